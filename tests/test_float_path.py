"""The float path (``stlagc_cli.expr.floats``, ``stlagc_cli.simulation.float_loop``) is the numpy path, bit for bit.

Small teams are evaluated on Python floats because numpy's per-call overhead dominates
arrays of a few elements. The claim that makes this safe is exactness: the same values as
the vectorised path, so no trajectory, verdict or emitted program depends on which path
ran. Here that claim is tested on random expression trees (hypothesis), on every shipped
scenario and test scenario at random states, and on whole runs; and the solver shortcut
(``LeanBDF``) against scipy's own BDF.
"""

from __future__ import annotations

import collections
import dataclasses
import glob
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from scipy.integrate import BDF

from stlagc_cli.expr import lowered as exprs
from stlagc_cli.analysis import psi_robustness as robustness
from stlagc_cli.expr import floats as scalar
from stlagc_cli.simulation import integrate as simulate
from stlagc_cli.simulation.controller import ClosedLoop
from stlagc_cli.expr.lowered import Const, Leaf, Op
from stlagc_cli.pipeline import check

ROOT = Path(__file__).resolve().parents[1]

# ----------------------------------------------------------------------------- random trees
# Three leaf slots of one member: a scalar, a 2-vector, another scalar.
COLS = (np.array([0]), np.array([[1, 2]]), np.array([3]))
SIZES = (1, 2, 1)
finite = st.floats(min_value=-50, max_value=50, allow_nan=False, width=64)
special = st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 3.0])
values = st.one_of(finite, special)


def _leaf(slot):
    return Leaf(slot, SIZES[slot])


UNARY = ["neg", "abs", "deg", "rad", "sin", "cos", "tan", "exp", "log", "sqrt"]
BINARY = ["add", "sub", "mul", "div", "min", "max", "atan2"]  # pow: see test_pow_keeps_the_numpy_path


@st.composite
def nodes(draw, size: int, depth: int):
    """A lowered tree of value size ``size`` (1 or 2), at most ``depth`` operators deep."""
    if depth == 0 or draw(st.integers(0, 4)) == 0:
        if size == 1:
            return draw(st.one_of(st.sampled_from([0, 2]).map(_leaf), values.map(Const)))
        return draw(st.one_of(st.just(_leaf(1)), st.tuples(values, values).map(lambda v: Const(np.array(v), 2))))
    sub = depth - 1
    if size == 1:
        kind = draw(st.sampled_from(["unary", "binary", "norm", "item"]))
        if kind == "unary":
            return Op(draw(st.sampled_from(UNARY)), (draw(nodes(1, sub)),), 1)
        if kind == "binary":
            return Op(draw(st.sampled_from(BINARY)), (draw(nodes(1, sub)), draw(nodes(1, sub))), 1)
        if kind == "norm":
            return Op("norm", (draw(nodes(2, sub)),), 1)
        return Op("item", (draw(nodes(2, sub)), Const(float(draw(st.sampled_from([0, 1, -1]))))), 1)
    kind = draw(st.sampled_from(["vv", "sv", "vs", "unary", "vec"]))
    if kind == "vec":
        return Op("vec", (draw(nodes(1, sub)), draw(nodes(1, sub))), 2)
    if kind == "unary":
        return Op(draw(st.sampled_from(["neg", "abs", "deg", "sin"])), (draw(nodes(2, sub)),), 2)
    a = draw(nodes(1 if kind == "sv" else 2, sub))
    b = draw(nodes(1 if kind == "vs" else 2, sub))
    return Op(draw(st.sampled_from(BINARY)), (a, b), 2)


trees = st.tuples(nodes(1, 6), nodes(2, 6))
states = st.tuples(values, values, values, values)


def _numpy_leaves(x):
    x = np.asarray(x, float)
    return [x[c] for c in COLS]


def _show(node) -> str:
    """A tree, compactly (hypothesis' repr of a falsifying tree is mostly spans)."""
    if isinstance(node, Const):
        return repr(np.asarray(node.value).tolist())
    if isinstance(node, Leaf):
        return f"leaf{node.slot}"
    return f"{node.op}(" + ", ".join(_show(a) for a in node.args) + ")"


def _same(a, b) -> bool:
    """Bitwise equality of a numpy value of one member and a float / tuple of floats."""
    a = np.asarray(a, float).reshape(-1)
    b = np.asarray(b if not isinstance(b, tuple) else list(b), float).reshape(-1)
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


COMPARED = "compared bit for bit"
NUMPY_RAISES = "numpy path raises: an unfolded constant-only subtree (the lowering folds these)"
FLOAT_DECLINES = "float path declines (ArithmeticError): the caller runs the numpy path instead"
FLOAT_DECLINES_GRADIENT = "float path declines the gradient (ArithmeticError): the numpy path runs instead"
NUMPY_GRADIENT_RAISES = "numpy gradient raises: an unfolded constant-only subtree"


def _compare_tapes(node, x, smooth) -> str:
    """Assert the float tape's value (and, for a scalar, gradient) is the numpy tape's, bit
    for bit; return :data:`COMPARED`, or why there was nothing to compare."""
    try:
        want = exprs.evaluate(node, _numpy_leaves(x), smooth)
    except ArithmeticError:  # constants alone (Python floats) divided by zero
        return NUMPY_RAISES
    lit = scalar._prepare_literal(node, COLS, smooth)
    assert lit is not None, _show(node)  # every op the lowering emits but pow has a float form
    leaves = [x[0], (x[1], x[2]), x[3]]
    try:
        got = scalar.value(lit, leaves)
    except ArithmeticError:  # a division by zero, an overflow: numpy's inf / nan decide
        return FLOAT_DECLINES
    assert _same(want, got), (_show(node), x, want, got)
    if node.size != 1:
        return COMPARED
    try:
        want_v, want_g = exprs.gradient(node, _numpy_leaves(x), smooth)
    except ArithmeticError:
        return NUMPY_GRADIENT_RAISES
    try:
        got_v, got_g = scalar.gradient(lit, leaves)
    except ArithmeticError:
        return FLOAT_DECLINES_GRADIENT
    assert _same(want_v, got_v)
    for slot, (w, g) in enumerate(zip(want_g, got_g)):
        assert (w is None) == (g is None), slot
        if w is not None:
            assert _same(w, g), (slot, _show(node), x, w, g)
    return COMPARED


def test_float_tape_is_the_numpy_tape_bit_for_bit():
    """Random trees and states: every example the float path evaluates agrees bitwise; the
    examples it declines (the controller then uses the numpy path) are rejected with
    ``assume``, counted by ``event``, and must stay a minority (measured: ~15%)."""
    outcomes: collections.Counter[str] = collections.Counter()

    @settings(max_examples=int(os.environ.get("STLAGC_FLOAT_EXAMPLES", "300")), deadline=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(tree=trees, x=states, smooth=st.sampled_from([0.0, 0.1]), which=st.sampled_from([0, 1]))
    def compare(tree, x, smooth, which):
        with np.errstate(all="ignore"):
            outcome = _compare_tapes(tree[which], x, smooth)
        outcomes[outcome] += 1
        event(outcome)
        assume(outcome == COMPARED)

    compare()
    total = sum(outcomes.values())
    if total >= 100:  # too few examples (STLAGC_FLOAT_EXAMPLES) say nothing about a rate
        assert outcomes[COMPARED] >= 0.6 * total, dict(outcomes)


@dataclasses.dataclass
class _OneMemberGroup:
    """What :func:`scalar.prepare` reads of a task group: one member, its literals, its columns."""

    literals: tuple
    cols: tuple = COLS
    size: int = 1


def _interpreted(task, x, eta, gradient):
    """The tape interpreter's answer (``floats.smooth_with_gradient``, flattened as the
    written-out task flattens it), or the ArithmeticError it raises."""
    try:
        if not gradient:
            return scalar.smooth(task, x, eta)
        rho, grads = scalar.smooth_with_gradient(task, x, eta)
    except ArithmeticError as exc:
        return type(exc)
    flat = []
    for cols, g in zip(task.cols, grads):
        flat += [g] if type(cols) is int else list(g)
    return rho, flat


def _written(task, x, eta, gradient):
    try:
        if not gradient:
            return task.value(x, eta)
        rho, flat = task.gradient(x, eta)
    except ArithmeticError as exc:
        return type(exc)
    return rho, list(flat)


@settings(max_examples=int(os.environ.get("STLAGC_FLOAT_EXAMPLES", "300")), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(literals=st.lists(nodes(1, 5), min_size=1, max_size=3), x=states, smooth=st.sampled_from([0.0, 0.1]),
       eta=st.sampled_from([0.5, 10.0]))
def test_written_out_task_is_the_interpreter_bit_for_bit(literals, x, smooth, eta):
    """``expr/float_codegen.py`` writes a task's tapes, reverse passes and soft-min out as one
    function: on random tasks and states it returns the interpreter's numbers, bit for bit
    (NaN for NaN), and raises where the interpreter raises (the controller then runs numpy)."""
    task = scalar.prepare(_OneMemberGroup(tuple(literals)), smooth)
    assume(task is not None)  # pow or an oversized vector: the numpy path
    # an item at a non-constant index is the only tape the writer declines
    assert task.gradient is not None or any(
        isinstance(n, Op) and n.op == "item" and not isinstance(n.args[1], Const)
        for lit in literals for n in exprs.tape_of(lit)[0]), [_show(n) for n in literals]
    assume(task.gradient is not None)
    xs = [x[0], x[1], x[2], x[3]]
    assert task.flat_cols == (0, 1, 2, 3)
    shown = [_show(n) for n in literals]
    with np.errstate(all="ignore"):
        for gradient in (False, True):
            want, got = _interpreted(task, xs, eta, gradient), _written(task, xs, eta, gradient)
            if isinstance(want, type):
                assert want is got, (shown, xs, want, got)
                continue
            assert not isinstance(got, type), (shown, xs, got)
            if gradient:
                assert _same(want[0], got[0]) and _same(want[1], tuple(got[1])), (shown, xs, want, got)
            else:
                assert _same(want, got), (shown, xs, want, got)


def test_written_out_task_known_answer():
    """``2 - |x0 - 3|`` and ``2 - x3``, soft-min with eta = 10, at x0 = 2, x3 = 1: both literals
    equal 1, so rho = 1 - log(2) / 10 and each literal weighs 1/2: d rho / d x0 = 1/2 (x0 < 3),
    d rho / d x3 = -1/2, and nothing reaches the 2-vector slot."""
    lit1 = Op("sub", (Const(2.0), Op("abs", (Op("sub", (Leaf(0, 1), Const(3.0)), 1),), 1)), 1)
    lit2 = Op("sub", (Const(2.0), Leaf(2, 1)), 1)
    task = scalar.prepare(_OneMemberGroup((lit1, lit2)), 0.0)
    rho, flat = task.gradient([2.0, 5.0, 6.0, 1.0], 10.0)
    assert rho == pytest.approx(1.0 - np.log(2.0) / 10.0, abs=1e-15)
    assert list(flat) == [0.5, 0.0, 0.0, -0.5]
    assert task.value([2.0, 5.0, 6.0, 1.0], 10.0) == rho


@settings(max_examples=200, deadline=None)
@given(values=st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=1, max_size=7),
       eta=st.sampled_from([0.5, 10.0, 1e3]), tie=st.booleans())
def test_float_soft_min_is_the_numpy_one_bit_for_bit(values, eta, tie):
    """The float path's soft-min and the package's numpy one: same value, same weights."""
    if tie and len(values) > 1:
        values[-1] = min(values)  # ties: np.minimum's choice, exp(0) == 1 in both
    want, want_w = robustness.soft_min(np.array(values)[:, None], eta)
    got, got_w = scalar.soft_min(values, eta)
    assert got == want[0]
    if len(values) == 1:
        assert got_w is None and want_w is None
    else:
        assert got_w == want_w[:, 0].tolist()


def test_soft_min_known_answer():
    """soft-min(1, 1) = 1 - ln 2 / eta with weights 1/2 on both paths; one value is itself."""
    value, weights = robustness.soft_min(np.array([[1.0], [1.0]]), 10.0)
    assert value[0] == pytest.approx(1.0 - np.log(2.0) / 10.0, abs=1e-15) and weights[:, 0].tolist() == [0.5, 0.5]
    assert scalar.soft_min([1.0, 1.0], 10.0) == (value[0], [0.5, 0.5])
    assert robustness.soft_min(np.array([[3.0]]), 10.0)[1] is None and scalar.soft_min([3.0], 10.0) == (3.0, None)


def test_pow_keeps_the_numpy_path():
    """On this machine np.power(0.1732..., 0.5) differs by one ulp between a broadcast and a
    contiguous operand (SIMD or not), so no float evaluation can be bitwise both: a tree
    with pow is not prepared, and its group keeps the numpy path."""
    assert scalar._prepare_literal(Op("pow", (_leaf(0), Const(2.0)), 1), COLS, 0.0) is None
    assert scalar._prepare_literal(Op("mul", (_leaf(0), Const(2.0)), 1), COLS, 0.0) is not None


def test_repeated_subtrees_are_one_tape_entry():
    """``p - q`` written twice (as in the robots' coupling term) is computed once."""
    p, q = Leaf(0, 2), Leaf(1, 2)
    term = Op("div", (Op("sub", (p, q), 2), Op("norm", (Op("sub", (p, q), 2),), 1)), 2)
    nodes, _ = exprs.tape_of(term)
    assert [getattr(n, "op", None) for n in nodes].count("sub") == 1
    leaves = [np.array([[3.0, 4.0]]), np.array([[0.0, 0.0]])]
    np.testing.assert_array_equal(exprs.evaluate_taped(term, leaves), [[0.6, 0.8]])


# ----------------------------------------------------------------------------- scenarios
SCENARIOS = [(ROOT / "specs" / "robots.yaml", {}), (ROOT / "specs" / "example1.yaml", {}),
             (ROOT / "specs" / "rooms.yaml", {"N": 20.0}), (ROOT / "specs" / "unicycles.yaml", {})] + [
    (Path(p), {}) for p in sorted(glob.glob(str(ROOT / "tests" / "data" / "*.yaml")))]


def _loops(path, sets):
    res = check(path, sets)
    assert res.ok, res.message
    fast = ClosedLoop(res.plan, res.funnels, res.plan.options.simulation.saturation)
    slow = ClosedLoop(res.plan, res.funnels, res.plan.options.simulation.saturation, float_path=False)
    assert slow.float_groups is None and slow.float_loop is None
    return res, fast, slow


@pytest.mark.parametrize("path,sets", SCENARIOS, ids=lambda v: Path(v).stem if isinstance(v, Path) else "")
def test_vector_field_on_floats_is_the_numpy_one(path, sets):
    res, fast, slow = _loops(path, sets)
    rng = np.random.default_rng(7)
    x0 = res.plan.x0
    for _ in range(40):
        x = x0 + rng.uniform(0.0, 2.0) * rng.standard_normal(x0.size)
        t = float(rng.uniform(0.0, 60.0))
        with np.errstate(all="ignore"):
            for name in ("__call__", "inputs", "weighted_gradient"):
                a = getattr(fast, name)(t, x) if name == "__call__" else getattr(fast, name)(x, t)
                b = getattr(slow, name)(t, x) if name == "__call__" else getattr(slow, name)(x, t)
                np.testing.assert_array_equal(a, b, err_msg=name)
            np.testing.assert_array_equal(fast.funnel_margin(t, x), slow.funnel_margin(t, x))  # NaN == NaN here


@pytest.mark.parametrize("path,sets", SCENARIOS, ids=lambda v: Path(v).stem if isinstance(v, Path) else "")
def test_a_small_batch_on_float_rows_is_the_numpy_batch(path, sets):
    """The coloured Jacobian's batch: up to ``FLOAT_ROWS`` states row by row on floats, more
    vectorised; either way the numpy path's numbers."""
    from stlagc_cli.simulation.controller import FLOAT_ROWS

    res, fast, slow = _loops(path, sets)
    rng = np.random.default_rng(11)
    x0 = res.plan.x0
    for B in (1, 3, FLOAT_ROWS, FLOAT_ROWS + 1):
        X = x0 + rng.uniform(0.0, 2.0) * rng.standard_normal((B, x0.size))
        t = float(rng.uniform(0.0, 60.0))
        with np.errstate(all="ignore"):
            for name in ("__call__", "inputs", "weighted_gradient"):
                a = getattr(fast, name)(t, X) if name == "__call__" else getattr(fast, name)(X, t)
                b = getattr(slow, name)(t, X) if name == "__call__" else getattr(slow, name)(X, t)
                assert a.shape == b.shape == X.shape[:1] + b.shape[1:]
                np.testing.assert_array_equal(a, b, err_msg=f"{name}, {B} states")
            times = rng.uniform(0.0, 60.0, (B, 1))  # the samples' inputs (kernel.input_samples): a time per state
            np.testing.assert_array_equal(fast.inputs(X, times), slow.inputs(X, times), err_msg=f"{B} times")


@pytest.mark.parametrize("spec", ["robots.yaml", "example1.yaml"])
def test_the_written_weighted_gradient_is_the_loop_it_replaces(spec):
    """``float_codegen.weighted_gradient_function`` against ``weighted_gradient_list``'s own
    loop over the groups (the path of a task that is not written out), bit for bit."""
    res, fast, _ = _loops(ROOT / "specs" / spec, {})
    assert fast._written_gradient is not None
    loop = ClosedLoop(res.plan, res.funnels, res.plan.options.simulation.saturation)
    loop._written_gradient = None
    rng = np.random.default_rng(5)
    for _ in range(40):
        xs = (res.plan.x0 + rng.uniform(0.0, 2.0) * rng.standard_normal(res.plan.x0.size)).tolist()
        t = float(rng.uniform(0.0, 60.0))
        assert fast.weighted_gradient_list(xs, t) == loop.weighted_gradient_list(xs, t)


def test_the_rooms_mix_floats_and_numpy():
    """The rooms: one vectorised group of N - 4 rooms, four rooms with tasks of their own
    evaluated on floats, in the groups' order."""
    _, fast, slow = _loops(ROOT / "specs" / "rooms.yaml", {"N": 20.0})
    assert fast.float_groups is None and fast.mixed_groups is not None and slow.mixed_groups is None
    kinds = [one is None for _, one in fast.mixed_groups]
    assert kinds.count(True) == 1 and kinds.count(False) == 4, kinds


def test_the_robots_run_on_floats():
    """The robots are the case the float path is for: every group and the whole loop."""
    _, fast, _ = _loops(ROOT / "specs" / "robots.yaml", {})
    assert fast.float_groups is not None and fast.float_loop is not None


@pytest.mark.parametrize("spec,horizon,sets", [("robots.yaml", 6.0, {}), ("example1.yaml", None, {}),
                                               ("unicycles.yaml", None, {}), ("rooms.yaml", None, {"N": 60.0})])
def test_whole_runs_are_identical_on_either_path(spec, horizon, sets):
    """Every path on floats: the robots' whole loop, the rooms' one-member groups beside the
    vectorised family (``ClosedLoop.mixed_groups``)."""
    res = check(ROOT / "specs" / spec, sets)
    opts = res.plan.options.simulation.model_copy(update={"horizon": horizon})
    fast = simulate.simulate(res.plan, res.funnels, options=opts)
    slow = simulate.simulate(res.plan, res.funnels, options=opts, float_path=False)
    np.testing.assert_array_equal(fast.t, slow.t)
    np.testing.assert_array_equal(fast.x, slow.x)
    np.testing.assert_array_equal(fast.u, slow.u)
    assert fast.stats.steps == slow.stats.steps and fast.stats.rhs_evaluations == slow.stats.rhs_evaluations


def test_a_deployment_runs_identically_on_either_path():
    """A campaign sample of the robots (plant's wheel radius 5 % off, start moved, the
    piecewise-constant disturbance): the deployed loop on floats (``FloatLoop.deployed``)
    gives the numpy path's run, step for step."""
    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.sample import _deployment

    ctx = prepare(ROOT / "specs" / "robots.yaml")
    plant = check(ROOT / "specs" / "robots.yaml", {"R": 0.021}).plan
    x0 = ctx.result.plan.x0 + 0.1
    deployment = _deployment(ctx.design, 3, x0, {"R": 0.021}, None)
    assert deployment.disturbance is not None
    opts = ctx.options.model_copy(update={"horizon": 6.0})
    runs = [simulate.simulate(ctx.result.plan, ctx.result.funnels, x0=x0, options=opts, deployment=deployment,
                              plant=plant, float_path=fp) for fp in (True, False)]
    np.testing.assert_array_equal(runs[0].t, runs[1].t)
    np.testing.assert_array_equal(runs[0].x, runs[1].x)
    np.testing.assert_array_equal(runs[0].u, runs[1].u)
    assert runs[0].stats.steps == runs[1].stats.steps > 50


def test_lean_bdf_is_scipys_bdf(monkeypatch):
    """LeanBDF calls LAPACK's getrf/getrs itself: the same factorisation and solves as
    scipy's lu_factor/lu_solve, so the same steps and the same trajectory."""
    res = check(ROOT / "specs" / "robots.yaml", {})
    opts = res.plan.options.simulation.model_copy(update={"horizon": 4.0, "newton_tol": None})
    lean = simulate.simulate(res.plan, res.funnels, options=opts)
    monkeypatch.setitem(simulate.SCIPY_SOLVERS, "BDF", BDF)
    plain = simulate.simulate(res.plan, res.funnels, options=opts)
    np.testing.assert_array_equal(lean.x, plain.x)
    assert lean.stats.steps == plain.stats.steps and lean.stats.lu_decompositions == plain.stats.lu_decompositions


def test_float_task_groups_need_one_member():
    res = check(ROOT / "specs" / "rooms.yaml", {"N": 20.0})
    assert all(scalar.prepare(t) is None for t in res.plan.tasks if t.size > 1)


def test_a_one_member_group_reads_its_own_columns():
    """The robots' groups have one member each: prepared, reading exactly the group's state
    columns, and frozen (the controller shares it across calls)."""
    res = check(ROOT / "specs" / "robots.yaml", {})
    x = [float(k) for k in range(res.plan.layout.n_state)]
    for t in res.plan.tasks:
        task = scalar.prepare(t)
        assert task is not None, t.text
        for leaf, cols in zip(task.leaves(x), t.cols):
            assert np.array_equal(np.atleast_1d(leaf), np.atleast_1d(cols[0]).astype(float)), (t.text, leaf, cols)
    with pytest.raises(dataclasses.FrozenInstanceError):
        task.cols = ()


def test_the_one_exec_refuses_text_in_generated_source():
    """``ops.compile_own_source`` is the package's only ``exec``: generated source is table
    templates, names and integer positions; a string literal (text) is refused."""
    from stlagc_cli.expr.ops import compile_own_source

    assert compile_own_source("def f(x):\n    return x + 1\n", "<t>", {}, "f")(1) == 2
    with pytest.raises(ValueError, match="string literal"):
        compile_own_source("def f(x):\n    return __import__('os')\n", "<t>", {}, "f")
