"""The sampled policy's closed-loop inputs, the slowest period each funnel tolerates, and the
check's warnings about them (the rule and its assumptions: ``analysis/sampled_funnels.py``).

``loop_authority`` computes ``q_j = |g^T d rho_j/dx|^2`` of every task at ``x0``: the gradient
of the smooth robustness (the controller's, ``analysis/psi_robustness``) against ``g`` column
by column (one input component of every agent at once, ``max(n_input)`` evaluations of the
plant), vectorised over agents.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..analysis.psi_robustness import Smoothing, smooth_with_gradient
from ..analysis.sampled_funnels import edge_rate, max_period, tracking_decay
from ..analysis.synthesis import Funnels
from ..compiler.plan import Plan
from ..diagnostics import Collector
from ..simulation import kernel
from ..simulation.controller import ClosedLoop


def sampled_agents(plan: Plan) -> np.ndarray:
    """``(A,)`` bool: the agents whose controller has a period (``control:``)."""
    control = plan.control
    if control is None:
        return np.zeros(plan.layout.n_agents, bool)
    return np.asarray(control.sampled, bool)


def input_columns(plan: Plan, funnels: Funnels) -> list[np.ndarray]:
    """``g(x0)`` column by column: entry ``k`` is ``(n,)``, agent i's rows holding ``g_i(x0)[:, k]``
    (input component ``k`` of every agent at once; zero for an agent with fewer inputs)."""
    loop = ClosedLoop(plan, funnels, limits=False)
    x0 = np.asarray(plan.x0, float)
    _, G = kernel.drift(loop.families, loop.coupling, x0)
    columns = []
    for k in range(max((fam.n_input for fam in loop.families), default=0)):
        u = np.zeros(plan.layout.n_input)
        for fam in loop.families:
            if k < fam.n_input:
                u[fam.u_offset + k:fam.u_offset + fam.count * fam.n_input:fam.n_input] = 1.0
        columns.append(kernel.add_input(loop.families, np.zeros_like(x0), G, u, x0))
    return columns


def loop_authority(plan: Plan, funnels: Funnels) -> np.ndarray:
    """``q_j = sum_i |g_i(x0)^T d rho_j/dx_i|^2`` per agent ``j`` (its task's smooth robustness,
    summed over every agent ``i`` the task reads), ``(A,)``; 0 for an agent without a task.
    One pass per task rule: the slots of a member that belong to one agent are summed (by
    a sort of ``member * A + agent``) before the square."""
    columns = input_columns(plan, funnels)
    column_agent, A = plan.layout.column_agents(), plan.layout.n_agents
    x0 = np.asarray(plan.x0, float)[None, :]
    smoothing = Smoothing.of(plan.options)
    q = np.zeros(A)
    for t in plan.tasks:
        if not t.cols:
            continue
        M = t.size
        with np.errstate(all="ignore"):
            _, grads = smooth_with_gradient(t, x0, smoothing)
        C = np.concatenate([np.asarray(c).reshape(M, -1) for c in t.cols], axis=1)  # (M, s) state columns
        W = np.concatenate([np.broadcast_to(np.asarray(g, float), (1,) + np.shape(c))[0].reshape(M, -1)
                            for c, g in zip(t.cols, grads)], axis=1)  # (M, s) d rho / d x at those columns
        key = np.arange(M, dtype=np.int64)[:, None] * A + column_agent[C]
        pairs, where = np.unique(key.ravel(), return_inverse=True)
        total = np.zeros(M)
        for g in columns:
            s = np.bincount(where, weights=(g[C] * W).ravel(), minlength=len(pairs))
            total += np.bincount(pairs // A, weights=s * s, minlength=M)
        q[t.agents] = total
    return q


def smallest_decay(funnels: Funnels) -> np.ndarray:
    """``(A,)`` a lower bound of ``l`` over every funnel inside eqs. ``funnelpara1``-``funnelpara2``
    for an agent starting outside its set (``rho(x0) < 0``; 0 otherwise): with
    ``gamma_0 > rho_max - rho(x0)``, ``r, gamma_inf > 0``, ``rho_max < rho_opt`` and ``t*`` at
    most its interval's end, ``l >= ln(1 - rho(x0) / rho_opt) / t*_max``."""
    rho0, rho_opt, t_hi = funnels.rho0, funnels.rho_opt, funnels.hi["t_star"]
    with np.errstate(all="ignore"):
        return np.where((rho0 < 0) & (t_hi > 0), np.log1p(-rho0 / rho_opt) / t_hi, 0.0)


def largest_tracking(q: np.ndarray, funnels: Funnels, margin: float) -> np.ndarray:
    """``(A,)`` an upper bound of :func:`~stlagc_cli.analysis.sampled_funnels.tracking_decay`
    over every funnel inside the intervals, for ``rho(x0) < 0`` (``inf`` otherwise):
    ``gamma_0 > -rho(x0)`` and ``gamma_0 - gamma_inf > r - rho(x0) > -rho(x0)``."""
    rho0 = funnels.rho0
    with np.errstate(all="ignore"):
        return np.where(rho0 < 0, q * edge_rate(margin) / ((1.0 - margin) * rho0 * rho0), np.inf)


def no_funnel_tracks(q: np.ndarray, funnels: Funnels, margin: float) -> np.ndarray:
    """``(A,)`` bool: no funnel inside the intervals has a decay the sampled loop follows at
    the margin (:func:`smallest_decay` above :func:`largest_tracking`)."""
    return smallest_decay(funnels) > largest_tracking(q, funnels, margin)


def predict(plan: Plan, funnels: Funnels, q: np.ndarray, col: Collector | None) -> Funnels:
    """``funnels`` with ``max_period`` (:func:`~stlagc_cli.analysis.sampled_funnels.max_period`
    at ``options.funnel.sampled_margin``); with ``col``, the warnings for the sampled agents:
    ``sampled-funnel-untracked`` where the funnel's decay outruns what the controller follows
    at the margin, ``sampled-period-too-slow`` where ``period + delay`` exceeds the prediction
    (one diagnostic per task rule)."""
    v, margin = funnels.values, plan.options.funnel.sampled_margin
    ok = funnels.active & ~funnels.failed
    with np.errstate(all="ignore"):
        # q = 0 at x0 (a start on a kink, or a task its own input cannot move there): no prediction
        p_max = np.where(ok & (q > 0), max_period(q, v["gamma_inf"], v["l"], margin), np.nan)
        l_track = tracking_decay(q, v["gamma_0"], v["gamma_inf"], margin)
    out = dataclasses.replace(funnels, max_period=p_max)
    sampled = sampled_agents(plan) & ok
    if col is None or not sampled.any():
        return out
    control, ids = plan.control, plan.layout.agent_ids()
    assert control is not None  # sampled_agents found agents with a period: the plan has a control plan
    hold = control.period + control.delay
    untracked = sampled & (v["l"] > l_track)
    hopeless = untracked & no_funnel_tracks(q, funnels, margin)
    slow = sampled & (hold > p_max)
    for t in plan.tasks:
        for untracked_rule, mask in ((True, untracked), (False, slow)):
            members = t.agents[mask[t.agents]]
            if not len(members):
                continue
            a = int(members[0])
            extra = f" ({len(members)} of {t.size} agents of this task rule)" if len(members) > 1 else ""
            if untracked_rule:
                col.warning("sampled-funnel-untracked",
                            f"agent {int(ids[a])}: its funnel narrows at l = {v['l'][a]:.4g} /s, but at {margin:g} "
                            f"from the funnel's edge its controller follows at most l = {l_track[a]:.3g} /s "
                            f"(q = |g^T d rho/dx|^2 = {q[a]:.3g} at x0, gamma_0 = {v['gamma_0'][a]:.4g}): the sampled "
                            f"run rides the edge{extra}", t.span,
                            hint=("no choice inside eqs. funnelpara1-funnelpara2 keeps it off the edge: every funnel "
                                  f"there narrows at l >= {smallest_decay(funnels)[a]:.3g} /s and is followed at most "
                                  f"at {largest_tracking(q, funnels, margin)[a]:.3g} /s; " if hopeless[a] else
                                  "another t*, gamma_0 or gamma_inf inside the intervals may hold it (options.funnel."
                                  "sampled: true takes t* and gamma_inf for the largest tolerated period); ")
                            + "give the task more time, start the agent nearer its goal, or give it more input "
                              "authority")
            else:
                col.warning("sampled-period-too-slow",
                            f"agent {int(ids[a])}: its controller holds each input {hold[a]:.4g} s (period + delay), "
                            f"above the slowest period its funnel tolerates, {p_max[a]:.4g} s "
                            f"({1 / p_max[a]:.4g} Hz, at a margin of {margin:g} from the funnel's edge){extra}",
                            t.span, hint="run the controller faster, or widen gamma_inf (the prediction grows with "
                                         "gamma_inf^2 / q; README 'Funnels a sampled loop can hold')")
    return out
