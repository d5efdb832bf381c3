"""The verdict of a run and the files of a results directory.

The verdict is independent of the funnels: each task's STL robustness is computed from
the sampled trajectory with the exact semantics of Sec. II-A (``stlagc_cli.monitor.temporal_robustness``);
satisfied means robustness > 0. The funnel margin (distance of the smooth robustness to
the nearer funnel bound, minimised over the run) is reported beside it.

Files are written to a temporary name and renamed into place, and ``verdict.json`` is
removed first and written last, so an interrupted run never leaves a directory that
looks complete.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..monitor import temporal_robustness as verify
from ..pipeline import CheckResult
from ..simulation.integrate import SimulationResult, temporal_spec
from .check_output import _num, to_json

VERDICT, TRAJECTORY, CHECK, CSV = "verdict.json", "trajectory.npz", "check.json", "trajectory.csv"


def make_verdict(result: CheckResult, sim: SimulationResult) -> dict:
    plan, f = result.plan, result.funnels
    L = plan.layout
    ids = L.agent_ids()
    spec = temporal_spec(plan)
    rob = verify.temporal_robustness(sim.t, sim.rho_exact, spec)
    robustness = np.where(rob.empty_window, np.nan, rob.robustness)
    margin = np.where(f.active, funnel_margin(sim), np.nan)
    satisfied = np.where(np.isnan(robustness), False, robustness > 0)
    left = dict(sim.left_funnel)
    group, _ = plan.task_of_agent()
    slices = L.agent_slices()
    agents = []
    for fam in L.families:
        names = fam.state_names()
        for m in range(fam.count):
            a = fam.agent_offset + m
            agents.append({
                "id": int(ids[a]), "task": plan.tasks[group[a]].text if group[a] >= 0 else None,
                "state": names, "slice": [int(slices[a, 0]), int(slices[a, 1])],
                "robustness": _num(robustness[a]), "robustness_at": _num(rob.argtime[a]),
                "funnel_margin": _num(margin[a]), "r": _num(f.values["r"][a]),
                "funnel": f.record(a) if f.active[a] else None, "relaxed": bool(f.relaxed[a]),
                "satisfied": bool(satisfied[a]), "left_funnel_at": left.get(int(ids[a])),
            })
    # NaN: the task's window reaches past the end of the run, so it cannot be verified.
    unverified = np.isnan(robustness)
    finite = np.where(unverified, np.inf, robustness)
    worst = int(np.argmin(finite)) if len(finite) and not unverified.all() else None
    warnings = [d.message for d in result.diagnostics if d.severity.value == "warning"]
    if sim.stats.get("saturation") is not None:
        warnings.append("input saturation is on: outside the guarantee of Theorem theorem")
    summary = {
        "satisfied": int(satisfied.sum()), "total": int(L.n_agents), "all_satisfied": bool(satisfied.all()),
        "min_robustness": _num(finite[worst]) if worst is not None else None,
        "min_robustness_agent": int(ids[worst]) if worst is not None else None,
        "unverified": int(unverified.sum()),
        "min_funnel_margin": _num(np.nanmin(margin)) if np.isfinite(margin).any() else None,
        "solver": sim.stats, "horizon": sim.horizon, "samples": int(len(sim.t)),
        "end_time": _num(sim.t[-1]) if len(sim.t) else None,
        "verification": {"semantics": "exact discrete-time max/min on the samples (Sec. II-A)",
                         "resolution": sim.stats.get("resolution"), "message": rob.message},
        "simulation_complete": bool(sim.success),
    }
    return {"scenario": {"name": plan.name, "file": plan.file}, "theorem": result.theorem.to_json(),
            "summary": summary, "agents": agents, "warnings": warnings, "events": list(sim.events)}


def funnel_margin(sim: SimulationResult, chunk: int = 4096) -> np.ndarray:
    """Per agent, the smallest distance of the smooth robustness to either funnel bound
    over the run, ``(A,)``; computed a block of agents at a time to keep memory flat."""
    A = sim.rho_smooth.shape[1]
    if not len(sim.t):
        return np.full(A, np.nan)
    out = np.empty(A)
    for lo in range(0, A, chunk):
        s = slice(lo, lo + chunk)
        rho = sim.rho_smooth[:, s]
        out[s] = np.minimum(rho - sim.lower[:, s], sim.upper[:, s] - rho).min(axis=0)
    return out


def _atomic_write_bytes(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)  # no half-written file left behind, hidden or not
        raise


def write_json(path: Path, data: dict) -> None:
    _atomic_write_bytes(path, lambda fh: fh.write(json.dumps(data, indent=1, allow_nan=False).encode()))


def trajectory_arrays(result: CheckResult, sim: SimulationResult) -> dict[str, np.ndarray]:
    L = result.plan.layout
    return {"t": sim.t, "x": sim.x, "u": sim.u, "agent_ids": L.agent_ids(), "rho_psi": sim.rho_exact,
            "rho_smooth": sim.rho_smooth, "funnel_lower": sim.lower, "funnel_upper": sim.upper,
            "x_slices": L.agent_slices(), "u_slices": L.input_slices()}


def write_results(directory: str | Path, result: CheckResult, sim: SimulationResult, *, csv: bool = False) -> dict:
    """Write check.json, trajectory.npz (and trajectory.csv), then verdict.json; return the verdict."""
    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # --out names an existing file, or a folder that cannot be made: a usage error
        from ..diagnostics import UsageError, error
        raise UsageError(error("file-unwritable", f"cannot write the results directory {out}: "
                               f"{'a file of that name exists' if out.is_file() else exc.strerror or exc}",
                               hint="--out names a directory; choose another name or remove the file")) from None
    (out / VERDICT).unlink(missing_ok=True)
    verdict = make_verdict(result, sim)
    arrays = trajectory_arrays(result, sim)
    _atomic_write_bytes(out / TRAJECTORY, lambda fh: np.savez(fh, **arrays))
    if csv:
        header = ["t"] + _column_names(result)
        table = np.column_stack([sim.t, sim.x])
        _atomic_write_bytes(out / CSV, lambda fh: np.savetxt(fh, table, delimiter=",", header=",".join(header),
                                                             comments="", fmt="%.10g"))
    write_json(out / CHECK, to_json(result))
    write_json(out / VERDICT, verdict)
    return verdict


def _column_names(result: CheckResult) -> list[str]:
    out = []
    for fam in result.plan.layout.families:
        names = fam.state_names()
        for i in fam.ids:
            out.extend(f"{fam.name}{i}.{n}" for n in names)
    return out
