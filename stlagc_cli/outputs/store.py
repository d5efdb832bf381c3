"""The trajectory store (``trajectory.zarr``) and the per-agent table (``agents.parquet``).

``trajectory.zarr`` is a Zarr v3 group, chunked and compressed (Blosc LZ4), that xarray, dask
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
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from .zarr_v3 import BLOSC, fsync_tree, write_array, write_group

STORE, TABLE = "trajectory.zarr", "agents.parquet"
ARRAY_GROUPS = {"x": ("x",), "u": ("u",), "rho": ("rho_psi", "rho_smooth"),
                "funnel": ("funnel_lower", "funnel_upper")}
ARRAY_DIMS = {"time": ("time",), "x": ("time", "state"), "u": ("time", "input"), "rho_psi": ("time", "agent"),
         "rho_smooth": ("time", "agent"), "funnel_lower": ("time", "agent"), "funnel_upper": ("time", "agent"),
         "agent": ("agent",), "state": ("state",), "input": ("input",), "x_slices": ("agent", "bound"),
         "u_slices": ("agent", "bound")}
# Chunks of about 1 MiB of float64: 128 samples by 1024 columns.
TIME_CHUNK, COLUMN_CHUNK = 128, 1024


def compressors():
    """The codec of the arrays zarr writes (the streamed group; ``outputs.zarr_v3`` writes the
    same, :data:`~stlagc_cli.outputs.zarr_v3.BLOSC`): Blosc's LZ4 after a byte shuffle.
    Measured on a rooms run's ``x`` and ``rho_psi`` (405 x 50,000 float64): 0.78 of the raw
    size at ~430 MB/s written, ~600 MB/s read, against zarr's default zstd (level 0): 0.92 at
    ~320 MB/s and ~200 MB/s (float64 trajectories compress poorly without the shuffle)."""
    from zarr.codecs import BloscCodec

    return (BloscCodec(**BLOSC),)


def chunk_shape(name: str, shape: tuple[int, ...]) -> tuple[int, ...]:
    dims = ARRAY_DIMS[name]
    return tuple(max(1, min(n, TIME_CHUNK if d == "time" else COLUMN_CHUNK if d != "bound" else 2))
                 for d, n in zip(dims, shape))


def write_store(path: Path, arrays: dict[str, np.ndarray], attrs: dict) -> None:
    """Write ``arrays`` (names of the module table) as the Zarr v3 group ``path``, all or nothing
    (written by ``outputs.zarr_v3``, as zarr writes it).

    Parameters
    ----------
    path : the store directory to create or replace; its parent must exist.
    arrays : name -> array, shapes as in the module table (any subset).
    attrs : JSON-able group attributes.
    """
    def write(tmp: Path) -> None:
        write_group(tmp, attrs)
        for name, value in arrays.items():
            value = np.asarray(value)
            write_array(tmp / name, value, chunk_shape(name, value.shape), ARRAY_DIMS[name])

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
        fsync_tree(tmp)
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


def read_store(path: Path, names: tuple[str, ...] | None = None) -> tuple[dict[str, object], dict]:
    """``(arrays, attrs)`` of a store: each array a lazy ``zarr.Array`` (index it for numpy)."""
    import zarr

    group = zarr.open_group(store=str(path), mode="r", zarr_format=3)
    keys = [k for k in group.array_keys() if names is None or k in names]
    return {k: group[k] for k in keys}, dict(group.attrs)


def write_table(path: Path, columns: Mapping[str, object], writer: Callable | None = None) -> None:
    """Write ``columns`` (equal lengths: numpy arrays, lists or pyarrow arrays) as the Parquet
    file ``path``, all or nothing (through ``writer``, default :func:`stlagc_cli.atomic.write_atomic`)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..atomic import write_atomic

    write_atomic = writer or write_atomic
    table = pa.table({k: arrow_column(v) for k, v in columns.items()})
    write_atomic(path, lambda fh: pq.write_table(table, fh, compression="zstd"))


def arrow_column(values):
    """``values`` (a numpy array or a list) as a pyarrow array, built from its buffers.

    ``pyarrow.array`` asks pandas whether the input is one of its types, which imports
    pandas when it is installed: 0.3 s, a tenth of a 1000-room run. Numbers and booleans
    are wrapped (NaN stays NaN, as ``pyarrow.array`` keeps it), texts (``str`` or None:
    null) encoded once per distinct value; anything else is left to ``pyarrow.array``.
    """
    import pyarrow as pa

    if isinstance(values, (pa.Array, pa.ChunkedArray)):
        return values
    if not isinstance(values, np.ndarray) and not len(values):  # pyarrow types [] as null
        return pa.array(values)
    try:
        v = np.asarray(values)
    except ValueError:  # ragged lists
        return pa.array(values)
    if v.dtype.kind == "U" and not isinstance(values, np.ndarray):
        v = np.array(values, dtype=object)  # numpy's fixed-width texts drop trailing "\x00"s
    if v.ndim == 1 and v.dtype == np.bool_:
        return pa.Array.from_buffers(pa.bool_(), len(v), [None, pa.py_buffer(np.packbits(v, bitorder="little"))])
    if v.ndim == 1 and v.dtype.kind in "iuf" and v.dtype.isnative:
        return pa.Array.from_buffers(pa.from_numpy_dtype(v.dtype), len(v),
                                     [None, pa.py_buffer(np.ascontiguousarray(v))])
    if v.ndim == 1 and v.dtype.kind in "OU":
        texts = strings_column(v)
        if texts is not None:
            return texts
    return pa.array(values)


def strings_column(v: np.ndarray):
    """A 1-D array of ``str``/None as a pyarrow string array (None if it holds anything else).

    Each distinct text is encoded once and the rows gathered through a dictionary, so that
    a column of 10^6 agents naming a few task rules costs one dict pass over its rows."""
    import pyarrow as pa

    obj = v.astype(object) if v.dtype.kind == "U" else v
    # None as a 0-d object array: numpy's stubs accept no bare None operand (the ufunc does, alike)
    absent = np.equal(obj, np.array(None, dtype=object))
    if absent.all():  # no text at all: pyarrow.array makes it a null column
        return None
    distinct, codes = _distinct_texts(obj[~absent])
    if distinct is None:
        return None
    data = [t.encode() for t in distinct]
    row_bytes = np.zeros(len(obj), np.int64)
    row_bytes[~absent] = np.array([len(b) for b in data], np.int64)[codes]
    offsets = np.concatenate([[0], np.cumsum(row_bytes)])
    if offsets[-1] >= 2**31:  # past a string array's 32-bit offsets
        return None
    # the rows' texts back to back (a null row holds none): built here rather than through
    # a dictionary array and ``cast``, which imports pyarrow.compute (~0.06 s)
    body = b"".join([data[c] for c in codes.tolist()])
    nulls = int(absent.sum())
    validity = pa.py_buffer(np.packbits(~absent, bitorder="little")) if nulls else None
    return pa.Array.from_buffers(pa.string(), len(obj), [validity, pa.py_buffer(offsets.astype(np.int32)),
                                                         pa.py_buffer(body)], null_count=nulls)


def _distinct_texts(present: np.ndarray):
    """``(distinct, codes)`` of an object array of texts: ``distinct[codes[k]] == present[k]``,
    or ``(None, None)`` when an element is not a ``str``. A dict pass (C-speed per element
    for repeated texts), not a sort of Python objects."""
    index: dict = {}
    try:
        codes = np.fromiter((index.setdefault(x, len(index)) for x in present), np.int32, len(present))
    except TypeError:
        return None, None
    distinct = list(index)
    if not all(isinstance(x, str) for x in distinct):
        return None, None
    return distinct, codes


def read_table(path: Path) -> dict[str, np.ndarray]:
    """The columns of a Parquet file as numpy arrays (strings as object arrays, nulls as None/NaN)."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}
