"""Benchmark of issue 26: today's integrator (``LeanBDF``) against SUNDIALS CVODE (scikit-sundae)
and scipy's Radau, side by side, on the shipped scenarios.

Every case runs in its own process (``--one CASE``); inside it the solvers alternate
(A, B, A, B, ... ``--repeat`` rounds), each run building its own closed loop, so that the
ratios compare runs on the same machine state. Per solver: steps, right-hand sides,
Jacobians, factorisations, the best wall time of ``simulate`` and where it went (phases),
the peak RSS of the run (Linux: the high-water mark is reset before each run through
``/proc/self/clear_refs``; the process's own memory before the run is subtracted), and the
verdict's smallest robustness against a reference run (LeanBDF at ``--ref-rtol``, atol
1e-12; only up to ``--ref-max-states`` states, since the reference costs ~10x a run).

Solvers: ``LeanBDF`` (``solver: BDF``, the default), ``CVODE`` (``solver: CVODE``: dense
LAPACK with the coloured Jacobian up to 64 states, else the band solver in reverse
Cuthill-McKee order with CVODE's band difference quotient), ``CVODE-sparse`` (SuperLU_MT
with the coloured Jacobian), ``CVODE-q2`` (CVODE capped at order 2), ``CVODE-noSLD``
(without BDF stability limit detection), ``Radau`` (scipy's, coloured Jacobian).

Usage::

    python benchmarks/bench_cvode.py [--cases example1 robots rooms1000 rooms1000_valve rooms10000]
        [--repeat 3] [--json BENCH.json]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _run import ROOT, in_subprocess  # noqa: E402

VALVE = "    inputs: {lower: [0], upper: [1]}          # the valve nu in [0, 1] (Sec. V-A)\n"

#: case -> (spec, N or None, solvers compared, most paired rounds: a run of minutes, whose
#: ratio is far from 1, is not repeated)
CASES = {
    "example1": ("specs/example1.yaml", None, ("LeanBDF", "CVODE", "CVODE-q2", "Radau"), 3),
    "robots": ("specs/robots.yaml", None, ("LeanBDF", "CVODE", "CVODE-q2", "CVODE-noSLD", "Radau"), 2),
    "rooms1000": ("specs/rooms.yaml", 1000, ("LeanBDF", "CVODE", "CVODE-q2", "CVODE-sparse"), 2),
    "rooms1000_valve": ("valve", 1000, ("LeanBDF", "CVODE", "CVODE-q2", "CVODE-sparse"), 1),
    "rooms10000": ("specs/rooms.yaml", 10_000, ("LeanBDF", "CVODE", "CVODE-sparse"), 2),
    "rooms3000_valve": ("valve", 3000, ("LeanBDF", "CVODE"), 1),
    "rooms10000_valve": ("valve", 10_000, ("LeanBDF", "CVODE"), 1),
    "rooms100000": ("specs/rooms.yaml", 100_000, ("LeanBDF", "CVODE"), 1),
}

#: solver -> (options.simulation.solver, CVODE linear solver, CVODE settings)
SOLVERS = {
    "LeanBDF": ("BDF", None, None),
    "Radau": ("Radau", None, None),
    "CVODE": ("CVODE", "auto", {}),
    "CVODE-sparse": ("CVODE", "sparse", {}),
    "CVODE-q2": ("CVODE", "auto", {"max_order": 2}),
    "CVODE-noSLD": ("CVODE", "auto", {"stability_limit_detection": False}),
}


def _spec(name: str) -> Path:
    spec = CASES[name][0]
    if spec != "valve":
        return ROOT / spec
    text = (ROOT / "specs" / "rooms.yaml").read_text(encoding="utf-8")
    marker = "    dynamics: {model: thermal_room}"
    j = text.index("\n", text.index(marker)) + 1
    path = Path(tempfile.mkdtemp(prefix="bench-cvode-")) / "rooms_valve.yaml"
    path.write_text(text[:j] + VALVE + text[j:], encoding="utf-8")
    return path


def _rss_mib() -> tuple[float, float]:
    """(current, peak) RSS of this process, MiB."""
    fields = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines() if ":" in line)
    return int(fields["VmRSS"].split()[0]) / 1024, int(fields["VmHWM"].split()[0]) / 1024


def _reset_peak() -> None:
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def _run(res, name: str, rtol=None, atol=None):
    from stlagc_cli.outputs.results_dir import make_verdict
    from stlagc_cli.simulation import integrate

    solver, linsolver, settings = SOLVERS[name]
    update = {"solver": solver}
    if rtol is not None:
        update.update(rtol=rtol, atol=atol)
    options = res.plan.options.simulation.model_copy(update=update)
    original = integrate.cvode_run
    if linsolver is not None:
        integrate.cvode_run = functools.partial(original, linsolver=linsolver, settings=settings)
    try:
        _reset_peak()
        before, _ = _rss_mib()
        t0 = time.perf_counter()
        sim = integrate.simulate(res.plan, res.funnels, options=options)
        wall = time.perf_counter() - t0
        _, peak = _rss_mib()
    finally:
        integrate.cvode_run = original
    verdict = make_verdict(res, sim)
    s = sim.stats
    return {"solver": name, "wall_s": wall, "steps": s["steps"], "rhs": s["rhs_evaluations"],
            "jac": s["jacobian_evaluations"], "lu": s["lu_decompositions"], "linear_solver": s.get("linear_solver"),
            "phases_s": s["phases_s"], "peak_mib": peak - before, "success": bool(sim.success),
            "message": sim.message[:120], "min_robustness": verdict["summary"]["min_robustness"],
            "satisfied": f"{verdict['summary']['satisfied']}/{verdict['summary']['total']}"}


def one(case: str, repeat: int, ref_rtol: float, ref_max_states: int) -> dict:
    from stlagc_cli import pipeline
    from stlagc_cli.simulation import cvode

    _, n, solvers, rounds = CASES[case]
    res = pipeline.check(_spec(case), {} if n is None else {"N": float(n)})
    assert res.ok, case
    if not cvode.available():
        solvers = tuple(s for s in solvers if not s.startswith("CVODE"))
    best: dict[str, dict] = {}
    repeat = min(repeat, rounds)
    for _ in range(repeat):  # A, B, A, B: paired rounds
        for name in solvers:
            r = _run(res, name)
            if name not in best or r["wall_s"] < best[name]["wall_s"]:
                peak = max(r["peak_mib"], best.get(name, {}).get("peak_mib", 0.0))
                best[name] = dict(r, peak_mib=peak)
    reference = None
    if res.plan.layout.n_state <= ref_max_states:
        reference = _run(res, "LeanBDF", rtol=ref_rtol, atol=1e-12)
    return {"case": case, "states": res.plan.layout.n_state, "runs": list(best.values()), "reference": reference,
            "ref_rtol": ref_rtol, "repeat": repeat}


def _fmt(v, spec=""):
    return "-" if v is None else format(v, spec)


def table(results: list[dict]) -> str:
    lines = [("| case | states | solver | lin. solver | steps | rhs | Jacobians | LUs | wall s | x LeanBDF | "
              "peak MiB | min robustness | vs reference | within 1e-6 | status |"),
             "| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |"]
    for c in results:
        base = next((r for r in c["runs"] if r["solver"] == "LeanBDF"), None)
        ref = c["reference"]
        for r in c["runs"]:
            diff = None
            if ref is not None and r["min_robustness"] is not None and ref["min_robustness"] is not None:
                diff = abs(r["min_robustness"] - ref["min_robustness"])
            ratio = r["wall_s"] / base["wall_s"] if base else None
            lines.append(
                f"| {c['case']} | {c['states']:,} | {r['solver']} | {r['linear_solver'] or '-'} | {r['steps']:,} | "
                f"{r['rhs']:,} | {r['jac']:,} | {_fmt(r['lu'], ',')} | {r['wall_s']:.3f} | {_fmt(ratio, '.2f')} | "
                f"{r['peak_mib']:.0f} | {_fmt(r['min_robustness'], '.7f')} | {_fmt(diff, '.1e')} | "
                f"{'-' if diff is None else ('yes' if diff <= 1e-6 else 'no')} | "
                f"{'ok' if r['success'] else r['message'][:40]} |")
        if ref is not None:
            lines.append(f"| {c['case']} | | reference (LeanBDF rtol {c['ref_rtol']:g}) | | {ref['steps']:,} | "
                         f"{ref['rhs']:,} | {ref['jac']:,} | {ref['lu']:,} | {ref['wall_s']:.3f} | | | "
                         f"{_fmt(ref['min_robustness'], '.7f')} | | | {'ok' if ref['success'] else 'stopped'} |")
    return "\n".join(lines)


def phases(results: list[dict]) -> str:
    out = []
    for c in results:
        for r in c["runs"]:
            ph = ", ".join(f"{k} {v:.3f}" for k, v in r["phases_s"].items() if v >= 0.0005)
            out.append(f"- {c['case']} {r['solver']}: {ph}")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["example1", "robots", "rooms1000", "rooms1000_valve",
                                                   "rooms10000", "rooms100000"], choices=sorted(CASES))
    ap.add_argument("--repeat", type=int, default=3, help="paired rounds per case, at most the case's own "
                    "(best wall time kept)")
    ap.add_argument("--ref-rtol", type=float, default=1e-10)
    ap.add_argument("--ref-max-states", type=int, default=1000)
    ap.add_argument("--json", type=Path, default=None, help="write the numbers here")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.repeat, args.ref_rtol, args.ref_max_states)))
        return
    results = []
    for case in args.cases:
        t0 = time.perf_counter()
        results.append(in_subprocess(Path(__file__), case, "--repeat", str(args.repeat), "--ref-rtol",
                                     str(args.ref_rtol), "--ref-max-states", str(args.ref_max_states)))
        print(f"{case}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    print(table(results))
    print()
    print("Where the time went (s, best run):")
    print(phases(results))
    if args.json:
        args.json.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                         "cpus": os.cpu_count(), "results": results}, indent=1))


if __name__ == "__main__":
    main()
