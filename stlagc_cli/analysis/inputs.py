"""The inputs the controller demands at t = 0+, and the bounded funnel policy built on them.

``stlagc check`` evaluates the library's controller (eq. ``controller``, one vectorised call
of :meth:`~stlagc_cli.simulation.controller.ClosedLoop.inputs` at ``(x0, 0)``) and reports
each agent's input (``input_at_start``), so that a kick is seen before the run.

Why a kick happens (``../shared/DESIGN.md``, "Zero initial effort is a parameter choice"):
with ``nu = (rho_max - rho(x0)) / gamma_0`` (the normalised headroom) an agent's own term is
``-g^T d rho/dx eps J`` with ``eps J = ln((1 - nu)/nu) / (headroom (1 - nu))``
(:func:`~stlagc_cli.analysis.synthesis.initial_gain`): zero at ``nu = 1/2``, and growing like
``ln(gamma_0/headroom) / headroom`` when rho(x0) sits just below ``rho_max`` (an agent
starting almost at ``rho_opt``, whose headroom is at most ``rho_opt - rho(x0)``).

The bounded policy (``options.funnel.policy: bounded``, the default) is two passes of the
synthesis: the first with the fraction policy's widths; where an agent's input at t = 0+
then exceeds ``max_initial_input`` (Euclidean norm), its gain ``|eps J|`` at t = 0 is capped
at ``|eps J| * max_initial_input / |u_i(0+)|`` and the second pass takes the widest
``gamma_0`` within that cap (:func:`~stlagc_cli.analysis.synthesis.bounded_gamma_0`, never
narrower than ``2 (rho_max - rho(x0))``, zero initial effort). The input is linear in the
agent's own gain, so the cap is exact for an agent whose input reads only its own task. The
terms of other tasks reading it (collaborative tasks: a cluster-mate's) can keep an input
above the bound; :func:`narrow_together` then narrows every funnel feeding that input
together (:func:`narrowed_caps`: the input is linear in each task's gain), from the terms
of eq. ``controller`` split by (task, agent read) (:func:`input_terms`), and where the terms
that cannot narrow exceed the bound alone, ``initial-input-bound-missed`` warns
(:func:`report_bound_missed`). The check reports the input of the final funnels. A spec
whose bound the second pass meets costs nothing more than the norms of its inputs.

``small-headroom`` warns where ``rho_max - rho(x0)`` is below :data:`SMALL_HEADROOM` of the
funnel's scale ``rho_max - r``. The gain ``J`` at t = 0 is then above ``1 / headroom`` (it is
``1 / (headroom (1 - nu))``) whatever ``gamma_0``: such an agent either gets a kick or a
narrow funnel for the whole run (``gamma_inf <= gamma_0``), a stiff loop. The test reads the
headroom, not ``gamma_0``, so that both policies warn about the same agents.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..compiler.plan import Plan
from ..diagnostics import Collector
from .synthesis import Funnels, initial_gain, synthesise

#: ``rho_max - rho(x0)`` below this fraction of ``rho_max - r`` is a small headroom.
SMALL_HEADROOM = 0.01
#: ``|u_i(0+)|`` up to this relative excess over ``max_initial_input`` meets the bound: a cap
#: is met to rounding (``bounded_gamma_0`` rounds towards zero effort, the controller's sums
#: round as they fall), and the capped agent of the second pass sits exactly at the bound.
BOUND_RTOL = 1e-9
#: At most this many narrowing passes after the second (:func:`narrow_together`); one
#: suffices unless narrowing a mate undoes a cancellation in a third agent's input.
NARROWING_PASSES = 4


def inputs_at_start(plan: Plan, funnels: Funnels) -> np.ndarray | None:
    """``u(x0, 0+)`` of eq. ``controller``, ``(m,)`` laid out family by family (unsaturated: the
    input the controller demands); None when some active agent has no valid funnel."""
    if (funnels.failed & funnels.active).any():
        return None
    return demand_at_start(plan, funnels)


def _unless_failed(funnels: Funnels, demand: np.ndarray) -> np.ndarray | None:
    """:func:`inputs_at_start` from a demand already computed."""
    return None if (funnels.failed & funnels.active).any() else demand


def over_bound(norms: np.ndarray, bound: float) -> np.ndarray:
    """``(A,)`` bool: ``|u_i(0+)|`` (``norms``, :func:`input_norms`) above ``bound`` by more
    than :data:`BOUND_RTOL`; NaN (not computed) is not above."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(norms) & (norms > bound * (1.0 + BOUND_RTOL))


def demand_at_start(plan: Plan, funnels: Funnels) -> np.ndarray:
    """``u(x0, 0+)`` whatever failed: NaN (or garbage, never used) where a failed agent's
    funnel enters, finite elsewhere."""
    from ..simulation.controller import ClosedLoop  # the simulation layer builds on the analysis

    with np.errstate(all="ignore"):
        return np.asarray(ClosedLoop(plan, funnels, limits=False).inputs(np.asarray(plan.x0, float), 0.0), float)


def input_norms(plan: Plan, u: np.ndarray) -> np.ndarray:
    """Per agent the Euclidean norm of its input block, ``(A,)`` (0 for an agent without input);
    ``u`` is ``(m,)`` or samples ``(K, m)`` (then ``(K, A)``)."""
    out = np.zeros(u.shape[:-1] + (plan.layout.n_agents,))
    for fam in plan.layout.families:
        if fam.n_input == 0:
            continue
        block = u[..., fam.u_offset:fam.u_offset + fam.count * fam.n_input]
        block = block.reshape(u.shape[:-1] + (fam.count, fam.n_input))
        out[..., fam.agent_offset:fam.agent_offset + fam.count] = np.sqrt(np.sum(block * block, axis=-1))
    return out


def gain_caps(funnels: Funnels, norms: np.ndarray, max_input: float) -> np.ndarray:
    """The bounded policy's cap on ``|eps J|`` at t = 0 per agent, ``(A,)``: ``inf`` where the
    input at t = 0+ is within ``max_input`` (or not finite), else the first pass's gain scaled
    by ``max_input / |u_i(0+)|``."""
    v = funnels.values
    with np.errstate(all="ignore"):
        eps, J = initial_gain(v["rho_max"] - funnels.rho0, v["gamma_0"])
        gain = np.abs(eps * J)
        over = funnels.active & np.isfinite(norms) & (norms > max_input) & np.isfinite(gain) & (gain > 0)
        return np.where(over, gain * max_input / np.where(over, norms, 1.0), np.inf)


def bounded_funnels(plan: Plan, rho0: np.ndarray, rho_opt: np.ndarray, overrides: dict, spans: dict,
                    col: Collector) -> tuple[Funnels, np.ndarray | None]:
    """The synthesis under ``options.funnel.policy`` and the inputs at t = 0+ of its funnels.

    ``fraction``: one pass. ``bounded``: a first pass (its diagnostics discarded; without the
    user's ``gamma_inf`` and ``l``, which u(0+) does not depend on), the inputs at t = 0+, and
    where one exceeds ``max_initial_input`` a second pass with :func:`gain_caps` and every
    override. An agent that fails the first pass keeps its own error and gets no cap; the
    others' caps are computed all the same. Where an input still exceeds the bound (a
    cluster-mate's term), :func:`narrow_together`; where even that cannot meet it,
    ``initial-input-bound-missed`` (:func:`report_bound_missed`). Only the last pass's
    diagnostics are kept.
    """
    policy = plan.options.funnel
    if policy.policy != "bounded":
        funnels = synthesise(plan, rho0, rho_opt, overrides, spans, col)
        return funnels, inputs_at_start(plan, funnels)
    # u(0+) depends on rho_max and gamma_0 only (gamma(0) = gamma_0 whatever gamma_inf and l),
    # so the first pass leaves out the user's gamma_inf and l: judged against the first pass's
    # wider gamma_0, a valid l (its interval's lower end grows with gamma_0) failed the agent,
    # u(0+) was then not computed and the second pass never ran (hypothesis found it).
    later = {"gamma_inf", "l"} & set(overrides)
    first = Collector()
    funnels = synthesise(plan, rho0, rho_opt, {k: v for k, v in overrides.items() if k not in later}, spans, first)
    # the caps of the agents whose funnels are valid, even where another agent failed (its own
    # error stands; its neighbours' overrides must not be judged against uncapped funnels)
    demand = demand_at_start(plan, funnels)
    usable = funnels.active & ~funnels.failed
    caps = np.where(usable, gain_caps(funnels, input_norms(plan, demand), policy.max_initial_input), np.inf)
    items = first.items
    if np.isfinite(caps).any() or later:  # no cap: the values as given, one more pass with every override
        second = Collector()
        funnels = synthesise(plan, rho0, rho_opt, overrides, spans, second,
                             gain_cap=caps if np.isfinite(caps).any() else None)
        items, demand = second.items, demand_at_start(plan, funnels)
    funnels, items, demand, terms = narrow_together(plan, rho0, rho_opt, overrides, spans, funnels, items, demand,
                                                    caps)
    col.extend(items)
    if terms is not None:
        report_bound_missed(plan, funnels, demand, terms, overrides, col)
    return funnels, _unless_failed(funnels, demand)


# ------------------------------------------------------------------------- a cluster narrowed together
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
    from ..simulation.kernel import EDGE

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


def _pinned(funnels: Funnels, overrides: dict) -> np.ndarray:
    """``(A,)`` bool: the agents whose ``gamma_0`` the policy may not narrow: the user's
    ``gamma_0``, or the user's ``gamma_inf`` (``gamma_0`` below it would refuse it)."""
    pinned = np.zeros(len(funnels.active), bool)
    for name in ("gamma_0", "gamma_inf"):
        ov = overrides.get(name)
        if ov is not None:
            pinned |= ~np.isnan(ov) & funnels.active
    return pinned


def _split_terms(funnels: Funnels, terms: InputTerms, pinned: np.ndarray):
    """``(gains (A,), movable (P,), size (P,), fixed (A,))``: the signed gains, which terms can
    narrow (:func:`narrowed_caps`'s rule), each term's norm, and per agent the norm of the
    sum of its terms that cannot."""
    gains = start_gains(funnels)
    free = funnels.active & ~funnels.failed & ~pinned & np.isfinite(gains) & (gains > 0)
    T = terms.at(gains)
    movable = free[terms.task]
    fixed = np.zeros((len(gains), T.shape[1]))
    np.add.at(fixed, terms.agent[~movable], T[~movable])
    return gains, movable, np.sqrt(np.sum(T * T, axis=1)), np.sqrt(np.sum(fixed * fixed, axis=1))


def judged_over(funnels: Funnels, terms: InputTerms, norms: np.ndarray, bound: float) -> np.ndarray:
    """``(A,)`` bool: :func:`over_bound`, among the agents whose input no failed funnel enters
    (a failed funnel's term is NaN or garbage: :func:`demand_at_start`)."""
    failed = funnels.failed & funnels.active
    tainted = failed.copy()
    tainted[terms.agent[failed[terms.task]]] = True
    return over_bound(norms, bound) & ~tainted


def narrowed_caps(funnels: Funnels, terms: InputTerms, over: np.ndarray, bound: float, caps: np.ndarray,
                  pinned: np.ndarray) -> np.ndarray | None:
    """One narrowing pass's caps on ``|eps J|`` at t = 0, ``(A,)``; None when none narrows.

    The rule (exact by the triangle inequality, as the input is linear in each gain): a term
    of j can narrow when j's funnel is valid, not ``pinned`` and its gain ``eps_j J_j > 0``
    (``gamma_0`` above ``2 (rho_max - rho(x0))``, zero initial effort; a gain at zero or
    below, ``gamma_0`` at the end of its interval with ``rho(x0)`` below mid-funnel, cannot).
    For an agent i over ``bound`` whose fixed terms sum to ``F_i = |sum_fixed T_ij| < bound``,
    every narrowable term feeding it is scaled by ``s_i = (bound - F_i) / sum_narrowable |T_ij|``,
    which gives ``|u_i| <= F_i + s_i sum |T_ij| = bound``; a j feeding several such agents
    takes the smallest ``s_i``. An agent with ``F_i >= bound`` narrows nobody: no narrowing
    meets its bound (``initial-input-bound-missed`` says so). Scaling a term may undo a
    cancellation in another agent's input; the next pass, judged on the synthesised funnels,
    narrows again (caps only ever fall).
    """
    A = len(caps)
    gains, movable, size, fixed = _split_terms(funnels, terms, pinned)
    spread = np.bincount(terms.agent[movable], weights=size[movable], minlength=A)
    meet = over & (fixed < bound) & (spread > 0)
    scale = np.ones(A)
    scale[meet] = (bound - fixed[meet]) / spread[meet]
    feeds = movable & meet[terms.agent]
    s = np.ones(A)
    np.minimum.at(s, terms.task[feeds], scale[terms.agent[feeds]])
    new = np.where(s < 1.0, np.minimum(caps, s * np.abs(gains)), caps)
    return new if (new < caps).any() else None


def narrow_together(plan: Plan, rho0: np.ndarray, rho_opt: np.ndarray, overrides: dict, spans: dict,
                    funnels: Funnels, items: list, demand: np.ndarray, caps: np.ndarray):
    """Where an input at t = 0+ still exceeds ``max_initial_input``, narrow the funnels of every
    task feeding it together (:func:`narrowed_caps`), re-synthesising, at most
    :data:`NARROWING_PASSES` times, until every input meets the bound or no cap narrows.

    ``items`` are the diagnostics of the pass that gave ``funnels``, ``demand`` ``(m,)`` its
    inputs at t = 0+, ``caps`` ``(A,)`` its caps. Returns ``(funnels, items, demand, terms)``
    of the last pass; ``terms`` (:class:`InputTerms`) None when the bound was met already,
    at no cost beyond the norms of ``demand``.
    """
    bound = plan.options.funnel.max_initial_input
    norms = input_norms(plan, demand)
    if not over_bound(norms, bound).any():
        return funnels, items, demand, None
    terms = input_terms(plan, funnels)  # the unit terms do not depend on the funnels
    pinned = _pinned(funnels, overrides)
    for _ in range(NARROWING_PASSES):
        over = judged_over(funnels, terms, norms, bound)
        new = narrowed_caps(funnels, terms, over, bound, caps, pinned) if over.any() else None
        if new is None:
            break
        caps, col = new, Collector()
        funnels = synthesise(plan, rho0, rho_opt, overrides, spans, col, gain_cap=caps)
        items, demand = col.items, demand_at_start(plan, funnels)
        norms = input_norms(plan, demand)
    return funnels, items, demand, terms


def report_bound_missed(plan: Plan, funnels: Funnels, demand: np.ndarray, terms: InputTerms, overrides: dict,
                        col: Collector) -> None:
    """Warn (``initial-input-bound-missed``) once per task rule about the agents whose input at
    t = 0+ still exceeds ``max_initial_input`` after :func:`narrow_together`: the first one,
    its ``|u_i(0+)|``, and the largest term of its input (whose task, its size, why it cannot
    narrow). An agent without a task of its own is reported at the largest term's task."""
    bound = plan.options.funnel.max_initial_input
    norms = input_norms(plan, demand)
    over = judged_over(funnels, terms, norms, bound)
    if not over.any():
        return
    pinned = _pinned(funnels, overrides)
    gains, movable, size, fixed = _split_terms(funnels, terms, pinned)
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
            why = f", narrowed {NARROWING_PASSES} times (the passes ran out)"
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


def report_small_headroom(plan: Plan, funnels: Funnels, u0: np.ndarray | None, col: Collector) -> np.ndarray:
    """Warn (``small-headroom``) once per task rule about the agents whose headroom
    ``rho_max - rho(x0)`` is below ``SMALL_HEADROOM (rho_max - r)``; returns that mask ``(A,)``."""
    v = funnels.values
    with np.errstate(all="ignore"):
        headroom = v["rho_max"] - funnels.rho0
        width = v["rho_max"] - v["r"]
        _, J = initial_gain(headroom, v["gamma_0"])
        small = funnels.active & ~funnels.failed & (headroom < SMALL_HEADROOM * width)
    if not small.any():
        return small
    ids = plan.layout.agent_ids()
    norms = input_norms(plan, u0) if u0 is not None else None
    for t in plan.tasks:
        members = t.agents[small[t.agents]]
        if not len(members):
            continue
        a = int(members[0])
        kick = f"; its input at t = 0+ is {norms[a]:.4g}" if norms is not None else ""
        extra = f" ({len(members)} of {t.size} agents of this task rule)" if len(members) > 1 else ""
        col.warning("small-headroom",
                    f"agent {int(ids[a])}: rho_max - rho(x0) = {headroom[a]:.3g} is {100 * headroom[a] / width[a]:.2g} % "
                    f"of the funnel's scale rho_max - r = {width[a]:.4g}, so the gain J = {J[a]:.4g} at t = 0 "
                    f"(eq. eq:J){kick}{extra}",
                    t.span,
                    hint="the agent starts almost at rho_opt (headroom at most rho_opt - rho(x0) = "
                         f"{funnels.rho_opt[a] - funnels.rho0[a]:.3g}): it gets a kick at t = 0+ or, with a narrow "
                         "gamma_0 (policy: bounded), a narrow funnel for the whole run; start it farther from the "
                         "optimum, or loosen the predicate")
    return small


# ------------------------------------------------------------------------- the families' limits
def report_limits_at_start(plan: Plan, u0: np.ndarray | None, col: Collector) -> None:
    """Warn (``input-limit-at-start``) once per family whose members demand an input beyond
    their ``inputs:`` limits at t = 0+ (``u0`` unsaturated, ``(m,)``)."""
    if u0 is None:
        return
    ids = plan.layout.agent_ids()
    for fam in plan.families:
        lim, L = fam.limits, fam.layout
        if lim is None or L.n_input == 0:
            continue
        block = u0[L.u_offset:L.u_offset + L.count * L.n_input].reshape(L.count, L.n_input)
        norm = np.sqrt(np.sum(block * block, axis=1))
        over = np.any((block < lim.lower) | (block > lim.upper), axis=1) | (norm > lim.norm)
        if not over.any():
            continue
        m = int(np.flatnonzero(over)[0])
        u = ", ".join(f"{v + 0.0:.4g}" for v in block[m])
        limits = (f"|u| <= {lim.norm:g}" if np.isfinite(lim.norm) else
                  " x ".join(f"[{lo:g}, {hi:g}]" for lo, hi in zip(lim.lower, lim.upper)))
        col.warning("input-limit-at-start",
                    f"{int(over.sum())} of {L.count} agents of family '{L.name}' demand an input beyond their limits "
                    f"at t = 0+ (first: agent {int(ids[L.agent_offset + m])}, u = [{u}], limits {limits})",
                    fam.span,
                    hint="simulate saturates it: outside the hypotheses of Theorem theorem (the funnel guarantee "
                         "no longer holds; the verdict rests on the simulation and the STL monitor)")


def saturated_fraction(plan: Plan, u: np.ndarray) -> np.ndarray | None:
    """Per agent, the fraction of the samples ``u`` ``(K, m)`` (saturated, as simulated) at which
    the controller's demand lies beyond the family's limits, ``(A,)``; None when no family has
    limits. Exact for the soft clip: its output is within ``w/4`` of a bound exactly when the
    demand is beyond it (``kernel.soft_clip``); NaN without samples."""
    from ..simulation.controller import input_limits

    limits = input_limits(plan, None)
    if limits is None:
        return None
    out = np.full(plan.layout.n_agents, np.nan)
    K = u.shape[0]
    if not K:
        return out
    if not isinstance(u, np.ndarray):  # a streamed store: read a block of samples at a time
        step = max(1, (1 << 22) // max(1, plan.layout.n_input))
        counts = np.zeros(plan.layout.n_agents)
        for lo in range(0, K, step):
            block = np.asarray(u[lo:lo + step], float)
            counts += saturated_fraction(plan, block) * len(block)
        return counts / K
    tol = 1e-12 * (1.0 + np.abs(np.where(np.isfinite(limits.upper), limits.upper, 0.0)))
    # soft clip: strictly beyond (a demand exactly at the bound is not saturated); hard clip
    # (width 0): at the bound, the only thing the samples can tell
    tol = np.where(limits.width > 0, -tol, tol)
    at = (u >= limits.upper - limits.width / 4 - tol) | (u <= limits.lower + limits.width / 4 + tol)  # (K, m)
    agent_at = np.zeros((len(u), plan.layout.n_agents), bool)
    for fam in plan.layout.families:
        if fam.n_input == 0:
            continue
        cols = at[:, fam.u_offset:fam.u_offset + fam.count * fam.n_input].reshape(len(u), fam.count, fam.n_input)
        agent_at[:, fam.agent_offset:fam.agent_offset + fam.count] = cols.any(axis=2)
    norms = input_norms(plan, u)
    for off, count, k, bound, width in limits.norms:
        fam = next(f for f in plan.layout.families if f.u_offset == off)
        sl = slice(fam.agent_offset, fam.agent_offset + count)
        agent_at[:, sl] |= norms[:, sl] >= bound - width / 4 + (1e-12 if width > 0 else -1e-12) * (1.0 + bound)
    limited = np.zeros(plan.layout.n_agents, bool)
    for f in plan.families:
        if f.limits is not None:
            limited[f.layout.agent_offset:f.layout.agent_offset + f.layout.count] = True
    return np.where(limited, agent_at.mean(axis=0), np.nan)
