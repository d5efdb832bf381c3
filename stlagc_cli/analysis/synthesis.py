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
modest ``r = 0.3 rho_max``.

Relaxation (opt-in, ``options.funnel.relax_rho_max``): when ``rho(x0) >= rho_opt`` the
interval of ``rho_max`` is empty (the paper's own room tasks ``phi_i``, i = 3..N-2:
``rho(x0) = rho_opt = 2``). Then ``rho_max = rho_opt + margin`` and ``r`` is kept below
``rho_opt``; this is outside Theorem ``theorem``'s hypotheses and reported as such.

Everything is vectorised over agents.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..diagnostics import Collector, Span
from ..compiler.plan import FG_KIND, G_KIND, TRUE_KIND, Plan, TaskGroup
from ..language.scenario import FunnelPolicy

PARAMS = ("t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l")
TOL = 1e-12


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

    def gamma(self, t: np.ndarray | float) -> np.ndarray:
        """``gamma(t) = (gamma_0 - gamma_inf) exp(-l t) + gamma_inf``: shape ``t.shape + (A,)``."""
        t = np.asarray(t, float)[..., None]
        v = self.values
        return (v["gamma_0"] - v["gamma_inf"]) * np.exp(-v["l"] * t) + v["gamma_inf"]

    def gamma_dot(self, t: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t, float)[..., None]
        v = self.values
        return -v["l"] * (v["gamma_0"] - v["gamma_inf"]) * np.exp(-v["l"] * t)

    def interval_text(self, name: str, a: int) -> str:
        lo, hi = self.lo[name][a], self.hi[name][a]
        left = "[" if self.lo_closed[name][a] else "("
        right = "]" if self.hi_closed[name][a] else ")"
        if name == "t_star" and lo == hi:
            return f"{{{lo:.6g}}}"
        return f"{left}{lo:.6g}, {hi:.6g}{right}"

    def record(self, a: int) -> dict:
        return {name: float(self.values[name][a]) for name in PARAMS}


@dataclasses.dataclass(frozen=True, eq=False)
class OverrideSpans:
    """Where the override of one parameter was written, per agent: ``entry[a]`` indexes
    ``spans`` (the ``funnel:`` entry that set agent ``a``'s value), -1 for no override."""

    entry: np.ndarray  # (A,) int
    spans: tuple[Span, ...]


def _inside(v, lo, hi, lo_closed, hi_closed) -> np.ndarray:
    scale = TOL * np.maximum(1.0, np.abs(v))
    ok_lo = np.where(lo_closed, v >= lo - scale, v > lo + 0 * scale)
    ok_hi = np.where(hi_closed, v <= hi + scale, v < hi)
    return ok_lo & ok_hi


def synthesise(plan: Plan, rho0: np.ndarray, rho_opt: np.ndarray, overrides: dict[str, np.ndarray],
               override_spans: dict, col: Collector) -> Funnels:
    """Pick every agent's funnel; problems are added to ``col`` (one diagnostic per task rule)."""
    # Agents with a `true` task carry inf bounds (inf - inf = nan): masked out below, and
    # not worth a RuntimeWarning on the user's terminal.
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return _synthesise(plan, rho0, rho_opt, overrides, override_spans, col)


def _synthesise(plan: Plan, rho0: np.ndarray, rho_opt: np.ndarray, overrides: dict[str, np.ndarray],
                override_spans: dict, col: Collector) -> Funnels:
    A = plan.layout.n_agents
    policy: FunnelPolicy = plan.options.funnel
    kind = np.full(A, TRUE_KIND)
    a = np.zeros(A)
    b = np.zeros(A)
    c = np.zeros(A)
    d = np.zeros(A)
    group_of = np.full(A, -1)
    for k, t in enumerate(plan.tasks):
        kind[t.agents], a[t.agents], b[t.agents], c[t.agents], d[t.agents] = t.kind, t.a, t.b, t.c, t.d
        group_of[t.agents] = k
    active = kind != TRUE_KIND
    nan = lambda: np.full(A, np.nan)  # noqa: E731
    val = {p: nan() for p in PARAMS}
    lo = {p: nan() for p in PARAMS}
    hi = {p: nan() for p in PARAMS}
    loc = {p: np.zeros(A, bool) for p in PARAMS}
    hic = {p: np.zeros(A, bool) for p in PARAMS}
    failed = np.zeros(A, bool)

    def choose(name, default, lo_v, hi_v, lo_c, hi_c):
        # Bounds may be given as scalars; broadcast so that per-agent messages can index them.
        lo_v, hi_v = np.broadcast_to(lo_v, (A,)), np.broadcast_to(hi_v, (A,))
        lo_c, hi_c = np.broadcast_to(lo_c, (A,)), np.broadcast_to(hi_c, (A,))
        lo[name][:], hi[name][:], loc[name][:], hic[name][:] = lo_v, hi_v, lo_c, hi_c
        ov = overrides.get(name)
        chosen = default.copy()
        if ov is not None:
            given = ~np.isnan(ov) & active
            chosen[given] = ov[given]
            bad = given & ~_inside(ov, lo_v, hi_v, lo_c, hi_c)
            _report(col, plan, "override-out-of-interval", bad, group_of,
                    lambda i: f"override {name} = {ov[i]:.6g} for agent {_id(plan, i)} lies outside its interval "
                              f"{_itext(lo_v[i], hi_v[i], lo_c[i], hi_c[i])}",
                    "values must satisfy eqs. funnelpara1-funnelpara2; remove the override to let the policy choose",
                    override_spans.get(name))
            failed[bad] = True
        val[name][:] = chosen
        return chosen

    # t*
    t_lo = np.where(kind == G_KIND, a, np.where(kind == FG_KIND, a + c, a))
    t_hi = np.where(kind == G_KIND, a, np.where(kind == FG_KIND, b + c, b))
    t_star = choose("t_star", t_lo + policy.t_star * (t_hi - t_lo), t_lo, t_hi, True, True)

    # rho_max (eq. para:rhomax)
    r_lo = np.maximum(0.0, rho0)
    unsat = active & ~(rho_opt > 0)
    empty = active & ~unsat & (r_lo >= rho_opt - TOL * np.maximum(1, np.abs(rho_opt)))
    relax = policy.relax_rho_max
    relaxed = empty & (relax is not None) & (rho0 >= rho_opt - 1e-6 * np.maximum(1, np.abs(rho_opt)))
    hopeless = empty & ~relaxed
    finite = np.isfinite(rho_opt)
    default = np.where(finite, r_lo + policy.rho_max * (rho_opt - r_lo), np.where(r_lo > 0, 2 * r_lo, 1.0))
    if relax is not None:
        default = np.where(relaxed, rho_opt + relax, default)
    rho_max = choose("rho_max", default, np.where(relaxed, rho_opt, r_lo), np.where(relaxed, np.inf, rho_opt),
                     False, False)
    _report(col, plan, "empty-funnel-interval", hopeless, group_of,
            lambda i: f"agent {_id(plan, i)}: rho_max must lie in (max(0, rho(x0)), rho_opt) = "
                      f"({r_lo[i]:.6g}, {rho_opt[i]:.6g}), which is empty: rho(x0) = {rho0[i]:.6g} "
                      f"{'equals' if abs(rho0[i] - rho_opt[i]) < 1e-6 else 'is not below'} rho_opt = {rho_opt[i]:.6g} "
                      "(eq. para:rhomax)",
            "the task is already optimally satisfied at t = 0, so no funnel of Remark remark:funneldesign exists; "
            "opt into the documented relaxation with options.funnel.relax_rho_max: 0.05 (reported as outside "
            "Theorem theorem)")
    failed |= hopeless | unsat

    # r
    cap = np.where(relaxed, np.minimum(rho_max, rho_opt), rho_max)
    r_default = policy.r * cap
    at_zero = active & (t_star <= 0)
    r_default = np.where(at_zero, policy.r * np.minimum(cap, np.maximum(rho0, 0.0)), r_default)
    r = choose("r", r_default, 0.0, cap, False, False)
    g_violated = at_zero & ~failed & (rho0 <= 0)
    _report(col, plan, "empty-funnel-interval", g_violated, group_of,
            lambda i: f"agent {_id(plan, i)}: its task must hold from t = 0 (t* = 0) but rho(x0) = {rho0[i]:.6g} <= 0, "
                      "so gamma_0 in (rho_max - rho(x0), rho_max - r] is empty",
            lambda i: _due_at_zero_hint(kind[i], a[i], b[i], c[i]))
    failed |= g_violated

    # gamma_0
    g0_lo = rho_max - rho0
    g0_hi = np.where(at_zero, rho_max - r, np.inf)
    g0_default = np.where(at_zero, rho_max - r,
                          np.maximum(2.0 * (rho_max - rho0), policy.gamma_0_min_width * (rho_max - r)))
    gamma_0 = choose("gamma_0", g0_default, g0_lo, g0_hi, False, at_zero)
    g0_empty = at_zero & ~failed & (r >= rho0)
    _report(col, plan, "empty-funnel-interval", g0_empty, group_of,
            lambda i: f"agent {_id(plan, i)}: gamma_0 in (rho_max - rho(x0), rho_max - r] = "
                      f"({g0_lo[i]:.6g}, {g0_hi[i]:.6g}] is empty because r = {r[i]:.6g} >= rho(x0) = {rho0[i]:.6g}",
            "choose r below rho(x0) for a task that must hold from t = 0")
    failed |= g0_empty

    # gamma_inf
    gi_hi = np.minimum(gamma_0, rho_max - r)
    gamma_inf = choose("gamma_inf", policy.gamma_inf * gi_hi, 0.0, gi_hi, False, True)

    # l
    needs = (rho_max - gamma_0) < r - TOL * np.maximum(1.0, np.abs(r))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (r + gamma_inf - rho_max) / (gamma_inf - gamma_0)
        l_min = np.where(needs, -np.log(ratio) / np.where(t_star > 0, t_star, np.nan), 0.0)
    # gamma_inf at (or within rounding of) rho_max - r makes l infinite in exact arithmetic;
    # r + gamma_inf - rho_max then rounds to +-1e-17 instead of 0 and gave a spurious finite l.
    at_cap = gamma_inf >= (rho_max - r) - TOL * np.maximum(1.0, np.abs(rho_max - r))
    l_min = np.where(needs & at_cap, np.inf, l_min)
    horizon = np.where(kind == FG_KIND, b + d, b)
    l_default = np.where(needs, l_min, 1.0 / np.maximum(horizon, 1.0))
    inf_l = active & needs & ~(np.isfinite(l_min)) & ~failed
    _report(col, plan, "empty-funnel-interval", inf_l, group_of,
            lambda i: f"agent {_id(plan, i)}: gamma_inf = {gamma_inf[i]:.6g} equals rho_max - r = "
                      f"{rho_max[i] - r[i]:.6g}, so the decay rate l of eq. funnelpara2 is infinite",
            "take gamma_inf strictly below rho_max - r")
    failed |= inf_l
    choose("l", np.where(np.isfinite(l_default), l_default, 0.0), np.where(np.isfinite(l_min), l_min, np.inf),
           np.inf, True, False)
    for p in PARAMS:
        val[p][~active] = np.nan
    return Funnels(active, val, lo, hi, loc, hic, rho0, rho_opt, relaxed, failed & active)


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


def _itext(lo, hi, lo_c, hi_c) -> str:
    return f"{'[' if lo_c else '('}{lo:.6g}, {hi:.6g}{']' if hi_c else ')'}"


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
        entries = np.unique(span.entry[in_rule]) if isinstance(span, OverrideSpans) else [None]
        for e in entries:
            members = np.flatnonzero(in_rule if e is None else in_rule & (span.entry == e))
            first = int(members[0])
            if isinstance(span, OverrideSpans):
                where = span.spans[e] if e >= 0 else group.span
            else:
                where = span or group.span
            extra = f" ({len(members)} of {group.size} agents of this task rule)" if len(members) > 1 else ""
            col.error(code, message(first) + extra, where, hint=hint(first) if callable(hint) else hint)


def lower_bound_at_t_star(f: Funnels) -> np.ndarray:
    """``rho_max - gamma(t*)`` for every agent (>= r by construction)."""
    v = f.values
    g = (v["gamma_0"] - v["gamma_inf"]) * np.exp(-v["l"] * v["t_star"]) + v["gamma_inf"]
    return v["rho_max"] - g
