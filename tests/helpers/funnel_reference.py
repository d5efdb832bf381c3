"""Independent reference implementations of the paper's formulas, for the tests.

Nothing here imports ``stlagc_cli``: the tests compare the library against this code,
written straight from the paper (``paper/000_cb63e3e982a39c66.txt``):

* soft-min of Sec. II-A: ``-1/eta ln sum_l exp(-eta rho_l)``;
* the funnel parameter intervals of eqs. ``funnelpara1``-``funnelpara2``
  (Remark ``remark:funneldesign``), evaluated in the paper's order (every interval
  depends on the values already fixed);
* the prescribed performance function ``gamma(t) = (gamma_0 - gamma_inf) exp(-l t) + gamma_inf``;
* the robust semantics of ``G``, ``F`` and ``F G`` on a sampled scalar signal.
"""

from __future__ import annotations

import math

import numpy as np

PARAMS = ("t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l")


def softmin(values, eta: float) -> float:
    """The paper's smooth conjunction, written naively (callers keep eta*values moderate)."""
    v = np.asarray(values, dtype=np.longdouble)
    if v.size == 1:
        return float(v[0])
    return float(-np.log(np.sum(np.exp(-eta * v))) / eta)


def smooth_abs(s, delta: float):
    """``sqrt(s^2 + delta^2)``: the conservative smoothing of ``|s|`` and ``||s||`` (DESIGN.md)."""
    s = np.atleast_1d(np.asarray(s, float))
    return math.sqrt(float(np.sum(s * s)) + delta * delta)


class Interval:
    def __init__(self, lo: float, hi: float, lo_closed: bool, hi_closed: bool):
        self.lo, self.hi, self.lo_closed, self.hi_closed = float(lo), float(hi), bool(lo_closed), bool(hi_closed)

    def contains(self, v: float, rtol: float = 1e-9) -> bool:
        tol = rtol * max(1.0, abs(v))
        ok_lo = v >= self.lo - tol if self.lo_closed else v > self.lo
        ok_hi = v <= self.hi + tol if self.hi_closed else v < self.hi
        return bool(ok_lo and ok_hi)

    def __repr__(self) -> str:
        return f"{'[' if self.lo_closed else '('}{self.lo:.6g}, {self.hi:.6g}{']' if self.hi_closed else ')'}"


def t_star_interval(kind: str, a: float, b: float, c: float = 0.0, d: float = 0.0) -> Interval:
    """eq. funnelpara1: {a} for G[a,b]; [a,b] for F[a,b]; [a + c, b + c] for F[a,b] G[c,d]."""
    if kind == "G":
        return Interval(a, a, True, True)
    if kind == "F":
        return Interval(a, b, True, True)
    if kind == "FG":
        return Interval(a + c, b + c, True, True)
    raise ValueError(kind)


def l_paper(v: dict) -> float:
    """The paper's decay rate (eq. funnelpara2, 'else' case): rho_max - gamma(t*) = r exactly."""
    ratio = (v["r"] + v["gamma_inf"] - v["rho_max"]) / (-v["gamma_0"] + v["gamma_inf"])
    return -math.log(ratio) / v["t_star"]


def needs_no_decay(v: dict) -> bool:
    """The first case of eq. funnelpara2, ``-gamma_0 + rho_max >= r`` (up to rounding: at t* = 0
    the widest choice gamma_0 = rho_max - r makes both sides equal in exact arithmetic)."""
    return -v["gamma_0"] + v["rho_max"] >= v["r"] - 1e-12 * max(1.0, abs(v["r"]))


def intervals(kind: str, a: float, b: float, c: float, d: float, rho0: float, rho_opt: float, v: dict,
              relaxed: bool = False) -> dict[str, Interval]:
    """Every parameter's interval given the values ``v`` already chosen (the paper's order).

    ``l``: the paper states a single value when ``rho_max - gamma_0 < r``; a larger ``l``
    reaches ``r`` sooner and keeps every guarantee, so the tool reports ``[l_paper, inf)``
    (its documented reading); we check the same.

    ``relaxed``: the tool's documented relaxation of eq. para:rhomax when rho(x0) = rho_opt:
    ``rho_max in (rho_opt, inf)`` and ``r in (0, rho_opt)``.
    """
    out = {"t_star": t_star_interval(kind, a, b, c, d)}
    if relaxed:
        out["rho_max"] = Interval(rho_opt, math.inf, False, False)
        out["r"] = Interval(0.0, min(v["rho_max"], rho_opt), False, False)
    else:
        out["rho_max"] = Interval(max(0.0, rho0), rho_opt, False, False)
        out["r"] = Interval(0.0, v["rho_max"], False, False)
    if v["t_star"] > 0:
        out["gamma_0"] = Interval(v["rho_max"] - rho0, math.inf, False, False)
    else:
        out["gamma_0"] = Interval(v["rho_max"] - rho0, v["rho_max"] - v["r"], False, True)
    out["gamma_inf"] = Interval(0.0, min(v["gamma_0"], v["rho_max"] - v["r"]), False, True)
    if needs_no_decay(v):
        out["l"] = Interval(0.0, math.inf, True, False)
    else:
        out["l"] = Interval(l_paper(v), math.inf, True, False)
    return out


def gamma(v: dict, t):
    t = np.asarray(t, float)
    return (v["gamma_0"] - v["gamma_inf"]) * np.exp(-v["l"] * t) + v["gamma_inf"]


def stl_of_signal(kind: str, a: float, b: float, c: float, d: float, t: np.ndarray, s: np.ndarray) -> float:
    """Robust semantics (Sec. II-A) at time 0 of G/F/FG applied to a sampled scalar signal ``s(t)``."""

    def window(lo, hi):
        return (t >= lo - 1e-12) & (t <= hi + 1e-12)

    if kind == "G":
        return float(s[window(a, b)].min())
    if kind == "F":
        return float(s[window(a, b)].max())
    best = -math.inf
    for t1 in t[window(a, b)]:
        best = max(best, float(s[window(t1 + c, t1 + d)].min()))
    return best
