"""Assumption ``assmp:lipschitz`` over the funnel's region, not only at ``x0`` (code ``singular-input-region``).

``g_i g_i^T`` must be positive definite wherever the closed loop can go. The funnel of eq.
``goalineq`` keeps ``rho_i`` above ``rho_max - gamma(t) >= rho_max - gamma_0`` (gamma decreases
from gamma_0), and the exact robustness is at least the smooth one, so agent ``i`` stays in

    R_i = {x : P_l(x) >= rho_max_i - gamma_0_i for every literal l of its task}.

Where that set bounds the agent's own state it is computable. The literals that read only
the agent's own state ("own" literals) are concave, so their common super-level set is
convex, and it contains ``x0`` (which starts inside its funnel): along a ray from ``x0`` its
boundary is found by doubling then bisection, vectorised over the members of a task rule.
One state component: the two rays give the interval exactly. Several: ``+-e_k`` and
``EXTRA_RAYS`` fixed random directions, a sample of the region (said so in the output).
``g``'s signed measure (``Model.input_margin``: ``g`` itself for a scalar ``g``, ``det g`` or
the smallest eigenvalue of ``g g^T`` otherwise) is sampled along every ray (``SAMPLES``
points), and the first zero or sign change relative to ``x0`` is located by bisection: the
funnel allows a state where the controller loses its authority. Not computable (and said
so): agents whose task bounds only differences with other agents' states (the rooms'
phi_i), or leaves a direction unbounded. Models whose ``g g^T`` does not depend on the
state (``input_margin`` = inf) need nothing beyond the check at x0.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..compiler.dynamics import ExpressionModel
from ..compiler.plan import Plan
from ..diagnostics import Collector
from ..expr.lowered import Leaf
from .conditions import Condition, ConditionStatus
from .own_gradient import own_columns
from .psi_robustness import literal_values
from .synthesis import Funnels

SAMPLES = 256  # points of g's measure sampled on each ray (plus both ends)
FAR = 1e6  # doubling stops here: beyond it a side counts as unbounded
BISECTIONS = 60
EXTRA_RAYS = 16  # for several state components: random directions besides the +-axes (fixed seed)


def rays(n: int) -> np.ndarray:
    """``(D, n)`` unit directions from x0: +-e_k, and for n > 1 ``EXTRA_RAYS`` fixed random ones
    (seeded: the same scenario always gets the same answer)."""
    eye = np.eye(n)
    if n == 1:
        return np.vstack([-eye, eye])
    extra = np.random.default_rng(20261215).standard_normal((EXTRA_RAYS, n))
    return np.vstack([-eye, eye, extra / np.linalg.norm(extra, axis=1, keepdims=True)])


def _ray_lengths(plan: Plan, group, own_lit: np.ndarray, level: np.ndarray, cols: np.ndarray,
                 D: np.ndarray) -> np.ndarray:
    """``(D, M)``: how far from ``x0`` along each direction of ``D`` (``(D, n)``) every own
    literal stays >= ``level`` (``cols``: ``(M, n)`` own columns); inf beyond ``FAR``. The set
    is convex (concave literals) and contains ``x0`` (it starts inside its funnel), so
    doubling then bisection finds its boundary; all rays are one batch of states."""
    x0 = plan.x0
    start = x0[cols]  # (M, n)

    def inside(s: np.ndarray) -> np.ndarray:  # s: (D, M)
        x = np.repeat(x0[None, :], len(D), axis=0)
        x[:, cols] = start[None] + s[:, :, None] * D[:, None, :]
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            P = literal_values(group, x)  # (L, D, M)
        return np.all(np.where(own_lit[:, None, :], P >= level, True), axis=0)

    step = np.ones((len(D), len(start)))
    done = ~inside(step)
    while not done.all() and step.max() < FAR:
        step = np.where(done, step, 2 * step)
        done |= ~inside(step)
    a, b = np.zeros_like(step), step  # a inside, b outside (where done)
    for _ in range(BISECTIONS):
        mid = 0.5 * (a + b)
        ok = inside(mid)
        a, b = np.where(ok, mid, a), np.where(ok, b, mid)
    return np.where(done, a, np.inf)


def _margin(model, X0: np.ndarray, pos: np.ndarray, values: np.ndarray | None) -> np.ndarray:
    """``model.input_margin`` of members ``pos`` of the family block ``X0`` (``(count, n)``),
    their states replaced by ``values`` (``(len(pos), n)``) when given: ``(len(pos),)``.

    An expression model reads its leaves by column of the whole block, so it is evaluated on
    the whole block; the library's models act row by row, so on the members' rows only
    (the rooms' 10^5-member block is never re-evaluated per sample).
    """
    if isinstance(model, ExpressionModel):
        X = X0.copy()
        if values is not None:
            X[pos] = values
        return np.asarray(model.input_margin(X), float)[pos]
    X = X0[pos].copy() if values is None else np.asarray(values, float)
    return np.asarray(model.input_margin(X), float)


def _slots(node, out: set) -> set:
    """The leaf slots a lowered tree reads."""
    if isinstance(node, Leaf):
        out.add(node.slot)
    for a in getattr(node, "args", ()):
        _slots(a, out)
    return out


@dataclasses.dataclass(frozen=True)
class _RayFan:
    """The checked members of one task rule and the rays from their ``x0``: ``start`` (K, n)
    their initial states, ``lengths`` (D, K) how far each ray stays in the funnel region,
    ``directions`` (D, n); ``ref`` (K,) g's measure at x0, to which the samples are relative."""

    model: Any  # the family's dynamics model
    X0: np.ndarray  # the family block (count, n)
    pos: np.ndarray  # (K,) the members' rows in the block
    start: np.ndarray
    lengths: np.ndarray
    directions: np.ndarray
    ref: np.ndarray

    def point(self, step: np.ndarray, ray: np.ndarray) -> np.ndarray:
        """``(K, n)``: member ``i``'s state at fraction ``step[i]`` of its ray ``ray[i]``."""
        along = self.lengths[ray, np.arange(len(ray))]
        return self.start + (step * along)[:, None] * self.directions[ray]

    def relative_margin(self, step: np.ndarray, ray: np.ndarray) -> np.ndarray:
        """g's measure at :meth:`point`, relative to x0's."""
        Z = self.point(step, ray)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return _margin(self.model, self.X0, self.pos, Z) / self.ref


def own_literals(plan: Plan, task) -> np.ndarray:
    """``(L, M)``: literal ``l`` is "own" for member ``m`` when every leaf it reads is the
    member's own state."""
    own = own_columns(plan, task)
    own_lit = np.zeros((len(task.literals), task.size), bool)
    for l, p in enumerate(task.literals):
        used = _slots(p, set())
        own_lit[l] = np.all([own[s] if own[s].ndim == 1 else own[s].all(axis=1) for s in used], axis=0) \
            if used else False
    return own_lit


def first_singular_samples(fan: _RayFan, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(step, ray)`` (K,) of each member's nearest sample (fraction ``grid`` of its rays) where
    g's measure vanishes, changes sign or is nan relative to x0; ``step`` inf: none."""
    K, D = len(fan.pos), len(fan.directions)
    hit_step, hit_ray = np.full(K, np.inf), np.zeros(K, np.int64)
    if isinstance(fan.model, ExpressionModel):  # evaluated on the whole block: one call per sample
        for j in range(len(grid)):  # nearest first: the first hit is kept
            for r in range(D):
                hit = ~(fan.relative_margin(np.full(K, grid[j]), np.full(K, r)) > 1e-9) & ~np.isfinite(hit_step)
                hit_step[hit], hit_ray[hit] = grid[j], r  # a zero, a sign change or nan
        return hit_step, hit_ray
    # the library's models act row by row: every sample of every ray in one call
    n = fan.start.shape[1]
    Z = (fan.start[:, None, None, :] + (grid[None, :, None, None] * fan.lengths.T[:, None, :, None])
         * fan.directions[None, None, :, :])  # (K, S, D, n)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        rel = np.asarray(fan.model.input_margin(Z.reshape(-1, n)), float).reshape(Z.shape[:3]) \
            / fan.ref[:, None, None]
    hit = ~(rel > 1e-9).reshape(K, -1)  # (K, S*D), nearest sample first
    first = np.argmax(hit, axis=1)
    any_hit = hit.any(axis=1)
    hit_step[any_hit] = grid[first[any_hit] // D]
    hit_ray[any_hit] = first[any_hit] % D
    return hit_step, hit_ray


def singular_points(fan: _RayFan, hit_step: np.ndarray, hit_ray: np.ndarray, spacing: float) -> np.ndarray:
    """``(K, n)``: bisected between the last regular sample (``spacing`` before the hit) and
    the hit, where g becomes singular on each member's ray (meaningless where no hit)."""
    lo_s, hi_s = np.where(np.isfinite(hit_step), hit_step - spacing, 0.0), np.where(
        np.isfinite(hit_step), hit_step, 0.0)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo_s + hi_s)
        ok = fan.relative_margin(mid, hit_ray) > 1e-9
        lo_s, hi_s = np.where(ok, mid, lo_s), np.where(ok, hi_s, mid)
    return fan.point(hi_s, hit_ray)


def _warn_singular(col: Collector, plan: Plan, task, fam, fan: _RayFan, agents: np.ndarray, bad: np.ndarray,
                   where: np.ndarray) -> None:
    """The ``singular-input-region`` warning of one task rule: its first bad member's region
    and the singular state found in it (``agents`` (K,) the checked members' indices)."""
    b = int(bad[0])
    names = fam.layout.state_names()
    if fan.start.shape[1] == 1:
        lo, hi = fan.start[b, 0] - fan.lengths[0, b], fan.start[b, 0] + fan.lengths[1, b]
        region = f"allows {names[0]} in [{lo:.4g}, {hi:.4g}]"
        at = f"near {names[0]} = {where[b, 0]:.4g}"
    else:
        region = (f"allows states up to {fan.lengths[:, b].max():.4g} from x0 (sampled on "
                  f"{len(fan.directions)} rays)")
        at = "near " + ", ".join(f"{nm} = {v:.4g}" for nm, v in zip(names, where[b]))
    col.warning("singular-input-region",
                f"the funnel of agent {plan.layout.agent_ids()[int(agents[b])]} {region}, which contains a state "
                f"where g g^T is singular ({at}; for this model: {fam.model.singular_where()})"
                + (f" ({bad.size} agents of this rule)" if bad.size > 1 else ""),
                task.span,
                hint="Assumption assmp:lipschitz needs g g^T > 0 wherever the closed loop can go; the region "
                     "is {rho >= rho_max - gamma_0} of eq. goalineq. If the run approaches that state the input "
                     "grows without bound and the run stops there; a smaller gamma_0 (options.funnel or a "
                     "funnel override) narrows the region, or the task or the model must change")


@dataclasses.dataclass
class _Tally:
    """What the check found, counted over the task rules."""

    checked: int = 0
    bad: int = 0
    sampled: int = 0  # regions of several state components: sampled on rays from x0
    relative: int = 0  # not computable: no literal bounds the own state alone
    far: int = 0  # not computable: unbounded
    constant: bool = True  # no member's g g^T depends on the state


def _check_rule(plan: Plan, funnels: Funnels, task, col: Collector, tally: _Tally) -> None:
    """One task rule's members: their funnel regions sampled on rays, a warning for the rule
    where one contains a singular g."""
    fam = next(f for f in plan.families if f.layout.name == task.family)
    L = fam.layout
    X0 = plan.x0[L.x_offset:L.x_offset + L.count * L.n_state].reshape(L.count, L.n_state)
    pos = task.agents - L.agent_offset
    m0 = _margin(fam.model, X0, pos, None)
    varies = np.isfinite(m0)
    if not varies.any():
        return
    tally.constant = False
    own_lit = own_literals(plan, task)
    bounded = own_lit.any(axis=0) & varies & funnels.active[task.agents]
    tally.relative += int((varies & ~bounded & funnels.active[task.agents]).sum())
    if not bounded.any():
        return
    level = (funnels.values["rho_max"] - funnels.values["gamma_0"])[task.agents]
    n = L.n_state
    cols = plan.layout.agent_slices()[task.agents, 0][:, None] + np.arange(n)[None, :]  # (M, n)
    D = rays(n)
    lengths = _ray_lengths(plan, task, own_lit, level, cols, D)  # (D, M)
    finite = bounded & np.isfinite(lengths).all(axis=0)
    tally.far += int((bounded & ~finite).sum())
    k = np.flatnonzero(finite)
    if not k.size:
        return
    tally.checked += k.size
    tally.sampled += k.size if n > 1 else 0
    fan = _RayFan(fam.model, X0, pos[k], plan.x0[cols[k]], lengths[:, k], D, np.where(m0[k] != 0, m0[k], 1.0))
    grid = np.linspace(0.0, 1.0, SAMPLES + 2)[1:]
    hit_step, hit_ray = first_singular_samples(fan, grid)
    bad = np.flatnonzero(np.isfinite(hit_step))
    if not bad.size:
        return
    where = singular_points(fan, hit_step, hit_ray, grid[0])
    tally.bad += bad.size
    _warn_singular(col, plan, task, fam, fan, task.agents[k], bad, where)


def check_input_region(plan: Plan, funnels: Funnels, col: Collector) -> Condition:
    """Assumption assmp:lipschitz on each agent's funnel region where it is computable."""
    tally = _Tally()
    for t in plan.tasks:
        if t.literals:
            _check_rule(plan, funnels, t, col, tally)
    title = "g g^T positive definite on the funnels' region"
    if tally.constant:
        return Condition("singular-input-region", "assmp:lipschitz", title, ConditionStatus.OK,
                         "g g^T does not depend on the state: the check at x0 covers the whole region")
    why = [f"{n} agents {text}" for n, text in ((tally.relative, "whose tasks bound only differences with other "
                                                 "agents' states"), (tally.far, "whose regions are unbounded")) if n]
    sampled = f" ({tally.sampled} with several state components, sampled on rays from x0)" if tally.sampled else ""
    unknown = f"; not computable for {'; '.join(why)}" if why else ""
    if tally.bad:
        return Condition("singular-input-region", "assmp:lipschitz", title, ConditionStatus.WARNING,
                         f"{tally.bad} of {tally.checked} bounded funnel regions{sampled} reach a singular g{unknown}")
    return Condition("singular-input-region", "assmp:lipschitz", title,
                     ConditionStatus.OK if tally.checked else ConditionStatus.NOT_APPLICABLE,
                     f"no singular g in the {tally.checked} bounded funnel regions{sampled}{unknown}")
