"""The one way this package writes a file: all or nothing.

The bytes go to a fresh temporary file in the target's own directory (so the rename
below never crosses a file system), are flushed and ``fsync``-ed, and the temporary is
renamed over the target with :func:`os.replace`; then the directory is ``fsync``-ed so
that the rename itself survives a crash. A reader therefore sees the old file or the
complete new one, never half a file; on any failure (a full disk, an exception in the
writer, Ctrl-C) the temporary is removed and the target is left as it was.

Used by the results directory (``verdict.json``, ``agents.parquet``, ...; the Zarr store is a
directory, renamed into place the same way by ``outputs.store``), the HTML
report, the emitted program and the parser cache.
"""

from __future__ import annotations

import functools
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

__all__ = ["write_atomic", "write_bytes_atomic", "write_text_atomic"]


def write_atomic(path: str | Path, write: Callable[[IO[bytes]], object]) -> None:
    """Create or replace ``path`` with what ``write(fh)`` writes to a binary file object.

    Parameters
    ----------
    path : the file to create or replace; its directory must exist.
    write : called once with a file object open for binary writing; whatever it raises
        propagates, with the temporary file removed and ``path`` untouched.

    Notes
    -----
    A replaced file keeps its permission bits; a new one gets ``0o666 & ~umask``, as
    ``open(path, "w")`` would give it (``mkstemp`` alone would make it ``0o600``).
    """
    path = Path(path)
    parent = path.parent
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~_umask()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_directory(parent)


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """:func:`write_atomic` of a bytes value."""
    write_atomic(path, lambda fh: fh.write(data))


def write_text_atomic(path: str | Path, text: str) -> None:
    """:func:`write_atomic` of a text, UTF-8, newlines written as ``\\n`` on every platform."""
    if not isinstance(text, str):  # checked first: no file is created for a wrong value
        raise TypeError(f"write_text_atomic expects str, not {type(text).__name__}")
    write_bytes_atomic(path, text.encode("utf-8"))


@functools.cache
def _umask() -> int:
    # The only portable way to read the umask is to set it; done once per process, since
    # another thread creating a file in between would get the temporary value.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _fsync_directory(directory: Path) -> None:
    """Make a rename in ``directory`` durable; best effort where the platform cannot."""
    if os.name != "posix":  # Windows cannot open a directory; NTFS journals the rename
        return
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a directory; the file itself is complete
    finally:
        os.close(fd)
