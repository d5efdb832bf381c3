"""A family's ``dynamics:`` entry compiled into a model (``stlagc_cli.compiler.dynamics``):
the model's parameters (numbers, or per-member arrays of the index ``i``), the matrices
of a linear model, or an expression model's ``f`` and ``g`` lowered for all members.
"""

from __future__ import annotations

import numpy as np

from ..expr.lowered import Const, Node
from .context import Context, component_nodes, state_component
from .dynamics import ExpressionModel, Linear, OmniRobot, SingleIntegrator, ThermalRoom, Unicycle
from .layout import FamilyLayout
from .lowering import LeafTable, Scope
from ..language.scenario import Family


def input_count(fam: Family, n: int) -> int:
    """How many inputs a member of ``fam`` (``n`` states) has."""
    d = fam.dynamics
    if d.model == "thermal_room":
        return 1
    if d.model == "omni_robot":
        return 3
    if d.model == "unicycle":
        return 2
    if d.model == "single_integrator":
        return n
    if d.model == "linear":
        return len(d.B[0]) if d.B else 1
    return d.inputs or (len(d.g[0]) if d.g else 1)


def _param_values(ctx: Context, k: int, fam: FamilyLayout, values: dict, names, defaults: dict) -> dict:
    scope = Scope.of_members(ctx.layout, ctx.params, fam, np.arange(fam.count),
                             f"a parameter of '{fam.name}'s dynamics", allow_state=False)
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
        node = ctx.lowered(("agents", k, "dynamics", "params", name), values[name], scope, LeafTable())
        v = np.asarray(node.value, float) if isinstance(node, Const) else np.nan
        out[name] = float(v) if np.ndim(v) == 0 else np.broadcast_to(v, (fam.count,)).copy()
    return out


def _matrix(ctx: Context, path: tuple, rows, fam: FamilyLayout) -> np.ndarray:
    scope = Scope.parameters_only(ctx.layout, ctx.params, "a matrix entry")
    ragged = next((r for r, row in enumerate(rows) if len(row) != len(rows[0])), None)
    if ragged is not None:
        ctx.col.error("shape-mismatch", f"row {ragged + 1} has {len(rows[ragged])} entries, row 1 has {len(rows[0])}",
                      ctx.doc.span_of(path + (ragged,)), hint="every row of a matrix has the same length")
        return np.full((len(rows), len(rows[0])), np.nan)
    out = np.zeros((len(rows), len(rows[0]) if rows else 0))
    for r, row in enumerate(rows):
        for c, v in enumerate(row):
            node = ctx.lowered(path + (r, c), v, scope, LeafTable())
            out[r, c] = float(np.asarray(node.value)) if isinstance(node, Const) and np.ndim(node.value) == 0 \
                else np.nan
    return out


def compile_model(ctx: Context, k: int, spec: Family, fam: FamilyLayout):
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
    if d.model == "unicycle":
        return _unicycle(ctx, k, spec, fam)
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


def _unicycle(ctx: Context, k: int, spec: Family, fam: FamilyLayout) -> Unicycle | None:
    """The look-ahead point is the family's ``position`` (else its size-2 component), the
    heading its ``heading`` (else its scalar component)."""
    pos = fam.component(spec.position) if spec.position else next((c for c in fam.components if c.size == 2), None)
    head = fam.component(spec.heading) if spec.heading else next((c for c in fam.components if c.size == 1), None)
    if fam.n_state != 3 or pos is None or pos.size != 2 or head is None or head.size != 1:
        ctx.col.error("model-state", "unicycle needs a look-ahead point of size 2 and a heading of size 1",
                      ctx.doc.span_of(("agents", k, "state")), hint="state: {q: 2, theta: 1}")
        return None
    vals = _param_values(ctx, k, fam, spec.dynamics.params, Unicycle.PARAMS, {})
    d = np.asarray(vals["lookahead"], float)
    if not np.all(np.isfinite(d)) and not ctx.col.errors:
        ctx.col.error("non-finite", "unicycle: lookahead must be a finite distance",
                      ctx.doc.span_of(("agents", k, "dynamics")))
        return None
    return Unicycle(vals["lookahead"], pos.offset, head.offset)


def _expression_model(ctx: Context, k: int, spec: Family, fam: FamilyLayout):
    d = spec.dynamics
    path = ("agents", k, "dynamics")
    if d.f is None or d.g is None:
        ctx.col.error("missing-key", "an expression model needs 'f' (per component) and 'g' (n rows of m entries)",
                      ctx.doc.span_of(path))
        return None
    scope = Scope.of_members(ctx.layout, ctx.params, fam, np.arange(fam.count), f"the dynamics of '{fam.name}'")
    leaves = LeafTable()
    f_nodes: list[Node] = [Const(0.0)] * fam.n_state
    for name, value in d.f.items():
        comp = state_component(ctx, fam, name, path + ("f", name), "f: ")
        if comp is None:
            continue
        for r, node in enumerate(component_nodes(ctx, path + ("f", name), value, comp.size, scope, leaves)):
            f_nodes[comp.offset + r] = node
    m = d.inputs or len(d.g[0])
    if len(d.g) != fam.n_state or any(len(row) != m for row in d.g):
        ctx.col.error("model-state", f"g must have {fam.n_state} rows of {m} entries", ctx.doc.span_of(path + ("g",)))
        return None
    g_nodes = [tuple(ctx.lowered(path + ("g", r, c), v, scope, leaves) for c, v in enumerate(row))
               for r, row in enumerate(d.g)]
    own = (fam.x_offset, fam.x_offset + fam.count * fam.n_state)
    local = []
    for cols in leaves.cols:
        if np.any((cols < own[0]) | (cols >= own[1])):
            ctx.col.error("coupling-in-f", f"f and g of '{fam.name}' may read only the agent's own state",
                          ctx.doc.span_of(path), hint="put terms that read other agents under 'coupling'")
        local.append(cols - fam.x_offset)
    return ExpressionModel(fam.n_state, m, tuple(f_nodes), tuple(g_nodes), tuple(local))
