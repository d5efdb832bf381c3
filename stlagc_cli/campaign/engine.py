"""Running a campaign on Dask: batches of samples, one Parquet file per finished batch.

* Without ``scheduler`` an in-process ``LocalCluster`` starts one single-threaded worker
  process per core; with it, the campaign is submitted to that running Dask cluster
  (``dask scheduler`` + ``dask worker`` processes) unchanged. The local workers run with
  :data:`WORKER_CONFIG`: Dask's sampling profiler off and its event-loop timers slowed down,
  because each wake-up of a worker's event loop takes the GIL from the simulation running in
  the worker's task thread (README, "Campaigns on a cluster", says how to start workers so).
* The context (checked plan, funnels, design) is scattered to the workers once; a task is
  a batch of sample indices, sized so that scheduling costs little next to simulating, the
  last batches shrinking to single samples (:func:`batch_layout`).
* Every finished batch is written by the client as ``DIR/batches/batch-NNNNNN.parquet``
  (temporary name, fsync, rename), so ``resume`` continues an interrupted campaign without
  redoing or duplicating a sample: a batch is either on disk whole or not at all. A batch
  whose worker dies is recomputed by Dask elsewhere; the client writes it once.
* At the end ``DIR/runs.parquet`` (one row per sample, in sample order) and
  ``DIR/summary.json`` are written; ``summary.json`` last, so its presence means complete.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from ..atomic import write_atomic
from ..json_numbers import NonFinite, json_number
from ..outputs.columns import SAMPLE_COLUMNS, names
from .sample import Context, run_sample

BATCHES = "batches"
RUNS, SUMMARY = "runs.parquet", "summary.json"


def run_batch(ctx: Context, indices: list[int]) -> list[dict]:
    """A Dask task: simulate the samples ``indices`` (values from (seed, index))."""
    return [run_sample(ctx, k) for k in indices]


TASKS_PER_WORKER = 25


def batch_size(design_batch: int | None, samples: int, workers: int) -> int:
    """Samples per task: the design's, or about :data:`TASKS_PER_WORKER` tasks per worker (at
    most 50 samples each), so that a task's own cost (scheduling, one Parquet file) stays a few
    milliseconds against seconds of simulation."""
    if design_batch:
        return int(design_batch)
    return max(1, min(50, math.ceil(samples / (TASKS_PER_WORKER * max(1, workers)))))


def batch_layout(size: int, samples: int, tail_workers: int | None = None) -> list[range]:
    """The campaign's batches: consecutive sample ranges covering ``range(samples)`` once.

    With ``tail_workers`` (the default batches) the last ones shrink, guided self-scheduling
    style: a batch takes ``ceil(rest / (2 * tail_workers))`` of the ``rest`` samples, at most
    ``size``. The campaign ends when the slowest worker finishes its last task, so with equal
    batches one worker idles about half a batch at the end (200 robots samples on 2 workers:
    batches of 4, ~2 samples idle, ~1 % of the wall time); with the shrinking tail the last
    tasks are single samples and the idle end is about half a sample. Dask runs the tasks in
    submission order, so the large batches go first. Without ``tail_workers`` (a batch size the
    design fixed) every batch but the last has ``size`` samples.
    """
    size = max(1, int(size))
    out, lo = [], 0
    while lo < samples:
        rest = samples - lo
        n = min(rest, size if tail_workers is None else min(size, max(1, math.ceil(rest / (2 * tail_workers)))))
        out.append(range(lo, lo + n))
        lo += n
    return out


def batch_path(directory: Path, b: int) -> Path:
    return directory / BATCHES / f"batch-{b:06d}.parquet"


def done_batches(directory: Path) -> set[int]:
    folder = directory / BATCHES
    if not folder.is_dir():
        return set()
    return {int(p.stem.split("-")[1]) for p in folder.glob("batch-*.parquet")}


def write_rows(path: Path, rows: list[dict]) -> None:
    """Sample rows as one Parquet file, atomically, with the columns of :func:`sample_schema`."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist(rows, schema=sample_schema(rows[0]))
    write_atomic(path, lambda f: pq.write_table(table, f))


def sample_schema(row: dict):
    """The ``pyarrow.Schema`` of a table of sample rows like ``row``: the columns
    :data:`~stlagc_cli.outputs.columns.SAMPLE_COLUMNS`, then one ``double`` per sampled
    dimension (the row's other keys, in its order)."""
    import pyarrow as pa

    fixed = names(SAMPLE_COLUMNS)
    missing = [k for k in fixed if k not in row]
    if missing:
        raise KeyError(f"a sample row without the columns {missing} (outputs/columns.py SAMPLE_COLUMNS)")
    return pa.schema([pa.field(c.name, c.arrow_type()) for c in SAMPLE_COLUMNS]
                     + [pa.field(k, pa.float64()) for k in row if k not in fixed])


def read_rows(paths: Iterable[Path]):
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = [pq.read_table(p) for p in sorted(paths)]
    return pa.concat_tables(tables, promote_options="default") if tables else None


@dataclasses.dataclass
class Progress:
    """A one-line progress bar on a terminal: samples done, violations so far, ETA."""

    total: int
    enabled: bool
    done: int = 0
    violations: int = 0
    start: float = dataclasses.field(default_factory=time.perf_counter)

    def update(self, rows: list[dict]) -> None:
        self.done += len(rows)
        self.violations += sum(not r.get("all_satisfied") for r in rows)
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done) if self.done else math.nan
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\rsweep [{bar:<30}] {self.done}/{self.total} samples, {self.violations} violations, "
                         f"ETA {eta:5.0f} s ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


# A worker's event loop (its main thread) wakes on timers: the sampling profiler every 10 ms,
# the tick every 20 ms, the memory monitor every 100 ms, the system monitor every 500 ms.
# Each wake-up takes the GIL from the task thread, and the simulation, a stream of small numpy
# calls each releasing the GIL, then hands it over at every call: measured in one robots
# worker, the loop thread woke ~2,800 times a second and a sample ran 1.2-1.7x slower in
# the task thread than in the loop thread of the same process. With these settings the loop
# thread used 0.03-0.05 s of CPU per 4-5 s batch (0.6 s before) and the two ran alike.
WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "5s",
                 "distributed.worker.memory.monitor-interval": "1s"}


def _client(scheduler: str | None, workers: int | None):
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="30s"), None
    # Ctrl-C on a terminal signals the whole process group: the worker processes are started
    # with SIGINT ignored (inherited across spawn), so that only the client stops, keeps the
    # finished batches and closes the cluster, instead of every worker printing a traceback.
    import signal
    import threading

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        with dask.config.set(WORKER_CONFIG):  # the nannies hand this config to their worker processes
            # silence_logs=CRITICAL: a worker whose scheduler closes first (Ctrl-C) logs its failed
            # heartbeat as an ERROR with a traceback; a sample's own failure reaches the client
            # as the task's exception, so nothing the user needs is lost
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=50)  # any free port: never 8787 taken
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


def run_campaign(ctx: Context, directory: str | Path, *, scheduler: str | None = None, workers: int | None = None,
                 resume: bool = False, progress: bool = False,
                 on_batch: Callable[[int, list[dict]], None] | None = None,
                 falsify: bool = False) -> dict:
    """Run every sample of ``ctx.design`` that is not on disk yet; return the summary.

    Parameters
    ----------
    ctx : Context
    directory : path
        The campaign directory (created). Without ``resume`` it must hold no batches.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default a LocalCluster.
    workers : int, optional
        LocalCluster worker processes (default: one per core).
    resume : bool
        Continue a campaign whose batches are partly on disk.
    falsify : bool
        After the Monte-Carlo samples (none when ``design.samples`` is 0), run the CMA-ES
        search of ``design.falsify`` on the same workers; writes ``DIR/falsify.parquet`` and
        the progress curve into ``summary.json``.

    With ``design.find`` (``sweep.find``), the bisection runs after them on the same workers
    (``campaign/find.py``); ``summary.json``'s ``find`` is its bracket and every point tried.

    Whatever ran, ``DIR/worst.yaml`` is the scenario of the row with the smallest
    robustness (Monte-Carlo or falsifier), which ``stlagc simulate`` reproduces.
    """
    from distributed import as_completed

    from .summary import write_summary

    directory = Path(directory)
    (directory / BATCHES).mkdir(parents=True, exist_ok=True)
    design = ctx.design
    done = done_batches(directory)
    if done and not resume:
        from ..diagnostics import UsageError, error

        raise UsageError(error("campaign-exists", f"{directory} already holds {len(done)} finished batch(es) of a "
                               "campaign", hint="pass --resume to continue it, or choose another --out"))
    (directory / SUMMARY).unlink(missing_ok=True)
    client, cluster = _client(scheduler, workers)
    bar = Progress(design.samples, progress)
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        size, tail = _resumed_layout(directory) or (batch_size(design.batch, design.samples, n_workers),
                                                    None if design.batch else n_workers)
        batches = [list(r) for r in batch_layout(size, design.samples, tail)]
        _write_manifest(directory, ctx, size, tail)
        todo = [b for b in range(len(batches)) if b not in done]
        bar.done = sum(len(batches[b]) for b in done if b < len(batches))
        shipped = client.scatter(ctx, broadcast=True)
        futures = {client.submit(run_batch, shipped, batches[b], key=f"stlagc-batch-{b}-{design.seed}",
                                 retries=2, pure=False): b for b in todo}
        for fut in as_completed(futures):
            b = futures[fut]
            rows = fut.result()
            write_rows(batch_path(directory, b), rows)
            bar.update(rows)
            if on_batch is not None:
                on_batch(b, rows)
        if falsify:
            found = _falsify_on(client, shipped, ctx, progress, _worst_values(ctx, directory, len(batches)))
        bracket = None
        if design.find is not None:  # the bisection of sweep.find: each point's K samples, one task each
            from .find import search as find_search

            def run_many(batch):
                return client.gather([client.submit(run_one, shipped, s, v, pure=False, retries=2,
                                                    key=f"stlagc-find-{s}-{float(v[design.find_index])!r}")
                                      for s, v in batch])

            bracket = find_search(ctx, run_many)
    finally:  # Ctrl-C or a failure: whole batches stay on disk, and nothing claims completeness

        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    import pyarrow.parquet as pq

    table = read_rows(batch_path(directory, b) for b in range(len(batches)))
    if table is None:  # a falsification only (no Monte-Carlo samples): an empty table of the same columns
        table = _empty_table(ctx)
    table = table.sort_by("sample")
    write_atomic(directory / RUNS, lambda f: pq.write_table(table, f))
    falsification = None
    candidates = []
    if falsify:
        candidates = found.pop("rows")
        if candidates:
            write_rows(directory / FALSIFY, candidates)
        best = found.pop("best")
        falsification = {**found, "best_sample": None if best is None else int(best["sample"]),
                         "best_objective": json_number(found["best_objective"], NonFinite.NULL),
                         # a refused candidate scores inf: null
                         "curve": [json_number(v, NonFinite.NULL) for v in found["curve"]]}
    _write_worst(directory, ctx, table.to_pylist() + candidates)
    return write_summary(directory, ctx, table, falsification, bracket)


FALSIFY, WORST = "falsify.parquet", "worst.yaml"


def _empty_table(ctx: Context):
    return sample_schema(run_sample(ctx, 0)).empty_table()


def _worst_values(ctx: Context, directory: Path, n_batches: int):
    """The sampled values of the Monte-Carlo row of smallest robustness (None without one)."""
    import numpy as np

    table = read_rows(batch_path(directory, b) for b in range(n_batches))
    rows = [] if table is None else [r for r in table.to_pylist() if r["min_robustness"] is not None
                                     and math.isfinite(r["min_robustness"])]
    if not rows:
        return None
    worst = min(rows, key=lambda r: (r["min_robustness"], r["sample"]))
    return np.array([worst[d.name] for d in ctx.design.dimensions], float)


def _falsify_on(client, shipped, ctx: Context, progress: bool, start=None) -> dict:
    """The CMA-ES search, every generation's candidates as one Dask task each."""
    from .falsify import falsify as search

    spec = ctx.design.falsify
    if spec is None:  # run_sweep_command gives --falsify a default Falsify()
        raise ValueError("the campaign's design has no sweep.falsify to search with")

    def evaluate_many(batch):
        futures = [client.submit(run_one, shipped, k, v, key=f"stlagc-falsify-{k}-{ctx.design.seed}", pure=False,
                                 retries=2) for k, v in batch]
        return client.gather(futures)

    def show(k, best):
        if progress:
            sys.stderr.write(f"\rfalsify: {k}/{spec.budget} simulations, smallest {best:.4g} ")
            sys.stderr.flush()

    try:
        return search(ctx, evaluate_many, show, start)
    finally:
        if progress:
            sys.stderr.write("\n")


def run_one(ctx: Context, index: int, values) -> dict:
    """A Dask task: one candidate of the falsifier (its values given, not drawn)."""
    return run_sample(ctx, index, values)


def _write_worst(directory: Path, ctx: Context, rows: list[dict]) -> None:
    """``DIR/worst.yaml``: the row of smallest robustness, as a scenario ``stlagc simulate`` reproduces."""
    import numpy as np

    from .scenario_out import sample_scenario

    scored = [r for r in rows if r.get("min_robustness") is not None and math.isfinite(r["min_robustness"])]
    if not scored:
        return
    worst = min(scored, key=lambda r: (r["min_robustness"], r["sample"]))
    values = np.array([worst[d.name] for d in ctx.design.dimensions], float)
    text = sample_scenario(ctx, int(worst["sample"]), values)
    write_atomic(directory / WORST, lambda f: f.write(text.encode()))


def _resumed_layout(directory: Path) -> tuple[int, int | None] | None:
    """A resumed campaign keeps its batches (size and shrinking tail), whatever the number of
    workers now: (size, tail_workers) from ``DIR/campaign.json``, or None for a new campaign."""
    path = directory / "campaign.json"
    manifest = json.loads(path.read_text()) if path.exists() else {}
    batch, tail = manifest.get("batch"), manifest.get("tail_workers")
    if not isinstance(batch, int):
        return None
    return batch, (tail if isinstance(tail, int) else None)


def _write_manifest(directory: Path, ctx: Context, size: int, tail_workers: int | None) -> None:
    """What the batches on disk were computed for, so ``resume`` refuses another campaign."""
    design = ctx.design
    manifest = {"scenario": ctx.source[0], "seed": design.seed, "samples": design.samples, "batch": size,
                "dimensions": [d.name for d in design.dimensions]}
    if tail_workers is not None:  # the layout of batch_layout's shrinking tail
        manifest["tail_workers"] = tail_workers
    path = directory / "campaign.json"
    if path.exists():
        old = json.loads(path.read_text())
        if old != manifest:
            from ..diagnostics import UsageError, error

            raise UsageError(error("campaign-mismatch", f"{directory} holds batches of another campaign "
                                   f"(seed {old.get('seed')}, {old.get('samples')} samples, batch {old.get('batch')})",
                                   hint="resume with the same scenario, seed, samples and batch size, or use a "
                                        "new --out"))
        return
    write_atomic(path, lambda f: f.write(json.dumps(manifest, indent=1).encode()))


def sequential(ctx: Context, indices: Iterable[int]) -> list[dict]:
    """The same samples in this process, one after another (the benchmark's baseline)."""
    return [run_sample(ctx, k) for k in indices]

