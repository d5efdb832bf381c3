"""Benchmark of ``stlagc simulate``: the robots of Sec. V-B and the ring of rooms as N grows.

Each configuration runs in a fresh process. ``simulate s`` is the wall time of
``simulate.simulate`` (integration and post-processing, after start-up and ``check``);
``verify s`` the independent STL verdict; ``peak RSS`` the process's high-water mark
(including check). ``ctrl us/agent`` is the cost of the controller of eq. ``controller``
(``ClosedLoop.inputs``: robustness, gradients, eps, J, scatter, ``-g^T``) per agent per
evaluation, and ``rhs us/agent`` that of the whole vector field (f + g u + h), both the
best of many evaluations at x0. ``growth`` is the wall time per agent relative to the
smallest rooms N of the same command (1.0 = linear in N).

Targets (issue #3): robots <= 1 s; rooms N = 1000 <= 2 s, 10,000 <= 10 s, 100,000 <= 120 s
within 4 GiB. The throw-away prototype of DESIGN.md took 2.3 s (N = 1000) and 57 s
(N = 10,000) on a machine like this one.

Usage::

    python benchmarks/bench_simulate.py [--sizes 1000 10000 100000] [--no-robots] [--repeat 5]

With ``--baseline DIR`` (another checkout, e.g. the commit before a refactor) every
configuration also runs ``--rounds`` times in turn with DIR's own copy of this script (this
checkout, DIR, this checkout, ...: a fresh process each), and a table ``paired`` gives each
configuration's median ``simulate`` and verdict times and the ratio this/DIR.

The robots run ``--repeat`` times (best and median printed), then once more with the
float path switched off (``simulate(..., float_path=False)``): the vectorised numpy path,
the baseline, in the same process, and the script asserts the two trajectories are equal.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _record import write_record  # noqa: E402
from _run import ROOT, in_subprocess, peak_rss_mib  # noqa: E402

PROTOTYPE = {1000: 2.3, 10_000: 57.0}


def _best_call(f, seconds: float = 0.5) -> float:
    best, spent = float("inf"), 0.0
    while spent < seconds:
        t0 = time.perf_counter()
        f()
        dt = time.perf_counter() - t0
        best, spent = min(best, dt), spent + dt
    return best


def one(spec: str, n: int | None, repeat: int = 1) -> dict:
    from stlagc_cli import pipeline
    from stlagc_cli.simulation import integrate as simulate
    from stlagc_cli.simulation.controller import ClosedLoop
    from stlagc_cli.outputs.results_dir import make_verdict

    sets = {} if n is None else {"N": float(n)}
    res = pipeline.check(ROOT / spec, sets)
    assert res.ok
    walls, sim = [], None
    for _ in range(repeat):  # every run builds its own ClosedLoop: nothing is reused
        t0 = time.perf_counter()
        run = simulate.simulate(res.plan, res.funnels)
        walls.append(time.perf_counter() - t0)
        if walls[-1] == min(walls):
            sim = run  # the statistics reported are the fastest run's
    wall = min(walls)
    numpy_wall = None
    if repeat > 1:  # the same run on the vectorised numpy path only, in this process: the baseline
        t0 = time.perf_counter()
        base = simulate.simulate(res.plan, res.funnels, float_path=False)
        numpy_wall = time.perf_counter() - t0
        assert np.array_equal(base.x, sim.x), "the float path must reproduce the numpy path bit for bit"
    t0 = time.perf_counter()
    verdict = make_verdict(res, sim)
    vwall = time.perf_counter() - t0
    loop = ClosedLoop(res.plan, res.funnels)
    x0 = res.plan.x0
    A = res.plan.layout.n_agents
    ctrl = _best_call(lambda: loop.inputs(x0, 1.0)) / A
    rhs = _best_call(lambda: loop(1.0, x0)) / A
    s, st = verdict["summary"], sim.stats
    return {"spec": Path(spec).stem, "N": A, "simulate": wall, "median": float(np.median(walls)), "runs": len(walls),
            "first": walls[0],
            "numpy_path": numpy_wall, "integrate": st["wall_time_s"], "verify": vwall,
            "steps": st["steps"], "rhs": st["rhs_evaluations"], "jac": st["jacobian_evaluations"],
            "colours": st["colours"], "satisfied": s["satisfied"], "total": s["total"],
            "min_rob": s["min_robustness"], "ctrl_us": ctrl * 1e6, "rhs_us": rhs * 1e6, "rss": peak_rss_mib()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--no-robots", action="store_true")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--spec", default="specs/rooms.yaml", help=argparse.SUPPRESS)
    ap.add_argument("--repeat", type=int, default=5, help="runs of the robots (best and median reported)")
    ap.add_argument("--baseline", type=Path, help="another stlagc checkout to pair every configuration against")
    ap.add_argument("--rounds", type=int, default=5, help="with --baseline: runs of each side, alternating")
    args = ap.parse_args(argv)
    if args.one:
        n = None if args.sizes[0] == 0 else args.sizes[0]
        print(json.dumps(one(args.spec, n, args.repeat)))
        return
    rows = [] if args.no_robots else [in_subprocess(Path(__file__), "--spec", "specs/robots.yaml", "--sizes", "0",
                                                    "--repeat", str(args.repeat))]
    rows += [in_subprocess(Path(__file__), "--spec", "specs/rooms.yaml", "--sizes", str(n), "--repeat", "1")
             for n in args.sizes]
    rooms = [r for r in rows if r["spec"] == "rooms"]
    base = rooms[0]["simulate"] / rooms[0]["N"] if rooms else None
    print(f"{'spec':>7} {'N':>7} {'simulate s':>10} {'integr. s':>9} {'verify s':>8} {'steps':>6} {'RHS':>6} "
          f"{'Jac':>4} "
          f"{'col':>3} {'satisfied':>13} {'min rob':>8} {'ctrl us/agent':>13} {'rhs us/agent':>12} {'growth':>6} "
          f"{'vs prototype':>12} {'peak RSS MiB':>12}")
    table, paths = [], []
    for r in rows:
        growth = f"{r['simulate'] / r['N'] / base:.2f}" if base and r["spec"] == "rooms" else "-"
        proto = PROTOTYPE.get(r["N"]) if r["spec"] == "rooms" else None
        vs = f"{proto / r['simulate']:.1f}x faster" if proto else "-"
        table.append({"spec": r["spec"], "N": r["N"], "simulate s": r["simulate"], "integr. s": r["integrate"],
                      "verify s": r["verify"], "steps": r["steps"], "RHS": r["rhs"], "Jac": r["jac"],
                      "col": r["colours"], "satisfied": f"{r['satisfied']}/{r['total']}", "min rob": r["min_rob"],
                      "ctrl us/agent": r["ctrl_us"], "rhs us/agent": r["rhs_us"],
                      "growth": r["simulate"] / r["N"] / base if base and r["spec"] == "rooms" else None,
                      "vs prototype": proto / r["simulate"] if proto else None, "peak RSS MiB": r["rss"]})
        print(f"{r['spec']:>7} {r['N']:>7} {r['simulate']:>10.2f} {r['integrate']:>9.2f} {r['verify']:>8.2f} "
              f"{r['steps']:>6} {r['rhs']:>6} {r['jac']:>4} {r['colours']:>3} {r['satisfied']:>6}/{r['total']:<6} "
              f"{r['min_rob']:>8.4f} {r['ctrl_us']:>13.3f} {r['rhs_us']:>12.3f} {growth:>6} {vs:>12} {r['rss']:>12.0f}")
    for r in rows:
        if r["numpy_path"]:
            print(f"{r['spec']}: best of {r['runs']} runs {r['simulate']:.2f} s (median {r['median']:.2f} s, the first "
                  f"run of the process {r['first']:.2f} s); the same "
                  f"run on the numpy path only, in the same process: {r['numpy_path']:.2f} s "
                  f"({r['numpy_path'] / r['simulate']:.1f}x), identical trajectory")
            paths.append({"spec": r["spec"], "runs": r["runs"], "best s": r["simulate"], "median s": r["median"],
                          "first run s": r["first"], "numpy path s": r["numpy_path"],
                          "numpy / float path": r["numpy_path"] / r["simulate"], "same trajectory": "yes"})
    paired = _paired(args) if args.baseline else []
    two = {"simulate s": ".2f", "integr. s": ".2f", "verify s": ".2f"}
    write_record("bench_simulate", {"runs": table, **({"float and numpy paths": paths} if paths else {}),
                                    **({"paired": paired} if paired else {})},
                 formats={"runs": {**two, "min rob": ".4f", "ctrl us/agent": ".3f", "rhs us/agent": ".3f",
                                   "growth": ".2f", "vs prototype": ".1f", "peak RSS MiB": ".0f"},
                          "float and numpy paths": {"best s": ".2f", "median s": ".2f", "first run s": ".2f",
                                                    "numpy path s": ".2f", "numpy / float path": ".1f"},
                          "paired": {"simulate s": ".3f", "baseline simulate s": ".3f", "simulate ratio": ".3f",
                                     "verify s": ".3f", "baseline verify s": ".3f", "verify ratio": ".3f"}})


def _paired(args) -> list[dict]:
    """Every configuration against the baseline checkout's own script, alternating."""
    theirs = args.baseline.resolve() / "benchmarks" / "bench_simulate.py"
    configs = ([] if args.no_robots else [("specs/robots.yaml", 0)]) + [("specs/rooms.yaml", n) for n in args.sizes]
    rows = []
    print(f"\npaired against {args.baseline} ({args.rounds} rounds, alternating; medians)")
    for spec, n in configs:
        ours, base = [], []
        for _ in range(args.rounds):
            for script, into in ((Path(__file__), ours), (theirs, base)):
                into.append(in_subprocess(script, "--spec", spec, "--sizes", str(n), "--repeat", "1"))
        med = {k: float(np.median([r[k] for r in ours])) for k in ("simulate", "verify")}
        bmed = {k: float(np.median([r[k] for r in base])) for k in ("simulate", "verify")}
        same = all(r["steps"] == base[0]["steps"] and r["min_rob"] == base[0]["min_rob"] for r in ours + base)
        row = {"spec": Path(spec).stem, "N": ours[0]["N"], "rounds": args.rounds,
               "simulate s": med["simulate"], "baseline simulate s": bmed["simulate"],
               "simulate ratio": med["simulate"] / bmed["simulate"], "verify s": med["verify"],
               "baseline verify s": bmed["verify"], "verify ratio": med["verify"] / bmed["verify"],
               "same steps and robustness": "yes" if same else "no"}
        rows.append(row)
        print(f"{row['spec']:>7} {row['N']:>7}  simulate {row['simulate s']:.3f} s "
              f"vs {row['baseline simulate s']:.3f} s ({row['simulate ratio']:.3f}x)  "
              f"verdict {row['verify s']:.3f} s vs {row['baseline verify s']:.3f} s "
              f"({row['verify ratio']:.3f}x)  same steps and robustness: {row['same steps and robustness']}")
    return rows


if __name__ == "__main__":
    main()
