"""The unicycle model, entries of vector states in tasks (``p[1][0]``) and open chains
(``chain: true``): known answers, properties and the diagnostics around them.

The shipped scenario ``specs/unicycles.yaml`` runs in the per-spec tests with the others
(check, simulate, rtamt, the float path, batches, the emitted program).
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from stlagc_cli.compiler.dynamics import OmniRobot, Unicycle
from stlagc_cli.diagnostics import Severity, StlagcError
from stlagc_cli.expr.lowered import Leaf, evaluate
from stlagc_cli.language.ast import ComponentRef, StateRef
from stlagc_cli.language.parser import parse_task
from stlagc_cli.language.source import TextOrigin
from stlagc_cli.pipeline import check
from stlagc_cli.simulation.controller import ClosedLoop

SPECS = Path(__file__).resolve().parent.parent / "specs"
angles = st.floats(-10.0, 10.0, allow_nan=False)
lookaheads = st.floats(-2.0, 2.0, allow_nan=False).filter(lambda d: abs(d) > 1e-3)


def _check(tmp_path: Path, text: str):
    """``(result, diagnostics)`` of ``check`` on a scenario written inline."""
    path = tmp_path / "scenario.yaml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    try:
        result = check(path, {})
    except StlagcError as exc:
        return None, exc.diagnostics
    return result, result.diagnostics


def _errors(diagnostics) -> list[str]:
    return [d.code for d in diagnostics if d.severity is Severity.ERROR]


UNICYCLE = """
scenario: {{name: u}}
agents:
  - name: cart
    ids: 1..{n}
    state: {state}
    dynamics: {{model: unicycle, params: {params}}}
    initial: {initial}
    task: "{task}"
"""


def _unicycle(tmp_path, task="F[0,10] (norm(q[i] - [3, 1]) <= 0.5)", n=1, state="{q: 2, theta: 1}",
              params="{lookahead: 0.2}", initial="{q: [0, 0], theta: 0}"):
    return _check(tmp_path, UNICYCLE.format(n=n, state=state, params=params, initial=initial, task=task))


# ---------------------------------------------------------------- the unicycle model
def test_unicycle_g_known_values():
    model = Unicycle(0.2)
    X = np.array([[5.0, -1.0, 0.0], [0.0, 0.0, math.pi / 2]])
    G = model.g(X)
    np.testing.assert_array_equal(G[0], [[1.0, 0.0], [0.0, 0.2], [0.0, 1.0]])
    np.testing.assert_allclose(G[1], [[0.0, -0.2], [1.0, 0.0], [0.0, 1.0]], atol=1e-15)
    assert model.n_input == 2 and model.steered_rows == (0, 1)
    np.testing.assert_array_equal(model.f(X), np.zeros_like(X))
    assert np.all(np.isinf(model.input_margin(X)))


@settings(max_examples=100, deadline=None)
@given(angles, lookaheads, st.floats(-3, 3), st.floats(-3, 3))
def test_unicycle_g_is_the_look_ahead_point_kinematics(theta, d, v, w):
    """``g [v, w]`` is ``d/dt (p + d [cos theta, sin theta])`` for ``p_dot = v [cos, sin]``,
    ``theta_dot = w``, and ``g`` on the look-ahead point has determinant ``d``."""
    G = Unicycle(d).g(np.array([[0.3, -0.7, theta]]))[0]
    c, s = math.cos(theta), math.sin(theta)
    q_dot = np.array([v * c, v * s]) + d * w * np.array([-s, c])
    np.testing.assert_allclose(G @ [v, w], [*q_dot, w], atol=1e-12)
    assert np.linalg.det(G[:2]) == pytest.approx(d, rel=1e-12)


def test_unicycle_heading_first_offsets():
    model = Unicycle(0.5, q_offset=1, theta_offset=0)
    G = model.g(np.array([[0.0, 7.0, 8.0]]))[0]
    np.testing.assert_array_equal(G, [[0.0, 1.0], [1.0, 0.0], [0.0, 0.5]])
    assert model.steered_rows == (1, 2)


@settings(max_examples=50, deadline=None)
@given(st.lists(angles, min_size=1, max_size=5), st.booleans(), st.booleans())
def test_omni_robot_floats_are_the_numpy_g_bit_for_bit(thetas, per_member, heading_first):
    """``g_floats`` (written out for the campaign's hot path) is ``g`` entry for entry, for
    shared and per-member wheel radii and for either state layout."""
    M = len(thetas)
    R = np.linspace(0.015, 0.025, M) if per_member else 0.02
    p, q = (1, 0) if heading_first else (0, 2)
    model = OmniRobot(R, 0.2, p, q)
    X = np.zeros((M, 3))
    X[:, q] = thetas
    X[:, p], X[:, p + 1] = np.arange(M), -np.arange(M)
    G = model.g(X)
    for m in range(M):
        assert [list(row) for row in model.g_floats(m, X[m].tolist())] == G[m].tolist()
        assert model.f_floats(m, X[m].tolist()) == [0.0, 0.0, 0.0]
    block = model.g_floats_block(X.ravel().tolist())
    assert [[list(row) for row in Gm] for Gm in block] == G.tolist()


@settings(max_examples=50, deadline=None)
@given(st.lists(angles, min_size=1, max_size=5), st.booleans())
def test_unicycle_floats_and_batches_are_the_numpy_g_bit_for_bit(thetas, per_member):
    M = len(thetas)
    d = np.linspace(0.1, 0.9, M) if per_member else 0.3
    model = Unicycle(d)
    X = np.stack([np.arange(M, dtype=float), -np.arange(M, dtype=float), thetas], axis=1)
    G = model.g(X)
    for m in range(M):
        assert model.g_floats(m, X[m].tolist()) == G[m].tolist()
        assert model.f_floats(m, X[m].tolist()) == [0.0, 0.0, 0.0]
    batch = np.stack([X, X + 0.25])
    np.testing.assert_array_equal(model.g(batch), np.stack([G, model.g(X + 0.25)]))


def test_unicycle_compiles_with_its_parameters(tmp_path):
    result, diags = _unicycle(tmp_path, n=2, state="{theta: 1, q: 2}", params='{lookahead: "0.1*i"}',
                              initial="{q: [0, 0], theta: 0}")
    assert result is not None and result.ok, diags
    model = result.plan.families[0].model
    assert isinstance(model, Unicycle)
    assert (model.q_offset, model.theta_offset) == (1, 0)
    np.testing.assert_array_equal(model.lookahead, [0.1, 0.2])
    cond = next(c for c in result.conditions if c.code == "singular-input")
    assert cond.status == "ok" and "0.01" in cond.details  # g g^T on q: diag(1, d^2), d = 0.1


@pytest.mark.parametrize("kwargs, code", [
    ({"params": "{}"}, "missing-key"),
    ({"state": "{q: 3}", "initial": "{q: [0, 0, 0]}", "task": "F[0,10] (norm(q[1]) <= 1)"}, "model-state"),
    ({"params": "{lookahead: 0}"}, "singular-input"),
    ({"params": "{lookahead: 0.2, speed: 1}"}, "unknown-key"),
    ({"task": "F[0,10] (abs(theta[1]) <= 0.1)"}, "unsteered-state"),
    ({"task": "F[0,10] (norm(q[1]) <= 0.1) and (theta[1] >= 0)"}, "unsteered-state"),
])
def test_unicycle_diagnostics(tmp_path, kwargs, code):
    _, diags = _unicycle(tmp_path, **kwargs)
    assert _errors(diags) == [code], diags


def test_a_task_reading_the_heading_is_located_at_the_reference(tmp_path):
    _, diags = _unicycle(tmp_path, task="F[0,10] (norm(q[1]) <= 1) and (theta[1] <= 1)")
    (d,) = diags
    assert d.code == "unsteered-state" and "'theta' of agent 1" in d.message
    assert "tasks may read 'q' of 'cart'" in d.hint
    line = (tmp_path / "scenario.yaml").read_text().splitlines()[d.span.line - 1]
    assert line[d.span.column - 1:d.span.end_column - 1] == "theta[1]"


def test_another_agents_task_may_not_read_a_unicycles_heading_either(tmp_path):
    text = UNICYCLE.format(n=1, state="{q: 2, theta: 1}", params="{lookahead: 0.2}",
                           initial="{q: [0, 0], theta: 0}", task="F[0,10] (norm(q[1]) <= 1)") + """
  - name: watcher
    ids: 2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[2] - theta[1]) <= 1)"
communication: [[1, 2]]
"""
    _, diags = _check(tmp_path, text)
    assert _errors(diags) == ["unsteered-state"]
    assert "the task of agent 2 reads 'theta' of agent 1" in diags[0].message


# ---------------------------------------------------------------- entries of vector states
def test_component_reference_parses_with_its_span():
    text = "F[0,1] q[i-1][1] >= 2"
    phi = parse_task(text, TextOrigin.synthetic(text))
    ref = phi.body.lhs
    assert ref == ComponentRef(StateRef("q", parse_task("F[0,1] i-1 >= 0", TextOrigin.synthetic("")).body.lhs),
                               parse_task("F[0,1] 1 >= 0", TextOrigin.synthetic("")).body.lhs)
    assert (ref.span.column, ref.span.end_column) == (8, 17)
    assert (ref.ref.span.column, ref.ref.span.end_column) == (8, 14)


def test_component_reference_lowers_to_one_state_column(tmp_path):
    result, diags = _check(tmp_path, """
        scenario: {name: c}
        agents:
          - name: a
            ids: 1..3
            state: {p: 2, s: 1}
            dynamics: {model: single_integrator}
            initial: {p: ["i", "10*i"], s: 0}
            task: "F[0,10] (p[i][1] - p[i][0] >= 1) and (p[i][(i - 1) mod 2] <= 100)"
        """)
    assert result is not None and result.ok, diags
    t = result.plan.tasks[0]
    # one scalar leaf per distinct column set: p[i][1], p[i][0], then p[i][(i-1) mod 2] shares them
    np.testing.assert_array_equal(t.cols[0], [1, 4, 7])
    np.testing.assert_array_equal(t.cols[1], [0, 3, 6])
    np.testing.assert_array_equal(t.cols[2], [0, 4, 6])
    x0 = result.plan.x0
    leaves = [x0[c] for c in t.cols]
    np.testing.assert_array_equal(evaluate(t.literals[0], leaves), [10 - 1 - 1, 20 - 2 - 1, 30 - 3 - 1])
    np.testing.assert_array_equal(evaluate(t.literals[1], leaves), [100 - 1, 100 - 20, 100 - 3])

    def leaf_sizes(node):
        if isinstance(node, Leaf):
            yield node.size
        for a in getattr(node, "args", ()):
            yield from leaf_sizes(a)
    assert set(leaf_sizes(t.literals[0])) == {1}
    assert t.literal_texts[0] == "p[i][1] - p[i][0] >= 1"


@pytest.mark.parametrize("task, code", [
    ("F[0,10] (p[1][2] <= 1)", "component-out-of-range"),
    ("F[0,10] (p[1][-1] <= 1)", "component-out-of-range"),
    ("F[0,10] (s[1][0] <= 1)", "component-of-scalar"),
    ("F[0,10] (p[1][0.5] <= 1)", "non-integer-index"),
    ("F[0,10] (p[1][s] <= 1)", "unknown-name"),  # as in an agent index: no states there
    ("F[0,10] (p[1][0][1] <= 1)", "stl-syntax"),
])
def test_component_reference_diagnostics(tmp_path, task, code):
    _, diags = _check(tmp_path, f"""
        scenario: {{name: c}}
        agents:
          - name: a
            ids: 1
            state: {{p: 2, s: 1}}
            dynamics: {{model: single_integrator}}
            initial: {{p: [0, 0], s: 0}}
            task: "{task}"
        """)
    assert _errors(diags) == [code], diags


def test_the_shipped_unicycles_use_components_and_stay_in_the_box():
    result = check(SPECS / "unicycles.yaml", {})
    assert result.ok, result.message
    leader = result.plan.tasks[0]
    assert leader.literal_texts == ("q[1][0] >= 8", "q[1][0] <= 9", "q[1][1] >= 3", "q[1][1] <= 4")
    assert [c.tolist() for c in leader.cols] == [[0], [1]]


# ---------------------------------------------------------------- open chains
CHAIN = """
scenario: {{name: chain}}
parameters: {{k: 0.5}}
agents:
  - name: car
    ids: 1..4
    {flag}
    state: {{x: 1}}
    dynamics: {{model: single_integrator}}
    coupling: {{neighbours: ["i-1", "i+1"], terms: {{x: "k*(x[j] - x)"}}}}
    initial: {{x: "i*i"}}
    communicates_with: ["i+1"]
    task: "F[0,10] (x[i] >= 20)"
"""


def test_chain_skips_the_missing_neighbours(tmp_path):
    result, diags = _check(tmp_path, CHAIN.format(flag="chain: true"))
    assert result is not None, diags
    plan = result.plan
    np.testing.assert_array_equal(plan.communication, [[0, 1], [1, 2], [2, 3]])
    # h_i = k sum_j (x_j - x_i) over the neighbours that exist: the ends have one
    x = np.array([1.0, 4.0, 9.0, 16.0])
    h = ClosedLoop(plan, result.funnels).coupling(x)
    np.testing.assert_allclose(h, [0.5 * 3, 0.5 * (-3 + 5), 0.5 * (-5 + 7), 0.5 * (-7)])


def test_a_ring_wraps_where_a_chain_stops(tmp_path):
    result, diags = _check(tmp_path, CHAIN.format(flag="ring: true"))
    assert result is not None, diags
    np.testing.assert_array_equal(result.plan.communication, [[0, 1], [0, 3], [1, 2], [2, 3]])
    h = ClosedLoop(result.plan, result.funnels).coupling(np.array([1.0, 4.0, 9.0, 16.0]))
    np.testing.assert_allclose(h, [0.5 * (15 + 3), 0.5 * (-3 + 5), 0.5 * (-5 + 7), 0.5 * (-7 - 15)])


def test_neither_ring_nor_chain_names_both_options(tmp_path):
    _, diags = _check(tmp_path, CHAIN.format(flag=""))
    errors = [d for d in diags if d.severity is Severity.ERROR]
    assert {d.code for d in errors} == {"index-out-of-range"}
    coupling = next(d for d in errors if "x[0]" in d.message)  # the coupling sum reaches agent 0
    assert "chain: true" in coupling.hint and "ring: true" in coupling.hint
    link = next(d for d in errors if "would talk to agent 5" in d.message)
    assert "'chain: true' to skip the neighbours past its ends" in link.hint


def test_ring_and_chain_together_conflict(tmp_path):
    _, diags = _check(tmp_path, CHAIN.format(flag="ring: true\n    chain: true"))
    assert _errors(diags) == ["conflicting-keys"]


def test_chain_does_not_excuse_a_task_reading_a_missing_agent(tmp_path):
    text = CHAIN.format(flag="chain: true").replace('"F[0,10] (x[i] >= 20)"', '"F[0,10] (x[i] - x[i+1] <= 1)"')
    _, diags = _check(tmp_path, text)
    (d,) = [d for d in diags if d.severity is Severity.ERROR]
    assert d.code == "index-out-of-range" and "x[5] for i = 4" in d.message
    assert "'for:'" in d.hint


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 30), st.integers(1, 3))
def test_chain_links_are_exactly_the_pairs_inside_the_family(n, step):
    assume(step < n)
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        text = CHAIN.format(flag="chain: true").replace("1..4", f"1..{n}").replace(
            'communicates_with: ["i+1"]', f'communicates_with: ["i+{step}", "i-{step}"]').replace(
            'coupling: {neighbours: ["i-1", "i+1"], terms: {x: "k*(x[j] - x)"}}', "")
        result, diags = _check(Path(tmp), text)
    assert result is not None, diags
    want = [[a, a + step] for a in range(n - step)]
    np.testing.assert_array_equal(result.plan.communication, np.array(want).reshape(-1, 2))


def test_a_unicycle_written_as_an_expression_model_is_pointed_to_the_unicycle_model(tmp_path):
    result, diags = _check(tmp_path, """
        scenario: {name: u}
        agents:
          - name: cart
            ids: 1
            state: {p: 2, theta: 1}
            dynamics:
              model: expression
              f: {p: [0, 0], theta: 0}
              g: [["cos(theta)", 0], ["sin(theta)", 0], [0, 1]]
            initial: {p: [0, 0], theta: 0}
            task: "F[0,10] (norm(p[1] - [3, 1]) <= 0.5)"
        """)
    (d,) = [d for d in diags if d.severity is Severity.ERROR]
    assert d.code == "singular-input"
    assert "fails where g loses row rank" in d.hint and "use 'model: unicycle'" in d.hint


# ---------------------------------------------------------------- plot labels
@pytest.mark.parametrize("name, agent, label", [
    ("p[0]", 3, "p[3][0]"), ("p[1]", "i", "p[i][1]"), ("theta", 3, "theta[3]"), ("T", 12, "T[12]"),
])
def test_component_labels_use_the_task_syntax(name, agent, label):
    from stlagc_cli.report.plots import component_label

    assert component_label(name, agent) == label


def test_report_labels_never_read_as_agent_references():
    """Component 0 of p is labelled p[1][0] on agent 1's plots (p[0] in a task is agent 0)."""
    import re

    from tests.helpers.report import robots_result
    from stlagc_cli.report import build_report

    html = build_report(*robots_result(200), focus=[1])
    state = re.search(r'<figure class="plot" data-plot="state" data-agent="1">(.*?)</figure>', html, re.S).group(1)
    inputs = re.search(r'<figure class="plot" data-plot="input" data-agent="1">(.*?)</figure>', html, re.S).group(1)
    plane = re.search(r'<figure class="plot plane" data-plot="plane">(.*?)</figure>', html, re.S).group(1)
    for label in ("p[1][0]", "p[1][1]", "theta[1]"):
        assert f">{label}<" in state, label
    assert ">u[1][0]<" in inputs and ">u[1][2]<" in inputs
    assert ">p[i][0]<" in plane and ">p[i][1]<" in plane
    for fig in (state, inputs, plane):
        assert not re.search(r">[a-z]+\[\d\]<", fig.replace(">theta[1]<", "")), "a bare x[k] label"
