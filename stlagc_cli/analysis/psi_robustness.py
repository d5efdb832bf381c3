"""Robustness of the non-temporal formulas psi_i (Sec. II-A), exact and smooth, with gradients.

* exact: ``rho = min_l P_l(x)`` (the verdict uses this, never the smooth one);
* smooth: the paper's soft-min ``-1/eta ln sum_l exp(-eta P_l)`` for conjunctions and,
  optionally, ``sqrt(s^2 + delta^2)`` in place of ``|s|`` / ``||s||``. Both can only lower
  a concave predicate, so ``smooth <= exact`` and a funnel on the smooth robustness is a
  guarantee for the exact one. ``eta`` and ``delta`` travel together as one
  :class:`Smoothing` (read from the scenario's options by :meth:`Smoothing.of`).

All functions evaluate a whole :class:`~stlagc_cli.compiler.plan.TaskGroup` at once on ``x`` of
shape ``(n,)`` or ``(K, n)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..expr.lowered import evaluate_taped, gradient
from ..compiler.plan import TaskGroup


@dataclasses.dataclass(frozen=True)
class Smoothing:
    """How the smooth robustness departs from the exact one: ``eta``, the soft-min's
    sharpness (Sec. II-A, ``options.soft_min``), and ``delta``, the ``|s| -> sqrt(s^2 +
    delta^2)`` smoothing of kinks in the predicates (``options.smoothing``; 0: exact kinks)."""

    eta: float
    delta: float = 0.0

    @classmethod
    def of(cls, options) -> Smoothing:
        """The scenario's ``options`` (``soft_min``, ``smoothing``)."""
        return cls(float(options.soft_min), float(options.smoothing))


def leaf_values(group: TaskGroup, x: np.ndarray) -> list[np.ndarray]:
    return [x[..., c] for c in group.cols]


def literal_values(group: TaskGroup, x: np.ndarray, delta: float = 0.0) -> np.ndarray:
    """``(L, ..., M)``: every literal ``P_l`` for every member (kinks smoothed by ``delta``)."""
    leaves = leaf_values(group, x)
    shape = x.shape[:-1] + (group.size,)
    vals = [np.asarray(evaluate_taped(p, leaves, delta), float) for p in group.literals]
    return np.stack([v if v.shape == shape else np.broadcast_to(v, shape) for v in vals])


def soft_min(values: np.ndarray, eta: float, weights: bool = True):
    """The paper's soft-min ``-1/eta ln sum_l exp(-eta v_l)`` over axis 0 and its weights.

    Parameters
    ----------
    values : (L, ...) array
        The literals ``P_l`` (one row each).
    eta : float
        Sharpness (> 0): the result is ``<= min_l v_l`` and tends to it as ``eta`` grows.
    weights : bool
        Also return ``d softmin / d v_l``, ``(L, ...)``, which sum to 1.

    Returns
    -------
    (value, weights) : value of shape ``values.shape[1:]``; weights None for one literal (the
        soft-min of one value is that value) or when not asked for.

    Computed stably, relative to the minimum. The one soft-min of the package: the value
    and gradient paths call it, the emitted program copies it, and
    :func:`stlagc_cli.expr.floats.soft_min` is its float counterpart (tested bitwise).
    """
    if values.shape[0] == 1:
        return values[0], None
    m = values.min(axis=0)
    e = np.exp(-eta * (values - m))
    s = e.sum(axis=0)
    return m - np.log(s) / eta, (e / s if weights else None)


def exact(group: TaskGroup, x: np.ndarray) -> np.ndarray:
    """Exact robustness ``min_l P_l``: shape ``x.shape[:-1] + (M,)``."""
    if not group.literals:
        return np.full(x.shape[:-1] + (group.size,), np.inf)
    return literal_values(group, x).min(axis=0)


def smooth(group: TaskGroup, x: np.ndarray, smoothing: Smoothing) -> np.ndarray:
    """The robustness the controller uses (soft-min, smoothed kinks): ``x.shape[:-1] + (M,)``."""
    if not group.literals:
        return np.full(x.shape[:-1] + (group.size,), np.inf)
    return soft_min(literal_values(group, x, smoothing.delta), smoothing.eta, weights=False)[0]


def smooth_with_gradient(group: TaskGroup, x: np.ndarray, smoothing: Smoothing):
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
        v, g = gradient(p, leaves, smoothing.delta)
        vals.append(v if v.shape == shape else np.broadcast_to(v, shape))
        grads.append(g)
    # weights d softmin / d P_l; None without a conjunction (the literal's own gradient)
    rho, weights = soft_min(vals[0][None] if len(vals) == 1 else np.stack(vals), smoothing.eta)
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
