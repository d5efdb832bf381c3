"""The bounded funnel policy's last step: the funnels feeding an input at t = 0+ narrowed together.

Agent i's input at t = 0+ (eq. ``controller``) sums one term per task reading x_i: its own,
and those of the cluster-mates whose tasks read it (collaborative tasks)::

    u_i(0+) = sum_j T_ij,   T_ij = -g_i(x0)^T (d rho_j / d x_i) eps_j J_j

:func:`input_terms` splits it by pair (j, i) at unit gain, in one numpy pass. Each term is
linear in its task's gain ``eps_j J_j`` at t = 0, and a cap on that gain is met exactly by
:func:`~stlagc_cli.analysis.synthesis.bounded_gamma_0` (down to zero, ``gamma_0 = 2 (rho_max -
rho(x0))``). The second pass of the policy (``policy/initial_inputs.py``) caps each agent's own
gain; where an input is still above ``max_initial_input`` (a mate's term), :func:`narrow_together`
narrows, at most :data:`NARROWING_PASSES` passes, each a synthesis and one controller
evaluation, only where the bound is missed:

* the first pass by :func:`narrowed_caps`: only the terms feeding an agent over the bound,
  by the triangle inequality (exact for that agent);
* the next ones by :func:`cluster_caps`: narrowing a term feeding two agents may undo a
  cancellation in the other one's input (a chain of rooms, whose terms cancel pairwise),
  so every narrowable term of the cluster (the agents joined by such terms) is scaled by one
  factor, which keeps every cancellation and meets every bound of the cluster at once.

A term cannot narrow where ``gamma_0`` is the user's (a ``gamma_0`` or ``gamma_inf`` override),
or its gain is not positive (a task due at t = 0: ``gamma_0 = rho_max - r``, the upper end of
its interval, with rho(x0) below mid-funnel). Where those alone keep an input above the bound,
:func:`report_bound_missed` warns (``initial-input-bound-missed``): never silently.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ..compiler.plan import Plan
from ..diagnostics import Collector
from ..compiler.layout import input_norms
from .demand import demand_at_start, over_bound
from ..analysis.synthesis import Funnels, synthesise

#: At most this many narrowing passes after the policy's second pass: one by
#: :func:`narrowed_caps`, then :func:`cluster_caps` (exact: one suffices but for rounding).
NARROWING_PASSES = 4


@dataclasses.dataclass(frozen=True, eq=False)
class InputTerms:
    """The terms of eq. ``controller`` at ``(x0, 0+)``, one per (task, agent it reads) pair,
    at unit gain: agent i's input is ``sum over the pairs (j, i) of unit * eps_j J_j``.

    ``task`` ``(P,)`` int: the agent j whose task the term is of; ``agent`` ``(P,)`` int: the
    agent i whose input it enters (``task == agent``: i's own term); ``unit`` ``(P, k)``:
    ``-g_i(x0)^T d rho_j / d x_i`` (input units per robustness unit), ``k`` the largest
    input size, zero padded. The pairs are sorted by ``(task, agent)``.
    """

    task: np.ndarray
    agent: np.ndarray
    unit: np.ndarray

    def at(self, gains: np.ndarray) -> np.ndarray:
        """The terms ``(P, k)`` at the signed gains ``eps_j J_j`` ``(A,)`` (:func:`start_gains`)."""
        return self.unit * gains[self.task][:, None]


def start_gains(funnels: Funnels) -> np.ndarray:
    """``eps_j J_j`` at ``(x0, 0)`` per agent, ``(A,)`` (0 without a funnel), as the kernel
    computes it (``kernel.add_group_gradient``: the same clip of ``e`` and order of products)."""
    from ..simulation.kernel import EDGE  # the simulation layer builds on the analysis

    v = funnels.values
    with np.errstate(all="ignore"):
        e = np.clip((funnels.rho0 - v["rho_max"]) / v["gamma_0"], -1.0 + EDGE, -EDGE)
        gain = -1.0 / (v["gamma_0"] * e * (1.0 + e)) * np.log(-(e + 1.0) / e)
    return np.where(funnels.active, gain, 0.0)


def input_terms(plan: Plan, funnels: Funnels) -> InputTerms:
    """Every term of eq. ``controller`` at ``x0`` by (task, agent read), at unit gain: each task
    group's gradient evaluated once (as the controller does), its entries grouped by pair
    with one sort, each family's ``g(x0)`` applied once; no loop over agents."""
    from ..simulation.controller import ClosedLoop
    from ..simulation.kernel import transpose_apply

    loop = ClosedLoop(plan, funnels, limits=False, float_path=False)
    x0 = np.asarray(plan.x0, float)
    L = plan.layout
    A = L.n_agents
    owner = np.zeros(L.n_state, np.int64)  # the agent of every state column, and its component
    comp = np.zeros(L.n_state, np.int64)
    for fam in L.families:
        cols = slice(fam.x_offset, fam.x_offset + fam.count * fam.n_state)
        owner[cols] = np.repeat(np.arange(fam.agent_offset, fam.agent_offset + fam.count), fam.n_state)
        comp[cols] = np.tile(np.arange(fam.n_state), fam.count)
    tasks, columns, grads = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros(0)]
    with np.errstate(all="ignore"):
        for gf in loop.groups:
            _, slot_grads = gf.rho_grad(x0)
            for c, g in zip(gf.cols, slot_grads):
                c = np.asarray(c, np.int64)
                shape = (-1,) + (1,) * (c.ndim - 1)
                g = np.broadcast_to(np.asarray(g, float), c.shape)
                keep = np.broadcast_to(np.asarray(gf.active).reshape(shape), c.shape) & (g != 0)
                tasks.append(np.broadcast_to(np.asarray(gf.agents, np.int64).reshape(shape), c.shape)[keep])
                columns.append(c[keep])
                grads.append(g[keep])
    task, column, grad = np.concatenate(tasks), np.concatenate(columns), np.concatenate(grads)
    key = task * A + owner[column]
    order = np.argsort(key, kind="stable")
    new = np.ones(len(key), bool)
    new[1:] = key[order][1:] != key[order][:-1]
    pair = np.empty(len(key), np.int64)
    pair[order] = np.cumsum(new) - 1
    keys = key[order][new]
    P = len(keys)
    n_state = max((f.n_state for f in L.families), default=0)
    k = max((f.n_input for f in L.families), default=0)
    grad_of_pair = np.bincount(pair * n_state + comp[column], weights=grad,
                               minlength=P * n_state).reshape(P, n_state)  # d rho_j / d x_i
    agent = keys % A
    unit = np.zeros((P, k))
    for fb in loop.families:
        mine = (agent >= fb.agent_offset) & (agent < fb.agent_offset + fb.count)
        if fb.n_input == 0 or not mine.any():
            continue
        G = fb.per_block(fb.g, fb.states(x0))  # (count, n, k) at x0
        unit[mine, :fb.n_input] = -transpose_apply(G[agent[mine] - fb.agent_offset], grad_of_pair[mine, :fb.n_state])
    return InputTerms(keys // A, agent, unit)


@dataclasses.dataclass(frozen=True, eq=False)
class _Split:
    """The terms at the current gains, split into those that can narrow and those that cannot.

    ``gains`` ``(A,)`` signed ``eps J``; ``free`` ``(A,)``: the agents whose gain can narrow
    (valid funnel, not pinned, gain > 0); ``terms`` ``(P, k)``; ``movable`` ``(P,)``: the
    term's task is free; ``fixed``, ``narrowable`` ``(A, k)``: per agent the sum of its
    terms that cannot / can narrow."""

    gains: np.ndarray
    free: np.ndarray
    terms: np.ndarray
    movable: np.ndarray
    fixed: np.ndarray
    narrowable: np.ndarray

    @classmethod
    def of(cls, funnels: Funnels, terms: InputTerms, pinned: np.ndarray) -> _Split:
        gains = start_gains(funnels)
        free = funnels.active & ~funnels.failed & ~pinned & np.isfinite(gains) & (gains > 0)
        T = terms.at(gains)
        movable = free[terms.task]
        fixed, narrowable = np.zeros((len(gains), T.shape[1])), np.zeros((len(gains), T.shape[1]))
        np.add.at(fixed, terms.agent[~movable], T[~movable])
        np.add.at(narrowable, terms.agent[movable], T[movable])
        return cls(gains, free, T, movable, fixed, narrowable)

    def size(self) -> np.ndarray:
        """Each term's Euclidean norm, ``(P,)``."""
        return np.sqrt(np.sum(self.terms * self.terms, axis=1))

    def fixed_norm(self) -> np.ndarray:
        return np.sqrt(np.sum(self.fixed * self.fixed, axis=1))


def _pinned(funnels: Funnels, overrides: dict) -> np.ndarray:
    """``(A,)`` bool: the agents whose ``gamma_0`` the policy may not narrow: the user's
    ``gamma_0``, or the user's ``gamma_inf`` (``gamma_0`` below it would refuse it)."""
    pinned = np.zeros(len(funnels.active), bool)
    for name in ("gamma_0", "gamma_inf"):
        ov = overrides.get(name)
        if ov is not None:
            pinned |= ~np.isnan(ov) & funnels.active
    return pinned


def judged_over(funnels: Funnels, terms: InputTerms, norms: np.ndarray, bound: float) -> np.ndarray:
    """``(A,)`` bool: :func:`~stlagc_cli.policy.initial_inputs.over_bound`, among the agents whose input
    no failed funnel enters (a failed funnel's term is NaN or garbage: ``demand_at_start``)."""
    failed = funnels.failed & funnels.active
    tainted = failed.copy()
    tainted[terms.agent[failed[terms.task]]] = True
    return over_bound(norms, bound) & ~tainted


def _narrowed(split: _Split, scale: np.ndarray, caps: np.ndarray) -> np.ndarray | None:
    """The caps ``min(caps, scale |eps J|)`` of the free agents with ``scale < 1`` (``(A,)``);
    None when none falls."""
    new = np.where(split.free & (scale < 1.0), np.minimum(caps, scale * np.abs(split.gains)), caps)
    return new if (new < caps).any() else None


def narrowed_caps(split: _Split, terms: InputTerms, over: np.ndarray, bound: float,
                  caps: np.ndarray) -> np.ndarray | None:
    """The first narrowing pass's caps on ``|eps J|`` at t = 0, ``(A,)``: the terms feeding an
    agent over the bound only; None when none narrows.

    For an agent i over ``bound`` whose fixed terms sum to ``F_i = |sum_fixed T_ij| < bound``,
    every narrowable term feeding it is scaled by ``s_i = (bound - F_i) / sum_narrowable |T_ij|``,
    so that ``|u_i| <= F_i + s_i sum |T_ij| = bound`` (the triangle inequality); a j feeding
    several such agents takes the smallest ``s_i``. An agent with ``F_i >= bound`` narrows
    nobody: no narrowing meets its bound (``initial-input-bound-missed`` says so).
    """
    A = len(caps)
    fixed = split.fixed_norm()
    size = split.size()
    spread = np.bincount(terms.agent[split.movable], weights=size[split.movable], minlength=A)
    meet = over & (fixed < bound) & (spread > 0)
    scale = np.ones(A)
    scale[meet] = (bound - fixed[meet]) / spread[meet]
    feeds = split.movable & meet[terms.agent]
    s = np.ones(A)
    np.minimum.at(s, terms.task[feeds], scale[terms.agent[feeds]])
    return _narrowed(split, s, caps)


def cluster_caps(split: _Split, terms: InputTerms, over: np.ndarray, bound: float,
                 caps: np.ndarray) -> np.ndarray | None:
    """The caps of a narrowing pass after the first, ``(A,)``: one factor per cluster; None
    when none narrows.

    The cluster: the agents joined by narrowable terms (connected components of the graph of
    pairs (j, i), ``scipy.sparse.csgraph``). Scaling all its narrowable terms by ``s`` gives
    ``u_i(s) = F_i + s N_i`` (``F_i``, ``N_i`` the sums of i's fixed and narrowable terms),
    every cancellation kept. ``|F_i + s N_i| <= bound`` holds on an interval of ``s`` that
    contains 0 when ``|F_i| < bound``, and 1 for an agent within the bound, so the largest
    root ``s_i`` of ``|N_i|^2 s^2 + 2 F_i.N_i s + |F_i|^2 - bound^2`` over the cluster's
    agents above the bound is exact for every agent of the cluster whose ``|F_i| < bound``.
    """
    A = len(caps)
    F, N = split.fixed, split.narrowable
    a, b, c = np.sum(N * N, axis=1), 2.0 * np.sum(F * N, axis=1), np.sum(F * F, axis=1) - bound * bound
    meet = over & (c < 0) & (a > 0)
    if not meet.any():
        return None
    a, b, c = a[meet], b[meet], c[meet]
    disc = np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):  # the root without cancellation, by b's sign
        root = np.where(b >= 0, 2.0 * c / (-b - disc), (-b + disc) / (2.0 * a))
    pairs = np.flatnonzero(split.movable)
    graph = sp.coo_matrix((np.ones(len(pairs)), (terms.task[pairs], terms.agent[pairs])), shape=(A, A))
    n, cluster = csgraph.connected_components(graph, directed=False)
    s = np.ones(n)
    np.minimum.at(s, cluster[meet], np.clip(root, 0.0, 1.0))
    return _narrowed(split, s[cluster], caps)


def narrow_together(plan: Plan, rho0: np.ndarray, rho_opt: np.ndarray, overrides: dict, spans: dict,
                    funnels: Funnels, items: list, demand: np.ndarray, norms: np.ndarray, caps: np.ndarray,
                    authority: np.ndarray | None = None):
    """Where an input at t = 0+ still exceeds ``max_initial_input``, narrow the funnels feeding
    it together (:func:`narrowed_caps`, then :func:`cluster_caps`), re-synthesising, at most
    :data:`NARROWING_PASSES` times, until every input meets the bound or no cap narrows.

    ``items`` are the diagnostics of the pass that gave ``funnels``, ``demand`` ``(m,)`` its
    inputs at t = 0+, ``norms`` ``(A,)`` their norms (``input_norms``), ``caps`` ``(A,)`` its
    caps. Returns ``(funnels, items, demand, terms)`` of the last pass; ``terms``
    (:class:`InputTerms`) None when the bound was met already, at no cost beyond a
    comparison of ``norms``. ``authority``: the sampled policy's (``synthesise``), passed on.
    """
    bound = plan.options.funnel.max_initial_input
    if not over_bound(norms, bound).any():
        return funnels, items, demand, None
    terms = input_terms(plan, funnels)  # the unit terms do not depend on the funnels
    pinned = _pinned(funnels, overrides)
    for k in range(NARROWING_PASSES):
        over = judged_over(funnels, terms, norms, bound)
        if not over.any():
            break
        new = (narrowed_caps if k == 0 else cluster_caps)(_Split.of(funnels, terms, pinned), terms, over, bound, caps)
        if new is None:
            break
        caps, col = new, Collector()
        funnels = synthesise(plan, rho0, rho_opt, overrides, spans, col, gain_cap=caps, authority=authority)
        items, demand = col.items, demand_at_start(plan, funnels)
        norms = input_norms(plan.layout, demand)
    return funnels, items, demand, terms


def report_bound_missed(plan: Plan, funnels: Funnels, demand: np.ndarray, terms: InputTerms, overrides: dict,
                        col: Collector) -> None:
    """Warn (``initial-input-bound-missed``) once per task rule about the agents whose input at
    t = 0+ still exceeds ``max_initial_input`` after :func:`narrow_together`: the first one,
    its ``|u_i(0+)|``, and the largest term of its input (whose task, its size, why it cannot
    narrow). An agent without a task of its own is reported at the largest term's task."""
    bound = plan.options.funnel.max_initial_input
    norms = input_norms(plan.layout, demand)
    over = judged_over(funnels, terms, norms, bound)
    if not over.any():
        return
    pinned = _pinned(funnels, overrides)
    split = _Split.of(funnels, terms, pinned)
    gains, movable, size, fixed = split.gains, split.movable, split.size(), split.fixed_norm()
    pairs = np.flatnonzero(over[terms.agent])
    pairs = pairs[np.lexsort((-size[pairs], terms.agent[pairs]))]  # by agent, the largest term first
    first = np.ones(len(pairs), bool)
    first[1:] = terms.agent[pairs][1:] != terms.agent[pairs][:-1]
    largest = np.full(len(over), -1, np.int64)  # per agent over the bound, its largest term's pair
    largest[terms.agent[pairs[first]]] = pairs[first]
    group, _ = plan.task_of_agent()
    rule = np.where(over, group, -1)
    rule[over & (group < 0)] = group[terms.task[largest[over & (group < 0)]]]
    ids = plan.layout.agent_ids()
    for k in np.unique(rule[over]):
        t = plan.tasks[int(k)]
        members = np.flatnonzero(over & (rule == k))
        a = int(members[0])
        p = int(largest[a])
        j = int(terms.task[p])
        whose = "its own task's term" if j == a else f"the term of agent {int(ids[j])}'s task"
        mate = "its own task" if j == a else f"agent {int(ids[j])}'s task"
        remedy = "raise options.funnel.max_initial_input"
        if not movable[p]:
            reason, fix = _why_fixed(funnels, gains, pinned, overrides, j)
            why, remedy = f", which cannot narrow: {reason}", f"{fix} ({mate}), or {remedy}"
        elif fixed[a] < bound:
            why = f", narrowed in {NARROWING_PASSES} passes (they ran out)"
        else:
            why = ", not narrowed further"
        extra = f" ({len(members)} of {t.size} agents of this task rule)" if len(members) > 1 else ""
        col.warning("initial-input-bound-missed",
                    f"agent {int(ids[a])}: its input at t = 0+ is |u| = {norms[a]:.4g}, above max_initial_input = "
                    f"{bound:g} (policy: bounded); the largest term is {whose}, of norm {size[p]:.4g}{why}; the "
                    f"terms that cannot narrow alone give |u| = {fixed[a]:.4g}{extra}",
                    t.span,
                    hint="narrowing the funnels that feed this input cannot bring it within the bound (check --json: "
                         f"input_at_start.max_initial_input_met is false); {remedy}")


def _why_fixed(funnels: Funnels, gains: np.ndarray, pinned: np.ndarray, overrides: dict, j: int) -> tuple[str, str]:
    """Why agent ``j``'s term cannot narrow (:func:`narrowed_caps`'s rule), and what frees it."""
    v = funnels.values
    if pinned[j]:
        if "gamma_0" in overrides and not np.isnan(overrides["gamma_0"][j]):
            return f"its gamma_0 = {v['gamma_0'][j]:.6g} is the override given", "remove the gamma_0 override"
        return (f"its gamma_inf = {v['gamma_inf'][j]:.6g} is the override given, and gamma_0 may not go below it",
                "remove the gamma_inf override")
    if gains[j] < 0:
        nu = (v["rho_max"][j] - funnels.rho0[j]) / v["gamma_0"][j]
        return (f"gamma_0 = {v['gamma_0'][j]:.6g} is the upper end of its interval and puts rho(x0) below the "
                f"funnel's middle ((rho_max - rho(x0)) / gamma_0 = {nu:.3g} > 1/2), so no gamma_0 in the interval "
                "lowers the gain", "give the task time: t* > 0 lifts that end")
    return "its gain is zero (zero initial effort)", "nothing to free"


