"""Robustness of the non-temporal formulas (Sec. II-A): exact vs smooth, gradients, vectorisation.

* smoothing (the paper's soft-min for conjunctions, ``sqrt(s^2 + delta^2)`` for ``|.|`` and
  ``||.||``) never raises a concave predicate: smooth <= exact, for random disciplined-concave
  expression trees and for the shipped scenarios' task groups;
* the reverse-mode gradient of ``stlagc_cli.expr.lowered`` agrees with central finite differences
  (random smooth expression trees, and the assembled drho/dx of whole task groups);
* soft-min -> min as eta grows, with the bound ``min - ln(L)/eta <= softmin <= min``;
* evaluating a family at once equals evaluating member by member, and a batch of states
  equals state by state.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from tests.helpers.funnel_reference import softmin as softmin_ref
from stlagc_cli.analysis import psi_robustness as robustness
from stlagc_cli.analysis.psi_robustness import Smoothing
from stlagc_cli.expr.lowered import AFFINE, CONCAVE, CONST, Const, Leaf, Op, curvature, evaluate, gradient
from stlagc_cli.pipeline import check

SPECS = Path(__file__).resolve().parent.parent / "specs"
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
M = 3  # members evaluated at once by every random tree


@pytest.fixture(scope="module")
def robots():
    return check(SPECS / "robots.yaml").plan


@pytest.fixture(scope="module")
def rooms():
    return check(SPECS / "rooms.yaml", {"N": 12}).plan


# --------------------------------------------------------------------- random expression trees
# Leaf slots: 0 and 1 scalar (M,), 2 a 2-vector (M, 2).
SLOTS = [(M,), (M,), (M, 2)]
small = st.integers(-30, 30).map(lambda k: k / 10)
positive = st.integers(1, 30).map(lambda k: k / 10)


def item(node, r):
    return Op("item", (node, Const(float(r))), 1)


@st.composite
def affine(draw):
    """sum_k w_k * leaf_k + c, possibly through deg(), with member-dependent constants."""
    terms = []
    for leaf in (Leaf(0), Leaf(1), item(Leaf(2, 2), 0), item(Leaf(2, 2), 1)):
        w = draw(small)
        if w != 0:
            if draw(st.integers(0, 5)) == 0:  # through deg(), as in the robots' heading literals
                leaf, w = Op("deg", (leaf,), 1), w / 60
            terms.append(Op("mul", (Const(w), leaf), 1))
    c = np.array([draw(small) for _ in range(M)])  # one constant per member, as lowering emits
    out = Const(c)
    for t in terms:
        out = Op("add", (out, t), 1)
    return out


@st.composite
def convex(draw, depth=2):
    k = draw(st.integers(0, 5 if depth > 0 else 2))
    if k == 0:
        return Op("abs", (draw(affine()),), 1)
    if k == 1:
        return Op("norm", (Op("vec", (draw(affine()), draw(affine())), 2),), 1)
    if k == 2:  # ||x_vec - c||, a vector leaf minus a constant vector
        return Op("norm", (Op("sub", (Leaf(2, 2), Const(np.array([draw(small), draw(small)]), 2)), 2),), 1)
    if k == 3:
        return Op("max", (draw(convex(depth - 1)), draw(convex(depth - 1))), 1)
    if k == 4:
        return Op("add", (draw(convex(depth - 1)), Op("mul", (Const(draw(positive)), draw(convex(depth - 1))), 1)), 1)
    return Op("pow", (draw(affine()), Const(2.0)), 1)


@st.composite
def concave(draw, depth=2):
    k = draw(st.integers(0, 4 if depth > 0 else 1))
    if k == 0:  # c - convex: the shape of every predicate 'convex <= c'
        return Op("sub", (Const(draw(positive)), draw(convex(depth))), 1)
    if k == 1:
        return Op("neg", (draw(convex(depth)),), 1)
    if k == 2:
        return Op("min", (draw(concave(depth - 1)), draw(concave(depth - 1))), 1)
    if k == 3:
        return Op("add", (draw(concave(depth - 1)), draw(affine())), 1)
    return Op("mul", (Const(draw(positive)), draw(concave(depth - 1))), 1)


leaves_strategy = st.tuples(*[hnp.arrays(np.float64, s, elements=st.floats(-5, 5, allow_subnormal=False))
                              for s in SLOTS])


@settings(max_examples=150, **SETTINGS)
@given(st.lists(concave(), min_size=1, max_size=3), leaves_strategy,
       st.sampled_from([1e-3, 0.05, 0.5, 2.0]), st.sampled_from([0.5, 3.0, 10.0, 100.0]))
def test_smooth_robustness_never_exceeds_exact(literals, leaves, delta, eta):
    leaves = list(leaves)
    for p in literals:  # the generator's trees are concave by the DCP rules the tool uses
        assert curvature(p)[0] in (CONCAVE, AFFINE, CONST)
    exact = np.stack([np.broadcast_to(evaluate(p, leaves, 0.0), (M,)) for p in literals])
    smooth = np.stack([np.broadcast_to(evaluate(p, leaves, delta), (M,)) for p in literals])
    tol = 1e-12 * (1 + np.abs(exact))
    assert np.all(smooth <= exact + tol)  # sqrt(s^2 + delta^2) >= |s| enters with a minus sign
    rho_exact = exact.min(axis=0)
    rho_smooth = robustness.soft_min(smooth, eta)[0]
    assert np.all(rho_smooth <= rho_exact + 1e-12 * (1 + np.abs(rho_exact)))
    # and the lowering is bounded: each smoothed atom moves by at most delta, soft-min by ln(L)/eta
    assert np.all(robustness.soft_min(exact, eta)[0] >= rho_exact - math.log(len(literals)) / eta - 1e-12)


@pytest.mark.parametrize("spec, sets", [("robots.yaml", None), ("rooms.yaml", {"N": 12}),
                                        ("example1.yaml", None), ("unicycles.yaml", None)])
def test_smooth_below_exact_on_shipped_task_groups(spec, sets):
    plan = check(SPECS / spec, sets).plan
    rng = np.random.default_rng(7)
    X = plan.x0 + rng.normal(scale=3.0, size=(400, plan.x0.size))
    X[:50] = plan.x0  # include the initial state itself
    for t in plan.tasks:
        ex = robustness.exact(t, X)
        assert ex.shape == (400, t.size)
        for eta in (1.0, 10.0, 1e3):
            for delta in (0.0, 0.05, 1.0):
                sm = robustness.smooth(t, X, Smoothing(eta, delta))
                assert np.all(sm <= ex + 1e-12), (t.text, eta, delta)
                if len(t.literals) == 1 and delta == 0.0:
                    assert np.array_equal(sm, ex)  # no conjunction, no smoothing: identical


# --------------------------------------------------------------------- gradients
@st.composite
def smooth_tree(draw, depth=3):
    """Trees of differentiable operations (abs/norm are evaluated with smoothing > 0)."""
    if depth == 0 or draw(st.integers(0, 3)) == 0:
        k = draw(st.integers(0, 3))
        if k == 3:
            return Const(np.array([draw(small) for _ in range(M)]))
        return Leaf(k) if k < 2 else item(Leaf(2, 2), draw(st.integers(0, 1)))
    op = draw(st.sampled_from(["add", "sub", "mul", "div", "sin", "cos", "exp", "deg", "rad", "neg", "abs",
                               "norm", "pow", "sqrt", "log", "max", "min", "normvec"]))
    a = draw(smooth_tree(depth - 1))
    if op in ("add", "sub", "mul", "max", "min"):
        return Op(op, (a, draw(smooth_tree(depth - 1))), 1)
    if op == "div":  # a / (1 + b^2): never divides by zero
        b = draw(smooth_tree(depth - 1))
        return Op("div", (a, Op("add", (Const(1.0), Op("mul", (b, b), 1)), 1)), 1)
    if op == "exp":
        return Op("exp", (Op("mul", (Const(0.2), a), 1),), 1)
    if op in ("sqrt", "log"):  # of 1 + a^2 > 0
        return Op(op, (Op("add", (Const(1.0), Op("mul", (a, a), 1)), 1),), 1)
    if op == "pow":
        return Op("pow", (a, Const(float(draw(st.integers(2, 3))))), 1)
    if op == "normvec":  # a 2-vector built from a scalar tree and the vector leaf
        v = Op("add", (Leaf(2, 2), Op("vec", (a, draw(smooth_tree(depth - 1))), 2)), 2)
        return Op("norm", (v,), 1)
    return Op(op, (a,), 1)


def _fd(node, leaves, delta, slot, idx, h):
    lp = [v.copy() for v in leaves]
    lm = [v.copy() for v in leaves]
    lp[slot][idx] += h
    lm[slot][idx] -= h
    fp = np.broadcast_to(evaluate(node, lp, delta), (M,))
    fm = np.broadcast_to(evaluate(node, lm, delta), (M,))
    return (fp - fm) / (2 * h)


def _kinks_far(node, leaves, h, delta):
    """min/max: the two arguments must not cross within the finite-difference step (with
    the smoothing the gradient is taken at: max(exp(0.2 x), |x|) ties at x = 0 for delta = 1)."""
    if isinstance(node, Op):
        if node.op in ("min", "max"):
            a = np.asarray(evaluate(node.args[0], leaves, delta), float)
            b = np.asarray(evaluate(node.args[1], leaves, delta), float)
            if np.any(np.abs(a - b) < 1e-3):
                return False
        return all(_kinks_far(x, leaves, h, delta) for x in node.args)
    return True


@settings(max_examples=200, **SETTINGS)
@given(smooth_tree(), st.tuples(*[hnp.arrays(np.float64, s, elements=st.floats(-2, 2, allow_subnormal=False))
                                  for s in SLOTS]), st.sampled_from([0.05, 0.3, 1.0]))
def test_reverse_mode_gradient_matches_central_differences(node, leaves, delta):
    leaves = [np.array(v) for v in leaves]
    h = 1e-6
    far = _kinks_far(node, leaves, h, delta)
    event("rejected: a kink within h of the state" if not far else "kinks far from the state")
    assume(far)
    value, grads = gradient(node, leaves, delta)
    value = np.broadcast_to(value, (M,))
    finite = bool(np.all(np.isfinite(value)))
    if not finite:  # exp(exp(...)) of a degree value overflows: float arithmetic, not a gradient error
        event("rejected: the value overflows")
    assume(finite)
    moderate = bool(np.all(np.abs(value) < 1e6))
    if not moderate:
        event("rejected: |value| >= 1e6 (difference quotients meaningless)")
    assume(moderate)
    assert np.allclose(value, np.broadcast_to(evaluate(node, leaves, delta), (M,)))
    for slot, shape in enumerate(SLOTS):
        g = grads[slot]
        assert g is None or g.shape == shape
        for idx in np.ndindex(*shape):
            fd = _fd(node, leaves, delta, slot, idx, h)
            # member m's value depends on member m's leaves only
            m = idx[0]
            got = 0.0 if g is None else g[idx]
            scale = 1 + np.abs(fd[m]) + np.abs(got)
            roundoff = 1e-15 * (1 + np.abs(value).max()) / h
            # the difference quotient itself must be trustworthy: a function such as
            # sin(exp(11 x)) turns by a radian within h, and then h and 2h disagree
            resolved = abs(fd[m] - _fd(node, leaves, delta, slot, idx, 2 * h)[m]) <= 1e-6 * scale + 10 * roundoff
            if not resolved:
                event("rejected: the difference quotient is unresolved (h and 2h disagree)")
            assume(resolved)
            assert abs(got - fd[m]) <= 1e-5 * scale + 10 * roundoff, (slot, idx, got, fd[m])
            others = np.delete(fd, m)
            assert np.all(np.abs(others) <= 1e-6 * (1 + np.abs(value).max()))


def dense_gradient(group, x, eta, delta):
    """Assemble d rho_m / d x (M, n) from the per-slot gradients of smooth_with_gradient."""
    rho, grads = robustness.smooth_with_gradient(group, x, Smoothing(eta, delta))
    D = np.zeros((group.size, x.size))
    rows = np.arange(group.size)
    for cols, g in zip(group.cols, grads):
        if cols.ndim == 1:
            np.add.at(D, (rows, cols), g)
        else:
            np.add.at(D, (np.repeat(rows, cols.shape[1]), cols.reshape(-1)), g.reshape(-1))
    return rho, D


@pytest.mark.parametrize("which", ["robots", "rooms"])
@pytest.mark.parametrize("eta, delta", [(10.0, 0.05), (2.0, 0.5), (50.0, 0.01), (10.0, 0.0)])
def test_task_group_gradients_match_central_differences(which, eta, delta, request):
    plan = request.getfixturevalue(which)
    rng = np.random.default_rng(11)
    h = 1e-6
    for _trial in range(3):
        x = plan.x0 + rng.normal(scale=1.0, size=plan.x0.size)  # generic: no kink within h when delta = 0
        for t in plan.tasks:
            rho, D = dense_gradient(t, x, eta, delta)
            smoothing = Smoothing(eta, delta)
            assert np.allclose(rho, robustness.smooth(t, x, smoothing), rtol=1e-12, atol=1e-12)
            fd = np.zeros_like(D)
            for c in range(x.size):
                e = np.zeros(x.size)
                e[c] = h
                fd[:, c] = (robustness.smooth(t, x + e, smoothing) - robustness.smooth(t, x - e, smoothing)) / (2 * h)
            assert np.allclose(D, fd, rtol=1e-5, atol=1e-6), (t.text, np.abs(D - fd).max())
            # the gradient is sparse in the paper's sense: member m reads only the agents of its task
            reads = np.zeros_like(D, bool)
            for cols in t.cols:
                c2 = cols if cols.ndim == 2 else cols[:, None]
                reads[np.repeat(np.arange(t.size), c2.shape[1]), c2.reshape(-1)] = True
            assert np.all(D[~reads] == 0)


# --------------------------------------------------------------------- soft-min
@settings(max_examples=200, **SETTINGS)
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 6), st.integers(1, 4)),
                  elements=st.floats(-50, 50, allow_subnormal=False)))
def test_soft_min_tends_to_min(values):
    L = values.shape[0]
    m = values.min(axis=0)
    prev = None
    for eta in (0.1, 1.0, 10.0, 100.0, 1e4, 1e8):
        s = robustness.soft_min(values, eta)[0]
        assert s.shape == m.shape and np.all(np.isfinite(s))
        assert np.all(s <= m + 1e-12 * (1 + np.abs(m)))
        assert np.all(s >= m - math.log(L) / eta - 1e-9 * (1 + np.abs(m)))
        if prev is not None:
            assert np.all(s >= prev - 1e-9 * (1 + np.abs(m)))  # non-decreasing in eta
        prev = s
    assert np.allclose(robustness.soft_min(values, 1e8)[0], m, atol=1e-7)
    # the paper's formula, written naively, where it does not overflow
    for eta in (0.5, 3.0):
        for k in range(values.shape[1]):
            assert robustness.soft_min(values, eta)[0][k] == pytest.approx(softmin_ref(values[:, k], eta),
                                                                       rel=1e-9, abs=1e-9)


def test_soft_min_is_stable_where_the_naive_formula_overflows():
    v = np.array([[800.0, -800.0], [801.0, -799.0]])
    s = robustness.soft_min(v, 10.0)[0]
    assert np.all(np.isfinite(s))
    assert s == pytest.approx([800 - math.log(1 + math.exp(-10)) / 10, -800 - math.log(1 + math.exp(-10)) / 10])
    assert robustness.soft_min(np.array([[2.0, 2.0], [2.0, 2.0]]), 10.0)[0] == pytest.approx([2 - math.log(2) / 10] * 2)


# --------------------------------------------------------------------- vectorisation
def by_hand_rooms(X, N):
    """Per room, from the scenario text (Sec. V-A), one room at a time."""
    T = lambda k: X[..., (k - 1) % N]  # noqa: E731
    out = {}
    out[1] = np.minimum.reduce([2 - abs(T(1) - T(N - 1)), 2 - abs(T(1) - T(3)), 0.5 - abs(T(1) - 23)])
    out[2] = np.minimum.reduce([2 - abs(T(2) - T(N)), 2 - abs(T(2) - T(4)), 0.5 - abs(T(2) - 29)])
    for i in range(3, N - 1):
        out[i] = 2 - abs(T(i) - T(i + 2))
    out[N - 1] = 0.5 - abs(T(N - 1) - 23)
    out[N] = 0.5 - abs(T(N) - 29)
    return out


def by_hand_robots(X):
    p = lambda k: X[..., 3 * (k - 1):3 * (k - 1) + 2]  # noqa: E731
    th = lambda k: X[..., 3 * (k - 1) + 2] * 180 / np.pi  # noqa: E731
    n = lambda v: np.linalg.norm(v, axis=-1)  # noqa: E731
    return {1: np.minimum(1 - n(p(1) - p(2)), 1 - n(p(1) - p(3))),
            2: np.minimum(1 - n(p(2) - p(3)), 7.5 - abs(th(2) - th(3))),
            3: np.minimum(0.1 - n(p(3) - np.array([14, 7])), 7.5 - abs(th(3))),
            4: np.minimum(0.1 - n(p(4) - np.array([14, 7.5])), 7.5 - abs(th(4))),
            5: 1 - n(p(5) - p(4))}


@settings(max_examples=40, **SETTINGS)
@given(st.integers(1, 5), st.integers(0, 2**31 - 1))
def test_family_evaluation_equals_per_agent_evaluation(rooms, robots, K, seed):
    rng = np.random.default_rng(seed)
    for plan, hand in ((rooms, lambda X: by_hand_rooms(X, 12)), (robots, by_hand_robots)):
        X = plan.x0 + rng.normal(scale=4.0, size=(K, plan.x0.size))
        expected = hand(X)
        ids = plan.layout.agent_ids()
        for t in plan.tasks:
            got = robustness.exact(t, X)  # (K, M): the whole task rule at once
            assert got.shape == (K, t.size)
            for m, a in enumerate(t.agents):
                assert np.allclose(got[:, m], expected[int(ids[a])], rtol=1e-13, atol=1e-12), (t.text, ids[a])
            for k in range(K):  # one state at a time gives the same numbers
                assert np.array_equal(robustness.exact(t, X[k]), got[k])
                rooms = Smoothing(10.0, 0.05)
                assert np.allclose(robustness.smooth(t, X[k], rooms), robustness.smooth(t, X, rooms)[k],
                                   rtol=1e-14, atol=1e-14)
            lv = robustness.literal_values(t, X)
            assert lv.shape == (len(t.literals), K, t.size)


def test_exact_robustness_at_the_rooms_initial_state(rooms):
    # Sec. V-A initial temperatures: rho(x0) = 2 for phi_i (equal temperatures two rooms apart)
    hand = by_hand_rooms(rooms.x0, 12)
    for t in rooms.tasks:
        got = robustness.exact(t, rooms.x0)
        ids = rooms.layout.agent_ids()[t.agents]
        assert got.tolist() == pytest.approx([float(hand[int(i)]) for i in ids])
    phi_i = next(t for t in rooms.tasks if t.size == 12 - 4)
    assert np.all(robustness.exact(phi_i, rooms.x0) == 2.0)


def test_smoothing_is_read_from_the_scenario_options_as_one_value():
    """eta (options.soft_min) and delta (options.smoothing) travel together: rooms.yaml sets
    smoothing 0.05 and keeps the default soft_min 10; robots.yaml sets soft_min 10, no smoothing."""
    rooms = check(SPECS / "rooms.yaml", {"N": 20.0})
    assert robustness.Smoothing.of(rooms.plan.options) == Smoothing(10.0, 0.05)
    robots = check(SPECS / "robots.yaml", {})
    assert robustness.Smoothing.of(robots.plan.options) == Smoothing(10.0, 0.0)
    task = rooms.plan.tasks[0]
    x = rooms.plan.x0
    # delta = 0 is the exact kinks: the literals of the exact robustness, soft-min'd
    assert np.array_equal(robustness.smooth(task, x, Smoothing(10.0, 0.0)),
                          robustness.soft_min(robustness.literal_values(task, x), 10.0)[0])
