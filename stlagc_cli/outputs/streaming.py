"""Streaming a run into its results directory: the samples go to disk as the integrator
passes them, in chunks, and are never held as whole (K, n) or (K, A) arrays.

:class:`RunStore` is the Zarr v3 group ``trajectory.zarr`` under a temporary name in the
results directory (``.trajectory.zarr.*.tmp``): ``simulate(..., stream=store)`` appends
``time_chunk`` samples at a time of ``x``, ``u``, ``rho_psi`` and ``rho_smooth``; the
funnel bounds are closed-form in time and never stored during the run
(``simulation.funnel_bounds``). The verdict then reads the store back in agent blocks
(``monitor.temporal_robustness`` and ``sampled_funnel_margin`` take any array that slices
in 2-D), which gives the very numbers of the in-memory run (min and max are exact, every
sample row is computed alone). :meth:`RunStore.publish` finally keeps what ``--save`` asks
for (writing the saved agents' funnel bounds) and renames the group to
``trajectory.zarr``; an interrupted run leaves only the temporary name, which
:meth:`RunStore.discard` (or the next run) removes.

The temporary arrays are compressed only when the group may be published as it is
(``whole``: every agent kept, the default up to 10,000 agents). Otherwise they are scratch,
written once and read once, and left raw: at 10^5 rooms the compressor was most of the
streaming time (zstd ~320 MB/s against ~860 MB/s raw, for 8 % less disk).

A small run is held, not streamed: its chunks stay in memory until they pass
:data:`HELD_BYTES` (64 MiB: rooms up to ~5,000 agents), and only then go to the temporary
group. A run that never passes it is published from memory by ``outputs.zarr_v3``, so it
imports neither zarr nor its write machinery (0.2 s and ~0.2 s of a 1000-room run), and
its verdict reads numpy arrays. Either way the published store is the same, array for array
and chunk for chunk; the arrays added at publication (the kept columns of a subset, the
funnel bounds, time, agents, slices) are always written by ``outputs.zarr_v3``.

Chunks hold about 2^17 elements (1 MiB of float64): ``time_chunk`` samples, at most 128
and fewer for wide runs (8 at 10^6 columns, so that a chunk of every array in memory
stays near 64 MiB), by as many columns as make up the rest (at least 1024).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..limits import LIMITS
from .store import STORE, ARRAY_DIMS, chunk_shape, compressors
from .zarr_v3 import ArrayWriter, fsync_tree, write_array, write_group

if TYPE_CHECKING:  # zarr is imported only by a run that streams (module docstring)
    import zarr

CHUNK_ELEMS = 1 << 17
HELD_BYTES = LIMITS.held_bytes  # a run's samples held in memory before the store is streamed (the default)
ROW_BUDGET = 1 << 23  # elements of one array's chunk of samples held in memory
_STREAMED = ("x", "u", "rho_psi", "rho_smooth")
_BOUNDS = ("funnel_lower", "funnel_upper")


def time_chunk_for(width: int) -> int:
    """Samples per streamed chunk for arrays of ``width`` columns at most."""
    return int(max(1, min(128, ROW_BUDGET // max(width, 1))))


class RunStore:
    """The temporary Zarr group a run writes into (module docstring).

    Parameters
    ----------
    directory : the results directory (must exist).
    n, m, A : states, inputs and agents of the run.
    whole : every agent will be kept (``--save``), so this group becomes ``trajectory.zarr``
        as it is: compress it as the published store is compressed.
    held_bytes : the samples are held in memory up to this many bytes, then streamed
        (``Limits.held_bytes``; 0: to disk from the first chunk).
    """

    def __init__(self, directory: Path, n: int, m: int, A: int, *, whole: bool = True,
                 held_bytes: int = HELD_BYTES):
        self.directory = Path(directory)
        _remove_stale(self.directory)
        self.path = Path(tempfile.mkdtemp(prefix=f".{STORE}.", suffix=".tmp", dir=self.directory))
        self.time_chunk = time_chunk_for(max(n, m, A))
        self.widths = {"x": n, "u": m, "rho_psi": A, "rho_smooth": A}
        self.whole = whole
        self.group: zarr.Group | None = None  # the zarr group, once the held samples pass HELD_BYTES
        self.arrays: dict = {}
        self.held: dict[str, list[np.ndarray]] | None = {name: [] for name in _STREAMED}
        self.held_bytes = 0
        self.held_limit = held_bytes
        self.rows = 0

    @property
    def streamed(self) -> bool:
        """True once the samples go to disk as they come (the run passed HELD_BYTES)."""
        return self.held is None

    @property
    def _streamed_group(self) -> zarr.Group:
        """:attr:`group`, for the code paths of a streamed run (``_spill`` opened it)."""
        if self.group is None:
            raise RuntimeError("the run is held in memory: it has no zarr group")
        return self.group

    def _open_group(self) -> None:
        import zarr

        codec = compressors() if self.whole else None
        try:
            group = self.group = zarr.open_group(store=str(self.path), mode="w", zarr_format=3)
            self.arrays = {name: group.create_array(name, shape=(0, w), dtype="float64",
                                                         chunks=self._chunks_of(w),
                                                         dimension_names=list(ARRAY_DIMS[name]),
                                                         fill_value=0.0, compressors=codec,
                                                         config={"write_empty_chunks": True})  # as zarr_v3 does
                           for name, w in self.widths.items()}
        except BaseException:
            self.discard()
            raise

    def _chunks_of(self, width: int) -> tuple[int, int]:
        """The chunks of a streamed array of ``width`` columns."""
        cols = max(1024, CHUNK_ELEMS // self.time_chunk)
        return self.time_chunk, max(1, min(cols, width))

    def write(self, t, x, u, rho_exact, rho_smooth) -> None:
        """Append the samples ``t`` (k,) with their arrays (k, n), (k, m), 2 x (k, A)."""
        k = len(t)
        if not k:
            return
        blocks = dict(zip(_STREAMED, (x, u, rho_exact, rho_smooth)))
        if self.held is not None:
            incoming = sum(np.asarray(b).nbytes for b in blocks.values())
            if self.held_bytes + incoming > self.held_limit:
                self._spill()
        if self.held is not None:  # copies: the caller reuses its buffers
            for name, block in blocks.items():
                self.held[name].append(np.array(block, dtype=float))
            self.held_bytes += incoming
        else:
            self._append(self.rows, blocks)
        self.rows += k

    def _append(self, start: int, blocks: dict) -> None:
        k = len(next(iter(blocks.values())))
        r = slice(start, start + k)
        for name, block in blocks.items():
            arr = self.arrays[name]
            arr.resize((start + k, arr.shape[1]))
            if arr.shape[1]:
                arr[r, :] = np.asarray(block)

    def _spill(self) -> None:
        """The samples would pass HELD_BYTES: open the group, write those held, stream from now on."""
        held, self.held = self.held, None
        assert held is not None  # write() spills only while it holds the samples
        self._open_group()
        if self.rows:
            self._append(0, {name: np.concatenate(blocks) for name, blocks in held.items()})

    def finish(self, samples: int) -> dict:
        """The arrays written, ``samples`` rows each: lazy ``zarr.Array`` when streamed, else numpy."""
        if samples != self.rows:
            raise RuntimeError(f"the stream holds {self.rows} samples, the run {samples}")
        if self.held is not None:
            self.arrays = {name: (np.concatenate(blocks) if blocks else np.zeros((0, self.widths[name])))
                           for name, blocks in self.held.items()}
            self.held = {name: [] for name in _STREAMED}
        return dict(self.arrays)

    def publish(self, target: Path, keep: dict[str, np.ndarray | None], extra: dict[str, np.ndarray],
                attrs: dict, bounds: dict | None = None) -> None:
        """Keep ``keep`` (array name -> the columns to keep, None: all; absent: dropped), add
        ``extra`` (small arrays: time, agent, slices), set ``attrs`` and rename to ``target``.
        ``bounds``: ``funnel_lower``/``funnel_upper`` as (K, A) arrays to index (the run's
        :class:`~stlagc_cli.simulation.funnel_bounds.FunnelBound`), written for the columns kept."""
        for name in _STREAMED:
            src = self.arrays[name]
            if name not in keep:
                if self.streamed:
                    del self._streamed_group[name]
                continue
            if keep[name] is None:  # every column: a streamed array stays as it was written
                if not self.streamed:
                    write_array(self.path / name, src, self._chunks_of(src.shape[1]), ARRAY_DIMS[name])
                continue
            cols = np.asarray(keep[name], np.int64)
            if not len(cols):
                data = np.zeros((src.shape[0], 0))
            elif self.streamed:
                data = src.get_orthogonal_selection((slice(None), cols))
            else:
                data = src[:, cols]
            if self.streamed:
                del self._streamed_group[name]
            self._put(name, data)
        for name in _BOUNDS:
            if name in keep:
                if bounds is None:
                    raise ValueError(f"publish keeps {name}: it needs the funnel bounds (bounds=)")
                self._put_bound(name, bounds[name], keep[name])
        for name, value in extra.items():
            self._put(name, np.asarray(value))
        write_group(self.path, attrs)
        fsync_tree(self.path)
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
            os.replace(target, old / "d")
            os.replace(self.path, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(self.path, target)

    def _put(self, name: str, value: np.ndarray) -> None:
        write_array(self.path / name, value, chunk_shape(name, value.shape), ARRAY_DIMS[name])

    def _put_bound(self, name: str, bound, cols: np.ndarray | None) -> None:
        """A funnel bound for the agents ``cols`` (None: all), computed a block of agents at a time."""
        cols = np.arange(bound.shape[1]) if cols is None else np.asarray(cols, np.int64)
        shape = (bound.shape[0], len(cols))
        chunks = chunk_shape(name, shape)
        arr = ArrayWriter(self.path / name, shape, chunks, np.float64, ARRAY_DIMS[name])
        step = max(1, (1 << 22) // max(1, shape[0]) // chunks[1]) * chunks[1]  # ~32 MiB, whole chunks
        for lo in range(0, len(cols), step):
            arr.write((0, lo), bound[:, cols[lo:lo + step]])

    def discard(self) -> None:
        """Remove the temporary group (an interrupted or failed run)."""
        shutil.rmtree(self.path, ignore_errors=True)


def reopened(directory: Path, sim, stream: RunStore | None = None):
    """``sim`` with its arrays those of the published ``trajectory.zarr`` of ``directory``:
    read lazily from it, or, when ``stream`` held the run in memory, its numpy arrays; an
    array the store does not hold for every agent is None. The funnel bounds stay ``sim``'s
    (closed-form, complete whatever was saved)."""
    import dataclasses

    fields = {"x": "x", "u": "u", "rho_exact": "rho_psi", "rho_smooth": "rho_smooth"}
    if stream is not None and not stream.streamed:
        attrs = json.loads((Path(directory) / STORE / "zarr.json").read_text())["attributes"]
        everyone = attrs.get("saved_agents") == attrs.get("n_agents")
        saved = set(attrs.get("saved_arrays", ()))
        return dataclasses.replace(sim, **{f: stream.arrays[name] if everyone and name in saved else None
                                           for f, name in fields.items()})
    import zarr

    group = zarr.open_group(store=str(Path(directory) / STORE), mode="r", zarr_format=3)
    everyone = group.attrs.get("saved_agents") == group.attrs.get("n_agents")
    return dataclasses.replace(sim, **{f: group[name] if everyone and name in group else None
                                       for f, name in fields.items()})


def _remove_stale(directory: Path) -> None:
    """Temporary stores of an earlier run that was killed (SIGKILL leaves them behind)."""
    for p in directory.glob(f".{STORE}.*"):
        if p.suffix in (".tmp", ".old"):
            shutil.rmtree(p, ignore_errors=True)
