"""Compile a validated scenario into a :class:`~stlagc_cli.compiler.plan.Plan`.

Each family is compiled once per template: a task rule, an initial-state rule or a
coupling term is parsed once and lowered for all the members it covers in one numpy
pass (``stlagc_cli.compiler.lowering``), never once per agent. All problems of the stage are
collected and raised together.
"""

from __future__ import annotations

import dataclasses
import difflib

import numpy as np

from ..language import ast
from ..diagnostics import Collector, Span, StlagcError
from ..expr.lowered import Const, Node
from .layout import Component, FamilyLayout, Layout
from .lowering import LeafTable, Scope, eval_index, lower
from .dynamics import ExpressionModel, Linear, OmniRobot, SingleIntegrator, ThermalRoom
from ..language.parser import parse_expr, parse_task
from .plan import F_KIND, FG_KIND, G_KIND, TRUE_KIND, CouplingTerm, FamilyPlan, Plan, TaskGroup
from ..language.printer import format_expr
from ..language.scenario import Family, Scenario
from .budget import DEFAULT_SAMPLES, refuse_if_too_large
from .requirements import check_requirements
from .selectors import parse_ids
from ..language.source import Document, TextOrigin


class _Ctx:
    def __init__(self, doc: Document, scenario: Scenario):
        self.doc = doc
        self.sc = scenario
        self.params = dict(scenario.parameters)
        self.col = Collector()

    def origin(self, path: tuple, value) -> TextOrigin:
        if isinstance(value, str):
            return self.doc.origin_of(path)
        span = self.doc.span_of(path)
        return TextOrigin(span.file, ((span.line, span.column),), str(value))

    def expr(self, path: tuple, value) -> ast.Expr | None:
        origin = self.origin(path, value)
        if isinstance(value, bool):
            self.col.error("wrong-type", "expected a number or an expression", self.doc.span_of(path))
            return None
        if isinstance(value, (int, float)):
            return ast.Num(float(value), origin.whole) if value >= 0 else \
                ast.Unary("-", ast.Num(float(-value), origin.whole), origin.whole)
        try:
            return parse_expr(str(value), origin)
        except StlagcError as exc:
            self.col.extend(exc.diagnostics)
            return None

    def selector(self, path: tuple, value, layout: Layout) -> np.ndarray | None:
        scope = Scope(layout, self.params, None, np.zeros(1, np.int64), {}, False, "an index selector")
        return parse_ids(self.origin(path, value), scope, self.col)


# ------------------------------------------------------------------------- layout
def _layout(ctx: _Ctx) -> Layout | None:
    families: list[FamilyLayout] = []
    x_off = u_off = a_off = 0
    owner: list[tuple[int, int, str]] = []
    empty = Layout((), 0, 0, 0)
    for k, fam in enumerate(ctx.sc.agents):
        path = ("agents", k, "ids")
        ids = ctx.selector(path, fam.ids, empty)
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
        comps, off = [], 0
        for name, size in fam.state.items():
            comps.append(Component(name, size, off))
            off += size
        n_input = _n_input(ctx, k, fam, off)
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
    if ctx.col.errors:
        return None
    return Layout(tuple(families), x_off, u_off, a_off)


def _n_input(ctx: _Ctx, k: int, fam: Family, n: int) -> int:
    d = fam.dynamics
    if d.model == "thermal_room":
        return 1
    if d.model == "omni_robot":
        return 3
    if d.model == "single_integrator":
        return n
    if d.model == "linear":
        return len(d.B[0]) if d.B else 1
    return d.inputs or (len(d.g[0]) if d.g else 1)


# ------------------------------------------------------------------------- models
def _param_values(ctx: _Ctx, k: int, fam: FamilyLayout, values: dict, names, defaults: dict) -> dict:
    scope = Scope(ctx.layout, ctx.params, None, np.arange(fam.count), {"i": fam.ids}, False,
                  f"a parameter of '{fam.name}'s dynamics")
    out = {}
    for name in values:
        if name not in names:
            ctx.col.error("unknown-key", f"model parameter '{name}' is not one of: {', '.join(names)}",
                          ctx.doc.key_span(("agents", k, "dynamics", "params", name)))
    for name in names:
        if name not in values:
            if name in defaults:
                out[name] = defaults[name]
                continue
            if name in ctx.params:
                out[name] = ctx.params[name]
                continue
            ctx.col.error("missing-key", f"dynamics of '{fam.name}' needs parameter '{name}'",
                          ctx.doc.span_of(("agents", k, "dynamics")),
                          hint=f"add it under dynamics.params, or as a scenario parameter '{name}'")
            out[name] = np.nan
            continue
        e = ctx.expr(("agents", k, "dynamics", "params", name), values[name])
        if e is None:
            out[name] = np.nan
            continue
        node = lower(e, scope, LeafTable(), ctx.col)
        v = np.asarray(node.value, float) if isinstance(node, Const) else np.nan
        out[name] = float(v) if np.ndim(v) == 0 else np.broadcast_to(v, (fam.count,)).copy()
    return out


def _matrix(ctx: _Ctx, path: tuple, rows, fam: FamilyLayout) -> np.ndarray:
    scope = Scope(ctx.layout, ctx.params, None, np.zeros(1, np.int64), {}, False, "a matrix entry")
    ragged = next((r for r, row in enumerate(rows) if len(row) != len(rows[0])), None)
    if ragged is not None:
        ctx.col.error("shape-mismatch", f"row {ragged + 1} has {len(rows[ragged])} entries, row 1 has {len(rows[0])}",
                      ctx.doc.span_of(path + (ragged,)), hint="every row of a matrix has the same length")
        return np.full((len(rows), len(rows[0])), np.nan)
    out = np.zeros((len(rows), len(rows[0]) if rows else 0))
    for r, row in enumerate(rows):
        for c, v in enumerate(row):
            e = ctx.expr(path + (r, c), v)
            node = lower(e, scope, LeafTable(), ctx.col) if e is not None else None
            out[r, c] = float(np.asarray(node.value)) if isinstance(node, Const) and np.ndim(node.value) == 0 else np.nan
    return out


def _model(ctx: _Ctx, k: int, spec: Family, fam: FamilyLayout):
    d = spec.dynamics
    path = ("agents", k, "dynamics")
    if d.model == "thermal_room":
        if fam.n_state != 1:
            ctx.col.error("model-state", "thermal_room needs exactly one scalar state (the temperature)",
                          ctx.doc.span_of(("agents", k, "state")))
        return ThermalRoom(**_param_values(ctx, k, fam, d.params, ThermalRoom.PARAMS, {}))
    if d.model == "omni_robot":
        comps = [c for c in fam.components]
        pos = next((c for c in comps if c.size == 2), None)
        head = next((c for c in comps if c.size == 1), None)
        if fam.n_state != 3 or pos is None or head is None:
            ctx.col.error("model-state", "omni_robot needs a position of size 2 and a heading of size 1",
                          ctx.doc.span_of(("agents", k, "state")), hint="state: {p: 2, theta: 1}")
            return None
        vals = _param_values(ctx, k, fam, d.params, OmniRobot.PARAMS, {"wheel_radius": 0.02, "body_radius": 0.2})
        for name in OmniRobot.PARAMS:  # B is invertible, and g g^T positive definite, only for R, L > 0
            if np.any(~(np.asarray(vals[name], float) > 0)) and not ctx.col.errors:
                where = ("agents", k, "dynamics", "params", name)
                ctx.col.error("out-of-range", f"omni_robot: {name} must be > 0, got "
                              f"{np.min(np.asarray(vals[name], float)):g}",
                              ctx.doc.span_of(where) if name in d.params else ctx.doc.span_of(path),
                              hint="the wheel radius R and body radius L are lengths (Sec. V-B: 0.02 m and 0.2 m)")
                return None
        return OmniRobot(vals["wheel_radius"], vals["body_radius"], pos.offset, head.offset)
    if d.model == "single_integrator":
        vals = _param_values(ctx, k, fam, d.params, SingleIntegrator.PARAMS, {"gain": 1.0})
        return SingleIntegrator(fam.n_state, vals["gain"])
    if d.model == "linear":
        if d.A is None or d.B is None:
            ctx.col.error("missing-key", "a linear model needs matrices A (n x n) and B (n x m)", ctx.doc.span_of(path))
            return None
        A, B = _matrix(ctx, path + ("A",), d.A, fam), _matrix(ctx, path + ("B",), d.B, fam)
        if A.shape != (fam.n_state, fam.n_state) or B.shape[0] != fam.n_state:
            ctx.col.error("model-state", f"A must be {fam.n_state}x{fam.n_state} and B {fam.n_state}x m; "
                          f"got {A.shape} and {B.shape}", ctx.doc.span_of(path))
            return None
        return Linear(A, B)
    return _expression_model(ctx, k, spec, fam)


def _expression_model(ctx: _Ctx, k: int, spec: Family, fam: FamilyLayout):
    d = spec.dynamics
    path = ("agents", k, "dynamics")
    if d.f is None or d.g is None:
        ctx.col.error("missing-key", "an expression model needs 'f' (per component) and 'g' (n rows of m entries)",
                      ctx.doc.span_of(path))
        return None
    scope = Scope(ctx.layout, ctx.params, fam, np.arange(fam.count), {"i": fam.ids}, True,
                  f"the dynamics of '{fam.name}'")
    leaves = LeafTable()
    f_nodes: list[Node] = [Const(0.0)] * fam.n_state
    for name, value in d.f.items():
        comp = fam.component(name)
        if comp is None:
            ctx.col.error("unknown-state", f"f: '{name}' is not a state component of '{fam.name}'",
                          ctx.doc.key_span(path + ("f", name)))
            continue
        for r, node in enumerate(_component_nodes(ctx, path + ("f", name), value, comp.size, scope, leaves)):
            f_nodes[comp.offset + r] = node
    m = d.inputs or len(d.g[0])
    if len(d.g) != fam.n_state or any(len(row) != m for row in d.g):
        ctx.col.error("model-state", f"g must have {fam.n_state} rows of {m} entries", ctx.doc.span_of(path + ("g",)))
        return None
    g_nodes = []
    for r, row in enumerate(d.g):
        g_row = []
        for c, v in enumerate(row):
            e = ctx.expr(path + ("g", r, c), v)
            g_row.append(lower(e, scope, leaves, ctx.col) if e is not None else Const(np.nan))
        g_nodes.append(tuple(g_row))
    own = (fam.x_offset, fam.x_offset + fam.count * fam.n_state)
    local = []
    for cols in leaves.cols:
        if np.any((cols < own[0]) | (cols >= own[1])):
            ctx.col.error("coupling-in-f", f"f and g of '{fam.name}' may read only the agent's own state",
                          ctx.doc.span_of(path), hint="put terms that read other agents under 'coupling'")
        local.append(cols - fam.x_offset)
    return ExpressionModel(fam.n_state, m, tuple(f_nodes), tuple(g_nodes), tuple(local))


def _component_nodes(ctx, path, value, size, scope, leaves) -> list[Node]:
    if isinstance(value, list):
        if len(value) != size:
            ctx.col.error("shape-mismatch", f"expected {size} entries", ctx.doc.span_of(path))
            return []
        out = []
        for r, v in enumerate(value):
            e = ctx.expr(path + (r,), v)
            node = lower(e, scope, leaves, ctx.col) if e is not None else Const(np.nan)
            if node.size != 1:
                ctx.col.error("shape-mismatch", f"entry {r + 1} has size {node.size}; each entry is a scalar",
                              ctx.doc.span_of(path + (r,)))
                node = Const(np.nan)
            out.append(node)
        return out
    e = ctx.expr(path, value)
    if e is None:
        return []
    node = lower(e, scope, leaves, ctx.col)
    if node.size != size:
        ctx.col.error("shape-mismatch", f"expression has size {node.size}, the component has size {size}",
                      ctx.doc.span_of(path))
        return []
    if size == 1:
        return [node]
    from ..expr.lowered import Op
    if isinstance(node, Op) and node.op == "vec":
        return list(node.args)
    return [_component(node, r) for r in range(size)]


def _component(node: Node, r: int) -> Node:
    """Component ``r`` of a vector node, as a scalar node."""
    from ..expr.lowered import Op
    return Op("item", (node, Const(float(r))), 1, node.span)


# ------------------------------------------------------------------------- initial states
def _cases(value) -> list[tuple[int | None, dict]]:
    if isinstance(value, list):
        return [(k, v) for k, v in enumerate(value)]
    return [(None, value)]


def _initial(ctx: _Ctx, k: int, spec: Family, fam: FamilyLayout, x0: np.ndarray) -> None:
    covered = np.zeros(fam.count, dtype=int)
    for case_k, case in _cases(spec.initial):
        base = ("agents", k, "initial") + ((case_k,) if case_k is not None else ())
        if not isinstance(case, dict):
            ctx.col.error("wrong-type", "each initial-state case is a mapping {for: ..., component: value}",
                          ctx.doc.span_of(base))
            continue
        if "for" in case:
            ids = ctx.selector(base + ("for",), case["for"], ctx.layout)
            if ids is None:
                continue
            if not members_only(ctx.col, ids, fam, "initial state", ctx.doc.span_of(base + ("for",))):
                continue
        elif case_k is not None and len(spec.initial) > 1:
            typo = next((key for key in case if isinstance(key, str) and fam.component(key) is None
                         and difflib.get_close_matches(key, ["for"], n=1, cutoff=0.6)), None)
            if typo is not None:  # 'fro: 1' is a misspelt selector, not a missing one
                ctx.col.error("unknown-key", f"unknown key '{typo}'", ctx.doc.key_span(base + (typo,)),
                              hint="did you mean 'for'? each initial-state case is {for: ..., component: value}")
            else:
                ctx.col.error("missing-key", "with several initial-state cases each needs 'for'",
                              ctx.doc.span_of(base))
            continue
        else:
            ids = fam.ids
        pos = ids - fam.first_id
        covered[pos] += 1
        scope = Scope(ctx.layout, ctx.params, fam, pos, {"i": ids}, False, "an initial state")
        for name, value in case.items():
            if name == "for":
                continue
            comp = fam.component(name)
            if comp is None:
                ctx.col.error("unknown-state", f"'{name}' is not a state component of '{fam.name}'",
                              ctx.doc.key_span(base + (name,)),
                              hint=f"components: {', '.join(c.name for c in fam.components)}")
                continue
            nodes = _component_nodes(ctx, base + (name,), value, comp.size, scope, LeafTable())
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


def _coverage(ctx: _Ctx, covered: np.ndarray, fam: FamilyLayout, path: tuple, what: str) -> None:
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


def _interval(ctx: _Ctx, iv: ast.Interval | None, scope: Scope) -> tuple[np.ndarray, np.ndarray]:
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


def _literals(ctx: _Ctx, psi: ast.Psi, scope: Scope, leaves: LeafTable):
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
        from ..expr.lowered import Op
        p = Op("sub", (rhs, lhs), 1, pred.span) if pred.op in ("<=", "<") else Op("sub", (lhs, rhs), 1, pred.span)
        if isinstance(lit, ast.Not):
            p = Op("neg", (p,), 1, lit.span)
        nodes.append(p)
        spans.append(lit.span)
        texts.append(("not " if isinstance(lit, ast.Not) else "") +
                     f"{format_expr(pred.lhs)} {pred.op} {format_expr(pred.rhs)}")
    return nodes, spans, texts


def _tasks(ctx: _Ctx, k: int, spec: Family, fam: FamilyLayout) -> list[TaskGroup]:
    rules: list[tuple[tuple, str, object]] = []
    if spec.task is not None and spec.tasks is not None:
        ctx.col.error("conflicting-keys", "write either 'task' or 'tasks', not both", ctx.doc.key_span(("agents", k, "tasks")))
        return []
    if spec.task is not None:
        rules.append((("agents", k, "task"), spec.task, None))
    for t, case in enumerate(spec.tasks or []):
        rules.append((("agents", k, "tasks", t, "task"), case.task, (("agents", k, "tasks", t, "for"), case.for_)))
    if not rules:
        ctx.col.error("missing-task", f"family '{fam.name}' has no task", ctx.doc.span_of(("agents", k)),
                      hint="every agent needs one STL task; write 'task: G[0,10] true' for none")
        return []
    covered = np.zeros(fam.count, dtype=int)
    groups = []
    for path, text, sel in rules:
        if sel is None:
            ids = fam.ids
        else:
            ids = ctx.selector(sel[0], sel[1], ctx.layout)
            if ids is None:
                continue
            if not members_only(ctx.col, ids, fam, "task", ctx.doc.span_of(sel[0])):
                continue
        pos = ids - fam.first_id
        covered[pos] += 1
        try:
            phi = parse_task(text, ctx.doc.origin_of(path))
        except StlagcError as exc:
            ctx.col.extend(exc.diagnostics)
            continue
        scope = Scope(ctx.layout, ctx.params, fam, pos, {"i": ids}, True, "a task")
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


def members_only(col: Collector, ids: np.ndarray, fam: FamilyLayout, what: str, span: Span) -> bool:
    """False, with an ``index-out-of-range`` error at ``span``, when a ``for:`` selector picks
    ids outside the family it is written under (a rule never reaches another family)."""
    outside = ids[(ids < fam.first_id) | (ids > fam.last_id)]
    if outside.size:
        col.error("index-out-of-range", f"{what} for id {outside[0]}, which is not in '{fam.name}' "
                  f"({fam.first_id}..{fam.last_id})", span, hint="write the rule under the family the agent belongs to")
        return False
    return True


# ------------------------------------------------------------------------- coupling
def _coupling(ctx: _Ctx, k: int, spec: Family, fam: FamilyLayout) -> tuple[CouplingTerm, ...]:
    if spec.coupling is None:
        return ()
    rules = spec.coupling if isinstance(spec.coupling, list) else [spec.coupling]
    terms: list[CouplingTerm] = []
    for n, rule in enumerate(rules):
        path = ("agents", k, "coupling") + ((n,) if isinstance(spec.coupling, list) else ())
        if rule.for_ is None:
            ids = fam.ids
        else:
            ids = ctx.selector(path + ("for",), rule.for_, ctx.layout)
            if ids is None:
                continue
            if not members_only(ctx.col, ids, fam, "coupling", ctx.doc.span_of(path + ("for",))):
                continue
        terms.extend(_coupling_rule(ctx, path, rule, fam, ids - fam.first_id))
    return tuple(terms)


def _coupling_rule(ctx: _Ctx, path: tuple, rule, fam: FamilyLayout, pos: np.ndarray) -> list[CouplingTerm]:
    ids = fam.first_id + pos
    base = Scope(ctx.layout, ctx.params, fam, pos, {"i": ids}, False, "a neighbour index")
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
        comp = fam.component(name)
        if comp is None:
            ctx.col.error("unknown-state", f"coupling: '{name}' is not a state component of '{fam.name}'",
                          ctx.doc.key_span(path + ("terms", name)))
            continue
        for j_ids, j_span in neighbour_ids:
            index_vars = {"i": ids} | ({} if j_ids is None else {"j": j_ids})
            scope = Scope(ctx.layout, ctx.params, fam, pos, index_vars, True, "a coupling term")
            leaves = LeafTable()
            nodes = _component_nodes(ctx, path + ("terms", name), value, comp.size, scope, leaves)
            for r, node in enumerate(nodes):
                terms.append(CouplingTerm(fam.agent_offset + pos, (comp.offset + r,), node, tuple(leaves.cols), j_span))
    return terms


def _id_ranges(layout: Layout) -> str:
    return ", ".join(f"{f.name} {f.first_id}..{f.last_id}" if f.count > 1 else f"{f.name} {f.first_id}"
                     for f in layout.families)


# ------------------------------------------------------------------------- communication
def _communication(ctx: _Ctx, layouts: list[tuple[int, Family, FamilyLayout]]) -> np.ndarray:
    pairs: list[np.ndarray] = []
    for n, (a, b) in enumerate(ctx.sc.communication):
        ends = []
        for side, v in enumerate((a, b)):
            e = ctx.expr(("communication", n, side), v)
            scope = Scope(ctx.layout, ctx.params, None, np.zeros(1, np.int64), {}, False, "a communication link")
            ids = eval_index(e, scope, ctx.col) if e is not None else None
            ends.append(ids)
        if ends[0] is None or ends[1] is None:
            continue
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
            scope = Scope(ctx.layout, ctx.params, fam, np.arange(fam.count), {"i": fam.ids}, False,
                          "a communication rule")
            ids = eval_index(e, scope, ctx.col)
            if ids is None:
                continue
            ids = fam.wrap(ids)
            other = ctx.layout.agent_index(ids)
            bad = np.flatnonzero(other < 0)
            if bad.size:
                ctx.col.error("index-out-of-range", f"agent {fam.first_id + bad[0]} would talk to agent {ids[bad[0]]}, "
                              "which does not exist", ctx.doc.span_of(path),
                              hint="mark the family 'ring: true' to wrap indices around")
                continue
            own = np.flatnonzero(other == fam.agent_offset + np.arange(fam.count))
            if own.size:
                ctx.col.error("self-link", f"agent {fam.first_id + own[0]} would talk to itself"
                              + (f" (the ring has {fam.count} member{'s' * (fam.count != 1)})" if fam.ring else ""),
                              ctx.doc.span_of(path), hint="a link joins two different agents")
                continue
            pairs.append(np.stack([fam.agent_offset + np.arange(fam.count), other], axis=1))
    if not pairs:
        return np.zeros((0, 2), np.int64)
    allp = np.concatenate(pairs)
    allp = allp[allp[:, 0] != allp[:, 1]]
    allp = np.sort(allp, axis=1)
    return np.unique(allp, axis=0) if len(allp) else allp


# ------------------------------------------------------------------------- entry point
def compile_scenario(doc: Document, scenario: Scenario) -> Plan:
    """Lower every family, task, coupling term, initial state and link of the scenario."""
    ctx = _Ctx(doc, scenario)
    check_requirements(doc, scenario.requires, ctx.params, Layout((), 0, 0, 0), ctx.col)
    ctx.col.raise_if_errors()
    layout = _layout(ctx)
    ctx.col.raise_if_errors()
    ctx.layout = layout
    biggest = int(np.argmax([f.count * f.n_state for f in layout.families]))
    refuse_if_too_large("the scenario", layout.n_agents, layout.n_state, layout.n_input, DEFAULT_SAMPLES,
                        ctx.doc.span_of(("agents", biggest, "state")))
    x0 = np.full(layout.n_state, np.nan)
    fam_plans, tasks, with_spec = [], [], []
    for k, (spec, fam) in enumerate(zip(scenario.agents, layout.families)):
        with_spec.append((k, spec, fam))
        model = _model(ctx, k, spec, fam)
        coupling = _coupling(ctx, k, spec, fam)
        fam_plans.append(FamilyPlan(fam, model, coupling, ctx.doc.span_of(("agents", k)),
                                    ctx.doc.key_span(("agents", k, "dynamics"))))
        _initial(ctx, k, spec, fam, x0)
        tasks.extend(_tasks(ctx, k, spec, fam))
    comm = _communication(ctx, with_spec)
    focus = []
    for n, v in enumerate(scenario.report.focus):
        e = ctx.expr(("report", "focus", n), v)
        scope = Scope(layout, ctx.params, None, np.zeros(1, np.int64), {}, False, "report.focus")
        ids = eval_index(e, scope, ctx.col) if e is not None else None
        if ids is None:
            continue
        if layout.agent_index(ids)[0] < 0:
            ctx.col.error("unknown-agent", f"report.focus names agent {ids[0]}, which does not exist",
                          ctx.doc.span_of(("report", "focus", n)))
            continue
        focus.append(int(ids[0]))
    focus = tuple(dict.fromkeys(focus))
    if not ctx.col.errors and np.any(~np.isfinite(x0)):
        bad = int(np.flatnonzero(~np.isfinite(x0))[0])
        agent = int(layout.column_agents()[bad])
        ctx.col.error("bad-initial", f"initial state of agent {int(layout.agent_ids()[agent])} is not a finite number",
                      ctx.doc.span_of(("agents",)))
    ctx.col.raise_if_errors()
    return Plan(scenario.scenario.name, doc.file, scenario.scenario.description, dict(ctx.params), scenario.options,
                layout, tuple(fam_plans), tuple(tasks), x0, comm, focus, tuple(ctx.col.warnings))
