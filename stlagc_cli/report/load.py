"""Reading a results directory and writing the report atomically."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from ..atomic import write_text_atomic

CHECK, VERDICT, TRAJECTORY = "check.json", "verdict.json", "trajectory.npz"


def _read_json(path: Path) -> dict:
    with path.open(encoding="utf-8") as fh:
        return json.load(fh)  # accepts Infinity/NaN as Python's json.dumps writes them


def _npz_member_memmap(path: Path, info: zipfile.ZipInfo) -> np.ndarray | None:
    """A read-only memmap of an uncompressed ``.npy`` member of an ``.npz``, else None."""
    if info.compress_type != zipfile.ZIP_STORED or info.flag_bits & 0x1:
        return None
    with path.open("rb") as fh:
        fh.seek(info.header_offset)
        local = fh.read(30)
        if local[:4] != b"PK\x03\x04":
            return None
        name_len = int.from_bytes(local[26:28], "little")
        extra_len = int.from_bytes(local[28:30], "little")
        start = info.header_offset + 30 + name_len + extra_len
        fh.seek(start)
        try:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                return None
        except ValueError:
            return None
        if dtype.hasobject:
            return None
        offset = fh.tell()
    if int(np.prod(shape)) == 0:
        return np.zeros(shape, dtype=dtype)
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape,
                     order="F" if fortran else "C")


def load_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of ``trajectory.npz``. Uncompressed members are memory-mapped, so a
    report of 100,000 agents reads only the columns it plots."""
    path = Path(path)
    out: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(path) as zf:
        infos = {i.filename: i for i in zf.infolist()}
    lazy = None
    for fname, info in infos.items():
        if not fname.endswith(".npy"):
            continue
        key = fname[:-4]
        arr = _npz_member_memmap(path, info)
        if arr is None:
            if lazy is None:
                lazy = np.load(path, allow_pickle=False)
            arr = lazy[key]
        out[key] = arr
    return out


def load_results(directory: str | Path) -> tuple[dict, dict | None, dict[str, np.ndarray] | None]:
    """``(check, verdict, trajectory)`` from a results directory; the last two may be None."""
    d = Path(directory)
    if not (d / CHECK).is_file():
        raise FileNotFoundError(f"{d / CHECK}: no check.json in the results directory "
                                "(write it with `stlagc check --json`)")
    check = _read_json(d / CHECK)
    verdict = _read_json(d / VERDICT) if (d / VERDICT).is_file() else None
    traj = load_trajectory(d / TRAJECTORY) if (d / TRAJECTORY).is_file() else None
    return check, verdict, traj


def write_report(path: str | Path, html: str) -> None:
    """Write ``html`` to ``path`` (UTF-8) all or nothing; missing directories are created."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, html)
