"""Benchmark of issue 26, whole process: the stiff integrators side by side in one run.

Every configuration (case x solver) is one fresh process that does what ``stlagc simulate
SPEC --out DIR`` does (check, simulate, verdict, results directory written), so that its
wall time is what a user would time and its peak memory (``ru_maxrss``) its own. The
parent times the process from start to exit (``whole s``: interpreter start-up and
imports included); the child reports its phases: ``import`` (the package and numerics),
``check`` (compile and synthesise), ``simulate`` (the integrator; inside it the solver's own
phases: right-hand sides, Jacobians, LU, linear solves, other = the integrator's
bookkeeping), ``verdict + write`` (robustness, refinement, the results directory) and the
interpreter's start-up and exit (``whole`` minus the others).

Cases: ``example1``, ``robots``, ``robots_sample`` (the robots campaign's costliest sample:
a campaign of ``--campaign-samples`` samples of ``specs/robots.yaml``'s ``sweep:`` design,
seed 1, is run first and the sample with the most solver steps written as a scenario by
``stlagc sweep --sample K``), ``rooms1000`` and ``rooms1000_valve`` (the paper's valve
limit nu in [0, 1]), ``rooms3000``, ``rooms10000`` and ``rooms10000_valve`` (where the
size classes meet), ``rooms100000``, ``rooms1000000``.

Solvers: ``LeanBDF`` (``solver: BDF``, the code before issue 26), ``CVODE`` (``solver:
CVODE`` as shipped), ``CVODE-q2`` (CVODE capped at order 2) and ``Radau`` (scipy's, on the
small teams only). The verdict's smallest robustness is compared with a reference run
(LeanBDF at rtol 1e-10, atol 1e-12, in its own process) up to ``--ref-max-states`` states;
above, the solvers are compared with each other.

The paired rounds (``--rounds``, small cases only) alternate the solvers (A, B, A, B) and
keep each one's best whole-process time. The large cases run once each, last, under
``--big-timeout`` seconds. The run ends with a JSON record (``benchmarks/_record.py``).

Usage::

    python benchmarks/bench_stiff.py [--cases ...] [--rounds 3] [--big-timeout 900]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_START = time.perf_counter()
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _run import ROOT, in_subprocess, peak_rss_mib  # noqa: E402

VALVE = "    inputs: {lower: [0], upper: [1]}          # the valve nu in [0, 1] (Sec. V-A)\n"

#: case -> (spec, N or None, solvers, paired rounds at most)
CASES = {
    "example1": ("specs/example1.yaml", None, ("LeanBDF", "CVODE", "Radau"), 3),
    "robots": ("specs/robots.yaml", None, ("LeanBDF", "CVODE", "CVODE-q2", "Radau"), 3),
    "robots_sample": ("sample", None, ("LeanBDF", "CVODE", "CVODE-q2"), 3),
    "rooms1000": ("specs/rooms.yaml", 1000, ("LeanBDF", "CVODE"), 2),
    "rooms1000_valve": ("valve", 1000, ("LeanBDF", "CVODE"), 1),
    "rooms3000": ("specs/rooms.yaml", 3000, ("LeanBDF", "CVODE"), 2),
    "rooms10000": ("specs/rooms.yaml", 10_000, ("LeanBDF", "CVODE"), 2),
    "rooms10000_valve": ("valve", 10_000, ("LeanBDF", "CVODE"), 1),
    "rooms100000": ("specs/rooms.yaml", 100_000, ("LeanBDF", "CVODE"), 1),
    "rooms1000000": ("specs/rooms.yaml", 1_000_000, ("LeanBDF", "CVODE"), 1),
}
BIG = 100_000  # from this many states a case runs once, under --big-timeout

#: solver -> (options.simulation.solver, CVODE settings or None)
SOLVERS = {
    "LeanBDF": ("BDF", None),
    "Radau": ("Radau", None),
    "CVODE": ("CVODE", None),
    "CVODE-q2": ("CVODE", {"max_order": 2}),
}
PHASES = ("rhs", "jacobian", "lu", "linear_solves", "samples", "writing", "waiting", "other")


def _valve_spec(directory: Path) -> Path:
    text = (ROOT / "specs" / "rooms.yaml").read_text(encoding="utf-8")
    marker = "    dynamics: {model: thermal_room}"
    j = text.index("\n", text.index(marker)) + 1
    path = directory / "rooms_valve.yaml"
    path.write_text(text[:j] + VALVE + text[j:], encoding="utf-8")
    return path


def _stlagc(*args: str, timeout: float = 1800) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stlagc_cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def costliest_sample(directory: Path, samples: int) -> tuple[Path, dict]:
    """Run a campaign of ``samples`` samples of the robots' sweep design (seed 1, one worker)
    and write its sample with the most solver steps as a scenario; ``(path, what was chosen)``."""
    import pandas as pd

    out = directory / "campaign"
    t0 = time.perf_counter()
    proc = _stlagc("sweep", "specs/robots.yaml", "--samples", str(samples), "--seed", "1", "--workers", "1",
                   "--out", str(out))
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1):
        raise SystemExit(f"the campaign failed:\n{proc.stderr[-3000:]}")
    runs = pd.read_parquet(out / "runs.parquet")
    row = runs.sort_values(["steps", "sample"], ascending=[False, True]).iloc[0]
    k = int(row["sample"])
    path = directory / f"robots_sample{k}.yaml"
    proc = _stlagc("sweep", "specs/robots.yaml", "--samples", str(samples), "--seed", "1", "--sample", str(k),
                   "-o", str(path))
    if proc.returncode != 0:
        raise SystemExit(f"writing sample {k} failed:\n{proc.stderr[-3000:]}")
    return path, {"campaign_samples": samples, "campaign_wall_s": wall, "sample": k, "steps": int(row["steps"]),
                  "median_steps": float(runs["steps"].median()), "min_robustness": float(row["min_robustness"]),
                  "smallest_robustness_sample": int(runs.sort_values("min_robustness").iloc[0]["sample"])}


def one(spec: str, n: int | None, name: str, rtol: float | None, atol: float | None, out: str | None) -> dict:
    """In the fresh process: ``stlagc simulate`` of ``spec`` with solver ``name``, timed by phase."""
    t_import = time.perf_counter()
    from stlagc_cli import pipeline
    from stlagc_cli.run import RunOptions, SimulationOverrides, run_checked
    from stlagc_cli.simulation import cvode, integrate

    t_check = time.perf_counter()
    res = pipeline.check(spec, {} if n is None else {"N": float(n)})
    assert res.ok, res.message
    t_run = time.perf_counter()
    solver, settings = SOLVERS[name]
    if settings is not None:
        integrate.cvode_run = functools.partial(cvode.cvode_run, settings=settings)
    simulation: dict = {"solver": solver}
    if rtol is not None:
        simulation.update(rtol=rtol, atol=atol)
    result = run_checked(res, RunOptions(simulation=SimulationOverrides.from_mapping(simulation), out=out))
    t_end = time.perf_counter()
    assert result.verdict is not None and result.simulation is not None
    s = result.verdict["summary"]
    st = s["solver"]
    sim_wall = float(st["wall_time_s"])
    phases = {k: float(st["phases_s"].get(k, 0.0)) for k in PHASES}
    return {"solver": name, "states": res.plan.layout.n_state, "steps": st["steps"], "rhs": st["rhs_evaluations"],
            "jac": st["jacobian_evaluations"], "lu": st["lu_decompositions"],
            "linear_solver": st.get("linear_solver", "-"), "simulate_s": sim_wall, "solver_phases_s": phases,
            "whole_phases_s": {"import": t_check - t_import, "check": t_run - t_check, "simulate": sim_wall,
                               "verdict_write": (t_end - t_run) - sim_wall},
            "in_process_s": t_end - _START, "peak_rss_mib": peak_rss_mib(), "success": bool(result.simulation.success),
            "message": result.simulation.message[:120], "min_robustness": s["min_robustness"],
            "semantics": "continuous" if (s.get("robustness_refinement") or {}).get("continuous") else "samples",
            "satisfied": f"{s['satisfied']}/{s['total']}"}


def _configuration(spec: Path, n: int | None, name: str, timeout: float, rtol=None, atol=None) -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench-stiff-out-"))
    args = [str(spec), str(n or 0), name, str(rtol or 0), str(atol or 0), str(out / "results")]
    t0 = time.perf_counter()
    try:
        row = in_subprocess(Path(__file__), *args, timeout=timeout)
        row["whole_s"] = time.perf_counter() - t0
        row["whole_phases_s"]["startup_exit"] = row["whole_s"] - row["in_process_s"]
        row["status"] = "ok" if row["success"] else row["message"][:40]
    except subprocess.TimeoutExpired:
        row = {"solver": name, "whole_s": None, "status": f"timeout ({timeout:.0f} s)"}
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return row


def run_case(case: str, spec: Path, rounds: int, timeout: float, ref_max_states: int, ref_rtol: float) -> dict:
    _, n, solvers, most = CASES[case]
    from stlagc_cli.simulation import cvode

    if not cvode.available():
        solvers = tuple(s for s in solvers if not s.startswith("CVODE"))
    big = (n or 0) >= BIG
    best: dict[str, dict] = {}
    for _ in range(1 if big else min(rounds, most)):
        for name in solvers:
            row = _configuration(spec, n, name, timeout)
            if row["whole_s"] is None and name in best:
                continue
            if name not in best or (row["whole_s"] is not None and row["whole_s"] < best[name]["whole_s"]):
                best[name] = row
    runs = list(best.values())
    states = next((r["states"] for r in runs if "states" in r), n)
    reference = None
    if states is not None and states <= ref_max_states:
        reference = _configuration(spec, n, "LeanBDF", timeout, rtol=ref_rtol, atol=1e-12)
    return {"case": case, "states": states, "runs": runs, "reference": reference, "ref_rtol": ref_rtol}


def _fmt(v, spec=""):
    return "-" if v is None else format(v, spec)


def rows_of(results: list[dict]) -> tuple[list[dict], list[dict]]:
    """The record's tables: one row per (case, solver), and the phases of every run."""
    table, phases = [], []
    for c in results:
        base = next((r for r in c["runs"] if r["solver"] == "LeanBDF" and r.get("whole_s")), None)
        ref = c["reference"]
        cvode_rob = next((r.get("min_robustness") for r in c["runs"] if r["solver"] == "CVODE"), None)
        for r in c["runs"]:
            rob = r.get("min_robustness")
            against = ref.get("min_robustness") if ref else None
            if ref is None and r["solver"] == "LeanBDF":
                against = cvode_rob
            elif ref is None:
                against = base.get("min_robustness") if base else None
            diff = abs(rob - against) if rob is not None and against is not None else None
            table.append({
                "case": c["case"], "states": c["states"], "solver": r["solver"],
                "linear_solver": r.get("linear_solver"), "steps": r.get("steps"), "rhs": r.get("rhs"),
                "jacobians": r.get("jac"), "factorisations": r.get("lu"), "simulate_s": r.get("simulate_s"),
                "simulate_x_leanbdf": (r["simulate_s"] / base["simulate_s"]) if base and r.get("simulate_s") else None,
                "whole_s": r.get("whole_s"),
                "whole_x_leanbdf": (r["whole_s"] / base["whole_s"]) if base and r.get("whole_s") else None,
                "peak_rss_mib": r.get("peak_rss_mib"), "min_robustness": rob, "semantics": r.get("semantics"),
                "compared_with": "reference" if ref else "the other solver", "difference": diff,
                "within_1e-6": None if diff is None else diff <= 1e-6, "status": r["status"]})
            if "whole_phases_s" in r:
                phases.append({"case": c["case"], "solver": r["solver"], **{f"whole.{k}": v for k, v in
                               r["whole_phases_s"].items()}, **{f"simulate.{k}": v for k, v in
                               r["solver_phases_s"].items()}})
        if ref is not None:
            table.append({"case": c["case"], "states": c["states"],
                          "solver": f"reference (LeanBDF rtol {c['ref_rtol']:g})",
                          "linear_solver": None, "steps": ref.get("steps"), "rhs": ref.get("rhs"),
                          "jacobians": ref.get("jac"), "factorisations": ref.get("lu"),
                          "simulate_s": ref.get("simulate_s"), "simulate_x_leanbdf": None,
                          "whole_s": ref.get("whole_s"),
                          "whole_x_leanbdf": None, "peak_rss_mib": ref.get("peak_rss_mib"),
                          "min_robustness": ref.get("min_robustness"), "semantics": ref.get("semantics"),
                          "compared_with": None, "difference": None, "within_1e-6": None, "status": ref["status"]})
    return table, phases


def markdown(table: list[dict], phases: list[dict]) -> str:
    lines = ["| case | states | solver | lin. | steps | rhs | Jac | LU | simulate s | x | whole s | x | peak MiB | "
             "min robustness | diff | within 1e-6 | status |",
             "| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
             "| --- | --- |"]
    for r in table:
        lines.append(
            f"| {r['case']} | {_fmt(r['states'], ',')} | {r['solver']} | {r['linear_solver'] or '-'} | "
            f"{_fmt(r['steps'], ',')} | {_fmt(r['rhs'], ',')} | {_fmt(r['jacobians'], ',')} | "
            f"{_fmt(r['factorisations'], ',')} | {_fmt(r['simulate_s'], '.2f')} | "
            f"{_fmt(r['simulate_x_leanbdf'], '.2f')} | "
            f"{_fmt(r['whole_s'], '.2f')} | {_fmt(r['whole_x_leanbdf'], '.2f')} | {_fmt(r['peak_rss_mib'], '.0f')} | "
            f"{_fmt(r['min_robustness'], '.7f')} | {_fmt(r['difference'], '.1e')} | "
            f"{'-' if r['within_1e-6'] is None else ('yes' if r['within_1e-6'] else 'no')} | {r['status']} |")
    lines += ["", "Where the time went (s):"]
    for p in phases:
        parts = ", ".join(f"{k} {v:.2f}" for k, v in p.items() if k not in ("case", "solver") and v >= 0.005)
        lines.append(f"- {p['case']} {p['solver']}: {parts}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--rounds", type=int, default=3, help="paired rounds of a small case (at most its own)")
    ap.add_argument("--campaign-samples", type=int, default=24)
    ap.add_argument("--ref-rtol", type=float, default=1e-10)
    ap.add_argument("--ref-max-states", type=int, default=1000)
    ap.add_argument("--timeout", type=float, default=900, help="s, a small configuration")
    ap.add_argument("--big-timeout", type=float, default=900, help=f"s, a configuration of >= {BIG:,} states")
    ap.add_argument("--one", nargs=6, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        spec, n, name, rtol, atol, out = args.one
        print(json.dumps(one(spec, int(n) or None, name, float(rtol) or None, float(atol) or None, out)))
        return
    from _record import write_record

    work = Path(tempfile.mkdtemp(prefix="bench-stiff-"))
    notes = [f"load average at start {os.getloadavg()}"]
    chosen = None
    results = []
    for case in args.cases:
        spec, n = CASES[case][0], CASES[case][1]
        if spec == "valve":
            path = _valve_spec(work)
        elif spec == "sample":
            path, chosen = costliest_sample(work, args.campaign_samples)
            notes.append(f"robots_sample: sample {chosen['sample']} of a {chosen['campaign_samples']}-sample campaign "
                         f"(seed 1), the most steps ({chosen['steps']}; median {chosen['median_steps']:.0f}); the "
                         f"smallest robustness was sample {chosen['smallest_robustness_sample']}")
        else:
            path = ROOT / spec
        big = (n or 0) >= BIG
        t0 = time.perf_counter()
        load = os.getloadavg()
        results.append(run_case(case, path, args.rounds, args.big_timeout if big else args.timeout,
                                args.ref_max_states, args.ref_rtol))
        notes.append(f"{case}: {time.perf_counter() - t0:.0f} s, load average before {load[0]:.2f}")
        print(notes[-1], file=sys.stderr, flush=True)
    table, phases = rows_of(results)
    print(markdown(table, phases))
    notes.append(f"load average at end {os.getloadavg()}")
    tables = {"runs": table, "phases": phases}
    if chosen is not None:
        tables["robots_sample"] = [chosen]
    write_record("bench_stiff", tables, notes="; ".join(notes))
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
