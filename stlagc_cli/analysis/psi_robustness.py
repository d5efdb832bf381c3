"""Robustness of the non-temporal formulas psi_i (Sec. II-A), exact and smooth, with gradients.

* exact: ``rho = min_l P_l(x)`` (the verdict uses this, never the smooth one);
* smooth: the paper's soft-min ``-1/eta ln sum_l exp(-eta P_l)`` for conjunctions and,
  optionally, ``sqrt(s^2 + delta^2)`` in place of ``|s|`` / ``||s||``. Both can only lower
  a concave predicate, so ``smooth <= exact`` and a funnel on the smooth robustness is a
  guarantee for the exact one.

All functions evaluate a whole :class:`~stlagc_cli.compiler.plan.TaskGroup` at once on ``x`` of
shape ``(n,)`` or ``(K, n)``.
"""

from __future__ import annotations

import numpy as np

from ..expr.lowered import evaluate_taped, gradient
from ..compiler.plan import TaskGroup


def leaf_values(group: TaskGroup, x: np.ndarray) -> list[np.ndarray]:
    return [x[..., c] for c in group.cols]


def literal_values(group: TaskGroup, x: np.ndarray, smoothing: float = 0.0) -> np.ndarray:
    """``(L, ..., M)``: every literal ``P_l`` for every member."""
    leaves = leaf_values(group, x)
    shape = x.shape[:-1] + (group.size,)
    vals = [np.asarray(evaluate_taped(p, leaves, smoothing), float) for p in group.literals]
    return np.stack([v if v.shape == shape else np.broadcast_to(v, shape) for v in vals])


def soft_min(values: np.ndarray, eta: float) -> np.ndarray:
    """``-1/eta ln sum exp(-eta v)`` over axis 0, computed stably (<= min, -> min as eta grows)."""
    if values.shape[0] == 1:
        return values[0]
    m = values.min(axis=0)
    return m - np.log(np.exp(-eta * (values - m)).sum(axis=0)) / eta


def exact(group: TaskGroup, x: np.ndarray) -> np.ndarray:
    """Exact robustness ``min_l P_l``: shape ``x.shape[:-1] + (M,)``."""
    if not group.literals:
        return np.full(x.shape[:-1] + (group.size,), np.inf)
    return literal_values(group, x).min(axis=0)


def smooth(group: TaskGroup, x: np.ndarray, eta: float, smoothing: float) -> np.ndarray:
    """The robustness the controller uses (soft-min, smoothed kinks)."""
    if not group.literals:
        return np.full(x.shape[:-1] + (group.size,), np.inf)
    return soft_min(literal_values(group, x, smoothing), eta)


def smooth_with_gradient(group: TaskGroup, x: np.ndarray, eta: float, smoothing: float):
    """Smooth robustness and its exact gradient at a state ``x`` of shape ``(n,)``, or at a
    batch of states ``(B, n)`` (the Jacobian's perturbed states, in one evaluation).

    Returns ``(rho, grads)``: ``rho`` of shape ``(M,)`` (``(B, M)``) and, for every leaf slot,
    ``d rho / d leaf`` of the shape of that slot's columns (``(M,)`` or ``(M, k)``, with the
    batch axis in front).
    """
    leaves = leaf_values(group, x)
    batch = x.shape[:-1]
    shape = batch + (group.size,)
    vals, grads = [], []
    for p in group.literals:
        v, g = gradient(p, leaves, smoothing)
        vals.append(v if v.shape == shape else np.broadcast_to(v, shape))
        grads.append(g)
    if len(vals) == 1:  # no conjunction: the literal's own value and gradient
        rho, weights = vals[0], None
    else:
        V = np.stack(vals)
        m = V.min(axis=0)
        e = np.exp(-eta * (V - m))
        s = e.sum(axis=0)
        rho = m - np.log(s) / eta
        weights = e / s  # d softmin / d P_l
    out: list[np.ndarray] = []
    for slot, cols in enumerate(group.cols):
        acc = None  # sum_l weight_l dP_l/dleaf (exactly the sum from 0: 0 + a == a)
        for l, g in enumerate(grads):
            if g[slot] is None:
                continue
            if weights is None:
                term = g[slot]
            else:
                term = (weights[l] if cols.ndim == 1 else weights[l][..., None]) * g[slot]
            acc = term if acc is None else acc + term
        want = batch + cols.shape
        out.append(np.zeros(want) if acc is None else acc if acc.shape == want else np.broadcast_to(acc, want))
    return rho, out
