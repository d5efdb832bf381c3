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

Chunks hold about 2^17 elements (1 MiB of float64): ``time_chunk`` samples, at most 128
and fewer for wide runs (8 at 10^6 columns, so that a chunk of every array in memory
stays near 64 MiB), by as many columns as make up the rest (at least 1024).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .store import STORE, _DIMS, _fsync_tree, compressors

CHUNK_ELEMS = 1 << 17
ROW_BUDGET = 1 << 23  # elements of one array's chunk of samples held in memory
_STREAMED = ("x", "u", "rho_psi", "rho_smooth")
_BOUNDS = ("funnel_lower", "funnel_upper")


def time_chunk_for(width: int) -> int:
    """Samples per streamed chunk for arrays of ``width`` columns at most."""
    return int(max(1, min(128, ROW_BUDGET // max(width, 1))))


class RunStore:
    """The temporary Zarr group a streamed run writes into (module docstring).

    Parameters
    ----------
    directory : the results directory (must exist).
    n, m, A : states, inputs and agents of the run.
    whole : every agent will be kept (``--save``), so this group becomes ``trajectory.zarr``
        as it is: compress it as the published store is compressed.
    """

    def __init__(self, directory: Path, n: int, m: int, A: int, *, whole: bool = True):
        import zarr

        self.directory = Path(directory)
        _remove_stale(self.directory)
        self.path = Path(tempfile.mkdtemp(prefix=f".{STORE}.", suffix=".tmp", dir=self.directory))
        self.time_chunk = time_chunk_for(max(n, m, A))
        cols = max(1024, CHUNK_ELEMS // self.time_chunk)
        widths = {"x": n, "u": m, "rho_psi": A, "rho_smooth": A}
        codec = compressors() if whole else None
        try:
            self.group = zarr.open_group(store=str(self.path), mode="w", zarr_format=3)
            self.arrays = {name: self.group.create_array(name, shape=(0, w), dtype="float64",
                                                         chunks=(self.time_chunk, max(1, min(cols, w))),
                                                         dimension_names=list(_DIMS[name]), fill_value=0.0,
                                                         compressors=codec)
                           for name, w in widths.items()}
        except BaseException:
            self.discard()
            raise
        self.times: list[np.ndarray] = []
        self.rows = 0

    def write(self, t, x, u, rho_exact, rho_smooth) -> None:
        """Append the samples ``t`` (k,) with their arrays (k, n), (k, m), 2 x (k, A)."""
        k = len(t)
        if not k:
            return
        r = slice(self.rows, self.rows + k)
        for name, block in zip(_STREAMED, (x, u, rho_exact, rho_smooth)):
            arr = self.arrays[name]
            arr.resize((self.rows + k, arr.shape[1]))
            if arr.shape[1]:
                arr[r, :] = np.asarray(block)
        self.times.append(np.array(t, dtype=float))
        self.rows += k

    def finish(self, samples: int) -> dict:
        """The arrays written (lazy ``zarr.Array``), ``samples`` rows each."""
        if samples != self.rows:
            raise RuntimeError(f"the stream holds {self.rows} samples, the run {samples}")
        return dict(self.arrays)

    def publish(self, target: Path, keep: dict[str, np.ndarray | None], extra: dict[str, np.ndarray],
                attrs: dict, bounds: dict | None = None) -> None:
        """Keep ``keep`` (array name -> the columns to keep, None: all; absent: dropped), add
        ``extra`` (small arrays: time, agent, slices), set ``attrs`` and rename to ``target``.
        ``bounds``: ``funnel_lower``/``funnel_upper`` as (K, A) arrays to index (the run's
        :class:`~stlagc_cli.simulation.funnel_bounds.FunnelBound`), written for the columns kept."""
        for name in _STREAMED:
            if name not in keep:
                del self.group[name]
            elif keep[name] is not None:
                cols = np.asarray(keep[name], np.int64)
                src = self.arrays[name]
                data = src.get_orthogonal_selection((slice(None), cols)) if len(cols) else \
                    np.zeros((src.shape[0], 0))
                del self.group[name]
                self._put(name, data)
        for name in _BOUNDS:
            if name in keep:
                self._put_bound(name, bounds[name], keep[name])
        for name, value in extra.items():
            self._put(name, np.asarray(value))
        self.group.attrs.update(attrs)
        _fsync_tree(self.path)
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
            os.replace(target, old / "d")
            os.replace(self.path, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(self.path, target)

    def _put(self, name: str, value: np.ndarray) -> None:
        from .store import _chunks

        arr = self.group.create_array(name, shape=value.shape, dtype=value.dtype, chunks=_chunks(name, value.shape),
                                      dimension_names=list(_DIMS[name]), fill_value=0, compressors=compressors())
        if value.size:
            arr[...] = value

    def _put_bound(self, name: str, bound, cols: np.ndarray | None) -> None:
        """A funnel bound for the agents ``cols`` (None: all), computed a block of agents at a time."""
        from .store import _chunks

        cols = np.arange(bound.shape[1]) if cols is None else np.asarray(cols, np.int64)
        shape = (bound.shape[0], len(cols))
        chunks = _chunks(name, shape)
        arr = self.group.create_array(name, shape=shape, dtype="float64", chunks=chunks,
                                      dimension_names=list(_DIMS[name]), fill_value=0, compressors=compressors())
        step = max(1, (1 << 22) // max(1, shape[0]) // chunks[1]) * chunks[1]  # ~32 MiB, whole chunks
        for lo in range(0, len(cols), step):
            arr[:, lo:lo + step] = bound[:, cols[lo:lo + step]]

    def discard(self) -> None:
        """Remove the temporary group (an interrupted or failed run)."""
        shutil.rmtree(self.path, ignore_errors=True)


def reopened(directory: Path, sim):
    """``sim`` with its arrays read lazily from the published ``trajectory.zarr`` of
    ``directory``; an array the store does not hold for every agent is None. The funnel
    bounds stay ``sim``'s (closed-form, complete whatever was saved)."""
    import dataclasses

    import zarr

    group = zarr.open_group(store=str(Path(directory) / STORE), mode="r", zarr_format=3)
    everyone = group.attrs.get("saved_agents") == group.attrs.get("n_agents")
    fields = {"x": "x", "u": "u", "rho_exact": "rho_psi", "rho_smooth": "rho_smooth"}
    return dataclasses.replace(sim, **{f: group[name] if everyone and name in group else None
                                       for f, name in fields.items()})


def _remove_stale(directory: Path) -> None:
    """Temporary stores of an earlier run that was killed (SIGKILL leaves them behind)."""
    for p in directory.glob(f".{STORE}.*"):
        if p.suffix in (".tmp", ".old"):
            shutil.rmtree(p, ignore_errors=True)
