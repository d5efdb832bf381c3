"""Benchmark of ``stlagc_cli.monitor.temporal_robustness.temporal_robustness`` at scale.

A agents x K = 200 samples on a uniform grid over [0, 25], F[a,b]G[c,d] tasks drawn from 3
distinct interval sets (the rooms scenario's F[0,5]G[10,20] and two others), assigned to the
agents at random (the worst case for grouping: every group is scattered over all columns)
and, separately, in contiguous blocks (each group a slice: no gather).

Times are best-of-``--repeat`` wall-clock seconds and, to be comparable across machines,
ratios to a same-process baseline: one ``np.min(values, axis=0)`` over the same (K, A)
array (a single pass over the data). ``extra MiB`` is the peak of the memory the call
allocates (tracemalloc, untimed run), besides the (K, A) input; ``peak RSS`` includes the
input itself (1526 MiB at A = 10^6).

Usage::

    python benchmarks/bench_verify.py [--sizes 1000 100000 1000000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _record import write_record  # noqa: E402
from stlagc_cli.monitor.temporal_robustness import KIND_FG, TemporalSpec, temporal_robustness  # noqa: E402

INTERVALS = [(0.0, 5.0, 10.0, 20.0), (2.0, 6.0, 5.0, 15.0), (0.0, 10.0, 0.0, 10.0)]


def _best(f, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def _spec(assign: np.ndarray) -> TemporalSpec:
    iv = np.asarray(INTERVALS)[assign]
    return TemporalSpec(np.full(assign.size, KIND_FG, np.int8), iv[:, 0], iv[:, 1], iv[:, 2], iv[:, 3])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1_000, 100_000, 1_000_000])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    K = args.samples
    t = np.linspace(0.0, 25.0, K)
    rng = np.random.default_rng(0)
    print(f"K = {K} samples, FG tasks, {len(INTERVALS)} distinct interval sets {INTERVALS}")
    print(f"{'A':>9} {'layout':>10} {'baseline s':>11} {'verify s':>9} {'ratio':>7} {'ns/agent':>9} "
          f"{'extra MiB':>10} {'peak RSS MiB':>13}")
    table = []
    for A in args.sizes:
        values = rng.random((K, A))
        base = _best(lambda values=values: np.min(values, axis=0), args.repeat)
        for layout in ("random", "blocks"):
            assign = rng.integers(0, len(INTERVALS), A) if layout == "random" else np.arange(A) * len(INTERVALS) // A
            spec = _spec(assign)
            tracemalloc.start()  # numpy reports its allocations to tracemalloc
            res = temporal_robustness(t, values, spec)
            extra = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
            assert res.success, res.message
            sec = _best(lambda values=values, spec=spec: temporal_robustness(t, values, spec), args.repeat)
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            print(f"{A:>9} {layout:>10} {base:>11.4f} {sec:>9.3f} {sec / base:>7.1f} {sec / A * 1e9:>9.0f} "
                  f"{extra:>10.0f} {rss:>13.0f}")
            table.append({"A": A, "layout": layout, "baseline s": base, "verify s": sec, "ratio": sec / base,
                          "ns/agent": sec / A * 1e9, "extra MiB": extra, "peak RSS MiB": rss})
        values = None  # free the input before allocating the next one
    write_record("bench_verify", {"sizes": table}, notes=f"K = {K} samples, FG tasks, interval sets {INTERVALS}",
                 formats={"sizes": {"baseline s": ".4f", "verify s": ".3f", "ratio": ".1f", "ns/agent": ".0f",
                                    "extra MiB": ".0f", "peak RSS MiB": ".0f"}})


if __name__ == "__main__":
    main()
