"""Assumption ``assmprho2`` (ii): ``d rho_i / d x_i != 0``, each agent's robustness moved by its own state.

The controller of eq. ``controller`` gives agent ``i`` the input
``u_i = -g_i^T sum_j (d rho_j / d x_i) J_j eps_j``: agent ``i`` moves its own robustness only
through ``d rho_i / d x_i``. Two findings, both vectorised over the members of a task rule:

* ``own-state-unused`` (error): the task of agent ``i`` reads no component of ``x_i`` at all
  (decided from the leaf columns, so it holds everywhere, not only at ``x0``). Its funnel
  then depends on other agents only, and ``simulate`` fails.
* ``flat-at-start`` (warning): the task reads ``x_i`` but the gradient the controller uses
  (soft-min, smoothed kinks) has ``d rho_i / d x_i = 0`` at ``x0``. On a kink of ``|s|`` or
  ``||s||`` (the argument vanishes at ``x0``) the smoothed gradient is exactly 0 and the
  exact one does not exist (its subdifferential contains 0): which side the agent leaves
  the kink to is decided by round-off, so the trajectory converges only at a tight
  tolerance, while the verdict does not hinge on it (``../shared/DESIGN.md``, "The rooms
  start on a kink"). Elsewhere a zero gradient is a stationary point of ``rho_i``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..compiler.plan import Plan, TaskGroup
from ..expr.lowered import convex_atoms, evaluate
from .psi_robustness import Smoothing, leaf_values, smooth_with_gradient

#: Own-gradient norms at or below this fraction of the member's whole gradient norm (or of 1)
#: count as zero: a kink of the smoothed |s| gives exactly 0, round-off gives ~1e-16.
FLAT = 1e-12


@dataclasses.dataclass(frozen=True)
class OwnGradient:
    """Per member of one task rule: does the task read its agent's state, and is it flat at x0."""

    reads_own: np.ndarray  # (M,) bool: some leaf column belongs to the member's own agent
    flat: np.ndarray  # (M,) bool: reads_own and |d rho_i / d x_i| = 0 at x0 (smooth gradient)
    on_kink: np.ndarray  # (M,) bool: flat and an abs/norm argument reading x_i vanishes at x0
    kink_literal: np.ndarray  # (M,) int: index of the first literal on a kink (-1: none)


def own_columns(plan: Plan, group: TaskGroup) -> list[np.ndarray]:
    """Per leaf slot, ``(M,)`` or ``(M, k)`` bool: the column belongs to the member's own agent."""
    owner = plan.layout.column_agents()
    out = []
    for c in group.cols:
        agents = group.agents if c.ndim == 1 else group.agents[:, None]
        out.append(owner[c] == agents)
    return out


def analyse_own_gradient(plan: Plan, group: TaskGroup) -> OwnGradient:
    M = group.size
    if not group.literals:  # 'true': no robustness to move
        none = np.zeros(M, bool)
        return OwnGradient(np.ones(M, bool), none, none, np.full(M, -1))
    own = own_columns(plan, group)
    reads_own = np.zeros(M, bool)
    for mask in own:
        reads_own |= mask if mask.ndim == 1 else mask.any(axis=1)
    norm, total = own_gradient_norms(plan, group, plan.x0[None, :], own)
    norm, total = norm[0], total[0]
    flat = reads_own & ~(norm > FLAT * np.maximum(1.0, total))
    kink_literal = np.full(M, -1)
    x0 = plan.x0
    if flat.any():
        leaves = leaf_values(group, x0)
        for l in reversed(range(len(group.literals))):
            for atom in convex_atoms(group.literals[l]):
                arg = np.asarray(evaluate(atom.args[0], leaves), float)
                arg = arg.reshape(M, -1) if arg.size == M * atom.args[0].size else np.broadcast_to(
                    arg.reshape(-1), (M, arg.size))
                zero = np.all(arg == 0.0, axis=1)
                kink_literal[flat & zero] = l
    return OwnGradient(reads_own, flat, flat & (kink_literal >= 0), kink_literal)


def own_gradient_norms(plan: Plan, group: TaskGroup, X: np.ndarray, own: list[np.ndarray] | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``(|d rho_i / d x_i|, |d rho_i / d x|)`` of every member at a batch of states.

    Parameters
    ----------
    plan, group : the plan and one task rule of it (``M`` members).
    X : (B, n) states.
    own : :func:`own_columns` of the group, when already at hand.

    Returns
    -------
    Two (B, M) arrays: the norm of the smooth robustness's gradient in the member's own
    state (a column read in several leaf slots summed first) and the root of the sum of
    squares of its gradient in every leaf slot. The hypotheses ledger evaluates them on a
    run's samples (Assumption ``assmprho2`` (ii) along the run), the check at ``x0``.
    """
    own = own_columns(plan, group) if own is None else own
    B, M = X.shape[0], group.size
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        _, grads = smooth_with_gradient(group, X, Smoothing.of(plan.options))
    total = np.zeros((B, M))
    if not _own_column_repeats(group, own):  # each own column in one slot: the norm of the masked gradients
        own_sq = np.zeros((B, M))
        for c, g, mask in zip(group.cols, grads, own):
            g = np.broadcast_to(np.asarray(g, float), (B,) + c.shape)
            g2 = g * g
            if c.ndim == 1:
                total += g2
                own_sq += np.where(mask, g2, 0.0)
            else:
                total += g2.sum(axis=2)
                own_sq += np.where(mask, g2, 0.0).sum(axis=2)
        return np.sqrt(own_sq), np.sqrt(total)
    lo = plan.layout.agent_slices()[group.agents, 0]
    n_own = int(np.max(np.diff(plan.layout.agent_slices()[group.agents], axis=1))) if M else 0
    # (M, n_own, B): one B-vector per own component, so that a column read in several slots
    # is summed before the norm is taken (the controller sees the sum)
    own_grad = np.zeros((M, max(n_own, 1), B))
    rows = np.arange(M)
    for c, g, mask in zip(group.cols, grads, own):
        g = np.broadcast_to(np.asarray(g, float), (B,) + c.shape)
        if c.ndim == 1:
            c, g, mask = c[:, None], g[:, :, None], mask[:, None]
        total += (g * g).sum(axis=2)
        r, k = np.nonzero(mask)
        np.add.at(own_grad, (rows[r], c[r, k] - lo[r]), g[:, r, k].T)
    norm = np.sqrt((own_grad * own_grad).sum(axis=1)).T
    return norm, np.sqrt(total)


def _own_column_repeats(group: TaskGroup, own: list[np.ndarray]) -> bool:
    """Whether some member reads one of its own state columns in two leaf slots (then the
    slots' gradients add before the norm)."""
    cols = [np.where(m, c, -1) if c.ndim == 1 else np.where(m, c, -1) for c, m in zip(group.cols, own)]
    table = np.concatenate([c[:, None] if c.ndim == 1 else c for c in cols], axis=1) if cols else np.zeros((0, 0))
    if table.shape[1] < 2:
        return False
    table = np.sort(table, axis=1)
    return bool(np.any((table[:, 1:] == table[:, :-1]) & (table[:, 1:] >= 0)))
