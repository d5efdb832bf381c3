"""The verdict of a run and the files of a results directory.

The verdict is independent of the funnels: each task's STL robustness is computed from
the sampled trajectory with the exact semantics of Sec. II-A (``stlagc_cli.monitor.temporal_robustness``);
satisfied means robustness > 0. The funnel margin is reported beside it, with the one
definition every output uses (README, "Funnel margin"): in robustness units,

    margin_a = min_k min(rho_a(t_k) - (rho_max,a - gamma_a(t_k)),  rho_max,a - rho_a(t_k))

over the samples ``t_k``, ``rho`` the smooth robustness the controller tracks; equal to
``gamma_a(t_k) * min(e + 1, -e)`` with the normalised error ``e = (rho - rho_max)/gamma``
of eq. ``eq:epsilon``, whose unscaled minimum only serves the integrator as a stop event.

Every file is written all or nothing (``stlagc_cli.atomic``), and ``verdict.json`` is
removed first and written last, so an interrupted run never leaves a directory that
looks complete.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..monitor import temporal_robustness as verify
from ..pipeline import CheckResult
from ..simulation.integrate import SimulationResult, temporal_spec
from ..atomic import write_atomic
from ..analysis.inputs import input_norms, saturated_fraction
from .check_output import _num, to_json
from .contract_verdict import add_contracts, blame_lines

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
    dep = result.deployment
    if dep is not None:
        what = [w for w, on in (("its parameters", bool(dep.parameters)), ("a disturbance", dep.disturbance is not None),
                                ("its initial state", not np.array_equal(dep.x0, plan.x0))) if on]
        if what:
            warnings.append("the deployment's plant differs from the controller's model (" + ", ".join(what) +
                            "): outside the hypotheses of Theorem theorem; the verdict rests on the simulation")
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
    verdict = add_contracts({"scenario": {"name": plan.name, "file": plan.file}, "theorem": result.theorem.to_json(),
                             "summary": summary, "agents": agents, "warnings": warnings, "events": list(sim.events)},
                            result, sim, robustness)
    add_input_records(verdict, plan, sim.u)
    return verdict


def add_input_records(verdict: dict, plan, u: np.ndarray) -> None:
    """Per agent ``peak_input``, the largest Euclidean norm of ``u_i`` over the samples ``u``
    ``(K, m)`` (null without samples; 0 for an agent without input), and the largest of
    all in the summary (``max_peak_input``, ``max_peak_input_agent``). With families' input
    limits, per agent ``saturated_fraction`` (of the samples) and a warning: the run is
    outside Theorem ``theorem``."""
    peak = np.full(plan.layout.n_agents, np.nan)
    if len(u):
        with np.errstate(invalid="ignore"):
            peak = np.max(input_norms(plan, np.asarray(u, float)), axis=0)
    for rec, p in zip(verdict["agents"], peak):
        rec["peak_input"] = _num(p)
    finite = np.isfinite(peak)
    top = int(np.argmax(np.where(finite, peak, -np.inf))) if finite.any() else None
    verdict["summary"]["max_peak_input"] = _num(peak[top]) if top is not None else None
    verdict["summary"]["max_peak_input_agent"] = int(plan.layout.agent_ids()[top]) if top is not None else None
    frac = saturated_fraction(plan, np.asarray(u, float))
    if frac is None:
        return
    for rec, p in zip(verdict["agents"], frac):
        rec["saturated_fraction"] = _num(p)
    hit = np.nan_to_num(frac) > 0
    verdict["summary"]["saturated_agents"] = int(hit.sum())
    if hit.any():
        worst = int(np.argmax(np.nan_to_num(frac)))
        verdict["warnings"].append(
            f"input limits (inputs:) saturated {int(hit.sum())} agent(s) (agent {int(plan.layout.agent_ids()[worst])} "
            f"{100 * frac[worst]:.3g} % of the time): outside the guarantee of Theorem theorem; the verdict rests on "
            "the simulation and the STL monitor")


def verdict_text(verdict: dict) -> str:
    """What ``stlagc simulate`` prints about a verdict: satisfied tasks, solver, events, warnings."""
    s = verdict["summary"]
    st = s["solver"]
    margin = s["min_funnel_margin"]
    smallest = ("not verified (no task's window fits in the run)" if s["min_robustness"] is None else
                f"{_g(s['min_robustness'])} (agent {s['min_robustness_agent']})")
    lines = [f"{s['satisfied']} of {s['total']} tasks satisfied; smallest robustness "
             f"{smallest}; smallest funnel margin "
             f"{margin if margin is None else round(margin, 6)}"
             + (f"; largest input {_g(s['max_peak_input'])} (agent {s['max_peak_input_agent']})"
                if s.get("max_peak_input") is not None else ""),
             f"solver {st['method']}: {st['steps']} steps, {st['rhs_evaluations']} RHS evaluations, "
             f"{st['jacobian_evaluations']} Jacobians ({st['colours']} colours), {st['wall_time_s']:.2f} s"]
    if s.get("unverified"):
        lines.append(f"{s['unverified']} task(s) not verified: their time windows reach past the end of "
                     f"the run (t = {_g(s['end_time'])})")
    lines += blame_lines(verdict.get("contracts"))
    lines += [f"event: {e}" for e in verdict["events"]]
    lines += [f"warning: {w}" for w in verdict["warnings"]]
    return "\n".join(lines)


def _g(v) -> str:
    """A JSON number (or "inf"/None) for people."""
    return f"{v:.4g}" if isinstance(v, (int, float)) else str(v)


def funnel_margin(sim: SimulationResult, chunk: int = 4096) -> np.ndarray:
    """Per agent, the funnel margin of the run (module docstring), ``(A,)``."""
    return sampled_funnel_margin(sim.rho_smooth, sim.lower, sim.upper, chunk)


def sampled_funnel_margin(rho: np.ndarray, lower: np.ndarray, upper: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """The funnel margin of each agent, in robustness units: ``min_k min(rho - lower, upper - rho)``.

    Parameters
    ----------
    rho : (K, A) smooth robustness of each agent's psi at the samples
    lower, upper : (K, A) the funnel bounds ``rho_max - gamma(t)`` and ``rho_max``
    chunk : agents per block (memory stays flat for 10^6 agents)

    Returns
    -------
    (A,) the smallest distance to either bound over the samples; NaN when ``K == 0``.
    Self-contained (numpy only), so that an emitted program can copy it.
    """
    K, A = rho.shape
    if not K:
        return np.full(A, np.nan)
    out = np.empty(A)
    for lo in range(0, A, chunk):
        s = slice(lo, lo + chunk)
        r = rho[:, s]
        out[s] = np.minimum(r - lower[:, s], upper[:, s] - r).min(axis=0)
    return out


def write_json(path: Path, data: dict) -> None:
    write_atomic(path, lambda fh: fh.write(json.dumps(data, indent=1, allow_nan=False).encode()))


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
    write_atomic(out / TRAJECTORY, lambda fh: np.savez(fh, **arrays))
    if csv:
        header = ["t"] + column_names(result)
        table = np.column_stack([sim.t, sim.x])
        write_atomic(out / CSV, lambda fh: np.savetxt(fh, table, delimiter=",", header=",".join(header),
                                                      comments="", fmt="%.10g"))
    write_json(out / CHECK, to_json(result))
    write_json(out / VERDICT, verdict)
    return verdict


def column_names(result: CheckResult) -> list[str]:
    """The name of every state column: ``<family><id>.<component>`` (``robot1.p[0]``)."""
    out = []
    for fam in result.plan.layout.families:
        names = fam.state_names()
        for i in fam.ids:
            out.extend(f"{fam.name}{i}.{n}" for n in names)
    return out


def to_xarray(run):
    """The sampled run as an ``xarray.Dataset`` with named dimensions.

    Dimensions ``time`` (K samples), ``column`` (n state columns, named ``<family><id>.<component>``),
    ``input`` (m input columns) and ``agent`` (A agents, by id). Variables ``x`` (time, column),
    ``u`` (time, input), ``rho_psi`` (exact robustness of psi), ``rho_smooth``, ``funnel_lower``,
    ``funnel_upper`` (time, agent); attributes: scenario name, solver statistics.
    """
    try:
        import xarray as xr
    except ImportError as exc:  # an optional dependency: say how to get it
        raise ImportError("to_xarray needs xarray: pip install xarray") from exc

    sim, plan = run.simulation, run.check.plan
    if sim is None:
        raise ValueError("this run was not simulated (its check failed, or simulate was off)")
    L = plan.layout
    ids = L.agent_ids()
    return xr.Dataset(
        {"x": (("time", "column"), sim.x), "u": (("time", "input"), sim.u),
         "rho_psi": (("time", "agent"), sim.rho_exact), "rho_smooth": (("time", "agent"), sim.rho_smooth),
         "funnel_lower": (("time", "agent"), np.asarray(sim.lower)),
         "funnel_upper": (("time", "agent"), np.asarray(sim.upper))},
        coords={"time": sim.t, "column": column_names(run.check), "input": np.arange(L.n_input), "agent": ids},
        attrs={"scenario": plan.name, "steps": int(sim.stats["steps"]), "success": int(sim.success)})
