"""The distributed controller of eq. ``controller`` and the closed-loop vector field.

For every agent i of cluster k (Theorem ``theorem``)::

    u_i = -g_i(x_i)^T  sum_{j in I_k}  (d rho_j / d x_i)  J_j(e_j, t)  eps_j(x, t)

with ``e_j = (rho_j - rho_max_j) / gamma_j(t)`` (the modulated error), ``eps_j = ln(-(e_j + 1)/e_j)``
(eq. ``eq:epsilon``) and ``J_j = -1 / (gamma_j e_j (1 + e_j))`` (eq. ``eq:J``).

``d rho_j / d x_i`` is non-zero only when task j reads agent i, and then i and j are in
the same cluster, so summing over *all* tasks is the same sum: we evaluate every task
group once (vectorised), scatter ``J_j eps_j drho_j/dx`` into one gradient vector of the
size of ``x`` with ``np.bincount``, and multiply by ``-g_i^T`` family by family. Agent
i's input therefore reads only the states of the agents its cluster's tasks read.

Two paths compute the same numbers. The vectorised numpy path evaluates a whole family
(10^5 rooms) per call. For a team of a few agents, numpy's overhead per call is most of
the cost, so one state is evaluated on Python floats instead: one-member task groups by
:mod:`stlagc_cli.expr.floats`, the whole vector field by :mod:`stlagc_cli.simulation.float_loop`, in the
same operations and order, so the result is bitwise the numpy path's (``FLOAT_PATH``
switches it off; ``tests/test_float_path.py``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..analysis import psi_robustness as robustness
from ..expr import floats as scalar
from .float_loop import FloatLoop
from ..expr.lowered import Const, Leaf, Node, Op, evaluate_taped
from ..compiler.plan import Plan
from ..analysis.synthesis import Funnels

#: Modulated errors are kept this far inside (-1, 0) when evaluating eps and J, so the
#: vector field stays finite while the funnel-exit event locates the crossing.
EDGE = 1e-9

#: One-member task groups and small teams are evaluated on floats (stlagc_cli.expr.floats,
#: stlagc_cli.simulation.float_loop), bit for bit as numpy would. False forces the vectorised numpy path
#: for every state: the benchmarks time both in one process.
FLOAT_PATH = True


@dataclasses.dataclass(frozen=True, eq=False)
class GroupFunnel:
    index: int
    rho_max: np.ndarray  # (M,)
    gamma_0: np.ndarray
    gamma_inf: np.ndarray
    l: np.ndarray
    active: np.ndarray  # (M,) bool


class ClosedLoop:
    """``x_dot = f(x) + g(x) u(x, t) + h(x)``, with ``u`` from eq. ``controller``.

    Parameters
    ----------
    plan : Plan
    funnels : Funnels
    saturation : (lo, hi) or None
        Optional elementwise clipping of ``u``; outside the paper's guarantee.
    """

    def __init__(self, plan: Plan, funnels: Funnels, saturation: tuple[float, float] | None = None):
        self.plan = plan
        self.funnels = funnels
        self.eta = plan.options.soft_min
        self.delta = plan.options.smoothing
        self.saturation = saturation
        self.n = plan.layout.n_state
        self.m = plan.layout.n_input
        self.groups: list[GroupFunnel] = []
        v = funnels.values
        for k, t in enumerate(plan.tasks):
            act = funnels.active[t.agents]
            if not act.any():
                continue
            a = t.agents
            self.groups.append(GroupFunnel(k, v["rho_max"][a], v["gamma_0"][a], v["gamma_inf"][a], v["l"][a], act))
        self._distinct_cols = [tuple(np.unique(c).size == c.size for c in plan.tasks[gf.index].cols)
                               for gf in self.groups]
        self.couplings = _merge_coupling(plan)
        self.shared_vectors = _shared_vectors(self.couplings)
        self.evaluations = 0
        # Every group with one member (a team of a few agents): one state is evaluated on
        # floats, bit for bit as numpy would (stlagc_cli.expr.floats), at a fraction of numpy's
        # per-call overhead. Batches, and large families, stay vectorised.
        prepared = [scalar.prepare(plan.tasks[gf.index], self.delta) for gf in self.groups] if FLOAT_PATH else [None]
        self.float_groups = None if any(p is None for p in prepared) else [
            (p, float(gf.rho_max[0]), float(gf.gamma_0[0]), float(gf.gamma_inf[0]), float(gf.l[0]))
            for p, gf in zip(prepared, self.groups)]
        self._gamma_memo: tuple = (None, [])
        self.float_loop = FloatLoop.build(self)

    # ------------------------------------------------------------------ pieces
    def gamma(self, gf: GroupFunnel, t: float) -> np.ndarray:
        return (gf.gamma_0 - gf.gamma_inf) * np.exp(-gf.l * t) + gf.gamma_inf

    def modulated_errors(self, x: np.ndarray, t: float) -> list[np.ndarray]:
        """``e_j`` for every active task, group by group (the funnel is ``-1 < e_j < 0``)."""
        out = []
        for gf in self.groups:
            rho = robustness.smooth(self.plan.tasks[gf.index], x, self.eta, self.delta)
            out.append(np.where(gf.active, (rho - gf.rho_max) / self.gamma(gf, t), -0.5))
        return out

    # Every method below takes one state ``x`` of shape ``(n,)`` or a batch ``(B, n)``: the
    # coloured Jacobian evaluates all its perturbed states in one call, which for a small
    # team costs about one evaluation instead of one per colour (numpy's per-call overhead
    # dominates there). Element by element the arithmetic is the same either way.
    def weighted_gradient(self, x: np.ndarray, t: float) -> np.ndarray:
        """``sum_j J_j eps_j d rho_j / d x`` as a vector of the size of ``x``."""
        if self.float_groups is not None and x.ndim == 1:
            try:
                return self._weighted_gradient_floats(x, t)
            except ArithmeticError:  # e.g. a division by zero: numpy's inf/nan semantics decide
                pass
        acc = np.zeros(x.shape)
        for gf, distinct in zip(self.groups, self._distinct_cols):
            task = self.plan.tasks[gf.index]
            rho, grads = robustness.smooth_with_gradient(task, x, self.eta, self.delta)
            gamma = self.gamma(gf, t)
            e = np.clip((rho - gf.rho_max) / gamma, -1.0 + EDGE, -EDGE)
            eps = np.log(-(e + 1.0) / e)
            J = -1.0 / (gamma * e * (1.0 + e))
            coef = np.where(gf.active, J * eps, 0.0)
            for cols, g, once in zip(task.cols, grads, distinct):
                w = coef * g if cols.ndim == 1 else coef[..., None] * g
                if once:  # no column twice in the slot: the same sums as bincount, one call
                    acc[..., cols] += w
                else:
                    _scatter_add(acc, cols, w)
        return acc

    def _weighted_gradient_floats(self, x: np.ndarray, t: float) -> np.ndarray:
        """:meth:`weighted_gradient` of one state, every group of one member, on floats: the
        same operations in the same order (np.clip, then eps and J as below, then the scatter
        slot by slot), so the result is bitwise that of the numpy path."""
        return np.array(self.weighted_gradient_list(x.tolist(), t))

    def weighted_gradient_list(self, xs: list[float], t: float) -> list[float]:
        """The float weighted gradient as a list (:mod:`stlagc_cli.simulation.float_loop` reads it)."""
        acc = [0.0] * len(xs)
        lo, hi = -1.0 + EDGE, -EDGE
        for (task, rho_max, *_), gamma in zip(self.float_groups, self._float_gammas(t)):
            rho, grads = scalar.smooth_with_gradient(task, xs, self.eta)
            e = (rho - rho_max) / gamma
            e = scalar.clip(e, lo, hi)
            eps = float(np.log(-(e + 1.0) / e))
            J = -1.0 / (gamma * e * (1.0 + e))
            coef = J * eps
            for cols, g in zip(task.cols, grads):
                if type(cols) is int:
                    acc[cols] += coef * g
                else:
                    for c, gc in zip(cols, g):
                        acc[c] += coef * gc
        return acc

    def _float_gammas(self, t: float) -> list[float]:
        """``gamma_j(t)`` of every float group (as :meth:`gamma` computes it), kept for the
        last ``t``: a step's Newton iterations all evaluate at the same time."""
        if self._gamma_memo[0] != t:
            self._gamma_memo = (t, [(g0 - gi) * float(np.exp(-l * t)) + gi for _, _, g0, gi, l in self.float_groups])
        return self._gamma_memo[1]

    def _block(self, fam, v: np.ndarray, width: int, offset: int) -> np.ndarray:
        L = fam.layout
        return v[..., offset:offset + L.count * width].reshape(v.shape[:-1] + (L.count, width))

    @staticmethod
    def _per_block(model_fn, fam, X: np.ndarray) -> np.ndarray:
        """``model_fn`` (a model's ``f`` or ``g``) of a family block ``(M, n)`` or a batch
        ``(B, M, n)``; models without ``BATCHED`` take one block at a time."""
        if X.ndim == 2 or getattr(fam.model, "BATCHED", False):
            return model_fn(X)
        return np.stack([model_fn(Xb) for Xb in X])

    def inputs(self, x: np.ndarray, t: float, G: list[np.ndarray] | None = None) -> np.ndarray:
        """``u`` of shape ``(m,)`` (``(B, m)``) laid out family by family, member by member."""
        grad = self.weighted_gradient(x, t)
        u = np.empty(x.shape[:-1] + (self.m,))
        for k, fam in enumerate(self.plan.families):
            L = fam.layout
            Gk = self._per_block(fam.model.g, fam, self._block(fam, x, L.n_state, L.x_offset)) if G is None else G[k]
            gb = self._block(fam, grad, L.n_state, L.x_offset)
            uk = -transpose_apply(Gk, gb)
            u[..., L.u_offset:L.u_offset + L.count * L.n_input] = uk.reshape(x.shape[:-1] + (-1,))
        if self.saturation is not None:
            np.clip(u, self.saturation[0], self.saturation[1], out=u)
        return u

    def coupling(self, x: np.ndarray) -> np.ndarray:
        """``h(x)``: every batch of structurally equal coupling terms is one evaluation."""
        h = np.zeros(x.shape)
        vectors: dict[int, np.ndarray] = {}
        for k, batch in enumerate(self.couplings):
            shared = self.shared_vectors.get(k)
            if shared is None:
                val = np.asarray(evaluate_taped(batch.node, [x[..., c] for c in batch.cols]), float)
            else:  # one component of a vector term another batch also reads: evaluate it once
                first, inner, r = shared
                if first not in vectors:
                    vectors[first] = np.asarray(evaluate_taped(inner, [x[..., c] for c in batch.cols]), float)
                val = vectors[first][..., r]
            want = x.shape[:-1] + (len(batch.rows),)
            if val.shape != want:
                val = np.broadcast_to(val, want)
            _scatter_add(h, batch.rows, val)
        return h

    # ------------------------------------------------------------------ vector field
    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        self.evaluations += 1 if x.ndim == 1 else x.shape[0]  # states evaluated
        if self.float_loop is not None and x.ndim == 1:
            try:
                return self.float_loop(t, x)
            except ArithmeticError:  # numpy's inf/nan semantics decide
                pass
        G = []
        xdot = self.coupling(x)
        for fam in self.plan.families:
            L = fam.layout
            X = self._block(fam, x, L.n_state, L.x_offset)
            G.append(self._per_block(fam.model.g, fam, X))
            f = self._per_block(fam.model.f, fam, X)
            xdot[..., L.x_offset:L.x_offset + L.count * L.n_state] += f.reshape(x.shape[:-1] + (-1,))
        return self._add_input(xdot, x, self.inputs(x, t, G), G)

    def _add_input(self, xdot: np.ndarray, x: np.ndarray, u: np.ndarray, G: list[np.ndarray]) -> np.ndarray:
        for k, fam in enumerate(self.plan.families):
            L = fam.layout
            U = self._block(fam, u, L.n_input, L.u_offset)
            gu = apply(G[k], U)
            xdot[..., L.x_offset:L.x_offset + L.count * L.n_state] += gu.reshape(x.shape[:-1] + (-1,))
        return xdot

    def open_loop(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``f(x) + g(x) u + h(x)`` for a given input ``u``: this loop's plant driven by another controller
        (a deployment whose plant differs from the controller's model)."""
        G = []
        xdot = self.coupling(x)
        for fam in self.plan.families:
            L = fam.layout
            X = self._block(fam, x, L.n_state, L.x_offset)
            G.append(self._per_block(fam.model.g, fam, X))
            xdot[..., L.x_offset:L.x_offset + L.count * L.n_state] += \
                self._per_block(fam.model.f, fam, X).reshape(x.shape[:-1] + (-1,))
        return self._add_input(xdot, x, u, G)

    def input_measures(self, x: np.ndarray) -> list[np.ndarray]:
        """Per family, the model's signed measure of ``g`` (``Model.input_margin``, ``(M,)``):
        zero, or a change of sign, where ``g g^T`` loses rank (Assumption ``assmp:lipschitz``)."""
        return [fam.model.input_margin(self._block(fam, x, fam.layout.n_state, fam.layout.x_offset))
                for fam in self.plan.families]

    def funnel_margin(self, t: float, x: np.ndarray) -> float:
        """Smallest normalised distance ``min(e + 1, -e)`` of any agent to its funnel bounds."""
        if self.float_groups is not None and x.ndim == 1:
            try:
                return self._funnel_margin_floats(t, x)
            except ArithmeticError:
                pass
        worst = np.inf
        for e in self.modulated_errors(x, t):
            if e.size:
                worst = min(worst, float(np.min(np.minimum(e + 1.0, -e))))
        return worst

    def _funnel_margin_floats(self, t: float, x: np.ndarray) -> float:
        xs = x.tolist()
        worst = np.inf
        for (task, rho_max, *_), gamma in zip(self.float_groups, self._float_gammas(t)):
            e = (scalar.smooth(task, xs, self.eta) - rho_max) / gamma
            worst = min(worst, scalar.minimum(e + 1.0, -e))
        return worst


def transpose_apply(G: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``g^T v`` per member: ``(..., M, n, k)``, ``(..., M, n)`` -> ``(..., M, k)``.

    Summed over ``n`` left to right, so that the float path (:mod:`stlagc_cli.simulation.float_loop`) and
    the emitted program can add in exactly this order (``np.einsum`` picks its own).
    Self-contained: ``stlagc compile --emit`` copies it."""
    acc = G[..., 0, :] * v[..., 0, None]
    for i in range(1, G.shape[-2]):
        acc = acc + G[..., i, :] * v[..., i, None]
    return acc


def apply(G: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``g u`` per member: ``(..., M, n, k)``, ``(..., M, k)`` -> ``(..., M, n)``, summed over
    ``k`` left to right (zero when the family has no input). Copied by the emitter too."""
    if G.shape[-1] == 0:
        return np.zeros(G.shape[:-1])
    acc = G[..., :, 0] * U[..., 0, None]
    for j in range(1, G.shape[-1]):
        acc = acc + G[..., :, j] * U[..., j, None]
    return acc


def _scatter_add(acc: np.ndarray, cols: np.ndarray, w: np.ndarray) -> None:
    """``acc[..., cols] += w`` with repeated columns summed (bincount: in input order)."""
    n = acc.shape[-1]
    if acc.ndim == 1:
        acc += np.bincount(cols.ravel(), weights=w.ravel(), minlength=n)
        return
    B = acc.shape[0]
    bins = (np.arange(B)[:, None] * n + cols.reshape(1, -1)).ravel()
    acc += np.bincount(bins, weights=w.reshape(B, -1).ravel(), minlength=B * n).reshape(B, n)


@dataclasses.dataclass(frozen=True, eq=False)
class CouplingBatch:
    """Coupling terms of one family with the same expression, stacked: ``h[rows] += node(x[cols])``."""

    rows: np.ndarray  # (M,) rows of x_dot
    node: Node
    cols: tuple[np.ndarray, ...]


def _shape_key(node: Node):
    """Structural identity of an expression tree, scalar constants by value; None when a
    constant holds one value per member (such a term cannot be stacked with others)."""
    if isinstance(node, Const):
        v = np.asarray(node.value)
        return ("c", float(v)) if v.ndim == 0 else None
    if isinstance(node, Leaf):
        return ("l", node.slot, node.size)
    keys = tuple(_shape_key(a) for a in node.args)
    return None if None in keys else (node.op, node.size) + keys


def _shared_vectors(batches: list[CouplingBatch]) -> dict[int, tuple[int, Node, int]]:
    """A vector coupling term is lowered one component at a time (``item(v, r)``, the same
    ``v`` for every ``r``), so its batches differ only in ``r``: ``{batch index: (index of
    the first batch of that vector, v, r)}`` for every such batch on the same columns.
    Taking ``v[..., r]`` of one evaluation of ``v`` is exactly what ``item`` computes."""
    first: dict[int, list[int]] = {}
    out = {}
    for k, b in enumerate(batches):
        n = b.node
        if not (isinstance(n, Op) and n.op == "item" and isinstance(n.args[1], Const)):
            continue
        inner = n.args[0]
        for j in first.setdefault(id(inner), []):
            if len(batches[j].cols) == len(b.cols) and all(
                    np.array_equal(p, q) for p, q in zip(batches[j].cols, b.cols)):
                out[k] = (j, inner, int(n.args[1].value))
                out.setdefault(j, (j, inner, int(batches[j].node.args[1].value)))
                break
        else:
            first[id(inner)].append(k)
    return out


def _merge_coupling(plan: Plan) -> list[CouplingBatch]:
    """Stack the scenario's coupling terms that share an expression (e.g. one rule per agent,
    one term per neighbour) so ``h`` costs one evaluation per distinct expression, not per rule."""
    batches: dict[tuple, list] = {}
    for f, fam in enumerate(plan.families):
        L = fam.layout
        for term in fam.coupling:
            shape = _shape_key(term.node)
            key = ("term", id(term)) if shape is None else (f, shape, tuple(c.shape[1:] for c in term.cols))
            rows = L.x_offset + (term.agents - L.agent_offset) * L.n_state + term.rows[0]
            batches.setdefault(key, []).append((rows, term))
    out = []
    for parts in batches.values():
        term = parts[0][1]
        rows = np.concatenate([r for r, _ in parts]).astype(np.int64)
        cols = tuple(np.concatenate([t.cols[k] for _, t in parts], axis=0) for k in range(len(term.cols)))
        out.append(CouplingBatch(rows, term.node, cols))
    return out
