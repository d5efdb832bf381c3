"""The verdict of a run and the files of a results directory.

The verdict is independent of the funnels: each task's STL robustness is computed from
the sampled trajectory with the exact semantics of Sec. II-A (``stlagc_cli.monitor.temporal_robustness``);
satisfied means robustness > 0. The funnel margin is reported beside it, with the one
definition every output uses (README, "Funnel margin"): in robustness units,

    margin_a = min_k min(rho_a(t_k) - (rho_max,a - gamma_a(t_k)),  rho_max,a - rho_a(t_k))

over the samples ``t_k``, ``rho`` the smooth robustness the controller tracks; equal to
``gamma_a(t_k) * min(e + 1, -e)`` with the normalised error ``e = (rho - rho_max)/gamma``
of eq. ``eq:epsilon``, whose unscaled minimum only serves the integrator as a stop event.

Every file is written all or nothing (``stlagc_cli.atomic``; the Zarr store under a
temporary name renamed into place), and ``verdict.json`` is removed first and written
last, so an interrupted run never leaves a directory that looks complete.

The trajectory goes to ``trajectory.zarr`` (``stlagc_cli.outputs.store``; which arrays and
agents, ``--save``: ``stlagc_cli.outputs.save``), every agent's check columns
(``stlagc_cli.outputs.check_columns``) and verdict row to ``agents.parquet``;
``verdict.json`` lists the agents up to :data:`VERDICT_AGENTS` of them, beyond that the
worst :data:`VERDICT_AGENTS` (the table has them all), and ``check.json`` lists them up
to the same limit (``check_output.CHECK_AGENTS_LISTED``), beyond it none.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..monitor import temporal_robustness as verify
from ..monitor.refine import Refinement, refine_robustness
from ..pipeline import CheckResult
from ..simulation.integrate import SimulationResult, temporal_spec
from ..atomic import write_atomic
from ..json_numbers import json_number
from ..compiler.layout import input_norms
from .columns import RUN_COLUMNS
from .ledger import hypotheses_ledger
from .check_output import CHECK_AGENTS_LISTED, to_json
from .contract_verdict import add_contracts, blame_lines

from .save import SaveSpec, saved_columns, select_agents
from .store import STORE, TABLE, write_store, write_table

VERDICT, CHECK, CSV = "verdict.json", "check.json", "trajectory.csv"
TRAJECTORY = STORE
# Agents listed in verdict.json (the same limit as check.json's); a larger run lists its worst
# ones, agents.parquet has all.
VERDICT_AGENTS = CHECK_AGENTS_LISTED


def make_verdict(result: CheckResult, sim: SimulationResult) -> dict:
    """The verdict of a run with every agent listed (a small run, the API, a campaign sample)."""
    return verdict_and_columns(result, sim)[0]


def verdict_and_columns(result: CheckResult, sim: SimulationResult, limit: int | None = None
                        ) -> tuple[dict, dict[str, np.ndarray]]:
    """``(verdict, columns)``: the verdict document and every agent's verdict as (A,) columns.

    The verdict lists every agent up to ``limit`` (None: no limit), else the ``limit`` of
    smallest robustness (unverified first) in id order, and then ``summary.agents_listed``
    says how many and ``summary.agents_table`` where all are. Everything is computed on
    the columns; a per-agent record is built only for a listed agent, so a run of 10^6
    agents builds 10,000 of them. ``columns``: ``robustness`` (refined between the samples,
    ``stlagc_cli.monitor.refine``), ``robustness_sampled``, ``robustness_at``,
    ``funnel_margin``, ``satisfied``, ``left_funnel_at``, ``peak_input`` and, with input
    limits, ``saturated_fraction`` (NaN where a value does not exist).
    """
    plan, f = result.plan, result.funnels
    L = plan.layout
    ids = L.agent_ids()
    spec = temporal_spec(plan)
    rob = verify.temporal_robustness(sim.t, sim.rho_exact, spec)
    between = getattr(sim, "between", None)
    refined = refine_robustness(sim.t, sim.rho_exact, spec, rob, between.signal if between is not None else None,
                                skipped=between.skipped if between is not None else "the run kept no interpolant",
                                source="the integrator's step interpolants")
    robustness = np.where(rob.empty_window, np.nan, refined.robustness)
    margin = np.where(f.active, funnel_margin(sim), np.nan)
    satisfied = np.where(np.isnan(robustness), False, robustness > 0)
    left = np.full(L.n_agents, np.nan)
    if sim.left_funnel:
        who, when = zip(*sim.left_funnel)
        order = np.argsort(ids, kind="stable")
        left[order[np.searchsorted(ids[order], np.asarray(who, ids.dtype))]] = when
    peak = peak_inputs(plan, sim.u)
    columns = {"robustness": robustness, "robustness_sampled": np.where(rob.empty_window, np.nan, rob.robustness),
               "robustness_at": np.where(rob.empty_window, np.nan, refined.argtime),
               "funnel_margin": margin, "satisfied": satisfied, "left_funnel_at": left, "peak_input": peak}
    ledger = hypotheses_ledger(result, sim)
    frac = ledger.limited_fraction  # exactly the samples the ledger counts as input-limited
    if frac is not None:
        columns["saturated_fraction"] = frac
    # NaN: the task's window reaches past the end of the run, so it cannot be verified.
    unverified = np.isnan(robustness)
    finite = np.where(unverified, np.inf, robustness)
    worst = int(np.argmin(finite)) if len(finite) and not unverified.all() else None
    warnings = [d.message for d in result.diagnostics if d.severity.value == "warning"]
    # every failed hypothesis, from the one ledger (outputs/ledger.py)
    warnings += [f"{f.code}: {f.detail}: outside Theorem {ledger.theorem or 'theorem'}; the verdict rests on the "
                 "STL monitor" for f in ledger.failed if f.code != "no-theorem"]
    summary = {
        "satisfied": int(satisfied.sum()), "total": int(L.n_agents), "all_satisfied": bool(satisfied.all()),
        "min_robustness": json_number(finite[worst]) if worst is not None else None,
        "min_robustness_agent": int(ids[worst]) if worst is not None else None,
        "unverified": int(unverified.sum()),
        "min_funnel_margin": json_number(np.nanmin(margin)) if np.isfinite(margin).any() else None,
        "solver": sim.stats.to_json(), "horizon": sim.horizon, "samples": int(len(sim.t)),
        "end_time": json_number(sim.t[-1]) if len(sim.t) else None,
        "verification": {"semantics": refined.semantics,
                         "resolution": sim.stats.resolution, "message": rob.message},
        "robustness_refinement": refinement_summary(refined, ids),
        "simulation_complete": bool(sim.success),
        "guarantee_covered": ledger.covered,
    }
    listed = listed_agents(robustness, limit)
    verdict = add_contracts({"scenario": {"name": plan.name, "file": plan.file}, "theorem": result.theorem.to_json(),
                             "guarantee": ledger.to_json(ids),
                             "summary": summary, "agents": agent_records(result, columns, listed),
                             "warnings": warnings, "events": list(sim.events)},
                            result, sim, robustness, ledger.agent_causes(), ledger.covered)
    _input_summary(verdict, plan, peak, frac)
    if len(listed) < L.n_agents:
        verdict["summary"] = dict(verdict["summary"], agents_listed=len(listed), agents_table=TABLE)
    return verdict, columns


def refinement_summary(refined: Refinement, ids: np.ndarray) -> dict:
    """``summary.robustness_refinement``: the tolerance, the largest ``|robustness -
    robustness_sampled|`` and its agent (id), the agents refined, the points added and the
    rounds (``stlagc_cli.monitor.refine``)."""
    diff = refined.difference
    top = int(np.argmax(diff)) if diff.size else None
    return {"tolerance": refined.tolerance, "largest_difference": json_number(diff[top]) if top is not None else 0.0,
            "agent": int(ids[top]) if top is not None and diff[top] > 0 else None,
            "agents_refined": int(refined.refined.sum()), "points_added": int(refined.points_added),
            "rounds": int(refined.rounds), "converged": bool(refined.converged),
            "continuous": bool(refined.refined.any())}


def listed_agents(robustness: np.ndarray, limit: int | None) -> np.ndarray:
    """The indices of the agents a verdict lists: all up to ``limit`` (None: all), else the
    ``limit`` of smallest robustness (NaN, unverified, first), in index order."""
    A = len(robustness)
    if limit is None or A <= limit:
        return np.arange(A)
    order = np.argsort(np.where(np.isnan(robustness), -np.inf, robustness), kind="stable")[:limit]
    return np.sort(order)


def agent_records(result: CheckResult, columns: dict[str, np.ndarray], listed: np.ndarray) -> list[dict]:
    """The verdict's entry of each agent ``listed`` (indices, in order): who it is, then every
    :data:`~stlagc_cli.outputs.columns.RUN_COLUMNS` the run has, each by its column's JSON
    rule, with the agent's level ``r``, funnel and relaxation after ``funnel_margin`` (the
    layout of the format)."""
    plan, f = result.plan, result.funnels
    L = plan.layout
    ids, slices = L.agent_ids(), L.agent_slices()
    group, _ = plan.task_of_agent()
    family_of = np.repeat(np.arange(len(L.families)), [fam.count for fam in L.families])
    names = [fam.state_names() for fam in L.families]
    present = [c for c in RUN_COLUMNS if c.name in columns]
    out = []
    for a in listed.tolist():
        rec = {"id": int(ids[a]), "task": plan.tasks[group[a]].text if group[a] >= 0 else None,
               "state": names[family_of[a]], "slice": [int(slices[a, 0]), int(slices[a, 1])]}
        for c in present:
            rec[c.name] = c.to_json(columns[c.name][a])
            if c.name == "funnel_margin":
                rec |= {"r": json_number(f.values["r"][a]), "funnel": f.record(a) if f.active[a] else None,
                        "relaxed": bool(f.relaxed[a])}
        out.append(rec)
    return out


def peak_inputs(plan, u: np.ndarray) -> np.ndarray:
    """Per agent ``peak_input``, the largest Euclidean norm of ``u_i`` over the samples ``u``
    ``(K, m)``, ``(A,)`` (NaN without samples; 0 for an agent without input). ``u`` may be
    a streamed store: it is read a block of samples at a time (~4 M values)."""
    peak = np.full(plan.layout.n_agents, np.nan)
    step = max(1, (1 << 22) // max(1, plan.layout.n_input))
    with np.errstate(invalid="ignore"):
        for lo in range(0, u.shape[0], step):
            block = np.max(input_norms(plan.layout, np.asarray(u[lo:lo + step], float)), axis=0)
            peak = block if lo == 0 else np.fmax(peak, block)
    return peak


def _input_summary(verdict: dict, plan, peak: np.ndarray, frac: np.ndarray | None) -> None:
    """The largest peak input of all (``max_peak_input``, ``max_peak_input_agent``) in the
    summary; with input limits, ``saturated_agents`` (the ledger's ``input-limited`` agents
    say the rest)."""
    finite = np.isfinite(peak)
    top = int(np.argmax(np.where(finite, peak, -np.inf))) if finite.any() else None
    verdict["summary"]["max_peak_input"] = json_number(peak[top]) if top is not None else None
    verdict["summary"]["max_peak_input_agent"] = int(plan.layout.agent_ids()[top]) if top is not None else None
    if frac is None:
        return
    hit = np.nan_to_num(frac) > 0
    verdict["summary"]["saturated_agents"] = int(hit.sum())


def verdict_text(verdict: dict) -> str:
    """What ``stlagc simulate`` prints about a verdict: satisfied tasks, solver, events, warnings."""
    s = verdict["summary"]
    st = s["solver"]
    margin = s["min_funnel_margin"]
    smallest = ("not verified (no task's window fits in the run)" if s["min_robustness"] is None else
                f"{_g(s['min_robustness'])} (agent {s['min_robustness_agent']})")
    g = verdict.get("guarantee")
    lines = [g["statement"]] if g else []
    lines += [f"{s['satisfied']} of {s['total']} tasks satisfied; smallest robustness "
             f"{smallest}; smallest funnel margin "
             f"{margin if margin is None else round(margin, 6)}"
             + (f"; largest input {_g(s['max_peak_input'])} (agent {s['max_peak_input_agent']})"
                if s.get("max_peak_input") is not None else ""),
             f"solver {st['method']}: {st['steps']} steps, {st['rhs_evaluations']} RHS evaluations, "
             f"{st['jacobian_evaluations']} Jacobians"
             + (f" ({st['colours']} colours)" if st.get("colours") is not None else "")
             + f", {st['wall_time_s']:.2f} s"]
    ref = s.get("robustness_refinement") or {}
    if ref.get("continuous"):  # which semantics decided (verification.semantics has the whole sentence)
        lines.append(f"verdict in continuous time: {ref['agents_refined']} task(s) refined between the samples to "
                     f"{_g(ref['tolerance'])}; largest change from the sampled robustness "
                     f"{_g(ref['largest_difference'])}")
    elif ref:
        lines.append("verdict on the samples only (" + str(s["verification"]["semantics"]) + ")")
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
    """Write ``data`` as JSON (no NaN) in the layout of :func:`json_text`: one list entry (an
    agent, a task rule, a contract) per line."""
    write_atomic(path, lambda fh: fh.write((json_text(data) + "\n").encode()))


def json_text(data, depth: int = 0, nested: int = 3) -> str:
    """``data`` as JSON text: objects indented one space a level down to ``nested`` levels, a
    list of objects or lists one entry per line, every entry and anything deeper compact.

    Python's indenting encoder is pure Python (8 s for a 10^4-agent check.json, 0.07 s of a
    1000-room run); the compact one is C. This layout uses the C encoder for every entry
    and keeps a file readable and greppable by agent at any size."""
    pad, end = " " * (depth + 1), " " * depth
    if isinstance(data, dict) and data and depth < nested and all(isinstance(k, str) for k in data):
        items = (f"{pad}{json.dumps(k)}: {json_text(v, depth + 1, nested)}" for k, v in data.items())
        return "{\n" + ",\n".join(items) + "\n" + end + "}"
    if isinstance(data, list) and data and isinstance(data[0], (dict, list)):
        return "[\n" + ",\n".join(pad + json.dumps(x, allow_nan=False) for x in data) + "\n" + end + "]"
    return json.dumps(data, allow_nan=False)


def trajectory_arrays(result: CheckResult, sim: SimulationResult) -> dict[str, np.ndarray]:
    L = result.plan.layout
    return {"t": sim.t, "x": sim.x, "u": sim.u, "agent_ids": L.agent_ids(), "rho_psi": sim.rho_exact,
            "rho_smooth": sim.rho_smooth, "funnel_lower": sim.lower, "funnel_upper": sim.upper,
            "x_slices": L.agent_slices(), "u_slices": L.input_slices()}


def write_results(directory: str | Path, result: CheckResult, sim: SimulationResult, *, csv: bool = False,
                  save: SaveSpec | None = None, stream=None) -> dict:
    """Write check.json, trajectory.zarr, agents.parquet (and trajectory.csv), then verdict.json.

    Returns the verdict as ``verdict.json`` holds it: every agent up to
    :data:`VERDICT_AGENTS`, beyond that the worst :data:`VERDICT_AGENTS` (``agents.parquet``
    has every agent). ``save`` says which arrays and agents the store keeps (default:
    ``SaveSpec()``, module ``save``). ``stream``: the
    :class:`~stlagc_cli.outputs.streaming.RunStore` that ``sim`` was streamed into (its
    arrays are read from it in blocks; it becomes ``trajectory.zarr``).
    """
    out = prepare_directory(directory)
    verdict, columns = verdict_and_columns(result, sim, VERDICT_AGENTS)
    save = save or SaveSpec()
    kept = select_agents(save, result.plan.layout.agent_ids(), columns["robustness"], list(result.plan.focus))
    if stream is None:
        arrays, attrs = store_arrays(result, sim, save, kept)
        write_store(out / STORE, arrays, attrs)
    else:
        stream.publish(out / STORE, *store_plan(result, sim, save, kept),
                       bounds={"funnel_lower": sim.lower, "funnel_upper": sim.upper})
    write_table(out / TABLE, agent_table(result, columns), write_atomic)
    if csv:
        header = ["t"] + column_names(result)
        table = np.column_stack([sim.t, sim.x])
        write_atomic(out / CSV, lambda fh: np.savetxt(fh, table, delimiter=",", header=",".join(header),
                                                      comments="", fmt="%.10g"))
    write_json(out / CHECK, to_json(result, table=TABLE))
    write_json(out / VERDICT, verdict)
    return verdict


def prepare_directory(directory: str | Path) -> Path:
    """Make the results directory and remove its ``verdict.json``, before anything is written."""
    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # --out names an existing file, or a folder that cannot be made: a usage error
        from ..diagnostics import UsageError, error
        raise UsageError(error("file-unwritable", f"cannot write the results directory {out}: "
                               f"{'a file of that name exists' if out.is_file() else exc.strerror or exc}",
                               hint="--out names a directory; choose another name or remove the file")) from None
    (out / VERDICT).unlink(missing_ok=True)
    return out


def store_plan(result: CheckResult, sim: SimulationResult, save: SaveSpec, kept: np.ndarray
               ) -> tuple[dict[str, np.ndarray | None], dict[str, np.ndarray], dict]:
    """What ``trajectory.zarr`` keeps of the run for the agents ``kept`` ``(S,)``:
    ``(keep, extra, attrs)``, ``keep`` the sampled arrays by name with the columns kept
    (None: all of them; an array not listed is dropped), ``extra`` the small arrays (time,
    agent ids and slices, the columns' layout indices), ``attrs`` the group's attributes."""
    L = result.plan.layout
    xs, us = L.agent_slices(), L.input_slices()
    n, m = L.n_state, L.n_input
    everyone = len(kept) == L.n_agents
    keep: dict[str, np.ndarray | None] = {}
    extra: dict[str, np.ndarray] = {"time": np.asarray(sim.t), "agent": L.agent_ids()[kept], "x_slices": xs[kept],
                                    "u_slices": us[kept]}
    for name, coord, slices, width in (("x", "state", xs, n), ("u", "input", us, m)):
        if name in save.arrays:
            cols = np.arange(width) if everyone else saved_columns(slices, kept)
            keep[name], extra[coord] = (None if everyone else cols), cols
    for group, names in (("rho", ("rho_psi", "rho_smooth")), ("funnel", ("funnel_lower", "funnel_upper"))):
        if group in save.arrays:
            for name in names:
                keep[name] = None if everyone else kept
    attrs = {"format": "stlagc trajectory store 1", "scenario": result.plan.name, "save": save.text,
             "saved_arrays": list(keep), "saved_agents": int(len(kept)), "n_agents": int(L.n_agents),
             "n_states": int(n), "n_inputs": int(m), "samples": int(len(sim.t)),
             "column_names": column_names(result) if L.n_agents <= VERDICT_AGENTS else None}
    return keep, extra, attrs


def store_arrays(result: CheckResult, sim: SimulationResult, save: SaveSpec, kept: np.ndarray
                 ) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and attributes of ``trajectory.zarr`` for the agents ``kept`` ``(S,)``."""
    keep, arrays, attrs = store_plan(result, sim, save, kept)
    full = {"x": sim.x, "u": sim.u, "rho_psi": sim.rho_exact, "rho_smooth": sim.rho_smooth,
            "funnel_lower": sim.lower, "funnel_upper": sim.upper}
    for name, cols in keep.items():
        arrays[name] = full[name] if cols is None else full[name][:, cols]
    return arrays, attrs


def agent_table(result: CheckResult, columns: dict[str, np.ndarray]) -> dict[str, object]:
    """The columns of ``agents.parquet``: one row per agent, the check's columns
    (:func:`~stlagc_cli.outputs.check_columns.check_columns`,
    :data:`~stlagc_cli.outputs.columns.CHECK_COLUMNS`) then the verdict's ``columns``
    (:func:`verdict_and_columns`, :data:`~stlagc_cli.outputs.columns.RUN_COLUMNS`; NaN: null)."""
    from .check_columns import check_columns, in_schema_order

    cols = check_columns(result)
    cols.update(in_schema_order(columns, RUN_COLUMNS))
    return cols


def column_names(result: CheckResult) -> list[str]:
    """The name of every state column: ``<family><id>.<component>`` (``robot1.p[0]``)."""
    out: list[str] = []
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
        attrs={"scenario": plan.name, "steps": int(sim.stats.steps), "success": int(sim.success)})
