"""The grammar files and their LALR parsers, built once per machine and cached.

Building the LALR tables of ``grammar/stl.lark`` takes about 0.2 s, a quarter of a whole
``stlagc check`` process; loading them back takes a few milliseconds. So the first process
saves the built parser (:meth:`lark.Lark.save`) in the user's cache directory and later
ones load it (:meth:`lark.Lark.load`). The file name is a hash of everything the tables
depend on (grammar text, options, lark and Python versions), so an edited grammar or an
upgraded lark never loads stale tables; the file is written all or nothing
(``stlagc_cli.atomic``), so concurrent first runs cannot see half a file.

The cache is an optimisation only: an unwritable or missing directory (a read-only home,
a sandbox), or an unreadable or corrupt file, means the parser is built as before and
nothing is written. Lark's own ``cache=True`` is not used because it writes in place
(a concurrent reader sees half a file) and, by default, into the shared temporary
directory, where another user could plant the pickle it loads.

Where: ``$STLAGC_CACHE_DIR`` if set (an empty value turns the cache off), else
``$XDG_CACHE_HOME/stlagc``, else ``~/.cache/stlagc``.
"""

from __future__ import annotations

import hashlib
import os
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import lark

from ..atomic import write_atomic

__all__ = ["grammar_text", "cache_directory", "cached_parser"]


def grammar_text(name: str) -> str:
    """Text of ``grammar/<name>``; the wheel ships it as ``stlagc_cli/grammar/<name>``."""
    packaged = resources.files("stlagc_cli").joinpath("grammar", name)
    if packaged.is_file():
        return packaged.read_text(encoding="utf-8")
    checkout = Path(__file__).resolve().parents[2] / "grammar" / name
    return checkout.read_text(encoding="utf-8")


def cache_directory() -> Path | None:
    """The directory of stlagc's caches, or None when caching is turned off."""
    explicit = os.environ.get("STLAGC_CACHE_DIR")
    if explicit is not None:
        return Path(explicit) if explicit else None
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and os.path.isabs(xdg):  # the XDG spec says to ignore a relative value
        return Path(xdg) / "stlagc"
    try:
        return Path.home() / ".cache" / "stlagc"
    except RuntimeError:  # no home directory to be found
        return None


def cached_parser(name: str, **options: Any) -> lark.Lark:
    """``lark.Lark(grammar_text(name), **options)``, loaded from the cache when it was built before.

    ``options`` must be picklable values that decide the tables (``parser="lalr"`` is
    required: only LALR parsers can be saved); a parser loaded from the cache behaves as a
    freshly built one.
    """
    text = grammar_text(name)
    directory = cache_directory()
    if directory is None:
        return lark.Lark(text, **options)
    key = hashlib.sha256("\0".join([text, repr(sorted(options.items())), lark.__version__,
                                    sys.version.split()[0]]).encode()).hexdigest()[:24]
    path = directory / f"{Path(name).stem}-{key}.lark"
    try:
        with open(path, "rb") as fh:
            return lark.Lark.load(fh)
    except Exception:  # noqa: BLE001  missing, unreadable or corrupt: build afresh and replace it
        pass
    parser = lark.Lark(text, **options)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        write_atomic(path, parser.save)
    except OSError:
        pass  # a read-only or full cache directory: the next process builds the parser again
    return parser
