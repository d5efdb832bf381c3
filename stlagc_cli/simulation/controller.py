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
:mod:`stlagc_cli.expr.floats`, the whole vector field by :mod:`stlagc_cli.simulation.float_loop`
(and the weighted gradient of a small batch row by row, :data:`FLOAT_ROWS`), in the
same operations and order, so the result is bitwise the numpy path's (``float_path=False``
switches it off; ``tests/test_float_path.py``). The numpy path itself is
:mod:`stlagc_cli.simulation.kernel`, which the emitted program copies.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from ..analysis import psi_robustness as robustness
from ..analysis.psi_robustness import Smoothing
from ..expr import floats as scalar
from ..expr.float_codegen import weighted_gradient_function
from .float_loop import FloatLoop
from . import kernel
from .kernel import EDGE, FamilyBlock, GroupFunnel, apply, scatter_add, transpose_apply
from ..expr.lowered import Const, Leaf, Node, Op, evaluate_taped
from ..compiler.plan import Plan
from ..analysis.synthesis import Funnels
from ..unique import unique_values

#: Batches of up to this many states (the coloured Jacobian's ``colours + 1`` perturbed
#: states of a small team) have their weighted gradient computed row by row on floats when
#: every task group has one member. On the five robots (13 states, 5 groups) that took
#: 0.35 ms against 1.52 ms for the vectorised tape interpreter, whose cost hardly depends
#: on the batch; the two met between 48 and 64 states (benchmarks/bench_float_rows.py,
#: 2026-12-19), so a batch of up to 48 goes row by row.
FLOAT_ROWS = 48

#: A one-member task group on floats: its prepared task, rho_max, gamma_0, gamma_inf and l.
FloatGroup = tuple[scalar.ScalarTask, float, float, float, float]

__all__ = ["EDGE", "ClosedLoop", "FamilyBlock", "GroupFunnel", "apply", "transpose_apply"]


class ClosedLoop:
    """``x_dot = f(x) + g(x) u(x, t) + h(x)``, with ``u`` from eq. ``controller``.

    The numpy path is :mod:`stlagc_cli.simulation.kernel` on this loop's records
    (:attr:`groups`, :attr:`families`); one state of a small team is evaluated on floats.

    Parameters
    ----------
    plan : Plan
    funnels : Funnels
    saturation : (lo, hi) or None
        Optional elementwise clipping of ``u``; outside the paper's guarantee.
    limits : bool
        Saturate by the families' ``inputs:`` limits (:func:`input_limits`); False gives the
        input the controller demands.
    float_path : bool
        Evaluate one-member task groups and small teams on floats (bit for bit the numpy
        path, faster); False forces the vectorised numpy path for every state (the
        benchmarks and the bitwise tests run both).
    """

    def __init__(self, plan: Plan, funnels: Funnels, saturation: tuple[float, float] | None = None, *,
                 float_path: bool = True, limits: bool = True):
        self.plan = plan
        self.funnels = funnels
        self.smoothing = Smoothing.of(plan.options)
        # (lo, hi), None, or the families' kernel.InputLimits; limits=False: the demand (check's input_at_start)
        self.saturation = input_limits(plan, saturation) if limits else saturation
        self.n = plan.layout.n_state
        self.m = plan.layout.n_input
        self.groups: list[GroupFunnel] = []
        v = funnels.values
        for k, t in enumerate(plan.tasks):
            act = funnels.active[t.agents]
            if not act.any():
                continue
            a = t.agents
            self.groups.append(GroupFunnel(
                k, a, tuple(t.cols), tuple(unique_values(c).size == c.size for c in t.cols),
                functools.partial(robustness.smooth, t, smoothing=self.smoothing),
                functools.partial(robustness.smooth_with_gradient, t, smoothing=self.smoothing),
                v["rho_max"][a], v["gamma_0"][a], v["gamma_inf"][a], v["l"][a], act))
        self.families = [
            FamilyBlock(f.layout.x_offset, f.layout.count, f.layout.n_state, f.layout.u_offset, f.layout.n_input,
                        f.layout.agent_offset, f.model.f, f.model.g, f.model.input_margin,
                        bool(getattr(f.model, "BATCHED", False)), f.model.singular_where())
            for f in plan.families]
        self.agent_ids = plan.layout.agent_ids()
        self.couplings = _merge_coupling(plan)
        self.shared_vectors = _shared_vectors(self.couplings)
        self.evaluations = 0
        # Every group with one member (a team of a few agents): one state is evaluated on
        # floats, bit for bit as numpy would (stlagc_cli.expr.floats), at a fraction of numpy's
        # per-call overhead. Batches, and large families, stay vectorised.
        delta = self.smoothing.delta
        prepared = [scalar.prepare(plan.tasks[gf.index], delta) for gf in self.groups] if float_path else [None]
        ready = [p for p in prepared if p is not None]
        self.float_groups: list[FloatGroup] | None = None if len(ready) < len(prepared) else [
            (p, float(gf.rho_max[0]), float(gf.gamma_0[0]), float(gf.gamma_inf[0]), float(gf.l[0]))
            for p, gf in zip(ready, self.groups)]
        # A large family beside a few one-member tasks (the rooms: 996 rooms in one group, four
        # rooms with a task of their own): one state evaluates the one-member groups on
        # floats and the others vectorised, group by group in order, so the sums are the
        # numpy path's. At 1000 rooms the four small groups were 184 of a 407 us right-hand side.
        self.mixed_groups: list[tuple[GroupFunnel, FloatGroup | None]] | None = None
        if self.float_groups is None and any(p is not None for p in prepared):
            self.mixed_groups = [
                (gf, None if p is None or not all(gf.distinct) else
                 (p, float(gf.rho_max[0]), float(gf.gamma_0[0]), float(gf.gamma_inf[0]), float(gf.l[0])))
                for p, gf in zip(prepared, self.groups)]
        self._gamma_memo: tuple = (None, [])
        self._written_gradient = None if self.float_groups is None else weighted_gradient_function(
            [(task, rho_max) for task, rho_max, *_ in self.float_groups], plan.layout.n_state, EDGE)
        self.float_loop = FloatLoop.build(self)

    # ------------------------------------------------------------------ pieces
    def modulated_errors(self, x: np.ndarray, t: float) -> list[np.ndarray]:
        """``e_j`` for every active task, group by group (the funnel is ``-1 < e_j < 0``)."""
        return kernel.modulated_errors(self.groups, x, t)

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
        if self.float_groups is not None and x.ndim == 2 and 0 < x.shape[0] <= FLOAT_ROWS and np.ndim(t) == 0:
            try:  # a small batch at one time (the coloured Jacobian's states) row by row: the same numbers
                return np.array([self.weighted_gradient_list(row, t) for row in x.tolist()])
            except ArithmeticError:
                pass
        if self.mixed_groups is not None and x.ndim == 1:
            try:
                return self._weighted_gradient_mixed(x, t)
            except ArithmeticError:
                pass
        return kernel.weighted_gradient(self.groups, x, t)

    def _weighted_gradient_mixed(self, x: np.ndarray, t: float) -> np.ndarray:
        """:meth:`weighted_gradient` of one state, one-member groups on floats, the others by
        ``kernel.add_group_gradient``, in the groups' order (bitwise the numpy path)."""
        assert self.mixed_groups is not None  # weighted_gradient comes here only then
        acc = np.zeros(x.shape)
        xs = None
        for gf, one in self.mixed_groups:
            if one is None:
                kernel.add_group_gradient(acc, gf, x, t)
                continue
            xs = x.tolist() if xs is None else xs
            task, rho_max, g0, gi, l = one
            gamma = (g0 - gi) * float(np.exp(-l * t)) + gi
            coef, cols, grad = self._float_group_terms(task, rho_max, gamma, xs)
            for c, g in zip(cols, grad):
                acc[c] += coef * g
        return acc

    def _weighted_gradient_floats(self, x: np.ndarray, t: float) -> np.ndarray:
        """:meth:`weighted_gradient` of one state, every group of one member, on floats: the
        same operations in the same order (np.clip, then eps and J as below, then the scatter
        slot by slot), so the result is bitwise that of the numpy path."""
        return np.array(self.weighted_gradient_list(x.tolist(), t))

    def weighted_gradient_list(self, xs: list[float], t: float) -> list[float]:
        """The float weighted gradient as a list (:mod:`stlagc_cli.simulation.float_loop` reads it);
        written out as one function when every task is (``float_codegen.weighted_gradient_function``)."""
        if self._written_gradient is not None:
            return self._written_gradient(xs, self.smoothing.eta, self._float_gammas(t))
        # callers come here only with every group on floats (weighted_gradient, FloatLoop.build)
        assert self.float_groups is not None
        acc = [0.0] * len(xs)
        for (task, rho_max, *_), gamma in zip(self.float_groups, self._float_gammas(t)):
            coef, cols, grad = self._float_group_terms(task, rho_max, gamma, xs)
            for c, g in zip(cols, grad):
                acc[c] += coef * g
        return acc

    def _float_group_terms(self, task, rho_max: float, gamma: float, xs: list[float]):
        """``(J eps, columns, d rho / d x_columns)`` of a one-member group on floats, slot by
        slot and component by component: the order in which the numpy path adds them."""
        eta = self.smoothing.eta
        if task.gradient is not None:  # the task written out (expr/float_codegen.py): same numbers
            rho, grad = task.gradient(xs, eta)
            cols = task.flat_cols
        else:
            rho, grads = scalar.smooth_with_gradient(task, xs, eta)
            cols, grad = [], []
            for c, g in zip(task.cols, grads):
                cols.extend([c] if type(c) is int else c)
                grad.extend([g] if type(c) is int else g)
        e = scalar.clip((rho - rho_max) / gamma, -1.0 + EDGE, -EDGE)
        eps = float(np.log(-(e + 1.0) / e))
        J = -1.0 / (gamma * e * (1.0 + e))
        return J * eps, cols, grad

    def _float_gammas(self, t: float) -> list[float]:
        """``gamma_j(t)`` of every float group (as :meth:`GroupFunnel.gamma` computes it), kept
        for the last ``t``: a step's Newton iterations all evaluate at the same time."""
        assert self.float_groups is not None  # only the float path (every group on floats) reads it
        memo = self._gamma_memo  # one read: a sampling thread may replace it meanwhile (background.py)
        if memo[0] != t:
            memo = (t, [(g0 - gi) * float(np.exp(-l * t)) + gi for _, _, g0, gi, l in self.float_groups])
            self._gamma_memo = memo
        return memo[1]

    def inputs(self, x: np.ndarray, t: float, G: list[np.ndarray] | None = None) -> np.ndarray:
        """``u`` of shape ``(m,)`` (``(B, m)``) laid out family by family, member by member."""
        return kernel.family_inputs(self.families, x, self.weighted_gradient(x, t), self.m, self.saturation, G)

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
            scatter_add(h, batch.rows, val)
        return h

    # ------------------------------------------------------------------ vector field
    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        self.evaluations += 1 if x.ndim == 1 else x.shape[0]  # states evaluated
        if self.float_loop is not None and x.ndim == 1:
            try:
                return self.float_loop(t, x)
            except ArithmeticError:  # numpy's inf/nan semantics decide
                pass
        if self.mixed_groups is not None and x.ndim == 1:  # kernel.vector_field, the gradient mixed
            xdot, G = kernel.drift(self.families, self.coupling, x)
            u = kernel.family_inputs(self.families, x, self.weighted_gradient(x, t), self.m, self.saturation, G)
            return kernel.add_input(self.families, xdot, G, u, x)
        return kernel.vector_field(self.families, self.groups, self.coupling, self.m, self.saturation, t, x)

    def open_loop(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``f(x) + g(x) u + h(x)`` for a given input ``u``: this loop's plant driven by another
        controller (a deployment whose plant differs from the controller's model)."""
        xdot, G = kernel.drift(self.families, self.coupling, x)
        return kernel.add_input(self.families, xdot, G, u, x)

    def input_measures(self, x: np.ndarray) -> list[np.ndarray]:
        """Per family, the model's signed measure of ``g`` (``Model.input_margin``, ``(M,)``):
        zero, or a change of sign, where ``g g^T`` loses rank (Assumption ``assmp:lipschitz``)."""
        return kernel.input_measures(self.families, x)

    def funnel_margin(self, t: float, x: np.ndarray) -> float:
        """Smallest normalised distance ``min(e + 1, -e)`` of any agent to its funnel bounds."""
        if self.float_groups is not None and x.ndim == 1:
            try:
                return self._funnel_margin_floats(t, x)
            except ArithmeticError:
                pass
        return kernel.funnel_margin(self.groups, t, x)

    def _funnel_margin_floats(self, t: float, x: np.ndarray) -> float:
        assert self.float_groups is not None  # funnel_margin comes here only then
        xs = x.tolist()
        worst = np.inf
        eta = self.smoothing.eta
        for (task, rho_max, *_), gamma in zip(self.float_groups, self._float_gammas(t)):
            rho = task.value(xs, eta) if task.value is not None else scalar.smooth(task, xs, eta)
            e = (rho - rho_max) / gamma
            worst = min(worst, scalar.minimum(e + 1.0, -e))
        return worst


@dataclasses.dataclass(frozen=True, eq=False)
class CouplingBatch:
    """Coupling terms of one family with the same expression, stacked: ``h[rows] += node(x[cols])``."""

    rows: np.ndarray  # (M,) rows of x_dot
    node: Node
    cols: tuple[np.ndarray, ...]


def input_limits(plan: Plan, saturation: tuple[float, float] | None):
    """What the kernel saturates ``u`` with: ``saturation`` as given when no family has an
    ``inputs:`` entry (the hard global clip, unchanged); else one
    :class:`~stlagc_cli.simulation.kernel.InputLimits` over the whole input vector, with the
    blend ``options.simulation.input_smoothing`` times each component's range (times
    ``max(1, |bound|)`` for a one-sided limit, times the bound for a norm)."""
    limited = [(f.layout, f.limits) for f in plan.families if f.limits is not None]
    if not limited:
        return saturation
    m = plan.layout.n_input
    lower, upper, width = np.full(m, -np.inf), np.full(m, np.inf), np.zeros(m)
    frac = plan.options.simulation.input_smoothing
    norms = []
    for L, lim in limited:
        cols = slice(L.u_offset, L.u_offset + L.count * L.n_input)
        lower[cols], upper[cols] = np.tile(lim.lower, L.count), np.tile(lim.upper, L.count)
        both = np.isfinite(lim.lower) & np.isfinite(lim.upper)
        one = np.where(np.isfinite(lim.lower), np.abs(lim.lower),
                       np.where(np.isfinite(lim.upper), np.abs(lim.upper), 0.0))
        w = np.where(both, frac * (lim.upper - lim.lower), frac * np.maximum(1.0, one))
        width[cols] = np.tile(np.where(both, np.minimum(w, 0.5 * (lim.upper - lim.lower)), w), L.count)
        if np.isfinite(lim.norm):
            norms.append((L.u_offset, L.count, L.n_input, float(lim.norm), float(frac * lim.norm)))
    return kernel.InputLimits(lower, upper, width, tuple(norms), saturation)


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
    first: dict[int, list[tuple[int, Const]]] = {}  # id(v) -> (batch index, its constant r) per batch reading v
    out: dict[int, tuple[int, Node, int]] = {}
    for k, b in enumerate(batches):
        n = b.node
        if not isinstance(n, Op) or n.op != "item":
            continue
        index = n.args[1]
        if not isinstance(index, Const):
            continue
        inner = n.args[0]
        for j, index_j in first.setdefault(id(inner), []):
            if len(batches[j].cols) == len(b.cols) and all(
                    np.array_equal(p, q) for p, q in zip(batches[j].cols, b.cols)):
                out[k] = (j, inner, int(index.value))
                out.setdefault(j, (j, inner, int(index_j.value)))
                break
        else:
            first[id(inner)].append((k, index))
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
