"""Funnels a sampled loop can hold: the slowest control period a funnel tolerates, and the
sampled policy's choice of ``t*``, ``gamma_inf`` (and with it ``l``) inside eqs.
``funnelpara1``-``funnelpara2``.

The derivation (README "Sampled-data control and networks", "Funnels a sampled loop can hold")
----------------------------------------------------------------------------------------------
Eqs. ``eq:epsilon``-``eq:J``: with the normalised error ``e = (rho - rho_max) / gamma`` in
``(-1, 0)``, ``eps = ln(-(1 + e) / e)`` and ``J = -1 / (gamma e (1 + e))`` (positive), the own
term of eq. ``controller`` is ``u = -g^T (d rho/dx) J eps``. It moves the robustness at

    d rho/dt = (d rho/dx) g u = -q J eps = (q / gamma) H(e),    H(e) = eps / (e (1 + e)),

with ``q = |g^T d rho/dx|^2`` (summed over every agent the task reads: each of them runs the
same term). ``H`` is odd about ``e = -1/2`` (``H(-1/2) = 0``) and grows like
``ln(1/d) / d`` at a distance ``d`` from either edge. Hence

    de/dt = (q / gamma^2) H(e) - e gamma'/gamma,    |gamma'/gamma| = l (1 - gamma_inf/gamma) <= l.

A sampled controller holds ``u`` for one period ``P``. For a plant whose robustness responds
to the held input like an integrator (``rho`` moves by ``P q J eps``: exact for a linear
predicate of a single-integrator agent, first order in ``P`` otherwise) the step of ``e`` over
one period is the forward-Euler step ``e_{k+1} = e_k + P (q / gamma^2) H(e_k)``. Take a margin
``m`` in ``(0, 1/2)``: the band ``[-1 + m, -m]`` (at least ``m`` from either edge) is
invariant under that step iff the step from the band's edge does not overshoot its other
edge, ``P (q/gamma^2) H(-1 + m) <= 1 - 2m`` (``H`` grows faster than the distance to ``-1/2``
towards the edge, so the band's edge is the worst point); the funnel's own motion adds at
most ``P l`` to the step. With the narrowest width ``gamma >= gamma_inf`` (``q / gamma^2`` is
largest there), the **slowest period the funnel tolerates** is

    P_max = (1 - 2m) / (q H(-1 + m) / gamma_inf^2 + l).                      (max_period)

Just above ``P_max`` (without the ``l`` term, which only makes it conservative) the step from
``-1 + m`` lands beyond ``-m``, the next one beyond the funnel: the loop leaves within two
periods (tests/test_sampled_design.py runs both sides).

The band only helps if the nominal run stays in it. Riding the lower edge happens when the
funnel's lower bound rises faster than the controller can follow at the margin: at ``e`` on
the band's edge the controller moves ``rho`` at ``(q / gamma) H(-1 + m)``, the lower bound
rises at ``l (gamma - gamma_inf)``, and ``rho`` keeps its place in the funnel when

    l <= l_track = q H(-1 + m) / ((1 - m) gamma_0 (gamma_0 - gamma_inf))     (tracking_decay)

(the worst case ``gamma = gamma_0``). Where even the smallest ``l`` of eq. ``funnelpara2``
exceeds it, no choice inside the intervals keeps the sampled run off the edge.

Assumptions, stated where they are used: ``q`` is bounded by its value at ``x0``
(``|d rho/dx|^2 max_i ||g_i||_F^2`` over the agents the task reads: exact for a norm or
linear predicate with a constant ``g``, an estimate otherwise); the drift ``f + h`` and the
other tasks' terms are left out (a coupling that pushes the agent adds to the speed the
controller must supply); the delay is not modelled (a delay ``d`` acts like a longer hold,
so the check compares ``period + delay`` with ``P_max``).

The sampled policy (automatic when some agent has ``control.period``; no effect otherwise):
``t*`` at the end of its interval (the smallest ``l``), and ``gamma_inf`` the fraction of its
interval (one of :data:`GAMMA_INF_FRACTIONS`) that maximises ``P_max`` with ``l`` at its
lower end, among the fractions whose ``l`` the loop tracks (all of them when none does).
Every value is then validated against its interval by the synthesis, as any other.
"""

from __future__ import annotations

import numpy as np

#: The candidate fractions of ``gamma_inf``'s interval the sampled policy compares.
GAMMA_INF_FRACTIONS = np.array([0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95])


def edge_rate(margin: float | np.ndarray) -> np.ndarray:
    """``H(-1 + m) = ln((1 - m) / m) / (m (1 - m))``: the controller's normalised push at a
    distance ``m`` from the lower edge (dimensionless; positive for ``m < 1/2``)."""
    m = np.asarray(margin, float)
    return np.log((1.0 - m) / m) / (m * (1.0 - m))


def max_period(q: np.ndarray, gamma_inf: np.ndarray, l: np.ndarray, margin: float) -> np.ndarray:
    """Eq. (max_period) of the module docstring: the slowest period [time units] a funnel
    tolerates with the band ``[-1 + m, -m]`` invariant, ``(A,)``; ``inf`` where ``q = 0`` and
    ``l = 0`` (nothing moves ``e``).

    Parameters
    ----------
    q : (A,) ``|g^T d rho/dx|^2`` bound ((robustness unit / time unit)^2 per input unit^2).
    gamma_inf, l : (A,) the funnel's final width (robustness units) and decay (1 / time unit).
    margin : the band's distance ``m`` from the edges, in (0, 1/2).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = q * edge_rate(margin) / (gamma_inf * gamma_inf) + l
        return np.where(rate > 0, (1.0 - 2.0 * margin) / rate, np.inf)


def tracking_decay(q: np.ndarray, gamma_0: np.ndarray, gamma_inf: np.ndarray, margin: float) -> np.ndarray:
    """Eq. (tracking_decay): the largest ``l`` [1 / time unit] whose lower bound the controller
    follows at the margin, ``(A,)`` (``inf`` where the funnel does not narrow)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        need = (1.0 - margin) * gamma_0 * (gamma_0 - gamma_inf)
        return np.where(need > 0, q * edge_rate(margin) / need, np.inf)


def decay_lower_end(t_star: np.ndarray, rho_max: np.ndarray, r: np.ndarray, gamma_0: np.ndarray,
                    gamma_inf: np.ndarray) -> np.ndarray:
    """The lower end of ``l``'s interval (eq. ``funnelpara2``), ``0`` where the funnel need not
    narrow, ``inf`` where no finite ``l`` exists; the formula of ``synthesis.l_interval``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        needs = (rho_max - gamma_0) < r
        ratio = (r + gamma_inf - rho_max) / (gamma_inf - gamma_0)
        l_min = -np.log(ratio) / np.where(t_star > 0, t_star, np.nan)
        return np.where(needs, np.where(np.isfinite(l_min) & (ratio > 0), l_min, np.inf), 0.0)


def sampled_gamma_inf(q: np.ndarray, t_star: np.ndarray, rho_max: np.ndarray, r: np.ndarray,
                      gamma_0: np.ndarray, gamma_inf_hi: np.ndarray, margin: float) -> np.ndarray:
    """The sampled policy's ``gamma_inf`` ``(A,)``: the candidate fraction of ``(0, gamma_inf_hi]``
    that maximises :func:`max_period` with ``l`` at its lower end, preferring the candidates
    whose ``l`` is at most :func:`tracking_decay`. One ``(K, A)`` pass, K = 12 candidates."""
    cand = GAMMA_INF_FRACTIONS[:, None] * gamma_inf_hi[None, :]  # (K, A)
    l = decay_lower_end(t_star, rho_max, r, gamma_0, cand)
    p = max_period(q, cand, l, margin)
    p = np.where(np.isfinite(l), p, -np.inf)  # an infinite l is no funnel
    tracked = np.asarray(l <= tracking_decay(q, gamma_0, cand, margin), bool)  # (K, A)
    score = np.where(np.asarray(tracked.any(axis=0))[None, :] & ~tracked, -np.inf, p)
    best = np.argmax(score, axis=0)
    return cand[best, np.arange(cand.shape[1])]
