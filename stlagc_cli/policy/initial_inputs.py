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
above the bound; :func:`~stlagc_cli.policy.narrowing.narrow_together` then narrows every
funnel feeding that input together (the input is linear in each task's gain), and where the
terms that cannot narrow exceed the bound alone, ``initial-input-bound-missed`` warns
(``policy/narrowing.py``). The check reports the input of the final funnels. A spec
whose bound the second pass meets costs nothing more: one comparison of the norms.

``small-headroom`` warns where ``rho_max - rho(x0)`` is below :data:`SMALL_HEADROOM` of the
funnel's scale ``rho_max - r``. The gain ``J`` at t = 0 is then above ``1 / headroom`` (it is
``1 / (headroom (1 - nu))``) whatever ``gamma_0``: such an agent either gets a kick or a
narrow funnel for the whole run (``gamma_inf <= gamma_0``), a stiff loop. The test reads the
headroom, not ``gamma_0``, so that both policies warn about the same agents.
"""

from __future__ import annotations

import numpy as np

from ..compiler.layout import input_norms
from ..compiler.plan import Plan
from ..diagnostics import Collector
from ..analysis.synthesis import Funnels, initial_gain, synthesise
from .demand import BOUND_RTOL, demand_at_start, over_bound
from .narrowing import narrow_together, report_bound_missed

__all__ = ["BOUND_RTOL", "SMALL_HEADROOM", "bounded_funnels", "demand_at_start", "gain_caps", "inputs_at_start",
           "over_bound", "report_limits_at_start", "report_small_headroom"]

#: ``rho_max - rho(x0)`` below this fraction of ``rho_max - r`` is a small headroom.
SMALL_HEADROOM = 0.01


def inputs_at_start(plan: Plan, funnels: Funnels) -> np.ndarray | None:
    """``u(x0, 0+)`` of eq. ``controller``, ``(m,)`` laid out family by family (unsaturated: the
    input the controller demands); None when some active agent has no valid funnel."""
    if (funnels.failed & funnels.active).any():
        return None
    return demand_at_start(plan, funnels)


def _unless_failed(funnels: Funnels, demand: np.ndarray) -> np.ndarray | None:
    """:func:`inputs_at_start` from a demand already computed."""
    return None if (funnels.failed & funnels.active).any() else demand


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
    cluster-mate's term), :func:`~stlagc_cli.policy.narrowing.narrow_together`; where even that
    cannot meet it, ``initial-input-bound-missed``. Only the last pass's
    diagnostics are kept.
    """
    from .sampled import loop_authority, predict, sampled_agents  # it builds on the synthesis too

    policy = plan.options.funnel
    sampled = sampled_agents(plan)
    authority, q = None, None
    if sampled.any():  # the prediction (and the sampled policy) need q at x0, which no funnel value changes
        q = loop_authority(plan, synthesise(plan, rho0, rho_opt, {}, spans, Collector()))
        authority = np.where(sampled, q, np.nan) if policy.sampled else None
    if policy.policy != "bounded":
        funnels = synthesise(plan, rho0, rho_opt, overrides, spans, col, authority=authority)
        funnels = funnels if q is None else predict(plan, funnels, q, col)
        return funnels, inputs_at_start(plan, funnels)
    # u(0+) depends on rho_max and gamma_0 only (gamma(0) = gamma_0 whatever gamma_inf and l),
    # so the first pass leaves out the user's gamma_inf and l: judged against the first pass's
    # wider gamma_0, a valid l (its interval's lower end grows with gamma_0) failed the agent,
    # u(0+) was then not computed and the second pass never ran (hypothesis found it).
    later = {"gamma_inf", "l"} & set(overrides)
    first = Collector()
    funnels = synthesise(plan, rho0, rho_opt, {k: v for k, v in overrides.items() if k not in later}, spans, first,
                         authority=authority)
    # the caps of the agents whose funnels are valid, even where another agent failed (its own
    # error stands; its neighbours' overrides must not be judged against uncapped funnels)
    demand = demand_at_start(plan, funnels)
    norms = input_norms(plan.layout, demand)
    usable = funnels.active & ~funnels.failed
    caps = np.where(usable, gain_caps(funnels, norms, policy.max_initial_input), np.inf)
    items = first.items
    if np.isfinite(caps).any() or later:  # no cap: the values as given, one more pass with every override
        second = Collector()
        funnels = synthesise(plan, rho0, rho_opt, overrides, spans, second,
                             gain_cap=caps if np.isfinite(caps).any() else None, authority=authority)
        items, demand = second.items, demand_at_start(plan, funnels)
        norms = input_norms(plan.layout, demand)

    funnels, items, demand, terms = narrow_together(plan, rho0, rho_opt, overrides, spans, funnels, items, demand,
                                                    norms, caps, authority)
    col.extend(items)
    if q is not None:
        funnels = predict(plan, funnels, q, col)
    if terms is not None:
        report_bound_missed(plan, funnels, demand, terms, overrides, col)
    return funnels, _unless_failed(funnels, demand)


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
    norms = input_norms(plan.layout, u0) if u0 is not None else None
    for t in plan.tasks:
        members = t.agents[small[t.agents]]
        if not len(members):
            continue
        a = int(members[0])
        kick = f"; its input at t = 0+ is {norms[a]:.4g}" if norms is not None else ""
        extra = f" ({len(members)} of {t.size} agents of this task rule)" if len(members) > 1 else ""
        col.warning("small-headroom",
                    f"agent {int(ids[a])}: rho_max - rho(x0) = {headroom[a]:.3g} is "
                    f"{100 * headroom[a] / width[a]:.2g} % "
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
