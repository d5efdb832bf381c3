"""What ``stlagc check`` shows: a JSON document and a readable text summary, both of a size
that does not grow with the agents beyond :data:`CHECK_AGENTS_LISTED`; and what any command
shows when it fails with diagnostics.

The document (format ``stlagc check 2``, README "check --json") groups by task rule: each
entry of ``tasks`` has the rule's summaries computed in numpy over its agents (ranges of
the funnel parameters, counts of empty intervals and of values outside them, the largest
input at t = 0+) and the full record of its first and last agent. The per-agent lists
(``agents``, ``funnels``, the graphs' edges, ``clusters``, ``contracts.agents``) are there
up to :data:`CHECK_AGENTS_LISTED` agents, unchanged from format 1; beyond it they are null
and every agent's values are in the Parquet table of ``check --table`` or a results
directory's ``agents.parquet`` (``stlagc_cli.outputs.check_columns``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..diagnostics import Diagnostic, Severity, render_all
from ..json_numbers import json_number, json_numbers
from ..pipeline import CheckResult
from ..compiler.plan import KIND_NAMES
from ..compiler.task_instances import group_instances, task_instances
from ..compiler.layout import input_norms
from ..policy.demand import over_bound
from ..analysis.synthesis import PARAMS, Funnels
from ..wording import plural

MAX_AGENTS_LISTED = 12  # the text summary's agents and task rules
# check.json lists every agent (agents, funnels, the graphs' edges, clusters) up to this many;
# beyond it those keys are null and the table (agents.parquet, check --table) has every agent.
# verdict.json's limit is the same constant (results_dir.VERDICT_AGENTS).
CHECK_AGENTS_LISTED = 10_000
CHECK_FORMAT = "stlagc check 2"
TABLE_HINT = ("agents not listed (more than the check document lists): every agent's values are in the table of "
              "'stlagc check SPEC --table FILE.parquet', or agents.parquet of a results directory")
LARGEST_INPUTS_LISTED = 3  # the text summary's "inputs at t = 0+" lines


def agent_records(result: CheckResult, agents: Sequence[int] | np.ndarray | None = None) -> list[dict]:
    """The ``agents`` entries of ``check.json``: one record per agent (default: every agent,
    in layout order; else the global indices ``agents``). A Python loop over the agents, so
    :func:`to_json` calls it for all agents only up to :data:`CHECK_AGENTS_LISTED`."""
    plan = result.plan
    L = plan.layout
    ids = L.agent_ids()
    slices = L.agent_slices()
    group, position = plan.task_of_agent()
    chosen = np.arange(L.n_agents) if agents is None else np.asarray(agents, np.int64)
    instances = task_instances(plan) if agents is None else _instances_of(plan, chosen, group, position)
    u0 = result.inputs_at_start
    u_slices = L.input_slices()
    families = sorted(L.families, key=lambda fam: fam.agent_offset)
    starts = np.array([fam.agent_offset for fam in families])
    state_names = [fam.state_names() for fam in families]
    out = []
    for a in chosen.tolist():
        k = int(np.searchsorted(starts, a, side="right")) - 1
        fam = families[k]
        pos_comp = fam.component(fam.position) if fam.position else None
        planar = pos_comp is not None and pos_comp.size == 2
        rec = {"id": int(ids[a]), "family": fam.name, "state": state_names[k],
               "slice": [int(slices[a, 0]), int(slices[a, 1])],
               "task": plan.tasks[group[a]].text if group[a] >= 0 else None,
               "task_instance": instances.get(a),
               "cluster": int(result.graphs.cluster_of[a]), "planar": planar,
               # u(x0, 0+) of eq. controller, unsaturated (policy/initial_inputs.py); null without valid funnels
               "input_at_start": None if u0 is None else [json_number(v) for v in u0[u_slices[a, 0]:u_slices[a, 1]]]}
        if planar and pos_comp is not None:  # (planar: a position component)
            c0 = int(slices[a, 0]) + pos_comp.offset
            rec["position"] = [c0, c0 + 1]
            heading = fam.component(fam.heading) if fam.heading else None
            if heading:
                rec["heading"] = int(slices[a, 0]) + heading.offset
        out.append(rec)
    return out


def _instances_of(plan, agents: np.ndarray, group: np.ndarray, position: np.ndarray) -> dict[int, str]:
    """The instantiated task of each of ``agents`` (global indices), without instantiating
    the other members of their rules (:func:`task_instances` is a loop over every agent)."""
    out: dict[int, str] = {}
    for k in np.unique(group[agents]):
        if k < 0:
            continue
        rule = plan.tasks[k]
        members = agents[group[agents] == k]
        pos = position[members]
        sub = dataclasses.replace(rule, agents=rule.agents[pos], ids=np.asarray(rule.ids)[pos])
        out.update(zip(members.tolist(), group_instances(plan, sub)))
    return out


def funnel_records(result: CheckResult, agents: Sequence[int] | np.ndarray | None = None) -> list[dict]:
    """The ``funnels`` entries of ``check.json``: one per active agent (default: every one;
    else those of the global indices ``agents`` that are active)."""
    f = result.funnels
    ids = result.plan.layout.agent_ids()
    chosen = np.flatnonzero(f.active) if agents is None else np.asarray(
        [a for a in np.asarray(agents, np.int64) if f.active[a]], np.int64)

    def column(values, convert=None) -> list:
        # one gather and one tolist per column: indexing numpy element by element costs
        # ~30 scalar reads per agent (a 1000-room check.json spent 0.06 s here)
        picked = np.asarray(values)[chosen]
        return json_numbers(picked) if convert is None else [convert(v) for v in picked.tolist()]

    values = {p: column(f.values[p]) for p in PARAMS}
    bounds = {p: (column(f.lo[p]), column(f.hi[p]), column(f.lo_closed[p], bool), column(f.hi_closed[p], bool))
              for p in PARAMS}
    rho0, rho0_exact, rho_opt = column(f.rho0), column(result.rho0_exact), column(f.rho_opt)
    relaxed, agent_ids = column(f.relaxed, bool), column(ids, int)
    slowest = None if f.max_period is None else column(f.max_period)  # the sampled policy's prediction
    out = []
    for n in range(len(chosen)):
        rec = {"id": agent_ids[n]}
        for p in PARAMS:
            rec[p] = values[p][n]
        rec["rho0"], rec["rho0_exact"], rec["rho_opt"] = rho0[n], rho0_exact[n], rho_opt[n]
        rec["intervals"] = {p: [b[0][n], b[1][n], b[2][n], b[3][n]] for p, b in bounds.items()}
        rec["relaxed"] = relaxed[n]
        if slowest is not None:
            rec["max_period"] = slowest[n]
        out.append(rec)
    return out


def agent_example(result: CheckResult, a: int) -> dict:
    """Agent ``a``'s full record: its ``agents`` entry merged with its ``funnels`` entry
    (none for an agent without a funnel) and ``active``."""
    rec = agent_records(result, [a])[0]
    for funnel in funnel_records(result, [a]):
        rec.update(funnel)
    rec["active"] = bool(result.funnels.active[a])
    return rec


def to_json(result: CheckResult, *, table: str | None = None, limit: int | None = None) -> dict:
    """The ``check.json`` document (format ``stlagc check 2``, README "check.json").

    Parameters
    ----------
    result : the check.
    table : the file holding every agent's values (``agents.parquet`` in a results
        directory, ``check --table FILE``), or None (then ``summary.agents_table_hint`` says
        how to get one when the agents are not listed).
    limit : list the agents (``agents``, ``funnels``, the graphs' edges, ``clusters``) when
        there are at most this many; default :data:`CHECK_AGENTS_LISTED`. Above it those
        keys are null and the per-rule summaries of ``tasks`` and the table carry the values.
    """
    plan, g = result.plan, result.graphs
    n = plan.layout.n_agents
    listed = n <= (CHECK_AGENTS_LISTED if limit is None else limit)
    clusters_listed = g.n_clusters <= (CHECK_AGENTS_LISTED if limit is None else limit)
    ids = plan.layout.agent_ids()
    as_ids = lambda e: (ids[e].tolist() if len(e) else []) if listed else None  # noqa: E731
    group, _ = plan.task_of_agent()
    contracts = None
    if result.contracts is not None:
        contracts = result.contracts.to_json(agents=listed)
        if not clusters_listed:
            contracts["cluster_dependencies"] = None
    return {
        "format": CHECK_FORMAT,
        "scenario": {"name": plan.name, "file": plan.file, "description": plan.description},
        "parameters": {k: json_number(v) for k, v in plan.parameters.items()},
        "options": plan.options.model_dump(),
        "agents": agent_records(result) if listed else None,
        "graphs": {"task": as_ids(g.task), "communication": as_ids(g.communication), "coupling": as_ids(g.coupling)},
        "graph_sizes": {"task": len(g.task), "communication": len(g.communication), "coupling": len(g.coupling)},
        "clusters": [ids[c].tolist() for c in g.clusters()] if listed else None,
        "cluster_sizes": _cluster_sizes(g),
        "cluster_graph": {"edges": g.cluster_edges.tolist() if clusters_listed else None,
                          "cyclic": g.cluster_graph_cyclic},
        "theorem": result.theorem.to_json(),
        "conditions": [c.to_json() for c in result.conditions],
        "funnels": funnel_records(result) if listed else None,
        "contracts": contracts,
        "tasks": task_rule_records(result),
        "diagnostics": [d.to_json() for d in result.diagnostics],
        "report_focus": list(plan.focus),
        "input_at_start": _largest_input_record(result),
        "timings": result.timings,
        "summary": CheckSummary(
            agents=n, clusters=g.n_clusters, ok=result.ok,
            errors=sum(d.severity is Severity.ERROR for d in result.diagnostics),
            warnings=sum(d.severity is Severity.WARNING for d in result.diagnostics),
            notes=sum(d.severity is Severity.NOTE for d in result.diagnostics),
            agents_without_task=int((group < 0).sum()), agents_listed=n if listed else 0, agents_table=table,
            agents_table_hint=None if listed or table is not None else TABLE_HINT).to_json(),
    }


@dataclasses.dataclass(frozen=True)
class CheckSummary:
    """``check.json``'s ``summary`` (README, "check.json"): the agents and clusters, whether
    the check passed, the diagnostics by severity, the agents without a task, how many
    agents the document lists (0: none, ``agents_table`` names the table that has them, or
    ``agents_table_hint`` says how to get one). :meth:`to_json` is the section, in this order."""

    agents: int
    clusters: int
    ok: bool
    errors: int
    warnings: int
    notes: int
    agents_without_task: int
    agents_listed: int
    agents_table: str | None
    agents_table_hint: str | None

    def to_json(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_json(cls, section: Mapping[str, Any]) -> CheckSummary:
        """The summary of a ``check.json`` read back (a key it lacks: 0, or None for the table's)."""
        def count(key: str) -> int:
            return int(section.get(key) or 0)

        return cls(agents=count("agents"), clusters=count("clusters"), ok=bool(section.get("ok")),
                   errors=count("errors"), warnings=count("warnings"), notes=count("notes"),
                   agents_without_task=count("agents_without_task"), agents_listed=count("agents_listed"),
                   agents_table=section.get("agents_table"), agents_table_hint=section.get("agents_table_hint"))


def _cluster_sizes(g) -> dict:
    sizes = np.bincount(g.cluster_of, minlength=g.n_clusters) if g.n_clusters else np.zeros(0, np.int64)
    return {"count": int(g.n_clusters), "min": int(sizes.min()) if len(sizes) else None,
            "max": int(sizes.max()) if len(sizes) else None}


# ----------------------------------------------------------------------------- per task rule
def empty_intervals(f: Funnels, name: str) -> np.ndarray:
    """``(A,)`` bool: :func:`interval_is_empty` for every agent at once."""
    lo, hi = np.asarray(f.lo[name], float), np.asarray(f.hi[name], float)
    both = np.asarray(f.lo_closed[name], bool) & np.asarray(f.hi_closed[name], bool)
    with np.errstate(invalid="ignore"):
        return ~(np.isnan(lo) | np.isnan(hi)) & ((lo > hi) | ((lo == hi) & ~both))


def outside_intervals(f: Funnels, name: str) -> np.ndarray:
    """``(A,)`` bool: the value lies outside a non-empty interval of an agent that is not
    relaxed (what :func:`_flag` marks OUTSIDE), for every agent at once."""
    v, lo, hi = (np.asarray(x, float) for x in (f.values[name], f.lo[name], f.hi[name]))
    with np.errstate(invalid="ignore"):
        below = (v < lo) | ((v == lo) & ~np.asarray(f.lo_closed[name], bool))
        above = (v > hi) | ((v == hi) & ~np.asarray(f.hi_closed[name], bool))
    return ~empty_intervals(f, name) & (below | above) & ~np.asarray(f.relaxed, bool)


def _range(values: np.ndarray) -> dict:
    """``{"min", "max"}`` of ``values`` ignoring NaN; nulls when none is a number."""
    v = values[~np.isnan(values)]
    return {"min": json_number(v.min()), "max": json_number(v.max())} if len(v) else {"min": None, "max": None}


def task_rule_records(result: CheckResult) -> list[dict]:
    """The ``tasks`` of ``check.json``: one entry per task rule, with its summaries computed
    over the rule's agents in numpy (the same at any N) and its first and last agent's
    full record as examples."""
    plan, f = result.plan, result.funnels
    ids = plan.layout.agent_ids()
    norms = None if result.inputs_at_start is None else input_norms(plan.layout, result.inputs_at_start)
    empty = {p: empty_intervals(f, p) for p in PARAMS}
    outside = {p: outside_intervals(f, p) for p in PARAMS}
    series = {**{p: f.values[p] for p in PARAMS}, "rho0": f.rho0, "rho0_exact": result.rho0_exact, "rho_opt": f.rho_opt}
    out = []
    for k, (t, an) in enumerate(zip(plan.tasks, result.analyses)):
        members = np.asarray(t.agents, np.int64)
        act = members[np.asarray(f.active, bool)[members]]
        funnels: dict[str, object] = {"active": int(len(act)), "relaxed": int(np.asarray(f.relaxed, bool)[act].sum())}
        funnels.update({name: _range(np.asarray(v, float)[act]) for name, v in series.items()})
        funnels["empty"] = {p: int(empty[p][act].sum()) for p in PARAMS}
        funnels["outside"] = {p: int(outside[p][act].sum()) for p in PARAMS}
        if f.max_period is not None:
            funnels["max_period"] = _range(np.asarray(f.max_period, float)[act])
        largest = None
        if norms is not None and len(members):
            j = members[int(np.argmax(np.where(np.isnan(norms[members]), np.inf, norms[members])))]
            largest = {"max_norm": json_number(norms[j]), "agent": int(ids[j])}
        out.append({"index": k, "family": t.family, "text": t.text, "ids": [int(t.ids[0]), int(t.ids[-1])],
                    "count": t.size, "kind": KIND_NAMES[t.kind], "line": t.span.line,
                    "rho_opt_method": an.rho_opt_method, "funnels": funnels, "input_at_start": largest,
                    "first_agent": agent_example(result, int(members[0])) if len(members) else None,
                    "last_agent": agent_example(result, int(members[-1])) if len(members) else None})
    return out


def _largest_inputs(result: CheckResult, count: int) -> list[tuple[int, float]]:
    """``(agent index, |u_i(0+)|)`` of the ``count`` largest inputs at t = 0+, largest first."""
    if result.inputs_at_start is None:
        return []
    norms = input_norms(result.plan.layout, result.inputs_at_start)
    order = np.argsort(-np.where(np.isnan(norms), np.inf, norms), kind="stable")[:count]
    return [(int(a), float(norms[a])) for a in order]


def _largest_input_record(result: CheckResult) -> dict | None:
    """The summary of the inputs at t = 0+ (of the final funnels): the largest Euclidean norm
    and its agent, the policy, ``options.funnel.max_initial_input`` and whether every agent's
    input is within it (``policy.initial_inputs.over_bound``: the bounded policy's promise, which
    ``initial-input-bound-missed`` reports broken; under ``fraction``, a fact about the inputs)."""
    top, u0 = _largest_inputs(result, 1), result.inputs_at_start
    if not top or u0 is None:  # (no inputs, no largest)
        return None
    a, norm = top[0]
    policy = result.plan.options.funnel
    met = not over_bound(input_norms(result.plan.layout, u0), policy.max_initial_input).any()
    return {"max_norm": json_number(norm), "agent": int(result.plan.layout.agent_ids()[a]), "policy": policy.policy,
            "max_initial_input": json_number(policy.max_initial_input), "max_initial_input_met": met}


def _inputs_text(result: CheckResult) -> list[str]:
    top, u0 = _largest_inputs(result, LARGEST_INPUTS_LISTED), result.inputs_at_start
    if not top or u0 is None:  # (no inputs, no largest)
        return []
    ids, L = result.plan.layout.agent_ids(), result.plan.layout
    sl = L.input_slices()
    cells = []
    for a, norm in top:
        u = u0[sl[a, 0]:sl[a, 1]]
        comps = ", ".join(f"{v + 0.0:.4g}" for v in u)  # + 0.0: no "-0"
        cells.append(f"agent {ids[a]}: |u| = {norm:.4g}" + (f" (u = [{comps}])" if 1 < len(u) <= 4 else ""))
    return ["", f"inputs at t = 0+ (largest; policy {result.plan.options.funnel.policy}): " + "; ".join(cells)]


def _sampled_text(result: CheckResult) -> list[str]:
    """The slowest control period each task rule's funnels tolerate (the sampled policy's
    prediction, ``analysis/sampled_funnels.max_period``), when predicted."""
    f, plan = result.funnels, result.plan
    if f.max_period is None:
        return []
    ids, cells = plan.layout.agent_ids(), []
    for k, t in enumerate(plan.tasks):
        p = np.where(np.isnan(f.max_period[t.agents]), np.inf, f.max_period[t.agents])
        if len(p) and np.isfinite(p.min()):
            a = int(t.agents[int(np.argmin(p))])
            cells.append(f"rule {k + 1}: {p.min():.4g} s ({1 / p.min():.4g} Hz, agent {int(ids[a])})")
    margin = plan.options.funnel.sampled_margin
    return ["", f"slowest control period tolerated (margin {margin:g} from the funnel's edge): "
                + ("; ".join(cells) if cells else "no bound")]


def _cluster_text(result: CheckResult) -> str:
    ids = result.plan.layout.agent_ids()
    parts = []
    for k, c in enumerate(result.graphs.clusters()[:MAX_AGENTS_LISTED]):
        members = ids[c]
        if len(members) <= 8:
            body = ", ".join(map(str, members))
        else:
            step = np.unique(np.diff(members))
            body = (f"{members[0]}, {members[1]}, ..., {members[-1]}" + (f" (step {step[0]})" if len(step) == 1 else "")
                    + f"; {plural(len(members), 'agent')}")
        parts.append(f"  I_{k + 1} = {{{body}}}")
    more = result.graphs.n_clusters - MAX_AGENTS_LISTED
    if more > 0:
        parts.append(f"  ... and {plural(more, 'more cluster')}")
    return "\n".join(parts)


def _task_rules_text(result: CheckResult) -> list[str]:
    """One line per task rule (at most :data:`MAX_AGENTS_LISTED`): its agents and the range
    of ``rho_opt`` over them."""
    plan, f = result.plan, result.funnels
    lines = [f"task rules ({len(plan.tasks)}):"]
    for t in plan.tasks[:MAX_AGENTS_LISTED]:
        act = np.asarray(t.agents)[np.asarray(f.active, bool)[t.agents]]
        opt = _range(np.asarray(f.rho_opt, float)[act])
        span = f"{t.ids[0]}" if t.size == 1 else f"{t.ids[0]}..{t.ids[-1]}"
        where = (f"rho_opt {opt['min']:.4g}" if opt["min"] == opt["max"]
                 else f"rho_opt {opt['min']:.4g}..{opt['max']:.4g}") \
            if isinstance(opt["min"], float) and isinstance(opt["max"], float) else "no funnel"
        lines.append(f"  line {t.span.line}: {t.family} {span} ({plural(t.size, 'agent')}): {where}")
    more = len(plan.tasks) - MAX_AGENTS_LISTED
    if more > 0:
        lines.append(f"  ... and {plural(more, 'more task rule')}")
    return lines


def interval_is_empty(f: Funnels, name: str, a: int) -> bool:
    """True when no number lies in parameter ``name``'s interval for agent ``a``."""
    lo, hi = f.lo[name][a], f.hi[name][a]
    if math.isnan(lo) or math.isnan(hi):
        return False
    return lo > hi or (lo == hi and not (f.lo_closed[name][a] and f.hi_closed[name][a]))


# Why each interval of eqs. funnelpara1-funnelpara2 can be empty (see analysis/synthesis.py).
_EMPTY_BECAUSE = {
    "rho_max": "rho(x0) >= rho_opt or rho_opt <= 0 (eq. para:rhomax)",
    "r": "rho_max <= 0",
    "gamma_0": "the task is due at t = 0 and r >= rho(x0)",
    "gamma_inf": "gamma_0 <= 0 or r >= rho_max",
    "l": "the decay rate of eq. funnelpara2 is infinite for the values before it (gamma_inf at or above "
         "rho_max - r, gamma_0 above it)",
}


def _flag(f: Funnels, name: str, a: int) -> str:
    """A mark after a listed value: its interval is empty (and why), or the value lies outside it."""
    if interval_is_empty(f, name, a):
        return f" EMPTY (no valid value: {_EMPTY_BECAUSE.get(name, 'lower end above upper end')})"
    v, lo, hi = f.values[name][a], f.lo[name][a], f.hi[name][a]
    below = v < lo or (v == lo and not f.lo_closed[name][a])
    above = v > hi or (v == hi and not f.hi_closed[name][a])
    return " OUTSIDE" if (below or above) and not f.relaxed[a] else ""


def text(result: CheckResult, contracts: bool = False) -> str:
    """The text summary; ``contracts``: with every cluster's contracts (``check --contracts``)."""
    plan, g, f = result.plan, result.graphs, result.funnels
    lines = [f"scenario {plan.name}: {plural(plan.layout.n_agents, 'agent')} in "
             f"{plural(len(plan.layout.families), 'family')}, {plural(len(plan.tasks), 'task rule')}",
             f"graphs: {plural(len(g.task), 'task dependency')}, {plural(len(g.communication), 'communication link')}, "
             f"{plural(len(g.coupling), 'coupling')}",
             f"clusters ({g.n_clusters}):", _cluster_text(result),
             f"cluster interconnection graph: {'cyclic' if g.cluster_graph_cyclic else 'acyclic'} "
             f"({plural(len(g.cluster_edges), 'edge')})",
             f"theorem: {result.theorem.label or 'none'} - {result.theorem.text}", ""]
    lines += _task_rules_text(result) + ["", "conditions:"]
    for c in result.conditions:
        mark = {"ok": "ok  ", "violated": "FAIL", "relaxed": "RELX", "warning": "warn"}.get(c.status, c.status)
        lines.append(f"  [{mark}] {c.title} ({c.label}): {c.details}")
    lines += ["", "funnels (value in interval):"]
    ids = plan.layout.agent_ids()
    active = np.flatnonzero(f.active)
    shown = active if len(active) <= MAX_AGENTS_LISTED else np.unique(np.concatenate(
        [t.agents[:1] for t in plan.tasks] + [t.agents[-1:] for t in plan.tasks]))
    for a in shown.tolist():
        if not f.active[a]:
            continue
        cells = [f"{p}={f.values[p][a]:.4g} in {f.interval_text(p, a)}" + _flag(f, p, a) for p in PARAMS]
        lines.append(f"  agent {ids[a]}{' (relaxed)' if f.relaxed[a] else ''}: rho(x0)={f.rho0[a]:.4g}, "
                     f"rho_opt={f.rho_opt[a]:.4g}")
        lines.append("      " + "; ".join(cells))
    if len(shown) < len(active):
        every = ("--json lists all" if plan.layout.n_agents <= CHECK_AGENTS_LISTED
                 else "--table FILE.parquet has all")
        lines.append(f"  ... {plural(len(active) - len(shown), 'more agent')} (first and last of every task rule "
                     f"shown; {every})")
    lines += _inputs_text(result) + _sampled_text(result)
    if contracts and result.contracts is not None:
        from .contracts_text import contracts_text

        lines += ["", contracts_text(result.contracts)]
    diags = render_all(result.diagnostics, {plan.file: result.source_text})
    if diags:
        lines += ["", diags]
    n_err = sum(d.severity is Severity.ERROR for d in result.diagnostics)
    n_warn = sum(d.severity is Severity.WARNING for d in result.diagnostics)
    n_note = len(result.diagnostics) - n_err - n_warn
    lines += ["", f"{'ok' if result.ok else 'FAILED'}: {n_err} error(s), {n_warn} warning(s)"
                  + (f", {n_note} note(s)" if n_note else "") + f"; checked in {sum(result.timings.values()):.2f} s"]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- a failed command
def failure_json(diagnostics: Sequence[Diagnostic]) -> dict:
    """The ``--json`` document of a command that raised: its diagnostics and a summary."""
    n_err = sum(d.severity is Severity.ERROR for d in diagnostics)
    return {"diagnostics": [d.to_json() for d in diagnostics],
            "summary": {"ok": False, "errors": n_err, "warnings": len(diagnostics) - n_err}}


def check_line(path: str | Path, result: CheckResult) -> str:
    """One line per scenario for ``stlagc check a.yaml b.yaml ...``."""
    plan = result.plan
    errors = sum(d.severity is Severity.ERROR for d in result.diagnostics)
    warnings = len(result.diagnostics) - errors
    head = f"{path}: {'ok' if result.ok else 'FAILED'}: {plural(plan.layout.n_agents, 'agent')}, " \
           f"{plural(result.graphs.n_clusters, 'cluster')}"
    theorem = f"Theorem {result.theorem.label}" if result.theorem.label else "no theorem applies"
    counts = ((f"; {plural(errors, 'error')}" if errors else "")
              + (f", {plural(warnings, 'warning')}" if warnings else ""))
    return f"{head}; {theorem}{counts}"


def failure_text(diagnostics: Sequence[Diagnostic], path: str | Path | None) -> str:
    """The diagnostics of a command that raised, with excerpts of ``path`` (the scenario,
    when it can be read), and the ``FAILED:`` line."""
    n_err = sum(d.severity is Severity.ERROR for d in diagnostics)
    n_warn = len(diagnostics) - n_err
    sources = error_sources(path) if path else {}
    return (render_all(diagnostics, sources) + "\n"
            + f"FAILED: {n_err} error(s)" + (f", {n_warn} warning(s)" if n_warn else ""))


def error_sources(path: str | Path) -> dict[str, str]:
    """``{path: text}`` for rendering diagnostics with source lines; empty when unreadable."""
    try:
        return {str(path): Path(path).read_text(encoding="utf-8")}
    except (OSError, UnicodeDecodeError):
        return {}
