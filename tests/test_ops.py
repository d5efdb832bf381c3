"""The operator table (``stlagc_cli.expr.ops``) and the operator added through it, atan2.

``atan2`` was added as one entry of ``OPS`` (and its name in ``language.ast.FUNCTIONS``):
these tests show that every backend then knows it: the numpy value and reverse-mode
gradient, the curvature analysis, the float path (bit for bit) and the emitted program.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from stlagc_cli.diagnostics import StlagcError
from stlagc_cli.emit.data import ArrayTable
from stlagc_cli.emit.exprgen import Block, ExprGen
from stlagc_cli.expr import floats as scalar
from stlagc_cli.expr import lowered as exprs
from stlagc_cli.expr.lowered import CONST, UNKNOWN, Const, Leaf, Op
from stlagc_cli.expr.ops import OPS
from stlagc_cli.language.ast import FUNCTIONS
from stlagc_cli.pipeline import check

ROOT = Path(__file__).resolve().parents[1]
Y, X = Leaf(0, 1), Leaf(1, 1)
COLS = (np.array([0]), np.array([1]))


def atan2(y, x) -> Op:
    return Op("atan2", (y, x), 1)


@pytest.mark.parametrize("y, x, angle", [(1.0, 1.0, math.pi / 4), (1.0, 0.0, math.pi / 2), (0.0, -1.0, math.pi),
                                         (-1.0, -1.0, -3 * math.pi / 4), (-2.0, 0.0, -math.pi / 2)])
def test_atan2_value_is_the_angle_of_x_y(y, x, angle):
    value = exprs.evaluate(atan2(Y, X), [np.array([y]), np.array([x])])
    assert value[0] == pytest.approx(angle, abs=1e-15)


def test_atan2_gradient_known_answer_and_finite_differences():
    # at (y, x) = (3, 4): d/dy = x / r^2 = 4/25, d/dx = -y / r^2 = -3/25
    y, x = np.array([3.0, -0.5, 2.0]), np.array([4.0, 1.5, -7.0])
    value, (gy, gx) = exprs.gradient(atan2(Y, X), [y, x])
    np.testing.assert_allclose(value, np.arctan2(y, x), rtol=0, atol=0)
    assert gy[0] == 4 / 25 and gx[0] == -3 / 25
    h = 1e-6
    fd_y = (np.arctan2(y + h, x) - np.arctan2(y - h, x)) / (2 * h)
    fd_x = (np.arctan2(y, x + h) - np.arctan2(y, x - h)) / (2 * h)
    np.testing.assert_allclose(gy, fd_y, rtol=1e-8)
    np.testing.assert_allclose(gx, fd_x, rtol=1e-8)


def test_atan2_gradient_through_a_tree_matches_finite_differences():
    inner = atan2(Op("sin", (Y,), 1), Op("add", (X, Y), 1))
    tree = Op("sub", (Const(2.0), Op("mul", (Const(3.0), inner), 1)), 1)
    y, x = np.array([0.3]), np.array([1.7])

    def f(yy, xx):
        return float(exprs.evaluate(tree, [np.array([yy]), np.array([xx])])[0])

    _, (gy, gx) = exprs.gradient(tree, [y, x])
    h = 1e-6
    assert gy[0] == pytest.approx((f(0.3 + h, 1.7) - f(0.3 - h, 1.7)) / (2 * h), rel=1e-7)
    assert gx[0] == pytest.approx((f(0.3, 1.7 + h) - f(0.3, 1.7 - h)) / (2 * h), rel=1e-7)


def test_atan2_curvature_is_unknown_and_blames_the_call():
    kind, blame = exprs.curvature(atan2(Y, X))
    assert kind == UNKNOWN and blame is not None
    assert exprs.curvature(atan2(Const(1.0), Const(2.0)))[0] == CONST


@pytest.mark.parametrize("smooth", [0.0, 0.1])
def test_atan2_float_path_is_the_numpy_path_bit_for_bit(smooth):
    tree = Op("add", (atan2(Y, Op("abs", (X,), 1)), Op("mul", (atan2(X, Const(-0.5)), Y), 1)), 1)
    lit = scalar._prepare_literal(tree, COLS, smooth)
    assert lit is not None
    rng = np.random.default_rng(7)
    for y, x in [(-0.0, -1.0), (1e-300, 3.0), (0.0, 2.0), *rng.uniform(-5, 5, (50, 2))]:
        leaves = [np.array([y]), np.array([x])]
        want_v, want_g = exprs.gradient(tree, leaves, smooth)
        got_v, got_g = scalar.gradient(lit, [float(y), float(x)])
        assert np.array_equal(want_v, [got_v], equal_nan=True)
        for w, g in zip(want_g, got_g):
            assert np.array_equal(w, [g], equal_nan=True), (y, x, w, g)
    # at the origin the gradient is 0/0: Python raises, and the caller falls back to numpy
    with pytest.raises(ArithmeticError):
        scalar.gradient(scalar._prepare_literal(atan2(Y, X), COLS, smooth), [0.0, 0.0])


def test_atan2_in_the_emitted_program_reproduces_the_library():
    tree = Op("sub", (Const(1.0), atan2(Y, Op("mul", (X, Const(2.0)), 1))), 1)
    leaves = [np.array([0.7]), np.array([-0.4])]
    block, table = Block(), ArrayTable()
    gen = ExprGen(block, table, [("l0", leaves[0]), ("l1", leaves[1])])
    (src, value), grads = gen.gradient(tree)
    assert "np.arctan2(" in block.text()
    scope = {"np": np, "l0": leaves[0], "l1": leaves[1]}
    exec(textwrap.dedent(block.text()), scope)  # the generated statements, on the same leaves
    want_v, want_g = exprs.gradient(tree, leaves)
    assert np.array_equal(scope[src], want_v)
    for (name, traced), want in zip(grads, want_g):
        assert np.array_equal(scope[name], want) and np.array_equal(traced, want)


def test_atan2_is_one_entry_and_a_language_function():
    rule = OPS["atan2"]
    assert rule.arity == 2 and FUNCTIONS["atan2"] == 2
    assert rule.value == "np.arctan2({a}, {b})" and rule.on_float_path


def _scenario_with(task: str, tmp_path: Path) -> Path:
    text = (ROOT / "specs" / "example1.yaml").read_text(encoding="utf-8")
    old = 'task: "G[0,10] (norm(x[3] - [20, 80]) <= 10)"'
    assert old in text
    path = tmp_path / "atan2.yaml"
    path.write_text(text.replace(old, f'task: "{task}"'), encoding="utf-8")
    return path


def _codes(path: Path) -> list[str]:
    try:
        return [d.code for d in check(path).diagnostics]
    except StlagcError as e:
        return [d.code for d in e.diagnostics]


def test_atan2_in_a_task_is_parsed_lowered_and_judged_not_concave(tmp_path):
    codes = _codes(_scenario_with("G[0,10] (atan2(norm(x[3] - [20, 80]), 1) <= 1.4)", tmp_path))
    assert "non-concave" in codes, codes
    assert "shape-mismatch" not in codes and "unknown-function" not in codes, codes


def test_atan2_of_a_vector_is_a_shape_mismatch(tmp_path):
    assert "shape-mismatch" in _codes(_scenario_with("G[0,10] (atan2(x[3], 1) <= 1.4)", tmp_path))


def test_every_rule_is_complete_and_covered_by_the_float_path_property_test():
    """A new operator needs all its parts, and the random-tree test of test_float_path must
    draw it (or say why not), so the bitwise claim covers every entry of the table."""
    from tests.test_float_path import BINARY, UNARY

    for name, rule in OPS.items():
        if rule.structural is not None:
            continue
        assert len(rule.adjoints) == rule.arity, name
        assert rule.float_value is None or len(rule.float_adjoints) == rule.arity, name
        for variant in (rule, rule.smoothed or rule):
            assert "{a}" in variant.value and all("{g}" in t for t in variant.adjoints), name
    drawn = set(UNARY) | set(BINARY) | {"norm", "item", "vec"}
    assert set(OPS) - drawn == {"pow"}  # pow keeps the numpy path: test_pow_keeps_the_numpy_path
