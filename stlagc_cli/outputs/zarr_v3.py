"""Zarr v3 arrays written without zarr: the published arrays of ``trajectory.zarr``.

Importing zarr costs ~0.2 s and its asynchronous array API a few milliseconds a call, which
was a fifth of a whole 1000-room ``stlagc simulate`` process and most of a 5-robot one. What
a results directory stores is simple enough to write directly, and this module writes it as
zarr itself would (``tests/test_zarr_v3.py`` compares the metadata and every chunk's bytes
with zarr's writer, and reads the stores back with zarr and xarray):

* a group: ``zarr.json`` with ``node_type: group`` and its attributes;
* arrays of a numeric or boolean dtype with a regular chunk grid, the default chunk key
  encoding (chunk ``(i, j)`` in ``c/i/j``), every chunk stored whole (an edge chunk padded
  with the fill value, which readers ignore), through the ``bytes`` codec (little endian)
  and Blosc's LZ4 after a byte shuffle (numcodecs, the library zarr calls for it).

Reading stays zarr's (``outputs.store.read_store``, ``stlagc_cli.results.open``); so does the
scratch group a large run streams into (``outputs.streaming``), which grows as it is written.
"""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path
from typing import Literal, TypedDict

import numpy as np


class BloscSettings(TypedDict):
    """The Blosc codec's configuration in ``zarr.json`` (zarr's ``BloscCodec`` keywords)."""

    cname: Literal["lz4", "lz4hc", "blosclz", "snappy", "zlib", "zstd"]
    clevel: int
    shuffle: Literal["noshuffle", "shuffle", "bitshuffle"]
    blocksize: int  # bytes; 0 lets Blosc choose


BLOSC: BloscSettings = {"cname": "lz4", "clevel": 5, "shuffle": "shuffle", "blocksize": 0}
_SHUFFLES = {"noshuffle": 0, "shuffle": 1, "bitshuffle": 2}


def write_group(path: Path, attrs: dict) -> None:
    """Create the group directory ``path`` (if needed) with ``attrs`` in its ``zarr.json``."""
    path.mkdir(parents=True, exist_ok=True)
    meta = {"attributes": attrs, "zarr_format": 3, "node_type": "group"}
    (path / "zarr.json").write_text(json.dumps(meta, indent=2, allow_nan=False))


class ArrayWriter:
    """One Zarr v3 array under ``path``, written a block of whole chunks at a time.

    Parameters
    ----------
    path : the array's directory (created; its parent is the group).
    shape, chunks : the array's shape and its chunk shape (same length).
    dtype : a numeric or boolean numpy dtype.
    dims : the ``dimension_names`` (xarray's axis names).
    compress : Blosc LZ4 + shuffle after the bytes codec (False: the bytes codec alone).
    fill_value : what a reader gives for a missing chunk (and what pads edge chunks).
    """

    def __init__(self, path: Path, shape: tuple[int, ...], chunks: tuple[int, ...], dtype, dims: tuple[str, ...],
                 *, compress: bool = True, fill_value=0):
        self.path, self.shape, self.chunks = Path(path), tuple(int(n) for n in shape), tuple(int(c) for c in chunks)
        self.dtype = np.dtype(dtype).newbyteorder("<")
        if self.dtype.kind not in "biuf":
            raise TypeError(f"zarr_v3 writes numeric arrays, not {self.dtype}")
        self.fill = self.dtype.type(fill_value)
        # One-byte types have no byte order: zarr then writes the bytes codec without one.
        codecs = [{"name": "bytes", "configuration": {"endian": "little"}} if self.dtype.itemsize > 1 else
                  {"name": "bytes"}]
        self.blosc = None
        if compress:
            from numcodecs import Blosc

            codecs.append({"name": "blosc", "configuration": {"typesize": self.dtype.itemsize, **BLOSC}})
            self.blosc = Blosc(cname=BLOSC["cname"], clevel=BLOSC["clevel"], shuffle=_SHUFFLES[BLOSC["shuffle"]],
                               blocksize=BLOSC["blocksize"])
        fill = bool(self.fill) if self.dtype.kind == "b" else self.fill.item()
        self.meta = {"shape": list(self.shape), "data_type": self.dtype.name,
                     "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": list(self.chunks)}},
                     "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
                     "fill_value": fill, "codecs": codecs, "attributes": {}, "dimension_names": list(dims),
                     "zarr_format": 3, "node_type": "array", "storage_transformers": []}
        self.path.mkdir(parents=True, exist_ok=True)
        self._write_meta()

    def _write_meta(self) -> None:
        (self.path / "zarr.json").write_text(json.dumps(self.meta, indent=2, allow_nan=False))

    def resize(self, shape: tuple[int, ...]) -> None:
        """Set the array's shape (chunks already written keep their place in the grid)."""
        self.shape = tuple(int(n) for n in shape)
        self.meta["shape"] = list(self.shape)
        self._write_meta()

    def write(self, origin: tuple[int, ...], block: np.ndarray) -> None:
        """Write ``block`` at ``origin``, a corner of the chunk grid; the block covers whole
        chunks, except where it reaches the end of the array in a dimension."""
        block = np.asarray(block)
        for d, (o, c, b, n) in enumerate(zip(origin, self.chunks, block.shape, self.shape)):
            if o % c or (b % c and o + b != n):
                raise ValueError(f"block {block.shape} at {origin} is not whole chunks of {self.chunks} "
                                 f"in dimension {d} of {self.shape}")
        first = [o // c for o, c in zip(origin, self.chunks)]
        counts = [-(-b // c) for b, c in zip(block.shape, self.chunks)]
        for index in itertools.product(*(range(k) for k in counts)):
            lo = [i * c for i, c in zip(index, self.chunks)]
            part = block[tuple(slice(a, a + c) for a, c in zip(lo, self.chunks))]
            self._write_chunk([f + i for f, i in zip(first, index)], part)

    def _write_chunk(self, index: list[int], part: np.ndarray) -> None:
        if part.shape != self.chunks:
            full = np.full(self.chunks, self.fill, self.dtype)
            full[tuple(slice(0, n) for n in part.shape)] = part
            part = full
        data = np.ascontiguousarray(part, self.dtype)
        payload = self.blosc.encode(data) if self.blosc is not None else data.tobytes()
        where = self.path.joinpath("c", *(str(i) for i in index[:-1]))
        where.mkdir(parents=True, exist_ok=True)
        with open(where / str(index[-1]) if index else self.path / "c", "wb") as fh:
            fh.write(payload)


def write_array(path: Path, value: np.ndarray, chunks: tuple[int, ...], dims: tuple[str, ...], *,
                compress: bool = True, fill_value=0) -> None:
    """Write the whole array ``value`` (a numpy array, in memory) as the Zarr v3 array ``path``."""
    value = np.asarray(value)
    writer = ArrayWriter(path, value.shape, chunks, value.dtype, dims, compress=compress, fill_value=fill_value)
    if value.size:
        writer.write((0,) * value.ndim, value)


def fsync_tree(root: Path) -> None:
    """fsync every file under ``root`` (POSIX), before the directory is renamed into place."""
    if os.name != "posix":
        return
    for dirpath, _, files in os.walk(root):
        for name in files:
            fd = os.open(os.path.join(dirpath, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
