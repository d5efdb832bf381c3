"""Where ``verdict + write`` goes: the part of ``stlagc simulate SPEC --out DIR`` after the integrator.

``bench_stiff.py`` reports ``verdict + write`` as the process's run time minus the
integrator's wall time: everything ``run_checked`` does after the integrator returns
(``simulate``'s own epilogue: the run's outcome, the stream closed and the funnel bounds;
then ``write_results``: the verdict (monitor, refinement between the samples, hypotheses
ledger, contracts), the store published, ``agents.parquet``, ``check.json``,
``verdict.json``; then the results directory reopened). This script runs the same
configuration as ``bench_stiff.py --one`` in a fresh process per solver and times each of
those calls with ``time.perf_counter`` wrappers put in place of the library's functions
(the functions themselves are unchanged; a wrapper costs ~1 us a call, and each is called
a few times a run), so the parts add up to the phase and say which one is large.

    python benchmarks/bench_verdict.py                       # rooms 10^5, LeanBDF and CVODE
    python benchmarks/bench_verdict.py --n 10000 --solvers LeanBDF
    python benchmarks/bench_verdict.py --baseline /path/to/other/checkout   # before/after, alternating

Every timed call is cumulative (a call nested in another is counted in both: ``refine``
inside ``monitor``, ``monitor`` inside ``build_verdict``). ``after integrator`` is the
process's time from the integrator's end (its ``wall_time_s``) to ``run_checked``'s return:
``bench_stiff.py``'s ``verdict + write`` less the setup before the integrator starts.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _run import in_subprocess, peak_rss_mib  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SOLVERS = {"LeanBDF": "BDF", "CVODE": "CVODE"}

#: (module, attribute, label): the calls timed, in the order they run.
TIMED = (
    ("stlagc_cli.simulation.integrate", "simulate", "simulate (whole call)"),
    ("stlagc_cli.simulation.background", "BackgroundSink.close", "  background close (in the solver's wall)"),
    ("stlagc_cli.simulation.kernel", "run_outcome", "  run outcome"),
    ("stlagc_cli.simulation.integrate", "run_samples", "  run samples (stream finish, bounds)"),
    ("stlagc_cli.outputs.results_dir", "build_verdict", "build_verdict"),
    ("stlagc_cli.outputs.verdict", "monitor_run", "  monitor"),
    ("stlagc_cli.monitor.temporal_robustness", "temporal_robustness", "    robustness on the samples"),
    ("stlagc_cli.outputs.verdict", "refine_robustness", "    refinement between the samples"),
    ("stlagc_cli.outputs.verdict", "hypotheses_ledger", "  hypotheses ledger"),
    ("stlagc_cli.outputs.verdict", "funnel_margin", "  funnel margin"),
    ("stlagc_cli.outputs.verdict", "peak_inputs", "  peak inputs"),
    ("stlagc_cli.outputs.verdict", "contracts_part", "  contracts and blame"),
    ("stlagc_cli.outputs.verdict", "agent_records", "  agent records"),
    ("stlagc_cli.outputs.results_dir", "select_agents", "select agents (--save)"),
    ("stlagc_cli.outputs.streaming", "RunStore.publish", "publish trajectory.zarr"),
    ("stlagc_cli.outputs.results_dir", "agent_table", "agents.parquet columns"),
    ("stlagc_cli.outputs.results_dir", "write_table", "agents.parquet write"),
    ("stlagc_cli.outputs.results_dir", "to_json", "check.json document"),
    ("stlagc_cli.outputs.results_dir", "write_json", "check.json + verdict.json write"),
    ("stlagc_cli.outputs.streaming", "reopened", "reopen the results directory"),
)


def _instrument(times: dict[str, float]) -> None:
    """Put a timing wrapper in place of every function of :data:`TIMED`."""
    for module_name, attribute, label in TIMED:
        module = importlib.import_module(module_name)
        owner, name = module, attribute
        if "." in attribute:
            cls, name = attribute.split(".")
            owner = getattr(module, cls)
        original = getattr(owner, name)
        times[label] = 0.0

        def timed(*args, _f=original, _label=label, **kwargs):
            start = time.perf_counter()
            try:
                return _f(*args, **kwargs)
            finally:
                times[_label] += time.perf_counter() - start

        setattr(owner, name, functools.wraps(original)(timed))


def one(spec: str, n: int, name: str, out: str) -> dict:
    """In the fresh process: ``stlagc simulate spec --set N=n --out out`` with ``name``, timed by call."""
    times: dict[str, float] = {}
    from stlagc_cli import pipeline
    from stlagc_cli.run import RunOptions, SimulationOverrides, run_checked

    _instrument(times)
    res = pipeline.check(spec, {"N": float(n)})
    assert res.ok, res.message
    t_run = time.perf_counter()
    result = run_checked(res, RunOptions(simulation=SimulationOverrides.from_mapping({"solver": SOLVERS[name]}),
                                         out=out))
    t_end = time.perf_counter()
    assert result.verdict is not None and result.simulation is not None
    st = result.verdict["summary"]["solver"]
    wall = float(st["wall_time_s"])
    import stlagc_cli

    return {"package": str(Path(stlagc_cli.__file__).resolve().parents[1]), "solver": name, "n": n,
            "steps": st["steps"], "samples": st["samples"], "simulate_s": wall,
            "verdict_write_s": (t_end - t_run) - wall,
            "after_integrator_s": (t_end - t_run) - wall - _before_integrator(times, wall),
            "phases_s": dict(st["phases_s"]), "calls_s": times, "peak_rss_mib": peak_rss_mib(),
            "refined": bool((result.verdict["summary"].get("robustness_refinement") or {}).get("continuous")),
            "min_robustness": result.verdict["summary"]["min_robustness"]}


def _before_integrator(times: dict[str, float], wall: float) -> float:
    """The part of ``simulate``'s call before the integrator starts (set-up): the call less
    the integrator's wall time less its epilogue (run outcome, run samples)."""
    epilogue = times["  run outcome"] + times["  run samples (stream finish, bounds)"]
    return max(0.0, times["simulate (whole call)"] - wall - epilogue)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default="specs/rooms.yaml")
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS), choices=list(SOLVERS))
    ap.add_argument("--label", default="", help="a word for the rows (e.g. before / after a change)")
    ap.add_argument("--baseline", type=Path, help="another checkout: each solver runs its package first "
                    "(label 'before'), then this one's ('after'), alternating, in the same session")
    ap.add_argument("--no-record", action="store_true", help="print only")
    ap.add_argument("--one", nargs=4, metavar=("SPEC", "N", "SOLVER", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        spec, n, name, out = args.one
        print(json.dumps(one(spec, int(n), name, out)))
        return
    import os

    rows, calls = [], []
    sides = [(args.label, None)] if args.baseline is None else [("before", args.baseline.resolve()), ("after", ROOT)]
    configurations = [(name, label, path) for name in args.solvers for label, path in sides]
    for name, label, path in configurations:
        out = Path(tempfile.mkdtemp(prefix="bench-verdict-"))
        load = os.getloadavg()[0]
        saved = os.environ.get("PYTHONPATH")
        if path is not None:  # the package of that checkout wins over the installed one
            os.environ["PYTHONPATH"] = str(path)
        try:
            r = in_subprocess(Path(__file__), args.spec, str(args.n), name, str(out / "results"), timeout=3600)
        finally:
            shutil.rmtree(out, ignore_errors=True)
            if saved is None:
                os.environ.pop("PYTHONPATH", None)
            else:
                os.environ["PYTHONPATH"] = saved
        rows.append({"label": label, "package": r["package"], "solver": name, "n": r["n"], "steps": r["steps"],
                     "simulate_s": r["simulate_s"], "verdict_write_s": r["verdict_write_s"],
                     "after_integrator_s": r["after_integrator_s"], "refined": "yes" if r["refined"] else "no",
                     "peak_mib": r["peak_rss_mib"], "load_before": load})
        for call, v in r["calls_s"].items():
            calls.append({"label": label, "solver": name, "call": call.strip(),
                          "depth": len(call) - len(call.lstrip()), "s": v})
        print(json.dumps(rows[-1]), flush=True)
    width = max(len(c["call"]) + c["depth"] for c in calls)
    for name, label, _ in configurations:
        print(f"\n{name} {label}:")
        for c in calls:
            if c["solver"] == name and c["label"] == label:
                print(f"  {' ' * c['depth'] + c['call']:<{width}} {c['s']:9.3f} s")
    if not args.no_record:
        from _record import write_record

        write_record("bench_verdict", {"runs": rows, "calls": calls},
                     notes=f"{args.spec} N={args.n}; each configuration a fresh process, one run each"
                     + (f"; before = {args.baseline}" if args.baseline else ""))


if __name__ == "__main__":
    main()
