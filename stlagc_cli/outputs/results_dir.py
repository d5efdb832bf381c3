"""The files of a results directory, and the verdict as ``stlagc simulate`` prints it.

The verdict is built by :mod:`stlagc_cli.outputs.verdict` (monitor, ledger, contracts, in
that order); this module writes it and the other files.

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
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..pipeline import CheckResult
from ..simulation.integrate import SimulationResult
from ..atomic import write_atomic
from .columns import RUN_COLUMNS
from .check_output import CHECK_AGENTS_LISTED, to_json
from .contract_verdict import blame_lines
from .verdict import Verdict, build_verdict

from .save import SaveSpec, saved_columns, select_agents
from .store import STORE, TABLE, write_store, write_table

VERDICT, CHECK, CSV = "verdict.json", "check.json", "trajectory.csv"
TRAJECTORY = STORE
# Agents listed in verdict.json (the same limit as check.json's); a larger run lists its worst
# ones, agents.parquet has all.
VERDICT_AGENTS = CHECK_AGENTS_LISTED


def make_verdict(result: CheckResult, sim: SimulationResult) -> dict:
    """The verdict document of a run with every agent listed (a small run, the API)."""
    return build_verdict(result, sim)[0].to_json()


def verdict_and_columns(result: CheckResult, sim: SimulationResult, limit: int | None = None
                        ) -> tuple[dict, dict[str, np.ndarray]]:
    """``(verdict, columns)``: the verdict document (:func:`~stlagc_cli.outputs.verdict.build_verdict`,
    listing up to ``limit`` agents, the rest in :data:`TABLE`) and every agent's run columns."""
    verdict, columns = build_verdict(result, sim, limit, TABLE)
    return verdict.to_json(), columns


def verdict_text(verdict: Mapping[str, Any]) -> str:
    """What ``stlagc simulate`` prints about a verdict (a typed :class:`~stlagc_cli.outputs.verdict.Verdict`
    or ``verdict.json``'s document, read alike): satisfied tasks, solver, events, warnings."""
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
                  save: SaveSpec | None = None, stream=None) -> Verdict:
    """Write check.json, trajectory.zarr, agents.parquet (and trajectory.csv), then verdict.json.

    Returns the typed verdict whose ``to_json()`` ``verdict.json`` holds: every agent up to
    :data:`VERDICT_AGENTS`, beyond that the worst :data:`VERDICT_AGENTS` (``agents.parquet``
    has every agent). ``save`` says which arrays and agents the store keeps (default:
    ``SaveSpec()``, module ``save``). ``stream``: the
    :class:`~stlagc_cli.outputs.streaming.RunStore` that ``sim`` was streamed into (its
    arrays are read from it in blocks; it becomes ``trajectory.zarr``).
    """
    out = prepare_directory(directory)
    verdict, columns = build_verdict(result, sim, VERDICT_AGENTS, TABLE)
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
    write_json(out / VERDICT, verdict.to_json())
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
