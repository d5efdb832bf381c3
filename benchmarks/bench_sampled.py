"""Sampled-data control against the continuous loop, paired in one process (issue 24, item 7).

    python benchmarks/bench_sampled.py [--N 100000] [--skip-robots]

Rooms (``specs/rooms.yaml --set N=...``): the continuous run as shipped, then the same
scenario with ``options.control.period: 0.1``. The rooms' funnels were synthesised for the
continuous loop, and a held input leaves them at t = 0.107 s (the run stops there), so a
third run, the deployment's view, saturates the valve to [0, 1] (the paper's own range) and
continues past funnel exits (``on_funnel_exit: continue``) to the horizon: the full-length
sampled run. Robots (``specs/robots.yaml``): continuous against 30 Hz (``period: 0.033``)
and 1 kHz; both leave a funnel at t = 1.71 s (continuing past it, the held input at the
edge's gain, ~1e9, makes every piece crawl: not a run worth timing). Prints wall times and the ratios sampled /
continuous (target: rooms <= 0.5, robots <= 1).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from _record import write_record
from stlagc_cli import pipeline
from stlagc_cli.compiler.control import ControlPlan
from stlagc_cli.simulation.integrate import simulate

ROOT = Path(__file__).resolve().parent.parent


def sampled(plan, period):
    A = plan.layout.n_agents
    return dataclasses.replace(plan, control=ControlPlan(np.full(A, period), np.zeros(A), np.zeros(A)))


def timed(label, plan, funnels, options=None, base=None, table=None):
    t0 = time.perf_counter()
    sim = simulate(plan, funnels, options=options)
    wall = time.perf_counter() - t0
    if table is not None:
        table.append({"run": label, "wall s": wall, "to t": float(sim.t[-1]), "steps": sim.stats["steps"],
                      "rhs": sim.stats["rhs_evaluations"], "ratio": wall / base if base else None,
                      "phases (s)": {k: round(v, 2) for k, v in sim.stats["phases_s"].items()}})
    ratio = f"  ratio {wall / base:.3f}" if base else ""
    print(f"{label:58s} {wall:8.2f} s  to t = {sim.t[-1]:.4g}  steps {sim.stats['steps']:6d}  "
          f"rhs {sim.stats['rhs_evaluations']:7d}{ratio}", flush=True)
    print("    phases:", {k: round(v, 2) for k, v in sim.stats["phases_s"].items()}, flush=True)
    return wall


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=10000)
    ap.add_argument("--skip-robots", action="store_true")
    args = ap.parse_args()
    table: list[dict] = []
    r = pipeline.check(ROOT / "specs" / "rooms.yaml", {"N": float(args.N)})
    base = timed(f"rooms N={args.N} continuous (as shipped)", r.plan, r.funnels, table=table)
    timed("rooms period 0.1 s (stops at the funnel exit)", sampled(r.plan, 0.1), r.funnels, base=base, table=table)
    opts = r.plan.options.simulation.model_copy(update={"saturation": (0.0, 1.0), "on_funnel_exit": "continue"})
    timed("rooms period 0.1 s, valve [0, 1], continue to the horizon", sampled(r.plan, 0.1), r.funnels, opts,
          base=base, table=table)
    if not args.skip_robots:
        r = pipeline.check(ROOT / "specs" / "robots.yaml")
        base = timed("robots continuous", r.plan, r.funnels, table=table)
        timed("robots 30 Hz (stops at the funnel exit)", sampled(r.plan, 0.033), r.funnels, base=base, table=table)
        timed("robots 1 kHz (stops at the funnel exit)", sampled(r.plan, 0.001), r.funnels, base=base, table=table)
    write_record("bench_sampled", {"runs": table}, notes="continuous and sampled runs back to back in one process",
                 formats={"runs": {"wall s": ".2f", "to t": ".4g", "ratio": ".3f"}})


if __name__ == "__main__":
    main()
