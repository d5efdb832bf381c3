"""Assumption ``assmp:lipschitz`` over the funnel's region, not only at ``x0`` (code ``singular-input-region``).

``g_i g_i^T`` must be positive definite wherever the closed loop can go. The funnel of eq.
``goalineq`` keeps ``rho_i`` above ``rho_max - gamma(t) >= rho_max - gamma_0`` (gamma decreases
from gamma_0), and the exact robustness is at least the smooth one, so agent ``i`` stays in

    R_i = {x : P_l(x) >= rho_max_i - gamma_0_i for every literal l of its task}.

Where that set bounds the agent's own state it is computable: for an agent with one state
component and literals that read only that component ("own" literals; concave, so each
super-level set is an interval containing ``x0``, which starts inside its funnel), the
interval ``[lo, hi]`` is found by doubling then bisection, vectorised over the members of a
task rule. ``g``'s signed measure (``Model.input_margin``: ``g`` itself for a scalar ``g``,
``det g`` or the smallest eigenvalue of ``g g^T`` otherwise) is then sampled on the interval
(``SAMPLES`` points plus both ends): a zero or a sign change relative to ``x0`` means the
funnel allows a state where the controller loses its authority. Not computable (and said so):
agents whose task bounds only differences with other agents' states (the rooms' phi_i), and
agents with several state components whose ``g`` depends on the state. Models whose ``g g^T``
does not depend on the state (``input_margin`` = inf) need nothing beyond x0.
"""

from __future__ import annotations

import numpy as np

from ..compiler.dynamics import ExpressionModel
from ..compiler.plan import Plan
from ..diagnostics import Collector
from ..expr.lowered import Leaf
from .conditions import Condition
from .own_gradient import own_columns
from .psi_robustness import literal_values
from .synthesis import Funnels

SAMPLES = 256  # points of g's measure sampled on each interval (plus both ends)
FAR = 1e6  # doubling stops here: beyond it a side counts as unbounded
BISECTIONS = 60


def _own_interval(plan: Plan, group, own_lit: np.ndarray, level: np.ndarray, cols: np.ndarray):
    """``(lo, hi)`` per member: the interval of its own (scalar) state where every own literal
    is >= ``level``; +-inf on a side no literal bounds within ``FAR``."""
    x0 = plan.x0
    start = x0[cols]

    def inside(z: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[cols] = z
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            P = literal_values(group, x)  # (L, M)
        return np.all(np.where(own_lit, P >= level, True), axis=0)

    ends = []
    for sign in (-1.0, 1.0):
        step = np.ones_like(start)
        done = ~inside(start + sign * step)
        while not done.all() and step.max() < FAR:
            step = np.where(done, step, 2 * step)
            done |= ~inside(start + sign * step)
        a, b = np.zeros_like(start), step  # a inside, b outside (where done)
        for _ in range(BISECTIONS):
            mid = 0.5 * (a + b)
            ok = inside(start + sign * mid)
            a, b = np.where(ok, mid, a), np.where(ok, b, mid)
        ends.append(np.where(done, start + sign * a, sign * np.inf))
    return ends[0], ends[1]


def _margin(model, X0: np.ndarray, pos: np.ndarray, values: np.ndarray | None) -> np.ndarray:
    """``model.input_margin`` of members ``pos`` of the family block ``X0`` (``(count, 1)``),
    their state replaced by ``values`` (``(len(pos),)``) when given: ``(len(pos),)``.

    An expression model reads its leaves by column of the whole block, so it is evaluated on
    the whole block; the library's models act row by row, so on the members' rows only
    (the rooms' 10^5-member block is never re-evaluated per sample).
    """
    if isinstance(model, ExpressionModel):
        X = X0.copy()
        if values is not None:
            X[pos, 0] = values
        return np.asarray(model.input_margin(X), float)[pos]
    X = X0[pos].copy()
    if values is not None:
        X[:, 0] = values
    return np.asarray(model.input_margin(X), float)


def _slots(node, out: set) -> set:
    """The leaf slots a lowered tree reads."""
    if isinstance(node, Leaf):
        out.add(node.slot)
    for a in getattr(node, "args", ()):
        _slots(a, out)
    return out


def check_input_region(plan: Plan, funnels: Funnels, col: Collector) -> Condition:
    """Assumption assmp:lipschitz on each agent's funnel region where it is computable."""
    ids = plan.layout.agent_ids()
    n_checked = n_unknown = n_bad = 0
    constant = True
    for t in plan.tasks:
        if not t.literals:
            continue
        fam = next(f for f in plan.families if f.layout.name == t.family)
        L = fam.layout
        X0 = plan.x0[L.x_offset:L.x_offset + L.count * L.n_state].reshape(L.count, L.n_state)
        pos = t.agents - L.agent_offset
        m0 = _margin(fam.model, X0, pos, None)
        varies = np.isfinite(m0)
        if not varies.any():
            continue
        constant = False
        if L.n_state != 1:
            n_unknown += int(varies.sum())
            continue
        own = own_columns(plan, t)
        own_lit = np.zeros((len(t.literals), t.size), bool)
        # A literal is "own" for a member when every leaf it reads is the member's own state:
        # the literals share the leaf slots, so this is decided per member over all slots the
        # literal reads.
        for l, p in enumerate(t.literals):
            used = _slots(p, set())
            own_lit[l] = np.all([own[s] if own[s].ndim == 1 else own[s].all(axis=1) for s in used], axis=0) \
                if used else False
        bounded = own_lit.any(axis=0) & varies & funnels.active[t.agents]
        n_unknown += int((varies & ~bounded).sum())
        if not bounded.any():
            continue
        level = (funnels.values["rho_max"] - funnels.values["gamma_0"])[t.agents]
        cols = plan.layout.agent_slices()[t.agents, 0]
        lo, hi = _own_interval(plan, t, own_lit, level, cols)
        finite = bounded & np.isfinite(lo) & np.isfinite(hi)
        n_unknown += int((bounded & ~finite).sum())
        k = np.flatnonzero(finite)
        if not k.size:
            continue
        n_checked += k.size
        s = np.linspace(0.0, 1.0, SAMPLES + 2)
        Z = lo[k, None] + (hi[k] - lo[k])[:, None] * s[None, :]  # (K, S)
        ref = np.where(m0[k] != 0, m0[k], 1.0)
        start = plan.x0[cols[k]]
        where = np.full(k.size, np.nan)  # the singular sample nearest x0
        for j in range(Z.shape[1]):
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                rel = _margin(fam.model, X0, pos[k], Z[:, j]) / ref
            hit = ~(rel > 1e-9)  # zero, sign change or nan
            nearer = hit & ~(np.abs(where - start) <= np.abs(Z[:, j] - start))
            where = np.where(nearer, Z[:, j], where)
        worst = np.where(np.isnan(where), 1.0, 0.0)
        bad = np.flatnonzero(worst <= 1e-9)
        if not bad.size:
            continue
        n_bad += bad.size
        b = int(bad[0])
        a = int(t.agents[k[b]])
        name = L.state_names()[0]
        col.warning("singular-input-region",
                    f"the funnel of agent {ids[a]} allows {name} in [{lo[k[b]]:.4g}, {hi[k[b]]:.4g}], which contains "
                    f"a state where g g^T is singular (near {name} = {where[b]:.4g}; for this model: "
                    f"{fam.model.singular_where()})" + (f" ({bad.size} agents of this rule)" if bad.size > 1 else ""),
                    t.span,
                    hint="Assumption assmp:lipschitz needs g g^T > 0 wherever the closed loop can go; the region "
                         "is {rho >= rho_max - gamma_0} of eq. goalineq. If the run approaches that state the input "
                         "grows without bound and the run stops there; a smaller gamma_0 (options.funnel or a "
                         "funnel override) narrows the region, or the task or the model must change")
    title = "g g^T positive definite on the funnels' region"
    if constant:
        return Condition("singular-input-region", "assmp:lipschitz", title, "ok",
                         "g g^T does not depend on the state: the check at x0 covers the whole region")
    unknown = f"; not computable for {n_unknown} agents (their tasks do not bound their own state alone, " \
              "or the state has several components)" if n_unknown else ""
    if n_bad:
        return Condition("singular-input-region", "assmp:lipschitz", title, "warning",
                         f"{n_bad} of {n_checked} bounded funnel regions reach a singular g{unknown}")
    return Condition("singular-input-region", "assmp:lipschitz", title, "ok" if n_checked else "not-applicable",
                     f"no singular g in the {n_checked} bounded funnel regions{unknown}")
