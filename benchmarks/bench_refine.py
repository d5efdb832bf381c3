"""Benchmark of the verdict between the samples (``stlagc_cli.monitor.refine``, issue 22 item 5).

For each shipped scenario (example1, the robots, rooms N = 1000), in one process and after
``check``: ``simulate`` + ``verdict_and_columns`` with the step interpolants kept and the
robustness refined (the default), and with none kept (``between.INTERPOLANT_BYTES = 0``:
the integrator builds no extra interpolant and the verdict is the sampled one, as before
the refinement). Best of ``--repeat`` of each, alternated. Printed: both wall times, their
ratio (target <= 1.10), the verdict's own share in each, and what the refinement did (points
added, rounds, largest |refined - sampled|).

Usage::

    python benchmarks/bench_refine.py [--repeat 5] [--cpu]

``--cpu`` times the process's CPU time instead of the wall clock: on a machine other jobs
load, the wall time of either configuration varies by more than the 10 % measured.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _record import write_record  # noqa: E402
from stlagc_cli.outputs.results_dir import verdict_and_columns  # noqa: E402
from stlagc_cli.pipeline import check  # noqa: E402
from stlagc_cli.simulation import between  # noqa: E402
from stlagc_cli.simulation.integrate import simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CLOCK = time.perf_counter
SCENARIOS = [("example1", "specs/example1.yaml", {}), ("robots", "specs/robots.yaml", {}),
             ("rooms N=1000", "specs/rooms.yaml", {"N": 1000})]


def _once(result, keep: bool) -> tuple[float, float, dict]:
    saved = between.INTERPOLANT_BYTES
    between.INTERPOLANT_BYTES = saved if keep else 0
    try:
        t0 = CLOCK()
        sim = simulate(result.plan, result.funnels)
        t1 = CLOCK()
        verdict = verdict_and_columns(result, sim, 10_000)[0]
        t2 = CLOCK()
    finally:
        between.INTERPOLANT_BYTES = saved
    return t2 - t0, t2 - t1, verdict["summary"]["robustness_refinement"]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cpu", action="store_true", help="process CPU time instead of wall time (a loaded machine)")
    args = ap.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if args.cpu else time.perf_counter
    print(f"{'CPU' if args.cpu else 'wall'} time, best of {args.repeat}")
    print(f"{'scenario':<14} {'sampled s':>10} {'refined s':>10} {'ratio':>6} {'verdict s':>10} {'(refined)':>10} "
          f"{'points':>7} {'rounds':>6} {'largest diff':>13}")
    table = []
    for name, path, sets in SCENARIOS:
        result = check(str(ROOT / path), sets)
        best = {True: (float("inf"), 0.0, {}), False: (float("inf"), 0.0, {})}
        for _ in range(args.repeat):
            for keep in (False, True):
                run = _once(result, keep)
                if run[0] < best[keep][0]:
                    best[keep] = run
        (plain, plain_verdict, _), (refined, verdict_s, info) = best[False], best[True]
        print(f"{name:<14} {plain:>10.3f} {refined:>10.3f} {refined / plain:>6.3f} {plain_verdict:>10.3f} "
              f"{verdict_s:>10.3f} "
              f"{info['points_added']:>7} {info['rounds']:>6} {info['largest_difference']:>13.3g}")
        table.append({"scenario": name, "sampled s": plain, "refined s": refined, "ratio": refined / plain,
                      "verdict s": plain_verdict, "(refined)": verdict_s, "points": info["points_added"],
                      "rounds": info["rounds"], "largest diff": info["largest_difference"]})
    write_record("bench_refine", {"scenarios": table}, notes=f"{'CPU' if args.cpu else 'wall'} time, best of "
                 f"{args.repeat}", formats={"scenarios": {"sampled s": ".3f", "refined s": ".3f", "ratio": ".3f",
                                                          "verdict s": ".3f", "(refined)": ".3f",
                                                          "largest diff": ".3g"}})


if __name__ == "__main__":
    main()
