"""Funnel synthesis: ``t*, rho_max, r, gamma_0, gamma_inf, l`` per eqs. ``funnelpara1``-``funnelpara2``.

For every agent, in this order, each value's interval is computed from the values
already fixed (Remark ``remark:funneldesign``)::

    t*        in {a} (G[a,b]),  [a, b] (F[a,b]),  [a+c, b+c] (F[a,b] G[c,d])
    rho_max   in (max(0, rho(x0)), rho_opt)                           eq. para:rhomax
    r         in (0, rho_max)
    gamma_0   in (rho_max - rho(x0), inf)           if t* > 0
              (rho_max - rho(x0), rho_max - r]      if t* = 0
    gamma_inf in (0, min(gamma_0, rho_max - r)]
    l         in [0, inf)                                              if rho_max - gamma_0 >= r
              [ -ln((r + gamma_inf - rho_max)/(gamma_inf - gamma_0)) / t*, inf )   otherwise

The paper states ``l`` as the single value at which the funnel's lower bound
``rho_max - gamma(t)`` reaches ``r`` exactly at ``t*``; any larger ``l`` reaches it sooner
and keeps every guarantee, so we report that value as the lower end of ``l``'s interval
(and the default policy picks it). A user value (override) is validated against the
same interval; a value the policy picks lies inside by construction (tested).

The default policy ("wide", DESIGN.md: narrow funnels made the room chain fail) puts
``rho(x0)`` in the middle of the funnel at t = 0 (zero initial effort) with
``gamma_0`` at least ``1.5 (rho_max - r)``, takes ``gamma_inf`` at 0.9 of its upper end and a
modest ``r = 0.3 rho_max``. ``policy: bounded`` (default) narrows that width where the input
at t = 0+ would exceed ``max_initial_input``: a second pass caps the gain ``|eps J|`` at t = 0
(:func:`bounded_gamma_0`, ``gain_cap``; ``policy/initial_inputs.py``).

Relaxation (opt-in, ``options.funnel.relax_rho_max``): when ``rho(x0) >= rho_opt`` the
interval of ``rho_max`` is empty (the paper's own room tasks ``phi_i``, i = 3..N-2:
``rho(x0) = rho_opt = 2``). Then ``rho_max = rho_opt + margin`` and ``r`` is kept below
``rho_opt``; this is outside Theorem ``theorem``'s hypotheses and reported as such.

Layout: one function per line of eqs. ``funnelpara1``-``funnelpara2`` gives that
parameter's interval from the values already fixed (``t_star_interval``,
``rho_max_interval``, ``r_interval``, ``gamma_0_interval``, ``gamma_inf_interval``,
``l_interval``); one step per parameter (``_fix_t_star`` ...) applies the policy, the
user's overrides and the diagnostics. Everything is vectorised over agents.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..diagnostics import Collector, Span
from ..compiler.plan import FG_KIND, G_KIND, TRUE_KIND, AgentTasks, Plan, TaskGroup
from ..language.scenario import FunnelPolicy
from .sampled_funnels import sampled_gamma_inf

PARAMS = ("t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l")
TOL = 1e-12


def format_interval(lo: float, hi: float, lo_closed: bool, hi_closed: bool) -> str:
    """``(lo, hi]`` and the like; a closed interval of one point is ``{lo}`` (t* of ``G[a,b]``)."""
    if lo_closed and hi_closed and lo == hi:
        return f"{{{lo:.6g}}}"
    return f"{'[' if lo_closed else '('}{lo:.6g}, {hi:.6g}{']' if hi_closed else ')'}"


@dataclasses.dataclass(frozen=True, eq=False)
class ParameterInterval:
    """One parameter's interval for every agent: bounds and closedness, arrays of shape ``(A,)``."""

    lo: np.ndarray
    hi: np.ndarray
    lo_closed: np.ndarray
    hi_closed: np.ndarray

    @classmethod
    def of(cls, lo, hi, lo_closed, hi_closed) -> ParameterInterval:
        """Scalars broadcast to the agents' shape (that of the array bound)."""
        shape = np.broadcast_shapes(np.shape(lo), np.shape(hi))
        return cls(*(np.broadcast_to(v, shape) for v in (lo, hi, lo_closed, hi_closed)))

    def contains(self, v: np.ndarray) -> np.ndarray:
        """``(A,)`` bool: ``v`` inside, with a relative tolerance ``TOL`` at the closed ends."""
        scale = TOL * np.maximum(1.0, np.abs(v))
        with np.errstate(invalid="ignore"):
            # lo + 0 * scale: an infinite v (scale inf) compares with NaN, so it is never inside an open end
            ok_lo = np.where(self.lo_closed, v >= self.lo - scale, v > self.lo + 0 * scale)
            ok_hi = np.where(self.hi_closed, v <= self.hi + scale, v < self.hi)
        return ok_lo & ok_hi


@dataclasses.dataclass(frozen=True, eq=False)
class Funnels:
    """Per-agent funnel parameters and their intervals; arrays of shape ``(A,)``.

    ``active[a]`` is False for agents whose task is ``true`` (no funnel, no control).
    """

    active: np.ndarray
    values: dict[str, np.ndarray]
    lo: dict[str, np.ndarray]
    hi: dict[str, np.ndarray]
    lo_closed: dict[str, np.ndarray]
    hi_closed: dict[str, np.ndarray]
    rho0: np.ndarray
    rho_opt: np.ndarray
    relaxed: np.ndarray
    failed: np.ndarray
    #: (A,) the slowest control period each funnel tolerates (``analysis/sampled_funnels.max_period``),
    #: NaN without a funnel; None when not predicted
    max_period: np.ndarray | None = None

    def gamma(self, t: np.ndarray | float) -> np.ndarray:
        """``gamma(t) = (gamma_0 - gamma_inf) exp(-l t) + gamma_inf``: shape ``t.shape + (A,)``."""
        t = np.asarray(t, float)[..., None]
        v = self.values
        return (v["gamma_0"] - v["gamma_inf"]) * np.exp(-v["l"] * t) + v["gamma_inf"]

    def interval_text(self, name: str, a: int) -> str:
        return format_interval(self.lo[name][a], self.hi[name][a], self.lo_closed[name][a], self.hi_closed[name][a])

    def record(self, a: int) -> dict:
        return {name: float(self.values[name][a]) for name in PARAMS}


@dataclasses.dataclass(frozen=True, eq=False)
class OverrideSpans:
    """Where the override of one parameter was written, per agent: ``entry[a]`` indexes
    ``spans`` (the ``funnel:`` entry that set agent ``a``'s value), -1 for no override."""

    entry: np.ndarray  # (A,) int
    spans: tuple[Span, ...]


# ------------------------------------------------------------------------- the paper's intervals
def t_star_interval(kind: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> ParameterInterval:
    """The time ``t*`` by which the funnel's lower bound reaches ``r``, eq. ``funnelpara1``.

    Parameters
    ----------
    kind : (A,) int
        ``G_KIND``, ``F_KIND`` or ``FG_KIND`` (any other kind is treated as ``F``).
    a, b, c : (A,) float
        Outer interval ``[a, b]`` and the inner one's start ``c`` of ``F[a,b] G[c,d]``
        (time units of the scenario).

    Returns
    -------
    ParameterInterval
        ``{a}`` for ``G[a,b]``, ``[a, b]`` for ``F[a,b]``, ``[a+c, b+c]`` for ``F[a,b] G[c,d]``.
    """
    lo = np.where(kind == G_KIND, a, np.where(kind == FG_KIND, a + c, a))
    hi = np.where(kind == G_KIND, a, np.where(kind == FG_KIND, b + c, b))
    return ParameterInterval.of(lo, hi, True, True)


def rho_max_interval(rho0: np.ndarray, rho_opt: np.ndarray, relaxed: np.ndarray) -> ParameterInterval:
    """The funnel's upper bound ``rho_max``, eq. ``para:rhomax``.

    Parameters
    ----------
    rho0, rho_opt : (A,) float
        Smooth robustness of psi at ``x0`` and its supremum ``rho_opt``.
    relaxed : (A,) bool
        Agents under the opt-in relaxation (``rho(x0) = rho_opt``, outside Theorem ``theorem``).

    Returns
    -------
    ParameterInterval
        ``(max(0, rho(x0)), rho_opt)``; ``(rho_opt, inf)`` for relaxed agents.
    """
    floor = np.maximum(0.0, rho0)
    return ParameterInterval.of(np.where(relaxed, rho_opt, floor), np.where(relaxed, np.inf, rho_opt), False, False)


def rho_max_is_empty(rho0: np.ndarray, rho_opt: np.ndarray) -> np.ndarray:
    """``(A,)`` bool: the interval of eq. ``para:rhomax`` is empty, ``max(0, rho(x0)) >= rho_opt``
    (up to a relative ``TOL``)."""
    return np.maximum(0.0, rho0) >= rho_opt - TOL * np.maximum(1, np.abs(rho_opt))


def r_interval(rho_max: np.ndarray, rho_opt: np.ndarray, relaxed: np.ndarray) -> ParameterInterval:
    """The robustness ``r`` the funnel guarantees at ``t*``, eqs. ``funnelpara1``-``funnelpara2``
    (third line).

    Parameters
    ----------
    rho_max, rho_opt : (A,) float
    relaxed : (A,) bool
        Relaxed agents keep ``r`` below ``rho_opt`` (their ``rho_max`` lies above it).

    Returns
    -------
    ParameterInterval
        ``(0, rho_max)``; ``(0, min(rho_max, rho_opt))`` for relaxed agents.
    """
    return ParameterInterval.of(0.0, np.where(relaxed, np.minimum(rho_max, rho_opt), rho_max), False, False)


def gamma_0_interval(rho0: np.ndarray, rho_max: np.ndarray, r: np.ndarray,
                     due_at_zero: np.ndarray) -> ParameterInterval:
    """The funnel's initial width ``gamma_0``, eqs. ``funnelpara1``-``funnelpara2`` (fourth line).

    Parameters
    ----------
    rho0, rho_max, r : (A,) float
    due_at_zero : (A,) bool
        ``t* = 0``: the task must hold from the start.

    Returns
    -------
    ParameterInterval
        ``(rho_max - rho(x0), inf)`` if ``t* > 0``, ``(rho_max - rho(x0), rho_max - r]`` if ``t* = 0``.
    """
    return ParameterInterval.of(rho_max - rho0, np.where(due_at_zero, rho_max - r, np.inf), False, due_at_zero)


def gamma_inf_interval(gamma_0: np.ndarray, rho_max: np.ndarray, r: np.ndarray) -> ParameterInterval:
    """The funnel's final width ``gamma_inf``, eqs. ``funnelpara1``-``funnelpara2`` (fifth line).

    Parameters
    ----------
    gamma_0, rho_max, r : (A,) float

    Returns
    -------
    ParameterInterval
        ``(0, min(gamma_0, rho_max - r)]``.
    """
    return ParameterInterval.of(0.0, np.minimum(gamma_0, rho_max - r), False, True)


def needs_decay(rho_max: np.ndarray, gamma_0: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``(A,)`` bool: ``rho_max - gamma_0 < r``, so the funnel must narrow by ``t*`` (the second
    case of eq. ``funnelpara2``); up to a relative ``TOL``."""
    return (rho_max - gamma_0) < r - TOL * np.maximum(1.0, np.abs(r))


def l_interval(t_star: np.ndarray, rho_max: np.ndarray, r: np.ndarray, gamma_0: np.ndarray,
               gamma_inf: np.ndarray) -> ParameterInterval:
    """The funnel's decay rate ``l`` (1 / time unit), eq. ``funnelpara2``.

    The paper gives the single value at which ``rho_max - gamma(t)`` reaches ``r`` exactly
    at ``t*``; any larger ``l`` reaches it sooner, so that value is the interval's lower end.

    Parameters
    ----------
    t_star, rho_max, r, gamma_0, gamma_inf : (A,) float

    Returns
    -------
    ParameterInterval
        ``[0, inf)`` if ``rho_max - gamma_0 >= r``, else
        ``[-ln((r + gamma_inf - rho_max) / (gamma_inf - gamma_0)) / t*, inf)``; the lower end is
        ``inf`` (an empty interval) where that value is not finite: ``t* = 0``, or
        ``gamma_inf = rho_max - r``.
    """
    needs = needs_decay(rho_max, gamma_0, r)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (r + gamma_inf - rho_max) / (gamma_inf - gamma_0)
        l_min = np.where(needs, -np.log(ratio) / np.where(t_star > 0, t_star, np.nan), 0.0)
    # gamma_inf at (or within rounding of) rho_max - r makes l infinite in exact arithmetic;
    # r + gamma_inf - rho_max then rounds to +-1e-17 instead of 0 and gave a spurious finite l.
    at_cap = gamma_inf >= (rho_max - r) - TOL * np.maximum(1.0, np.abs(rho_max - r))
    l_min = np.where(needs & at_cap, np.inf, l_min)
    return ParameterInterval.of(np.where(np.isfinite(l_min), l_min, np.inf), np.inf, True, False)


# ------------------------------------------------------------------------- the gain at t = 0+
def initial_gain(headroom: np.ndarray, gamma_0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(eps, J)`` of eqs. ``eq:epsilon``-``eq:J`` at t = 0 for ``rho_max - rho(x0) = headroom``.

    With ``nu = headroom / gamma_0`` (the normalised headroom, ``e = -nu``):
    ``eps = ln((1 - nu) / nu)`` and ``J = 1 / (gamma_0 nu (1 - nu)) = 1 / (headroom (1 - nu))``
    (1 / robustness unit). An agent's own term of eq. ``controller`` is ``-g^T d rho/dx J eps``:
    ``nu = 1/2`` gives zero initial effort, ``nu -> 0`` (rho(x0) at the upper bound) an
    input that grows like ``ln(gamma_0 / headroom) / headroom``.

    Parameters
    ----------
    headroom, gamma_0 : (A,) float
        ``rho_max - rho(x0)`` and ``gamma_0`` (robustness units), ``0 < headroom < gamma_0``.
    """
    nu = headroom / gamma_0
    return np.log((1.0 - nu) / nu), 1.0 / (headroom * (1.0 - nu))


def bounded_gamma_0(headroom: np.ndarray, max_gain: np.ndarray) -> np.ndarray:
    """The widest ``gamma_0`` with ``|eps J| <= max_gain`` at t = 0 (the bounded policy).

    ``eps J = f(nu) / headroom`` with ``f(nu) = ln((1 - nu)/nu) / (1 - nu)``, decreasing from
    ``inf`` at ``nu -> 0`` to 0 at ``nu = 1/2``; the answer is ``headroom / nu*`` with
    ``f(nu*) = max_gain headroom``, found by bisection on ``(0, 1/2]`` (60 halvings,
    vectorised over agents), rounded towards ``nu = 1/2`` so the bound holds.

    Parameters
    ----------
    headroom : (A,) float
        ``rho_max - rho(x0) > 0`` (robustness units).
    max_gain : (A,) float
        The cap on ``|eps J|`` (1 / robustness unit); ``inf`` for no cap.

    Returns
    -------
    (A,) float
        ``headroom / nu*`` in ``[2 headroom, inf)``; ``inf`` where ``max_gain`` is not finite.
    """
    target = max_gain * headroom
    lo = np.zeros(np.shape(target))  # f(lo) > target (f(0+) = inf)
    hi = np.full(np.shape(target), 0.5)  # f(1/2) = 0 <= target
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        above = np.log((1.0 - mid) / mid) / (1.0 - mid) > target
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    return np.where(np.isfinite(target), headroom / hi, np.inf)


# ------------------------------------------------------------------------- choosing the values
class _Choices:
    """The values fixed so far (policy default, or the user's override if given), their
    intervals, and the agents that failed; problems go to ``col``, one per task rule."""

    def __init__(self, plan: Plan, tasks: AgentTasks, overrides: dict[str, np.ndarray], override_spans: dict,
                 col: Collector):
        A = plan.layout.n_agents
        self.plan, self.tasks, self.col = plan, tasks, col
        self.overrides, self.override_spans = overrides, override_spans
        self.active = tasks.kind != TRUE_KIND
        self.values = {p: np.full(A, np.nan) for p in PARAMS}
        self.lo = {p: np.full(A, np.nan) for p in PARAMS}
        self.hi = {p: np.full(A, np.nan) for p in PARAMS}
        self.lo_closed = {p: np.zeros(A, bool) for p in PARAMS}
        self.hi_closed = {p: np.zeros(A, bool) for p in PARAMS}
        self.failed = np.zeros(A, bool)

    def choose(self, name: str, interval: ParameterInterval, default: np.ndarray) -> np.ndarray:
        """Fix parameter ``name``: the policy's ``default``, or the user's value, checked against ``interval``."""
        self.lo[name][:], self.hi[name][:] = interval.lo, interval.hi
        self.lo_closed[name][:], self.hi_closed[name][:] = interval.lo_closed, interval.hi_closed
        ov = self.overrides.get(name)
        chosen = default.copy()
        if ov is not None:
            given = ~np.isnan(ov) & self.active
            chosen[given] = ov[given]
            iv = interval  # short, for the message below
            self.reject("override-out-of-interval", given & ~iv.contains(ov),
                        lambda i: f"override {name} = {ov[i]:.6g} for agent {_id(self.plan, i)} lies outside its "
                                  f"interval {format_interval(iv.lo[i], iv.hi[i], iv.lo_closed[i], iv.hi_closed[i])}",
                        "values must satisfy eqs. funnelpara1-funnelpara2; remove the override to let the policy "
                        "choose", self.override_spans.get(name))
        self.values[name][:] = chosen
        return chosen

    def reject(self, code: str, mask: np.ndarray, message, hint, span=None) -> None:
        """Mark the agents in ``mask`` failed, with one diagnostic per task rule they belong to."""
        _report(self.col, self.plan, code, mask, self.tasks.group, message, hint, span)
        self.failed |= mask

    def funnels(self, rho0: np.ndarray, rho_opt: np.ndarray, relaxed: np.ndarray) -> Funnels:
        for p in PARAMS:
            self.values[p][~self.active] = np.nan
        return Funnels(self.active, self.values, self.lo, self.hi, self.lo_closed, self.hi_closed, rho0, rho_opt,
                       relaxed, self.failed & self.active)


def synthesise(plan: Plan, rho0: np.ndarray, rho_opt: np.ndarray, overrides: dict[str, np.ndarray],
               override_spans: dict, col: Collector, gain_cap: np.ndarray | None = None,
               authority: np.ndarray | None = None) -> Funnels:
    """Pick every agent's funnel; problems are added to ``col`` (one diagnostic per task rule).

    ``gain_cap`` ``(A,)``: the largest ``|eps J|`` at t = 0 per agent (``inf``: none), the
    bounded policy's second pass (:func:`stlagc_cli.policy.initial_inputs.bounded_funnels`).
    ``authority`` ``(A,)``: the bound ``q`` on ``|g^T d rho/dx|^2`` at x0, NaN for an agent whose
    controller is continuous; given, the sampled agents get the sampled policy's ``t*`` and
    ``gamma_inf`` (``analysis/sampled_funnels.py``)."""
    # Agents with a `true` task carry inf bounds (inf - inf = nan): masked out below, and
    # not worth a RuntimeWarning on the user's terminal.
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        ch = _Choices(plan, plan.agent_tasks(), overrides, override_spans, col)
        policy: FunnelPolicy = plan.options.funnel
        sampled = np.zeros(plan.layout.n_agents, bool) if authority is None else ~np.isnan(authority)
        t_star = _fix_t_star(ch, policy, sampled)
        rho_max, relaxed = _fix_rho_max(ch, policy, rho0, rho_opt)
        due_at_zero = ch.active & (t_star <= 0)
        r = _fix_r(ch, policy, rho0, rho_opt, rho_max, relaxed, due_at_zero)
        gamma_0 = _fix_gamma_0(ch, policy, rho0, rho_max, r, due_at_zero, gain_cap)
        # the policy: the fraction policy.gamma_inf of its upper end
        gamma_inf_iv = gamma_inf_interval(gamma_0, rho_max, r)
        gamma_inf_default = policy.gamma_inf * gamma_inf_iv.hi
        if sampled.any():  # the largest slowest period inside the interval (sampled_funnels.py)
            assert authority is not None  # sampled agents are those with a finite authority
            gamma_inf_default = np.where(sampled, sampled_gamma_inf(
                np.where(sampled, authority, 0.0), t_star, rho_max, r, gamma_0, gamma_inf_iv.hi,
                policy.sampled_margin), gamma_inf_default)
        gamma_inf = ch.choose("gamma_inf", gamma_inf_iv, gamma_inf_default)
        _fix_l(ch, t_star, rho_max, r, gamma_0, gamma_inf)
        return ch.funnels(rho0, rho_opt, relaxed)


def _fix_t_star(ch: _Choices, policy: FunnelPolicy, sampled: np.ndarray) -> np.ndarray:
    """The policy's ``t*`` is the fraction ``policy.t_star`` of the way through its interval;
    its end for a ``sampled`` agent (the slowest funnel, the smallest ``l``)."""
    iv = t_star_interval(ch.tasks.kind, ch.tasks.a, ch.tasks.b, ch.tasks.c)
    return ch.choose("t_star", iv, np.where(sampled, iv.hi, iv.lo + policy.t_star * (iv.hi - iv.lo)))


def _fix_rho_max(ch: _Choices, policy: FunnelPolicy, rho0: np.ndarray, rho_opt: np.ndarray):
    """``rho_max`` (and which agents are relaxed); agents with an empty interval fail."""
    plan, active = ch.plan, ch.active
    unsat = active & ~(rho_opt > 0)  # Assumption assmprho2 (i), reported by the conditions
    empty = active & ~unsat & rho_max_is_empty(rho0, rho_opt)
    relax = policy.relax_rho_max
    relaxed = empty & (relax is not None) & (rho0 >= rho_opt - 1e-6 * np.maximum(1, np.abs(rho_opt)))
    floor = np.maximum(0.0, rho0)
    default = np.where(np.isfinite(rho_opt), floor + policy.rho_max * (rho_opt - floor),
                       np.where(floor > 0, 2 * floor, 1.0))
    if relax is not None:
        default = np.where(relaxed, rho_opt + relax, default)
    rho_max = ch.choose("rho_max", rho_max_interval(rho0, rho_opt, relaxed), default)
    ch.reject("empty-funnel-interval", empty & ~relaxed,
              lambda i: f"agent {_id(plan, i)}: rho_max must lie in (max(0, rho(x0)), rho_opt) = "
                        f"({floor[i]:.6g}, {rho_opt[i]:.6g}), which is empty: rho(x0) = {rho0[i]:.6g} "
                        f"{'equals' if abs(rho0[i] - rho_opt[i]) < 1e-6 else 'is not below'} rho_opt = "
                        f"{rho_opt[i]:.6g} (eq. para:rhomax)",
              "the task is already optimally satisfied at t = 0, so no funnel of Remark remark:funneldesign exists; "
              "opt into the documented relaxation with options.funnel.relax_rho_max: 0.05 (reported as outside "
              "Theorem theorem)")
    ch.failed |= unsat
    return rho_max, relaxed


def _fix_r(ch: _Choices, policy: FunnelPolicy, rho0, rho_opt, rho_max, relaxed, due_at_zero) -> np.ndarray:
    """The policy's ``r`` is ``policy.r`` times its upper end (times ``rho(x0)`` if that is lower
    and the task is due at t = 0, so that ``gamma_0``'s interval is not empty)."""
    iv = r_interval(rho_max, rho_opt, relaxed)
    default = np.where(due_at_zero, policy.r * np.minimum(iv.hi, np.maximum(rho0, 0.0)), policy.r * iv.hi)
    r = ch.choose("r", iv, default)
    plan = ch.plan
    ch.reject("empty-funnel-interval", due_at_zero & ~ch.failed & (rho0 <= 0),
              lambda i: f"agent {_id(plan, i)}: its task must hold from t = 0 (t* = 0) but rho(x0) = {rho0[i]:.6g} "
                        "<= 0, so gamma_0 in (rho_max - rho(x0), rho_max - r] is empty",
              lambda i: _due_at_zero_hint(ch.tasks.kind[i], ch.tasks.a[i], ch.tasks.b[i], ch.tasks.c[i]))
    return r


def _fix_gamma_0(ch: _Choices, policy: FunnelPolicy, rho0, rho_max, r, due_at_zero, gain_cap=None) -> np.ndarray:
    """The policy's ``gamma_0`` puts ``rho(x0)`` mid-funnel (zero initial effort), at least
    ``policy.gamma_0_min_width (rho_max - r)`` wide; ``rho_max - r`` if the task is due at t = 0.
    ``gain_cap`` ``(A,)`` (the bounded policy) caps it by :func:`bounded_gamma_0`."""
    iv = gamma_0_interval(rho0, rho_max, r, due_at_zero)
    default = np.where(due_at_zero, rho_max - r,
                       np.maximum(2.0 * (rho_max - rho0), policy.gamma_0_min_width * (rho_max - r)))
    if gain_cap is not None:  # the bounded policy's second pass (policy/initial_inputs.py)
        # headroom / nu with nu in (0, 1/2]: at least 2 headroom, inside (headroom, ...) whatever the cap
        default = np.minimum(default, bounded_gamma_0(rho_max - rho0, gain_cap))
    gamma_0 = ch.choose("gamma_0", iv, default)
    plan = ch.plan
    ch.reject("empty-funnel-interval", due_at_zero & ~ch.failed & (r >= rho0),
              lambda i: f"agent {_id(plan, i)}: gamma_0 in (rho_max - rho(x0), rho_max - r] = "
                        f"({iv.lo[i]:.6g}, {iv.hi[i]:.6g}] is empty because r = {r[i]:.6g} >= rho(x0) = "
                        f"{rho0[i]:.6g}",
              "choose r below rho(x0) for a task that must hold from t = 0")
    return gamma_0


def _fix_l(ch: _Choices, t_star, rho_max, r, gamma_0, gamma_inf) -> np.ndarray:
    """The policy's ``l`` is the paper's (the lower end) where the funnel must narrow, else
    ``1 / horizon`` (at most 1); an infinite lower end fails."""
    iv = l_interval(t_star, rho_max, r, gamma_0, gamma_inf)
    needs = needs_decay(rho_max, gamma_0, r)
    tasks, plan = ch.tasks, ch.plan
    horizon = np.where(tasks.kind == FG_KIND, tasks.b + tasks.d, tasks.b)
    default = np.where(needs, iv.lo, 1.0 / np.maximum(horizon, 1.0))
    ch.reject("empty-funnel-interval", ch.active & needs & ~np.isfinite(iv.lo) & ~ch.failed,
              lambda i: f"agent {_id(plan, i)}: gamma_inf = {gamma_inf[i]:.6g} equals rho_max - r = "
                        f"{rho_max[i] - r[i]:.6g}, so the decay rate l of eq. funnelpara2 is infinite",
              "take gamma_inf strictly below rho_max - r")
    return ch.choose("l", iv, np.where(np.isfinite(default), default, 0.0))


def _due_at_zero_hint(kind: int, a: float, b: float, c: float) -> str:
    """How to give a task that must hold at t = 0 (t* = 0, rho(x0) <= 0) time, by its kind."""
    start = "start the agent inside its target set (rho(x0) > 0), or "
    if kind == G_KIND:  # t* = a
        return start + "delay the task: G[a,b] with a > 0"
    if kind == FG_KIND:  # t* in [a + c, b + c]
        if b + c > 0:
            return start + (f"let t* move off 0: it may lie in [{a + c:.6g}, {b + c:.6g}] (remove the t_star "
                            "override, or raise options.funnel.t_star above 0)")
        return start + "delay the task: F[a,b] G[c,d] with b + c > 0"
    if b > 0:  # F: t* in [a, b]
        return start + (f"let t* move off 0: it may lie in [{a:.6g}, {b:.6g}] (remove the t_star override, "
                        "or raise options.funnel.t_star above 0)")
    return start + "give the task time: F[a,b] with b > 0"


def _id(plan: Plan, a: int) -> int:
    return int(plan.layout.agent_ids()[a]) if plan.layout.n_agents < 10**7 else a


def _report(col: Collector, plan: Plan, code: str, mask: np.ndarray, group_of: np.ndarray, message, hint,
            span: Span | OverrideSpans | None = None) -> None:
    """One diagnostic per task rule (and per override entry, for an override's problem): the
    first offending agent, and how many share the problem. ``hint`` is a text or a function
    of the first offending agent's index."""
    if not mask.any():
        return
    for k in np.unique(group_of[mask]):
        in_rule = mask & (group_of == k)
        group: TaskGroup = plan.tasks[k]
        # An override's problem is reported at each override entry that caused it.
        if isinstance(span, OverrideSpans):
            places = [(in_rule & (span.entry == e), span.spans[e] if e >= 0 else group.span)
                      for e in np.unique(span.entry[in_rule])]
        else:
            places = [(in_rule, span or group.span)]
        for in_place, where in places:
            members = np.flatnonzero(in_place)
            first = int(members[0])
            extra = f" ({len(members)} of {group.size} agents of this task rule)" if len(members) > 1 else ""
            col.error(code, message(first) + extra, where, hint=hint(first) if callable(hint) else hint)
