"""The trajectory store (``trajectory.zarr``) and the per-agent table (``agents.parquet``).

``trajectory.zarr`` is a Zarr v3 group, chunked and compressed (zstd), that xarray, dask
and plain ``zarr`` read lazily. Every array carries its ``dimension_names`` (the Zarr v3
form of xarray's ``_ARRAY_DIMENSIONS``), so ``xarray.open_zarr`` names the axes:

======================  ==================  ====================================================
array                   dimensions          what
======================  ==================  ====================================================
``time``                (time,)             sample times (``t`` of the report)
``x``                   (time, state)       the saved state columns
``u``                   (time, input)       the saved input columns
``rho_psi``             (time, agent)       exact robustness of each saved agent's psi
``rho_smooth``          (time, agent)       the smooth robustness the controller tracks
``funnel_lower/upper``  (time, agent)       the funnel bounds ``rho_max - gamma(t)``, ``rho_max``
``agent``               (agent,)            the saved agents' ids (a coordinate)
``state`` / ``input``   (state,) / (input,) each saved column's index in the full layout
``x_slices``            (agent, bound)      each saved agent's columns ``[start, stop)`` of ``x``
``u_slices``            (agent, bound)      the same for ``u``
======================  ==================  ====================================================

An array left out by ``--save`` is absent; the group's attributes say what was saved
(``saved_arrays``, ``saved_agents``) and the full run's sizes (``n_states``, ``n_inputs``,
``n_agents``). The group is written under a temporary name in the results directory and
renamed into place, so a reader never sees half a store.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

STORE, TABLE = "trajectory.zarr", "agents.parquet"
ARRAY_GROUPS = {"x": ("x",), "u": ("u",), "rho": ("rho_psi", "rho_smooth"),
                "funnel": ("funnel_lower", "funnel_upper")}
_DIMS = {"time": ("time",), "x": ("time", "state"), "u": ("time", "input"), "rho_psi": ("time", "agent"),
         "rho_smooth": ("time", "agent"), "funnel_lower": ("time", "agent"), "funnel_upper": ("time", "agent"),
         "agent": ("agent",), "state": ("state",), "input": ("input",), "x_slices": ("agent", "bound"),
         "u_slices": ("agent", "bound")}
# Chunks of about 1 MiB of float64: 128 samples by 1024 columns.
TIME_CHUNK, COLUMN_CHUNK = 128, 1024


def compressors():
    """The codec of every stored array: Blosc's LZ4 after a byte shuffle. Measured on a
    rooms run's ``x`` and ``rho_psi`` (405 x 50,000 float64): 0.78 of the raw size at
    ~430 MB/s written, ~600 MB/s read, against zarr's default zstd (level 0): 0.92 at
    ~320 MB/s and ~200 MB/s (float64 trajectories compress poorly without the shuffle)."""
    from zarr.codecs import BloscCodec

    return (BloscCodec(cname="lz4", clevel=5, shuffle="shuffle"),)


def _chunks(name: str, shape: tuple[int, ...]) -> tuple[int, ...]:
    dims = _DIMS[name]
    return tuple(max(1, min(n, TIME_CHUNK if d == "time" else COLUMN_CHUNK if d != "bound" else 2))
                 for d, n in zip(dims, shape))


def write_store(path: Path, arrays: dict[str, np.ndarray], attrs: dict) -> None:
    """Write ``arrays`` (names of the module table) as the Zarr v3 group ``path``, all or nothing.

    Parameters
    ----------
    path : the store directory to create or replace; its parent must exist.
    arrays : name -> array, shapes as in the module table (any subset).
    attrs : JSON-able group attributes.
    """
    import zarr

    def write(tmp: Path) -> None:
        group = zarr.open_group(store=str(tmp), mode="w", zarr_format=3)
        group.attrs.update(attrs)
        for name, value in arrays.items():
            value = np.asarray(value)
            arr = group.create_array(name, shape=value.shape, dtype=value.dtype, chunks=_chunks(name, value.shape),
                                     dimension_names=list(_DIMS[name]), fill_value=0, compressors=compressors())
            if value.size:
                arr[...] = value

    replace_directory(path, write)


def replace_directory(path: Path, write: Callable[[Path], object]) -> None:
    """Create or replace the directory ``path`` with what ``write(tmp)`` puts in ``tmp``.

    ``tmp`` is a fresh directory beside ``path``; on success it is renamed to ``path`` (an
    old ``path`` is first renamed aside, then removed), on any failure it is removed.
    """
    path = Path(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        write(tmp)
        _fsync_tree(tmp)
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=path.parent))
            os.replace(path, old / "d")
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _fsync_tree(root: Path) -> None:
    if os.name != "posix":
        return
    for dirpath, _, files in os.walk(root):
        for name in files:
            fd = os.open(os.path.join(dirpath, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


def read_store(path: Path, names: tuple[str, ...] | None = None) -> tuple[dict[str, object], dict]:
    """``(arrays, attrs)`` of a store: each array a lazy ``zarr.Array`` (index it for numpy)."""
    import zarr

    group = zarr.open_group(store=str(path), mode="r", zarr_format=3)
    keys = [k for k in group.array_keys() if names is None or k in names]
    return {k: group[k] for k in keys}, dict(group.attrs)


def write_table(path: Path, columns: dict[str, np.ndarray | list], writer: Callable | None = None) -> None:
    """Write ``columns`` (equal lengths: numpy arrays, lists or pyarrow arrays) as the Parquet
    file ``path``, all or nothing (through ``writer``, default :func:`stlagc_cli.atomic.write_atomic`)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..atomic import write_atomic

    write_atomic = writer or write_atomic
    table = pa.table({k: v if isinstance(v, (pa.Array, pa.ChunkedArray)) else pa.array(v) for k, v in columns.items()})
    write_atomic(path, lambda fh: pq.write_table(table, fh, compression="zstd"))


def read_table(path: Path) -> dict[str, np.ndarray]:
    """The columns of a Parquet file as numpy arrays (strings as object arrays, nulls as None/NaN)."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}
