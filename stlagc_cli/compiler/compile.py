"""Compile a validated scenario into a :class:`~stlagc_cli.compiler.plan.Plan`.

Each family is compiled once per template: a task rule, an initial-state rule or a
coupling term is parsed once and lowered for all the members it covers in one numpy
pass (``stlagc_cli.compiler.lowering``), never once per agent. All problems of the stage are
collected and raised together. The shared state is a :class:`~.context.Context`; a
family's ``dynamics:`` entry is compiled by :mod:`.family_dynamics`, ``for:`` selectors
are resolved by :mod:`.selectors`.
"""

from __future__ import annotations

import dataclasses
import difflib

import numpy as np

from ..language import ast
from ..diagnostics import Span, StlagcError
from ..expr.lowered import Const, Op
from .input_limits import family_limits
from .control import compile_control
from .context import Context, component_nodes, state_component
from .family_dynamics import compile_model, input_count
from .layout import Component, FamilyLayout, Layout
from .lowering import LeafTable, Scope, eval_index, lower
from ..language.parser import parse_task
from .plan import F_KIND, FG_KIND, G_KIND, TRUE_KIND, CouplingTerm, FamilyPlan, Plan, TaskGroup
from ..language.numbers import Scalar
from ..language.printer import format_expr
from ..language.scenario import Family, Scenario
from .selectors import members_only, parse_ids, value_origin  # noqa: F401  (members_only: pipeline imports it from here)
from ..language.source import Document
from .budget import DEFAULT_SAMPLES, refuse_if_too_large
from .requirements import check_requirements
from .steering import unsteered_reads
from ..unique import unique_rows


# ------------------------------------------------------------------------- layout
def _layout(ctx: Context) -> Layout:
    families: list[FamilyLayout] = []
    x_off = u_off = a_off = 0
    owner: list[tuple[int, int, str]] = []
    empty = Layout((), 0, 0, 0)
    for k, fam in enumerate(ctx.sc.agents):
        path = ("agents", k, "ids")
        scope = Scope.parameters_only(empty, ctx.params, "an index selector")  # no agents yet
        ids = parse_ids(value_origin(ctx.doc, path, fam.ids), scope, ctx.col)
        if ids is None:
            continue
        if ids.size == 0 or np.any(np.diff(ids) != 1):
            ctx.col.error("bad-ids", f"family '{fam.name}': ids must be one contiguous range such as '1..N'",
                          ctx.doc.span_of(path))
            continue
        lo, hi = int(ids[0]), int(ids[-1])
        for (olo, ohi, oname) in owner:
            if lo <= ohi and olo <= hi:
                ctx.col.error("duplicate-id", f"ids {max(lo, olo)}..{min(hi, ohi)} of family '{fam.name}' "
                              f"are already used by '{oname}'", ctx.doc.span_of(path))
        owner.append((lo, hi, fam.name))
        if fam.ring and fam.chain:
            ctx.col.error("conflicting-keys", f"family '{fam.name}' is marked both 'ring: true' and 'chain: true'",
                          ctx.doc.key_span(("agents", k, "chain")),
                          hint="a ring wraps indices around; an open chain skips the neighbours past its ends: "
                               "pick one")
        comps, off = [], 0
        for name, size in fam.state.items():
            comps.append(Component(name, size, off))
            off += size
        n_input = input_count(fam, off)
        for attr in ("position", "heading"):
            comp = getattr(fam, attr)
            if comp is not None and comp not in fam.state:
                ctx.col.error("unknown-state", f"{attr} '{comp}' is not a state component of '{fam.name}'",
                              ctx.doc.span_of(("agents", k, attr)))
        families.append(FamilyLayout(fam.name, lo, hi - lo + 1, fam.ring, tuple(comps), off, n_input,
                                     x_off, u_off, a_off, fam.position, fam.heading))
        x_off += off * (hi - lo + 1)
        u_off += n_input * (hi - lo + 1)
        a_off += hi - lo + 1
    ctx.col.raise_if_errors()  # no layout from families with errors
    return Layout(tuple(families), x_off, u_off, a_off)


# ------------------------------------------------------------------------- initial states
def _cases(value) -> list[tuple[int | None, dict]]:
    if isinstance(value, list):
        return [(k, v) for k, v in enumerate(value)]
    return [(None, value)]


def _initial(ctx: Context, k: int, spec: Family, fam: FamilyLayout, x0: np.ndarray) -> None:
    covered = np.zeros(fam.count, dtype=int)
    for case_k, case in _cases(spec.initial):
        base = ("agents", k, "initial") + ((case_k,) if case_k is not None else ())
        if not isinstance(case, dict):
            ctx.col.error("wrong-type", "each initial-state case is a mapping {for: ..., component: value}",
                          ctx.doc.span_of(base))
            continue
        if "for" not in case and case_k is not None and len(spec.initial) > 1:
            typo = next((key for key in case if isinstance(key, str) and fam.component(key) is None
                         and difflib.get_close_matches(key, ["for"], n=1, cutoff=0.6)), None)
            if typo is not None:  # 'fro: 1' is a misspelt selector, not a missing one
                ctx.col.error("unknown-key", f"unknown key '{typo}'", ctx.doc.key_span(base + (typo,)),
                              hint="did you mean 'for'? each initial-state case is {for: ..., component: value}")
            else:
                ctx.col.error("missing-key", "with several initial-state cases each needs 'for'",
                              ctx.doc.span_of(base))
            continue
        ids = ctx.rule_ids(base + ("for",), case.get("for"), fam, "initial state")
        if ids is None:
            continue
        pos = ids - fam.first_id
        covered[pos] += 1
        scope = Scope.of_members(ctx.layout, ctx.params, fam, pos, "an initial state", allow_state=False)
        for name, value in case.items():
            if name == "for":
                continue
            comp = state_component(ctx, fam, name, base + (name,))
            if comp is None:
                continue
            nodes = component_nodes(ctx, base + (name,), value, comp.size, scope, LeafTable())
            cols = fam.columns(name, pos)
            for r, node in enumerate(nodes):
                if isinstance(node, Const):
                    x0[cols[:, r]] = np.broadcast_to(np.asarray(node.value, float), (len(pos),))
        missing = [c.name for c in fam.components if c.name not in case]
        if missing:
            ctx.col.error("missing-key", f"initial state of '{fam.name}' lacks {', '.join(missing)}",
                          ctx.doc.span_of(base))
    _coverage(ctx, covered, fam, ("agents", k, "initial"), "an initial state")


def _bare(what: str) -> str:
    """'a task' -> 'task', 'an initial state' -> 'initial state' (for 'has no ...')."""
    for article in ("an ", "a "):
        if what.startswith(article):
            return what[len(article):]
    return what


def _coverage(ctx: Context, covered: np.ndarray, fam: FamilyLayout, path: tuple, what: str) -> None:
    none = np.flatnonzero(covered == 0)
    many = np.flatnonzero(covered > 1)
    if none.size:
        ctx.col.error("uncovered-agent", f"agent {fam.first_id + none[0]} of '{fam.name}' has no {_bare(what)}"
                      + (f" ({none.size} agents in all)" if none.size > 1 else ""), ctx.doc.span_of(path),
                      hint=f"every member needs exactly one {_bare(what)}; check the 'for' selectors")
    if many.size:
        ctx.col.error("overlapping-rules", f"agent {fam.first_id + many[0]} of '{fam.name}' gets {what} from "
                      f"{covered[many[0]]} rules", ctx.doc.span_of(path), hint="make the 'for' selectors disjoint")


# ------------------------------------------------------------------------- tasks
def _temporal(phi: ast.Phi):
    if isinstance(phi, ast.Always):
        return G_KIND, phi.interval, None, phi.body
    if isinstance(phi, ast.Eventually):
        return F_KIND, phi.interval, None, phi.body
    return FG_KIND, phi.outer, phi.inner, phi.body


def _interval(ctx: Context, iv: ast.Interval | None, scope: Scope) -> tuple[np.ndarray, np.ndarray]:
    M = scope.members
    if iv is None:
        return np.zeros(M), np.zeros(M)
    out = []
    before = len(ctx.col.errors)
    bound_scope = dataclasses.replace(scope, allow_state=False, what="a time interval")
    for e in (iv.lo, iv.hi):
        node = lower(e, bound_scope, LeafTable(), ctx.col)
        out.append(np.broadcast_to(np.asarray(node.value, float), (M,)).copy() if isinstance(node, Const)
                   else np.full(M, np.nan))
    lo, hi = out
    if len(ctx.col.errors) > before:  # already reported (a state in a bound, 1/0, ...)
        return lo, hi
    infinite = np.flatnonzero(~np.isfinite(lo) | ~np.isfinite(hi))
    if infinite.size:
        k = infinite[0]
        ctx.col.error("bad-interval", f"interval [{lo[k]:g}, {hi[k]:g}] is invalid: its bounds must be finite",
                      iv.span, hint="the fragment needs 0 <= a <= b < inf (eqs. syntax1-syntax2)")
        return lo, hi
    bad = np.flatnonzero((lo > hi) | (lo < 0))
    if bad.size:
        k = bad[0]
        why = f"its lower bound {lo[k]:g} exceeds its upper bound {hi[k]:g}" if lo[k] > hi[k] else \
            f"its lower bound {lo[k]:g} is negative"
        ctx.col.error("bad-interval", f"interval [{lo[k]:g}, {hi[k]:g}] is invalid: {why}", iv.span,
                      hint="the fragment needs 0 <= a <= b (eqs. syntax1-syntax2)")
    return lo, hi


def _literals(ctx: Context, psi: ast.Psi, scope: Scope, leaves: LeafTable):
    nodes, spans, texts = [], [], []
    for lit in ast.predicates(psi):
        pred = lit.predicate if isinstance(lit, ast.Not) else lit
        before = len(ctx.col.errors)
        lhs = lower(pred.lhs, scope, leaves, ctx.col)
        rhs = lower(pred.rhs, scope, leaves, ctx.col)
        if lhs.size != 1 or rhs.size != 1:
            ctx.col.error("vector-predicate", "a predicate compares two scalars; wrap vectors in norm(...)",
                          pred.span)
            continue
        if isinstance(lhs, Const) and isinstance(rhs, Const) and len(ctx.col.errors) == before:
            ctx.col.error("constant-predicate", "this predicate reads no agent state, so it is always true or "
                          "always false", pred.span, hint="a task without a requirement is written 'G[0,10] true'")
            continue
        p = Op("sub", (rhs, lhs), 1, pred.span) if pred.op in ("<=", "<") else Op("sub", (lhs, rhs), 1, pred.span)
        if isinstance(lit, ast.Not):
            p = Op("neg", (p,), 1, lit.span)
        nodes.append(p)
        spans.append(lit.span)
        texts.append(("not " if isinstance(lit, ast.Not) else "") +
                     f"{format_expr(pred.lhs)} {pred.op} {format_expr(pred.rhs)}")
    return nodes, spans, texts


def _tasks(ctx: Context, k: int, spec: Family, fam: FamilyLayout) -> list[TaskGroup]:
    rules: list[tuple[tuple, str, tuple[tuple, Scalar | None]]] = []  # (path, task, (selector path, for:))
    if spec.task is not None and spec.tasks is not None:
        ctx.col.error("conflicting-keys", "write either 'task' or 'tasks', not both",
                      ctx.doc.key_span(("agents", k, "tasks")))
        return []
    if spec.task is not None:
        # no for: the whole family (rule_ids reads the selector's path only for a selector)
        rules.append((("agents", k, "task"), spec.task, (("agents", k, "task"), None)))
    for t, case in enumerate(spec.tasks or []):
        rules.append((("agents", k, "tasks", t, "task"), case.task, (("agents", k, "tasks", t, "for"), case.for_)))
    if not rules:
        ctx.col.error("missing-task", f"family '{fam.name}' has no task", ctx.doc.span_of(("agents", k)),
                      hint="every agent needs one STL task; write 'task: G[0,10] true' for none")
        return []
    covered = np.zeros(fam.count, dtype=int)
    groups = []
    for path, text, (sel_path, selector) in rules:
        ids = ctx.rule_ids(sel_path, selector, fam, "task")
        if ids is None:
            continue
        pos = ids - fam.first_id
        covered[pos] += 1
        try:
            phi = parse_task(text, ctx.doc.origin_of(path))
        except StlagcError as exc:
            ctx.col.extend(exc.diagnostics)
            continue
        scope = Scope.of_members(ctx.layout, ctx.params, fam, pos, "a task")
        kind, outer, inner, psi = _temporal(phi)
        a, b = _interval(ctx, outer, scope)
        c, d = _interval(ctx, inner, scope)
        leaves = LeafTable()
        nodes, spans, texts = _literals(ctx, psi, scope, leaves)
        if isinstance(psi, ast.TrueF):
            kind = TRUE_KIND
        groups.append(TaskGroup(fam.name, text, ctx.doc.span_of(path), phi, fam.agent_offset + pos, ids, kind,
                                a, b, c, d, tuple(nodes), tuple(spans), tuple(texts), tuple(leaves.cols)))
    _coverage(ctx, covered, fam, ("agents", k, "tasks" if spec.tasks is not None else "task"), "a task")
    return groups


# ------------------------------------------------------------------------- coupling
def _coupling(ctx: Context, k: int, spec: Family, fam: FamilyLayout) -> tuple[CouplingTerm, ...]:
    if spec.coupling is None:
        return ()
    rules = spec.coupling if isinstance(spec.coupling, list) else [spec.coupling]
    terms: list[CouplingTerm] = []
    for n, rule in enumerate(rules):
        path = ("agents", k, "coupling") + ((n,) if isinstance(spec.coupling, list) else ())
        ids = ctx.rule_ids(path + ("for",), rule.for_, fam, "coupling")
        if ids is None:
            continue
        terms.extend(_coupling_rule(ctx, path, rule, fam, ids - fam.first_id, spec.chain))
    return tuple(terms)


def _coupling_rule(ctx: Context, path: tuple, rule, fam: FamilyLayout, pos: np.ndarray,
                   chain: bool = False) -> list[CouplingTerm]:
    base = Scope.of_members(ctx.layout, ctx.params, fam, pos, "a neighbour index", allow_state=False)
    neighbour_ids: list[tuple[np.ndarray | None, Span]] = []
    if rule.neighbours is None:
        neighbour_ids.append((None, ctx.doc.span_of(path)))
    else:
        for n, v in enumerate(rule.neighbours):
            e = ctx.expr(path + ("neighbours", n), v)
            if e is None:
                continue
            j = eval_index(e, base, ctx.col)
            if j is not None:
                neighbour_ids.append((fam.wrap(j), e.span))
    terms = []
    for name, value in rule.terms.items():
        comp = state_component(ctx, fam, name, path + ("terms", name), "coupling: ")
        if comp is None:
            continue
        for j_ids, j_span in neighbour_ids:
            at = pos
            if chain and j_ids is not None:  # an open chain: a member whose neighbour is no agent has no term
                present = ctx.layout.agent_index(j_ids) >= 0
                at, j_ids = pos[present], j_ids[present]
                if not at.size:
                    continue
            scope = Scope.of_members(ctx.layout, ctx.params, fam, at, "a coupling term", j=j_ids)
            leaves = LeafTable()
            nodes = component_nodes(ctx, path + ("terms", name), value, comp.size, scope, leaves)
            for r, node in enumerate(nodes):
                terms.append(CouplingTerm(fam.agent_offset + at, (comp.offset + r,), node, tuple(leaves.cols), j_span))
    return terms


def _id_ranges(layout: Layout) -> str:
    return ", ".join(f"{f.name} {f.first_id}..{f.last_id}" if f.count > 1 else f"{f.name} {f.first_id}"
                     for f in layout.families)


# ------------------------------------------------------------------------- communication
CHAIN_HINT = ("mark the family 'ring: true' to wrap indices around (a ring), or 'chain: true' to skip the "
              "neighbours past its ends (an open chain, such as a platoon)")


def _communication(ctx: Context, layouts: list[tuple[int, Family, FamilyLayout]]) -> np.ndarray:
    pairs: list[np.ndarray] = []
    for n, (a, b) in enumerate(ctx.sc.communication):
        end_a, end_b = [ctx.agent_id(("communication", n, side), v, "a communication link")
                        for side, v in enumerate((a, b))]
        if end_a is None or end_b is None:
            continue
        ends = (end_a, end_b)
        idx = ctx.layout.agent_index(np.array([ends[0][0], ends[1][0]]))
        if ends[0][0] == ends[1][0]:
            ctx.col.error("self-link", f"communication link from agent {int(ends[0][0])} to itself",
                          ctx.doc.span_of(("communication", n)), hint="a link joins two different agents")
            continue
        if np.any(idx < 0):
            side = int(np.flatnonzero(idx < 0)[0])  # point at the end that names no agent
            ctx.col.error("unknown-agent", f"communication link names agent {int(ends[side][0])}, which does not "
                          "exist", ctx.doc.span_of(("communication", n, side)),
                          hint=f"agents of this scenario: {_id_ranges(ctx.layout)}")
            continue
        pairs.append(idx[None, :])
    for k, spec, fam in layouts:
        for n, v in enumerate(spec.communicates_with):
            path = ("agents", k, "communicates_with", n)
            e = ctx.expr(path, v)
            if e is None:
                continue
            scope = Scope.of_members(ctx.layout, ctx.params, fam, np.arange(fam.count), "a communication rule",
                                     allow_state=False)
            ids = eval_index(e, scope, ctx.col)
            if ids is None:
                continue
            ids = fam.wrap(ids)
            other = ctx.layout.agent_index(ids)
            members = fam.agent_offset + np.arange(fam.count)
            if spec.chain:  # an open chain: the ends have a neighbour fewer
                members, other = members[other >= 0], other[other >= 0]
            bad = np.flatnonzero(other < 0)
            if bad.size:
                ctx.col.error("index-out-of-range", f"agent {fam.first_id + bad[0]} would talk to agent {ids[bad[0]]}, "
                              "which does not exist", ctx.doc.span_of(path), hint=CHAIN_HINT)
                continue
            own = np.flatnonzero(other == members)
            if own.size:
                ctx.col.error("self-link", f"agent {ctx.layout.agent_ids()[members[own[0]]]} would talk to itself"
                              + (f" (the ring has {fam.count} member{'s' * (fam.count != 1)})" if fam.ring else ""),
                              ctx.doc.span_of(path), hint="a link joins two different agents")
                continue
            pairs.append(np.stack([members, other], axis=1))
    if not pairs:
        return np.zeros((0, 2), np.int64)
    allp = np.concatenate(pairs)
    allp = allp[allp[:, 0] != allp[:, 1]]
    allp = np.sort(allp, axis=1)
    return unique_rows(allp) if len(allp) else allp


# ------------------------------------------------------------------------- entry point
def compile_scenario(doc: Document, scenario: Scenario) -> Plan:
    """Lower every family, task, coupling term, initial state and link of the scenario."""
    ctx = Context(doc, scenario)
    check_requirements(doc, scenario.requires, ctx.params, Layout((), 0, 0, 0), ctx.col)
    ctx.col.raise_if_errors()
    layout = _layout(ctx)
    ctx.layout = layout
    biggest = int(np.argmax([f.count * f.n_state for f in layout.families]))
    refuse_if_too_large("the scenario", layout.n_agents, layout.n_state, layout.n_input, DEFAULT_SAMPLES,
                        ctx.doc.span_of(("agents", biggest, "state")))
    x0 = np.full(layout.n_state, np.nan)
    fam_plans, tasks, with_spec = [], [], []
    for k, (spec, fam) in enumerate(zip(scenario.agents, layout.families)):
        with_spec.append((k, spec, fam))
        model = compile_model(ctx, k, spec, fam)
        coupling = _coupling(ctx, k, spec, fam)
        fam_plans.append(FamilyPlan(fam, model, coupling, ctx.doc.span_of(("agents", k)),
                                    ctx.doc.key_span(("agents", k, "dynamics")), family_limits(ctx, k, spec, fam)))
        _initial(ctx, k, spec, fam, x0)
        tasks.extend(_tasks(ctx, k, spec, fam))
    unsteered_reads(layout, fam_plans, tasks, ctx.col)
    comm = _communication(ctx, with_spec)
    control = compile_control(ctx, layout, tasks, comm)
    focus_ids: list[int] = []
    for n, v in enumerate(scenario.report.focus):
        ids = ctx.agent_id(("report", "focus", n), v, "report.focus")
        if ids is None:
            continue
        if layout.agent_index(ids)[0] < 0:
            ctx.col.error("unknown-agent", f"report.focus names agent {ids[0]}, which does not exist",
                          ctx.doc.span_of(("report", "focus", n)))
            continue
        focus_ids.append(int(ids[0]))
    focus = tuple(dict.fromkeys(focus_ids))  # first mention first, repeats dropped
    if not ctx.col.errors and np.any(~np.isfinite(x0)):
        bad = int(np.flatnonzero(~np.isfinite(x0))[0])
        agent = int(layout.column_agents()[bad])
        ctx.col.error("non-finite", f"initial state of agent {int(layout.agent_ids()[agent])} is not a finite number",
                      ctx.doc.span_of(("agents",)))
    ctx.col.raise_if_errors()
    simulation_spans = {key: doc.span_of(("options", "simulation", key)) for key in ("resolution", "horizon")
                        if ("options", "simulation", key) in doc.spans}
    return Plan(scenario.scenario.name, doc.file, scenario.scenario.description, dict(ctx.params), scenario.options,
                layout, tuple(fam_plans), tuple(tasks), x0, comm, focus, tuple(ctx.col.warnings),
                dict(ctx.col.shaping), simulation_spans, control)
