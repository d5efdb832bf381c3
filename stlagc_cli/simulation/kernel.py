"""The closed loop's numpy path on plain data: controller, vector field, funnel exit.

Everything here reads only numpy and the records :class:`GroupFunnel` (a task group with
an active funnel: its robustness functions and funnel parameters) and :class:`FamilyBlock`
(a block of agents with the same dynamics: its slices of ``x`` and ``u`` and its model's
``f``, ``g``). :class:`~stlagc_cli.simulation.controller.ClosedLoop` builds those records
from a plan and calls these functions; ``stlagc compile --emit`` copies the very source of
this module's functions and classes into the standalone program and builds the same
records from baked-in data (:data:`COPIED`), so the library and the emitted program run
one text. Nothing here may import from the package.

Shapes: ``x`` is one state ``(n,)`` or a batch ``(B, n)`` (the coloured Jacobian's perturbed
states); element by element the arithmetic is the same either way.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

#: Modulated errors are kept this far inside (-1, 0) when evaluating eps and J, so the
#: vector field stays finite while the funnel-exit event locates the crossing.
EDGE = 1e-9


@dataclasses.dataclass(frozen=True, eq=False)
class GroupFunnel:
    """One task group with an active funnel (eq. ``goalineq``).

    ``rho(x)`` is the smooth robustness of the ``M`` members, shape ``x.shape[:-1] + (M,)``;
    ``rho_grad(x)`` returns ``(rho, grads)``, one ``d rho / d leaf`` per leaf slot, of the
    shape of ``cols[slot]`` (batch axis in front). ``distinct[slot]``: no column twice in the
    slot, so the scatter is one fancy-indexed add. Funnel parameters are ``(M,)`` arrays.
    """

    index: int
    agents: np.ndarray  # (M,) global agent indices
    cols: tuple[np.ndarray, ...]  # per leaf slot, (M,) or (M, k) state columns
    distinct: tuple[bool, ...]  # per leaf slot
    rho: Callable[[np.ndarray], np.ndarray]  # x -> rho
    rho_grad: Callable[[np.ndarray], tuple[np.ndarray, Sequence[np.ndarray]]]  # x -> (rho, grads)
    rho_max: np.ndarray
    gamma_0: np.ndarray
    gamma_inf: np.ndarray
    l: np.ndarray
    active: np.ndarray  # (M,) bool

    def gamma(self, t):
        """``gamma(t) = (gamma_0 - gamma_inf) exp(-l t) + gamma_inf``, ``(M,)``."""
        return (self.gamma_0 - self.gamma_inf) * np.exp(-self.l * t) + self.gamma_inf


@dataclasses.dataclass(frozen=True, eq=False)
class FamilyBlock:
    """A block of agents with the same dynamics: ``x[x_offset : x_offset + count*n_state]``,
    ``u[u_offset : u_offset + count*n_input]``. ``f(X)`` ``(M, n)``, ``g(X)`` ``(M, n, k)`` and
    ``input_margin(X)`` ``(M,)`` (the signed measure of ``g``) take a block ``X`` ``(M, n)``,
    and a batch ``(B, M, n)`` when ``batched``. ``singular_where`` says where ``g g^T`` is singular."""

    x_offset: int
    count: int
    n_state: int
    u_offset: int
    n_input: int
    agent_offset: int
    f: Callable[[np.ndarray], np.ndarray]  # X -> array
    g: Callable[[np.ndarray], np.ndarray]
    input_margin: Callable[[np.ndarray], np.ndarray]
    batched: bool
    singular_where: str

    def states(self, v):
        """This family's block of a state (batch): ``(..., M, n_state)``."""
        end = self.x_offset + self.count * self.n_state
        return v[..., self.x_offset:end].reshape(v.shape[:-1] + (self.count, self.n_state))

    def per_block(self, model_fn, X):
        """``model_fn`` (``f`` or ``g``) of a block ``(M, n)`` or a batch ``(B, M, n)``; a
        model that is not ``batched`` takes one block at a time."""
        if X.ndim == 2 or self.batched:
            return model_fn(X)
        return np.stack([model_fn(Xb) for Xb in X])


def scatter_add(acc, cols, w):
    """``acc[..., cols] += w`` with repeated columns summed (bincount: in input order)."""
    n = acc.shape[-1]
    if acc.ndim == 1:
        acc += np.bincount(cols.ravel(), weights=w.ravel(), minlength=n)
        return
    B = acc.shape[0]
    bins = (np.arange(B)[:, None] * n + cols.reshape(1, -1)).ravel()
    acc += np.bincount(bins, weights=w.reshape(B, -1).ravel(), minlength=B * n).reshape(B, n)


def transpose_apply(G, v):
    """``g^T v`` per member: ``(..., M, n, k)``, ``(..., M, n)`` -> ``(..., M, k)``.

    Summed over ``n`` left to right, so that the float path (:mod:`stlagc_cli.simulation.float_loop`)
    can add in exactly this order (``np.einsum`` picks its own)."""
    acc = G[..., 0, :] * v[..., 0, None]
    for i in range(1, G.shape[-2]):
        acc = acc + G[..., i, :] * v[..., i, None]
    return acc


def apply(G, U):
    """``g u`` per member: ``(..., M, n, k)``, ``(..., M, k)`` -> ``(..., M, n)``, summed over
    ``k`` left to right (zero when the family has no input)."""
    if G.shape[-1] == 0:
        return np.zeros(G.shape[:-1])
    acc = G[..., :, 0] * U[..., 0, None]
    for j in range(1, G.shape[-1]):
        acc = acc + G[..., :, j] * U[..., j, None]
    return acc


def modulated_errors(groups, x, t):
    """``e_j = (rho_j - rho_max_j) / gamma_j(t)`` for every active task, group by group
    (the funnel is ``-1 < e_j < 0``; inactive members read -1/2)."""
    return [np.where(gf.active, (gf.rho(x) - gf.rho_max) / gf.gamma(t), -0.5) for gf in groups]


def add_group_gradient(acc, gf, x, t):
    """``acc += J_j eps_j d rho_j / d x`` for the members of one group (``acc`` of the shape of ``x``)."""
    rho, grads = gf.rho_grad(x)
    gamma = gf.gamma(t)
    e = np.clip((rho - gf.rho_max) / gamma, -1.0 + EDGE, -EDGE)
    eps = np.log(-(e + 1.0) / e)  # eq. eq:epsilon
    J = -1.0 / (gamma * e * (1.0 + e))  # eq. eq:J
    coef = np.where(gf.active, J * eps, 0.0)
    for cols, g, once in zip(gf.cols, grads, gf.distinct):
        w = coef * g if cols.ndim == 1 else coef[..., None] * g
        if once:  # no column twice in the slot: the same sums as bincount, one call
            acc[..., cols] += w
        else:
            scatter_add(acc, cols, w)


def weighted_gradient(groups, x, t):
    """``sum_j J_j eps_j d rho_j / d x`` (eqs. ``eq:epsilon``, ``eq:J``), of the shape of ``x``."""
    acc = np.zeros(x.shape)
    for gf in groups:
        add_group_gradient(acc, gf, x, t)
    return acc


@dataclasses.dataclass(frozen=True, eq=False)
class InputLimits:
    """The families' input limits over the whole input vector (``inputs:`` entries).

    ``lower``, ``upper`` ``(m,)`` (``-inf``/``inf``: unbounded), ``width`` ``(m,)`` the blend of
    :func:`soft_clip` (0: the hard clip); ``norms``: per family with a norm bound,
    ``(u_offset, count, n_input, bound, width)``; ``clip``: the global
    ``options.simulation.saturation`` ``(lo, hi)`` (hard, applied first) or None.
    """

    lower: np.ndarray
    upper: np.ndarray
    width: np.ndarray
    norms: tuple[tuple[int, int, int, float, float], ...]
    clip: tuple[float, float] | None = None


def soft_clip(u, lower, upper, width):
    """A C^1 saturation of ``u`` to ``[lower, upper]``, elementwise.

    The identity on ``[lower + w, upper - w]``, the bound beyond ``upper + w`` (``lower - w``),
    and between them the quadratic ``u - (u - upper + w)^2 / (4 w)`` that meets both with
    matching slope; so ``|soft_clip - clip| <= w / 4`` everywhere, attained at the bounds, and
    ``soft_clip(u) >= upper - w/4`` exactly when ``u >= upper``. ``w = 0`` is the hard clip;
    ``w`` must not exceed half the range. Keeps the right-hand side smooth for BDF (a hard
    clip is a kink: rooms N = 1000 took 2236 steps instead of 241, BENCHMARKS.md).
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # the branches np.where drops
        z = u - (upper - width)
        up = np.where(z <= 0, u, np.where(z >= 2 * width, upper, u - z * z / (4 * width)))
        z = (lower + width) - up
        return np.where(z <= 0, up, np.where(z >= 2 * width, lower, up + z * z / (4 * width)))


def limit_inputs(u, limits):
    """``u`` ``(m,)`` (``(B, m)``) saturated by ``limits`` (:class:`InputLimits`): the global
    clip, the components' :func:`soft_clip`, then each norm bound as a soft clip of ``|u_i|``."""
    if limits.clip is not None:
        u = np.clip(u, limits.clip[0], limits.clip[1])
    u = soft_clip(u, limits.lower, limits.upper, limits.width)
    for off, count, k, bound, width in limits.norms:
        block = u[..., off:off + count * k].reshape(u.shape[:-1] + (count, k))
        r = np.sqrt(np.sum(block * block, axis=-1))
        s = soft_clip(r, -np.inf, bound, width)
        scale = np.where(r > 0, s / np.where(r > 0, r, 1.0), 1.0)
        u[..., off:off + count * k] = (block * scale[..., None]).reshape(u.shape[:-1] + (-1,))
    return u


def family_inputs(families, x, grad, n_input, saturation, G=None):
    """``u_i = -g_i(x_i)^T grad_i`` (eq. ``controller``), ``(m,)`` (``(B, m)``), laid out family
    by family, member by member; ``G`` (per family ``g`` of the block) when already at hand;
    ``saturation`` ``(lo, hi)`` clips ``u`` (outside Theorem ``theorem``), an
    :class:`InputLimits` saturates it (:func:`limit_inputs`), or is None."""
    u = np.empty(x.shape[:-1] + (n_input,))
    for k, fam in enumerate(families):
        Gk = fam.per_block(fam.g, fam.states(x)) if G is None else G[k]
        uk = -transpose_apply(Gk, fam.states(grad))
        u[..., fam.u_offset:fam.u_offset + fam.count * fam.n_input] = uk.reshape(x.shape[:-1] + (-1,))
    if isinstance(saturation, InputLimits):
        u = limit_inputs(u, saturation)
    elif saturation is not None:
        np.clip(u, saturation[0], saturation[1], out=u)
    return u


def drift(families, coupling, x):
    """``(f(x) + h(x), G)``: the drift of eq. ``eqn:subsys`` and every family's ``g(x)``."""
    G = []
    xdot = coupling(x)
    for fam in families:
        X = fam.states(x)
        G.append(fam.per_block(fam.g, X))
        f = fam.per_block(fam.f, X)
        xdot[..., fam.x_offset:fam.x_offset + fam.count * fam.n_state] += f.reshape(x.shape[:-1] + (-1,))
    return xdot, G


def add_input(families, xdot, G, u, x):
    """``xdot + g(x) u``, family by family (``G`` from :func:`drift`)."""
    for k, fam in enumerate(families):
        U = u[..., fam.u_offset:fam.u_offset + fam.count * fam.n_input].reshape(x.shape[:-1] + (fam.count, fam.n_input))
        gu = apply(G[k], U)
        xdot[..., fam.x_offset:fam.x_offset + fam.count * fam.n_state] += gu.reshape(x.shape[:-1] + (-1,))
    return xdot


def vector_field(families, groups, coupling, n_input, saturation, t, x):
    """``x_dot = f(x) + g(x) u(x, t) + h(x)`` (eq. ``eqn:subsys``) with ``u`` of eq. ``controller``."""
    xdot, G = drift(families, coupling, x)
    u = family_inputs(families, x, weighted_gradient(groups, x, t), n_input, saturation, G)
    return add_input(families, xdot, G, u, x)


def input_measures(families, x):
    """Per family, the model's signed measure of ``g`` (``(M,)``): zero, or a change of sign,
    where ``g g^T`` loses rank (Assumption ``assmp:lipschitz``)."""
    return [fam.input_margin(fam.states(x)) for fam in families]


def funnel_margin(groups, t, x):
    """Smallest normalised distance ``min(e + 1, -e)`` of any agent to its funnel bounds."""
    worst = np.inf
    for e in modulated_errors(groups, x, t):
        if e.size:
            worst = min(worst, float(np.min(np.minimum(e + 1.0, -e))))
    return worst


def sampled_margin(groups, t, X):
    """The run's funnel margin in robustness units, the verdict's ``min_funnel_margin``:
    ``min over samples and active agents of min(rho - (rho_max - gamma(t)), rho_max - rho)``
    on the smooth robustness (``t`` (K,), ``X`` (K, n)); ``inf`` without a funnel or a sample.
    :func:`funnel_margin` is the integrator's normalised stop test, not this."""
    worst = np.inf
    for gf in groups:
        if not len(t):
            break
        rho = gf.rho(X)
        lower = gf.rho_max - gf.gamma(np.asarray(t, float)[:, None])
        m = np.minimum(rho - lower, gf.rho_max - rho)[:, gf.active]
        if m.size:
            worst = min(worst, float(m.min()))
    return worst


def stop_margin(measures, margin_of_funnels, x0, funnel_exits_stop=True):
    """The function whose first zero ends the run: the funnel margin (eq. ``goalineq``,
    ``margin_of_funnels(t, x)``; only when ``funnel_exits_stop``), and for models whose ``g``
    can degenerate, ``g``'s signed measure (``measures(x)``) relative to its value at ``x0``.
    The continuous closed loop cannot cross a state where ``g g^T`` is singular (e.g. a room
    at the heater temperature), but an implicit step can jump over it.

    With ``funnel_exits_stop`` false (``on_funnel_exit: continue``) a funnel exit does not
    stop the run: the controller holds the normalised error ``e`` at ``-1 + EDGE`` or
    ``-EDGE`` (:func:`weighted_gradient`), outside Theorem ``theorem``, and only a singular
    ``g`` stops it (``inf``: nothing does)."""
    ref = [np.where(m0 != 0, m0, 1.0) for m0 in measures(x0)]
    watched = [k for k, r in enumerate(ref) if np.isfinite(r).any()]
    if not watched:
        return margin_of_funnels if funnel_exits_stop else (lambda t, x: np.inf)

    def margin(t, x):
        m = measures(x)
        worst = min(float(np.min(m[k] / ref[k])) for k in watched if m[k].size)
        return min(margin_of_funnels(t, x), worst) if funnel_exits_stop else worst

    return margin


def leavers(groups, agent_ids, t, x):
    """Ids of the agents at (or past) their funnel bounds: the smallest margin over all
    task rules, and every agent within 1e-9 of it (at most 10)."""
    margins = [np.minimum(e + 1.0, -e) for e in modulated_errors(groups, x, t)]
    if not any(m.size for m in margins):
        return []
    worst = max(min(float(m.min()) for m in margins if m.size), 0.0)
    out: list[int] = []
    for gf, m in zip(groups, margins):
        out.extend(int(agent_ids[gf.agents[k]]) for k in np.flatnonzero(m <= worst + 1e-9))
    return sorted(out)[:10]


def singular(families, agent_ids, x0, x, tol=1e-9):
    """``(agent id, where)`` of the agents whose ``g`` measure has reached ``tol`` of its value
    at ``x0`` (or changed sign) (at most 10)."""
    out: list[tuple[int, str]] = []
    for fam, m0, m in zip(families, input_measures(families, x0), input_measures(families, x)):
        with np.errstate(invalid="ignore"):
            bad = np.flatnonzero(np.isfinite(m0) & (m * np.sign(m0) <= tol * np.abs(m0)))
        out.extend((int(agent_ids[fam.agent_offset + k]), fam.singular_where) for k in bad[:10])
    return out[:10]


def initial_events(margin_of_funnels, x0):
    """The events known before the run: an initial state outside a funnel."""
    if margin_of_funnels(0.0, x0) <= 0:
        return ["the initial state is outside a funnel: the synthesis did not hold"]
    return []


def run_outcome(solver, stop, events, families, groups, agent_ids, x0, steps=0):
    """``(success, message, left)`` of a run that ended with ``solver`` and ``stop``
    (``(t_exit, x_exit)`` or None); appends the run's events to ``events``; ``left`` holds
    ``(agent id, t_exit)`` of the agents that left their funnels."""
    success = solver.status == "finished" and stop is None
    message = "the integration reached the horizon" if success else (solver.status if stop is None else "")
    if solver.status == "failed":
        message = f"the solver failed at t = {solver.t:.6g}"
        events.append(message)
    if solver.status == "step budget":  # a crawling run (along a funnel edge, say): stop, do not take minutes
        message = (f"stopped at t = {solver.t:.6g} after {steps:,} solver steps (simulation.max_steps): the run "
                   "crawls; the tasks whose windows it did not reach are unverified")
        events.append(message)
    left = []
    if stop is not None:
        te, xe = stop
        stuck = singular(families, agent_ids, x0, xe)
        who = leavers(groups, agent_ids, te, xe) if not stuck else []
        left = [(a, te) for a in who]
        # A funnel exit next to a singular g has that cause (the input grows without bound there).
        near = dict(singular(families, agent_ids, x0, xe, tol=1e-3)) if who else {}
        for agent_id in who:
            cause = (f", next to a state where g g^T is singular (for this model: {near[agent_id]}): Assumption "
                     "assmp:lipschitz fails there and the controller loses its authority" if agent_id in near else "")
            events.append(f"agent {agent_id} left its funnel at t = {te:.6g}{cause}")
        for agent_id, where in stuck:
            events.append(f"agent {agent_id}: g g^T became singular at t = {te:.6g} ({where}); Assumption "
                          "assmp:lipschitz fails there and the controller loses its authority")
        message = f"stopped at t = {te:.6g}: " + "; ".join(events)
    return success, message, left


def input_samples(inputs, t, X, n_input, rows=1):
    """``u`` at every sample, ``(K, m)``: ``inputs(x, t)`` on ``rows`` samples at a time (one
    ``(K, m)`` array). With ``rows > 1`` ``inputs`` takes a batch ``(B, n)`` at times ``(B, 1)``;
    element by element the arithmetic is that of one row (the emitted program, whose
    controller is specialised to one state, passes 1)."""
    U = np.empty((len(t), n_input))
    if rows > 1:
        t = np.asarray(t, dtype=float)
        for k in range(0, len(t), rows):
            U[k:k + rows] = inputs(X[k:k + rows], t[k:k + rows, None])
        return U
    for k in range(len(t)):
        U[k] = inputs(X[k], t[k])
    return U


#: What ``stlagc compile --emit`` copies into the standalone program, in this order
#: (``EDGE`` is written as its value).
COPIED = (GroupFunnel, FamilyBlock, InputLimits, soft_clip, limit_inputs, scatter_add, transpose_apply, apply,
          modulated_errors, add_group_gradient, weighted_gradient, family_inputs, drift, add_input, vector_field,
          input_measures, funnel_margin, sampled_margin, stop_margin, leavers, singular, initial_events, run_outcome,
          input_samples)
