"""A long flat sum is not nesting (issue 23, item 5): ``x + x + ... + x`` of 500 and 5000 terms
parses, lowers, and its value and gradient agree on every backend (numpy ``lowered``, the
float tape, the written-out ``float_codegen`` function) with the known answer."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from stlagc_cli.diagnostics import StlagcError
from stlagc_cli.expr import floats
from stlagc_cli.expr import lowered
from stlagc_cli.language.parser import BALANCED_CHAIN, MAX_DEPTH, parse_expr
from stlagc_cli.language.printer import format_expr
from stlagc_cli.language.source import TextOrigin
from stlagc_cli.pipeline import compile_plant

K = 4  # entries of the agent's vector state p


def _origin(text: str) -> TextOrigin:
    return TextOrigin("<test>", ((1, 1),), text)


def _scenario(n: int) -> tuple[str, np.ndarray]:
    """A one-agent scenario whose task is ``(c_0 p[1][0] + c_1 p[1][1] - ... ) / n >= 1``, with
    signs alternating in blocks, and the known gradient of that sum with respect to p (K,)."""
    coef = 1.0 + np.arange(n) % 7
    signs = np.where((np.arange(n) // 3) % 2 == 0, 1.0, -1.0)
    signs[0] = 1.0
    parts = [f"{coef[0]:g} * p[1][0]"]
    for k in range(1, n):
        parts.append(f"{'+' if signs[k] > 0 else '-'} {coef[k]:g} * p[1][{k % K}]")
    grad = np.zeros(K)
    np.add.at(grad, np.arange(n) % K, signs * coef / n)
    text = f"""scenario: {{name: flat}}
agents:
  - name: a
    ids: 1
    state: {{p: {K}}}
    dynamics: {{model: single_integrator}}
    initial: {{p: [0.1, 0.2, 0.3, 0.4]}}
    task: "F[0,10] (({' '.join(parts)}) / {n} >= -1000) and (norm(p[1]) <= 10)"
"""
    return text, grad


@pytest.mark.parametrize("n", [500, 5000])
def test_a_flat_sum_checks_and_every_backend_has_its_gradient(n: int, tmp_path: Path) -> None:
    """The front end (load, compile: what a deployment's plant runs through) in well under a
    second per thousand terms, and the whole ``check`` too: the predicate analysis evaluates
    the affine literal by its form ``a @ z + c``, not its thousand-node tree
    (``MemberProblem.use_affine_forms``; before, 29 s at 500 terms, now about 1 s)."""
    text, want = _scenario(n)
    t0 = time.perf_counter()
    plan = compile_plant(text, str(tmp_path / "flat.yaml"), {})
    assert time.perf_counter() - t0 < 30
    group = plan.tasks[0]
    literal = group.literals[0]  # lhs - rhs of 'sum / n >= -1000': its gradient is want
    x = np.array([0.1, 0.2, 0.3, 0.4])
    leaves = [np.asarray(x[np.asarray(c)], float) for c in group.cols]
    value, grads = lowered.gradient(literal, leaves)
    numpy_grad = np.zeros(K)
    for c, g in zip(group.cols, grads):
        if g is not None:
            np.add.at(numpy_grad, np.asarray(c).reshape(-1), np.asarray(g).reshape(-1))
    np.testing.assert_allclose(numpy_grad, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(float(np.ravel(value)[0]), float(want @ x) + 1000.0, rtol=1e-12)

    task = floats.prepare(group, 0.0)
    assert task is not None and task.gradient is not None  # the written-out function exists
    xs = list(x)
    rho_float, slot_grads = floats.smooth_with_gradient(task, xs, 10.0)
    rho_written, flat = task.gradient(xs, 10.0)
    assert rho_written == rho_float
    interpreted = []
    for cols, g in zip(task.cols, slot_grads):
        interpreted += [g] if type(cols) is int else list(g)
    assert list(flat) == interpreted  # bit for bit
    # the soft-min of the two literals against numpy's evaluation of both
    values = [float(np.ravel(lowered.evaluate(lit, leaves))[0]) for lit in group.literals]
    soft = -np.log(np.sum(np.exp(-10.0 * np.array(values)))) / 10.0
    assert rho_float == pytest.approx(soft, rel=1e-12, abs=1e-12)


def test_a_short_chain_keeps_its_order_and_a_long_one_is_balanced() -> None:
    short = " - ".join(f"x{k}" for k in range(BALANCED_CHAIN))
    assert format_expr(parse_expr(short, _origin(short))) == short
    long = " - ".join(f"x{k}" for k in range(BALANCED_CHAIN + 8))
    written = format_expr(parse_expr(long, _origin(long)))
    assert written != long and written.startswith("x0 - x1 - ")
    # the same value: x0 - x1 - ... - x39 at x_k = 2^k is 1 - (2^40 - 2), exactly
    env = {f"x{k}": float(2 ** k) for k in range(BALANCED_CHAIN + 8)}
    from stlagc_cli.compiler.lowering import LeafTable, Scope, lower
    from stlagc_cli.compiler.layout import Layout
    from stlagc_cli.diagnostics import Collector

    col = Collector()
    node = lower(parse_expr(long, _origin(long)), Scope.parameters_only(Layout((), 0, 0, 0), env, "a test"),
                 LeafTable(), col)
    assert not col.errors
    assert float(node.value) == 1.0 - (2.0 ** 40 - 2.0)
    divided = " / ".join(["2"] * 60)
    node = lower(parse_expr(divided, _origin(divided)), Scope.parameters_only(Layout((), 0, 0, 0), {}, "a test"),
                 LeafTable(), col)
    assert float(node.value) == 2.0 ** -58


def test_real_nesting_is_still_limited() -> None:
    nested = "(1 + " * (MAX_DEPTH + 1) + "x" + ")" * (MAX_DEPTH + 1)  # nested on the right: real nesting
    with pytest.raises(StlagcError) as exc:
        parse_expr(nested, _origin(nested))
    assert exc.value.diagnostics[0].code == "too-deep"
    calls = "abs(" * (MAX_DEPTH + 1) + "x" + ")" * (MAX_DEPTH + 1)
    with pytest.raises(StlagcError) as exc:
        parse_expr(calls, _origin(calls))
    assert exc.value.diagnostics[0].code == "too-deep"
    flat = " * ".join(["x"] * 5000)
    parse_expr(flat, _origin(flat))  # a flat product is not nesting either


def test_a_flat_sums_check_has_the_known_rho_opt(tmp_path: Path) -> None:
    """``check`` of the 500-term scenario: ``rho_opt`` is the known answer 10 (the norm literal
    ``10 - |p|`` is largest at p = 0, where the average's literal is 1000), found through the
    affine literal's form; and a lone flat average is unbounded, said by the linear programme."""
    from stlagc_cli.pipeline import check

    text, _ = _scenario(500)
    path = tmp_path / "flat.yaml"
    path.write_text(text)
    result = check(path)
    assert result.ok, result.message
    analysis = result.analyses[0]
    assert analysis.rho_opt_method == "concave maximisation"
    np.testing.assert_allclose(analysis.rho_opt_exact, [10.0], rtol=0, atol=1e-6)
    alone = text.replace(" and (norm(p[1]) <= 10)", "")
    path.write_text(alone)
    result = check(path)
    assert result.analyses[0].rho_opt_method == "unbounded"
    assert not result.analyses[0].well_posed.any()
