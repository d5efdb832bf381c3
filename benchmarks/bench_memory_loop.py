"""Memory of many check + simulate runs in one process (issue 8 item 5).

A sweep calls the pipeline thousands of times in one process; no cache may keep the old
plans alive. This runs ``check`` + ``simulate`` of ``specs/example1.yaml`` (horizon 1 s)
``--loops`` times and prints the resident set size and the live lowered-expression nodes
after a warm-up and at the end. Flat means: the same node count, RSS within a few MiB.

Usage::

    python benchmarks/bench_memory_loop.py [--loops 1000] [--horizon 1.0]
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _record import write_record  # noqa: E402
from _run import ROOT  # noqa: E402


def rss_mib() -> float:
    """The current (not peak) resident set size, from /proc (Linux)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    import os

    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loops", type=int, default=1000)
    ap.add_argument("--horizon", type=float, default=1.0)
    ap.add_argument("--warmup", type=int, default=10)
    args = ap.parse_args(argv)

    from stlagc_cli.expr.lowered import Const, Leaf, Op
    from stlagc_cli.pipeline import check
    from stlagc_cli.simulation import integrate

    def once() -> None:
        res = check(ROOT / "specs" / "example1.yaml")
        options = res.plan.options.simulation.model_copy(update={"horizon": args.horizon})
        integrate.simulate(res.plan, res.funnels, options=options)

    def state() -> tuple[float, int]:
        gc.collect()
        return rss_mib(), sum(1 for o in gc.get_objects() if isinstance(o, (Op, Leaf, Const)))

    for _ in range(args.warmup):
        once()
    rss0, nodes0 = state()
    t0 = time.perf_counter()
    for _ in range(args.loops):
        once()
    wall = time.perf_counter() - t0
    rss1, nodes1 = state()
    print(f"{args.loops} x check+simulate (example1, horizon {args.horizon}): {wall:.1f} s, "
          f"{1e3 * wall / args.loops:.0f} ms per run")
    print(f"RSS after warm-up {rss0:.1f} MiB, after the loop {rss1:.1f} MiB ({rss1 - rss0:+.1f} MiB)")
    print(f"live lowered nodes after warm-up {nodes0}, after the loop {nodes1}")
    write_record("bench_memory_loop", {"loop": [{"loops": args.loops, "horizon": args.horizon, "wall s": wall,
                                                 "ms per run": 1e3 * wall / args.loops, "RSS after warm-up MiB": rss0,
                                                 "RSS after the loop MiB": rss1, "RSS change MiB": rss1 - rss0,
                                                 "nodes after warm-up": nodes0, "nodes after the loop": nodes1}]},
                 notes="check + simulate of specs/example1.yaml in one process",
                 formats={"loop": {"wall s": ".1f", "ms per run": ".0f", "RSS after warm-up MiB": ".1f",
                                   "RSS after the loop MiB": ".1f", "RSS change MiB": "+.1f"}})


if __name__ == "__main__":
    main()
