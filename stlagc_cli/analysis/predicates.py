"""Analysis of each task's predicate functions: concavity, rho_opt and well-posedness.

Assumption ``assmprho1`` asks rho^psi to be concave (i) and well posed (ii: bounded
super-level sets); Assumption ``assmprho2`` asks ``rho_opt = sup rho^psi > 0``.

* Concavity is decided by disciplined-convex rules on the lowered tree
  (``stlagc_cli.expr.lowered.curvature``): a predicate ``lhs <= rhs`` is concave when
  ``rhs - lhs`` is; ``not mu`` negates it; conjunctions (min, soft-min) keep concavity.
* ``rho_opt`` is exact when every state read sits inside an ``abs``/``norm`` of an
  affine map and those maps can vanish together (one least-squares solve): the concave
  literals are then all maximal at that point. Otherwise it is found by concave
  maximisation (BFGS on the smooth robustness; SLSQP on the epigraph for the exact one).
* Well-posedness: the recession cone of a literal ``c - ||E z + b||`` is ``ker E``; the
  task is well posed when the stacked maps of all its literals have full column rank.

Members of a family share a template, so the work is done once per *class* of members
(same constants, same aliasing of the agents a template reads), not once per agent.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..expr.lowered import AFFINE, CONCAVE, CONST, Const, Leaf, Node, Op, convex_atoms, curvature, evaluate, gradient
from ..compiler.plan import TaskGroup
from .psi_robustness import Smoothing, soft_min


@dataclasses.dataclass(frozen=True)
class LiteralShape:
    curvature: str
    blame: object  # Span or None


@dataclasses.dataclass(frozen=True)
class GroupAnalysis:
    curvatures: tuple[LiteralShape, ...]
    rho_opt_exact: np.ndarray  # (M,)
    rho_opt_smooth: np.ndarray  # (M,)
    rho_opt_method: str  # "closed form" | "concave maximisation" | "unbounded"
    well_posed: np.ndarray  # (M,) bool
    unbounded_direction: tuple[str, ...] | None  # one recession direction, described


def _member_node(node: Node, m: int, M: int) -> Node:
    """The tree for member ``m`` alone: member-dependent constants sliced to that member."""
    if isinstance(node, Const):
        v = node.value
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == M and not (node.size > 1 and v.ndim == 1):
            return Const(v[m:m + 1], node.size, node.span)
        return node
    if isinstance(node, Leaf):
        return node
    return Op(node.op, tuple(_member_node(a, m, M) for a in node.args), node.size, node.span)


def _const_signature(node: Node, M: int, out: list) -> None:
    if isinstance(node, Const):
        v = node.value
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == M and not (node.size > 1 and v.ndim == 1):
            out.append(v.reshape(M, -1))
    elif isinstance(node, Op):
        for a in node.args:
            _const_signature(a, M, out)


def member_classes(group: TaskGroup) -> tuple[np.ndarray, np.ndarray]:
    """Representatives and class label of every member: equal constants and equal aliasing."""
    M = group.size
    cols = [c if c.ndim == 2 else c[:, None] for c in group.cols]
    parts: list[np.ndarray] = []
    for p in group.literals:
        _const_signature(p, M, parts)
    if len(cols) > 1:
        first = np.stack([c[:, 0] for c in cols], axis=1)
        alias = (first[:, :, None] == first[:, None, :]).reshape(M, -1)
        parts.append(alias.astype(float))
    if not parts:
        return np.zeros(1, np.int64), np.zeros(M, np.int64)
    sig = np.concatenate(parts, axis=1)
    _, reps, labels = np.unique(sig, axis=0, return_index=True, return_inverse=True)
    return reps.astype(np.int64), labels.reshape(-1).astype(np.int64)


class MemberProblem:
    """The literals of one member as functions of a compact vector ``z`` of its states."""

    def __init__(self, group: TaskGroup, m: int):
        M = group.size
        flat = [np.atleast_1d(c[m]) for c in group.cols]  # (1,) or (k,) columns per slot
        if flat:
            self.columns, inverse = np.unique(np.concatenate(flat), return_inverse=True)
        else:
            self.columns, inverse = np.zeros(0, np.int64), np.zeros(0, np.int64)
        self.local, k = [], 0
        for c in flat:
            self.local.append(inverse[k:k + len(c)])
            k += len(c)
        self.literals = [_member_node(p, m, M) for p in group.literals]
        self.affine: list[tuple[np.ndarray, float] | None] = [None] * len(self.literals)

    def use_affine_forms(self, vec: list[bool]) -> bool:
        """Evaluate each affine literal as ``a @ z + c`` from now on; True when all are affine.

        An affine literal's gradient is constant, so one reverse sweep at ``z = 0`` gives its
        whole form. The optimisers evaluate the literals thousands of times, and a written-out
        average (``(x[1] + ... + x[500]) / 500``) is a tree of a thousand nodes: its form costs
        one dot product. The closed-form path never calls this and evaluates the trees.
        """
        q = len(self.columns)
        leaves = self._leaves(np.zeros(q), vec)
        for l, p in enumerate(self.literals):
            if curvature(p)[0] not in (AFFINE, CONST):
                continue
            v, gs = gradient(p, leaves, 0.0)
            a = np.zeros(q)
            for idx, g in zip(self.local, gs):
                if g is not None:
                    np.add.at(a, idx, np.asarray(g).reshape(-1))
            self.affine[l] = (a, float(np.asarray(v).reshape(-1)[0]))
        return all(f is not None for f in self.affine)

    def _leaves(self, z: np.ndarray, slot_vector: list[bool]) -> list[np.ndarray]:
        return [z[idx][None, :] if vec else z[idx] for idx, vec in zip(self.local, slot_vector)]

    def values(self, z: np.ndarray, smoothing: float, vec: list[bool]) -> np.ndarray:
        leaves = self._leaves(z, vec)
        return np.array([float(form[0] @ z + form[1]) if form is not None
                         else float(np.asarray(evaluate(p, leaves, smoothing)).reshape(-1)[0])
                         for p, form in zip(self.literals, self.affine)])

    def grads(self, z: np.ndarray, smoothing: float, vec: list[bool]) -> tuple[np.ndarray, np.ndarray]:
        leaves = self._leaves(z, vec)
        vals, G = [], np.zeros((len(self.literals), len(z)))
        for l, p in enumerate(self.literals):
            form = self.affine[l]
            if form is not None:
                vals.append(float(form[0] @ z + form[1]))
                G[l] = form[0]
                continue
            v, gs = gradient(p, leaves, smoothing)
            vals.append(float(np.asarray(v).reshape(-1)[0]))
            for idx, g in zip(self.local, gs):
                if g is not None:
                    np.add.at(G[l], idx, np.asarray(g).reshape(-1))
        return np.array(vals), G


def _atom_system(prob: MemberProblem, vec: list[bool]) -> tuple[np.ndarray, np.ndarray] | None:
    """Stacked affine maps ``E z + b`` inside every abs/norm of every literal."""
    rows_E, rows_b = [], []
    q = len(prob.columns)
    for p in prob.literals:
        for atom in convex_atoms(p):
            arg = atom.args[0]
            size = arg.size
            for r in range(size):
                node = arg if size == 1 else Op("item", (arg, Const(float(r))), 1)
                z0 = np.zeros(q)
                leaves = prob._leaves(z0, vec)
                v, gs = gradient(node, leaves)
                e = np.zeros(q)
                for idx, g in zip(prob.local, gs):
                    if g is not None:
                        np.add.at(e, idx, np.asarray(g).reshape(-1))
                rows_E.append(e)
                rows_b.append(float(np.asarray(v).reshape(-1)[0]))
    if not rows_E:
        return None
    return np.array(rows_E), np.array(rows_b)


def _leaves_inside_atoms(node: Node, inside: bool = False) -> bool:
    if isinstance(node, Leaf):
        return inside
    if isinstance(node, Const):
        return True
    now = inside or (node.rules is not None and node.rules[0].convex_atom)  # abs, norm (ops.OPS)
    return all(_leaves_inside_atoms(a, now) for a in node.args)


def analyse_group(group: TaskGroup, x0: np.ndarray, smoothing: Smoothing) -> GroupAnalysis:
    # The optimiser may probe points outside a predicate's domain (sqrt, log of negatives):
    # those evaluate to nan and are rejected, with no RuntimeWarning for the user.
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return _analyse_group(group, x0, smoothing)


def _analyse_group(group: TaskGroup, x0: np.ndarray, smoothing: Smoothing) -> GroupAnalysis:
    M = group.size
    shapes = tuple(LiteralShape(*curvature(p)) for p in group.literals)
    if not group.literals:
        inf = np.full(M, np.inf)
        return GroupAnalysis(shapes, inf, inf, "trivial", np.ones(M, bool), None)
    concave = all(s.curvature in (CONCAVE, AFFINE, CONST) for s in shapes)
    reps, labels = member_classes(group)
    vec = [c.ndim == 2 for c in group.cols]
    opt_e, opt_s = np.empty(len(reps)), np.empty(len(reps))
    wp = np.ones(len(reps), bool)
    method, direction = "closed form", None
    for k, m in enumerate(reps):
        prob = MemberProblem(group, int(m))
        system = _atom_system(prob, vec)
        z_start = x0[prob.columns]
        closed = concave and system is not None and all(_leaves_inside_atoms(p) for p in prob.literals)
        if closed and system is not None:  # (closed implies a system: the test above)
            E, b = system
            z_star, *_ = np.linalg.lstsq(E, -b, rcond=None)
            closed = np.allclose(E @ z_star + b, 0.0, atol=1e-9 * (1 + np.abs(b).max()))
        if closed:
            opt_e[k] = prob.values(z_star, 0.0, vec).min()
            opt_s[k] = soft_min(prob.values(z_star, smoothing.delta, vec)[:, None], smoothing.eta, weights=False)[0][0]
            rank = np.linalg.matrix_rank(E) if E.size else 0
            wp[k] = rank == len(prob.columns)
            if not wp[k] and direction is None:
                _, _, vt = np.linalg.svd(E)
                d = vt[-1]
                direction = tuple(f"{c}:{v:+.3g}" for c, v in zip(prob.columns.tolist(), d) if abs(v) > 1e-9)
        else:
            method = "concave maximisation" if concave else "not concave"
            opt_e[k], opt_s[k], wp[k] = _maximise(prob, z_start, smoothing, vec)
            if not np.isfinite(opt_s[k]):
                method = "unbounded"
    return GroupAnalysis(shapes, opt_e[labels], opt_s[labels], method, wp[labels], direction)


def _soft(prob: MemberProblem, z: np.ndarray, smoothing: Smoothing, vec) -> tuple[float, np.ndarray]:
    """Soft-min of the literals (kinks smoothed by ``delta``) and its gradient in ``z``."""
    vals, G = prob.grads(z, smoothing.delta, vec)
    value, w = soft_min(vals, smoothing.eta)
    return float(value), (G[0] if w is None else w @ G)


def _ascend(prob: MemberProblem, z0: np.ndarray, stages, vec) -> tuple[np.ndarray, float]:
    """Maximise the soft-min of the literals by BFGS; on failure, stage by stage (a continuation).

    ``|.|`` and ``||.||`` are not differentiable where they vanish, and a concave optimum
    often sits exactly there (a goal disc inside a larger safe disc): BFGS's line search
    then fails on its first step and returns the starting point, which made a satisfiable
    task look unsatisfiable. So when BFGS on the function asked for (the last stage) does
    not converge, each stage (a :class:`Smoothing`) is run from the previous stage's result, every
    one smoother than the next; the best point every run evaluated is kept (a valid lower
    bound on the supremum).
    """
    z = np.asarray(z0, float)

    def run(z, smoothing):
        best = [z, _soft(prob, z, smoothing, vec)[0]]

        def neg(w):
            v, g = _soft(prob, w, smoothing, vec)
            if np.isfinite(v) and v > best[1]:
                best[0], best[1] = w.copy(), v
            return -v, -g

        from scipy import optimize  # here: closed-form tasks (every shipped spec) never pay its import

        res = optimize.minimize(neg, z, jac=True, method="BFGS", options={"maxiter": 500, "gtol": 1e-10})
        return best[0], best[1], bool(res.success)

    def unbounded(z, value):
        return not np.isfinite(value) or value > 1e8 or np.linalg.norm(z - z0) > 1e8

    z, value, ok = run(z, stages[-1])
    if ok or unbounded(z, value):
        return z, (np.inf if unbounded(z, value) else value)
    first = z
    for stage in stages:
        z, v, _ = run(z, stage)
        if unbounded(z, v):
            return z, np.inf
    if v < value:  # the continuation never loses the plain run's best point
        z, v = first, value
    return z, v


def _affine_unbounded(prob: MemberProblem) -> bool:
    """Whether ``sup_z min_l a_l @ z + c_l`` is infinite: the linear programme ``max t`` subject
    to ``a_l @ z + c_l >= t`` (HiGHS) is unbounded."""
    from scipy import optimize  # here: closed-form tasks never pay its import (see _ascend)

    A = np.array([form[0] for form in prob.affine if form is not None])
    c = np.array([form[1] for form in prob.affine if form is not None])
    q = A.shape[1]
    objective = np.zeros(q + 1)
    objective[q] = -1.0
    lp = optimize.linprog(objective, A_ub=np.hstack([-A, np.ones((len(c), 1))]), b_ub=c,
                          bounds=[(None, None)] * (q + 1), method="highs")
    return lp.status == 3


def _maximise(prob: MemberProblem, z0: np.ndarray, smoothing: Smoothing, vec) -> tuple[float, float, bool]:
    """Concave maximisation: BFGS on the smooth robustness, SLSQP epigraph for the exact one.

    When every literal is affine, the supremum of their minimum is a linear programme; an
    unbounded one is said at once (BFGS would walk to 1e8 first, thousands of evaluations).
    """
    if prob.use_affine_forms(vec) and _affine_unbounded(prob):
        return np.inf, np.inf, False
    warm = [Smoothing(smoothing.eta, d) for d in (1.0, 1e-2, 1e-4, 1e-6) if d > smoothing.delta]
    z_s, smooth_opt = _ascend(prob, z0, warm + [smoothing], vec)
    if not np.isfinite(smooth_opt):
        return np.inf, np.inf, False
    q = len(z0)

    def cons(w):
        return prob.values(w[:q], 0.0, vec) - w[q]

    def epigraph(z):
        from scipy import optimize  # here: closed-form tasks never pay its import (see _ascend)

        at = float(prob.values(z, 0.0, vec).min())
        ex = optimize.minimize(lambda w: -w[q], np.concatenate([z, [at]]), method="SLSQP",
                               constraints=[{"type": "ineq", "fun": cons}], options={"maxiter": 300, "ftol": 1e-12})
        return max(float(-ex.fun) if ex.success else -np.inf, at), bool(ex.success)

    exact_opt, ok = epigraph(z_s)
    if not ok:  # a kink at the optimum: sharpen the soft-min and unsmooth the kinks step by step, then retry
        sharper = [Smoothing(max(smoothing.eta, 1e2), 1e-2), Smoothing(1e4, 1e-4), Smoothing(1e6, 1e-6),
                   Smoothing(1e8, 1e-8)]
        z_e, _ = _ascend(prob, z_s, sharper, vec)
        exact_opt = max(exact_opt, epigraph(z_e)[0])
    res_x = z_s
    # Well-posed iff the smooth robustness falls off in every direction from its maximiser.
    well = True
    for d in np.vstack([np.eye(q), -np.eye(q)]):
        far = prob.values(res_x + 1e6 * d, smoothing.delta, vec)
        if soft_min(far[:, None], smoothing.eta, weights=False)[0][0] > smooth_opt - 1.0:
            well = False
            break
    return exact_opt, smooth_opt, well
