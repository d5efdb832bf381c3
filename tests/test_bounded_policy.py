"""The bounded funnel policy keeps its word when a cluster-mate's term dominates (issue 22 item 4).

Agent i's input at t = 0+ sums one term per task reading x_i (eq. ``controller``): its own and
its cluster-mates'. The second pass caps each agent's own gain; where a mate's term still keeps
an input above ``max_initial_input``, ``policy.narrowing.narrow_together`` narrows every funnel
feeding it together, and where the terms that cannot narrow (an override, a task due at t = 0
with rho(x0) below mid-funnel) exceed the bound alone, ``initial-input-bound-missed`` warns.
"""

from __future__ import annotations

import dataclasses
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from stlagc_cli.policy import initial_inputs as inputs, narrowing
from stlagc_cli.compiler.layout import input_norms
from stlagc_cli.policy.initial_inputs import BOUND_RTOL
from stlagc_cli.policy.narrowing import input_terms, start_gains
from stlagc_cli.analysis.synthesis import PARAMS
from stlagc_cli.diagnostics import Severity
from stlagc_cli.outputs.check_output import empty_intervals, outside_intervals, to_json
from stlagc_cli.pipeline import check
from stlagc_cli.simulation.controller import ClosedLoop

ROOT = Path(__file__).resolve().parents[1]
_TMPDIR = tempfile.TemporaryDirectory(prefix="stlagc-bounded-")  # removed at interpreter exit
TMP = Path(_TMPDIR.name)

# Agent 2's task reads 10*x[1]: its term enters agent 1's input ten times as large as its own.
# Agent 2 starts 5e-4 from its target (a small headroom, a large gain): the second pass caps
# agent 2's own input at 50, which left agent 1 at 500.
PAIR = """\
scenario: {{name: pair}}
communication: [[1, 2]]
agents:
  - name: a
    ids: 1..2
    state: {{x: 1}}
    dynamics: {{model: single_integrator}}
    initial:
      - {{for: 1, x: 0}}
      - {{for: 2, x: {x2}}}
    tasks:
      - {{for: 1, task: "F[0,10] G[0,5] (abs(x[1] - 1) <= 2)"}}
      - {{for: 2, task: "{op} (abs(x[2] - 10*x[1]) <= 0.2 and abs(x[2]) <= 10)"}}
{funnel}"""


def pair(tmp_path: Path, x2: float = 0.0005, op: str = "F[0,10] G[0,5]", funnel: str = ""):
    path = tmp_path / f"pair-{abs(hash((x2, op, funnel)))}.yaml"
    path.write_text(PAIR.format(x2=x2, op=op, funnel=funnel), encoding="utf-8")
    return check(path)


def norms_of(result) -> np.ndarray:
    return input_norms(result.plan.layout, result.inputs_at_start)


def assert_inside_intervals(result) -> None:
    """Every active agent has a valid funnel, each value inside its interval of eqs.
    funnelpara1-funnelpara2 (the relaxed ones excepted for rho_max, as ``check`` flags them)."""
    f = result.funnels
    assert f.active.any() and not (f.failed & f.active).any()
    for p in PARAMS:
        assert not (empty_intervals(f, p) & f.active).any() and not (outside_intervals(f, p) & f.active).any(), p


def codes(result, severity=None) -> list[str]:
    return [d.code for d in result.diagnostics if severity is None or d.severity is severity]


def test_a_mates_dominating_term_is_narrowed_together(tmp_path, monkeypatch):
    monkeypatch.setattr(narrowing, "NARROWING_PASSES", 0)  # the policy before: own gains capped only
    before = pair(tmp_path)
    assert norms_of(before) == pytest.approx([500.0, 50.0], rel=1e-5)
    monkeypatch.undo()
    after = pair(tmp_path)
    assert after.ok and "initial-input-bound-missed" not in codes(after)
    u = norms_of(after)
    assert u.max() <= 50.0 * (1 + BOUND_RTOL)
    # both terms of agent 1's input scaled by (50 - 0) / (|own| + |mate's|): agent 1 at the bound,
    # agent 2's own input (a tenth of its term into agent 1) at 5
    assert u[0] == pytest.approx(50.0, rel=1e-9) and u[1] == pytest.approx(5.0, rel=1e-5)
    assert_inside_intervals(after)
    f0, f1 = before.funnels.values, after.funnels.values
    assert (f1["gamma_0"] < f0["gamma_0"]).all()  # the cluster narrowed together
    for p in ("t_star", "rho_max", "r"):  # u(0+) reads gamma_0 only: nothing else moves
        assert np.array_equal(f0[p], f1[p]), p
    # the funnels still do what Remark remark:funneldesign promises: rho(x0) inside at t = 0,
    # the lower bound at r by t*
    f = after.funnels
    assert ((f1["rho_max"] - f1["gamma_0"] < f.rho0) & (f.rho0 < f1["rho_max"])).all()
    assert (f1["rho_max"] - f.gamma(f1["t_star"]).diagonal() >= f1["r"] * (1 - 1e-9)).all()
    record = to_json(after)["input_at_start"]
    assert record["max_initial_input_met"] is True and record["max_initial_input"] == 50.0
    assert to_json(before)["input_at_start"]["max_initial_input_met"] is False


def test_the_policy_reports_the_input_of_the_final_funnels(tmp_path):
    result = pair(tmp_path)
    u0 = ClosedLoop(result.plan, result.funnels, limits=False).inputs(result.plan.x0, 0.0)
    assert np.array_equal(result.inputs_at_start, u0)
    doc = to_json(result)
    assert [a["input_at_start"] for a in doc["agents"]] == [[float(v)] for v in u0]
    assert doc["input_at_start"]["max_norm"] == pytest.approx(float(np.abs(u0).max()), rel=1e-15)


def test_a_fixed_mate_term_above_the_bound_warns_with_the_mate_and_the_value(tmp_path):
    """Agent 2's task is due at t = 0 (t* = 0): gamma_0 = rho_max - r, the upper end of its
    interval, with rho(x0) below mid-funnel; its term into agent 1 is 63.8 alone."""
    result = pair(tmp_path, x2=0.1, op="G[0,5]")
    assert result.ok
    warned = [d for d in result.diagnostics if d.code == "initial-input-bound-missed"]
    assert len(warned) == 1 and warned[0].severity is Severity.WARNING
    u = norms_of(result)
    message = warned[0].message
    assert message.startswith(f"agent 1: its input at t = 0+ is |u| = {u[0]:.4g}, above max_initial_input = 50 ")
    assert "the largest term is the term of agent 2's task, of norm 63.83, which cannot narrow: gamma_0 = 0.16 " \
           "is the upper end of its interval" in message
    assert warned[0].span.line == 12  # agent 1's task rule
    assert "agent 2's task" in warned[0].hint
    # the term of agent 2 by hand: -d rho_2/d x_1 * eps_2 J_2, d rho_2/d x_1 = 10 d rho_2/d x_2
    terms = input_terms(result.plan, result.funnels)
    T = terms.at(start_gains(result.funnels))[:, 0]
    mate = (terms.task == 1) & (terms.agent == 0)
    own2 = (terms.task == 1) & (terms.agent == 1)
    assert T[mate][0] == pytest.approx(-10 * T[own2][0], rel=1e-9)
    assert abs(T[mate][0]) == pytest.approx(63.83, abs=0.005)
    assert to_json(result)["input_at_start"]["max_initial_input_met"] is False


def test_a_gamma_0_override_is_not_narrowed_and_is_named(tmp_path):
    # gamma_0 = 0.00095 for a headroom of 0.00045: nu = 0.47, a gain of 231 into agent 1 ten times
    result = pair(tmp_path, funnel="    funnel: [{for: 2, gamma_0: 0.00095}]\n")
    assert result.ok and result.funnels.values["gamma_0"][1] == 0.00095
    messages = {d.message.split(":")[0]: d.message for d in result.diagnostics
                if d.code == "initial-input-bound-missed"}
    assert set(messages) == {"agent 1", "agent 2"}  # agent 2's own input is above 50 as well
    assert "the term of agent 2's task" in messages["agent 1"] and "gamma_0 = 0.00095 is the override given" \
        in messages["agent 1"]
    assert "its own task's term" in messages["agent 2"]
    u = norms_of(result)
    assert u[1] > 50 and u[0] > 10 * 50 * 0.99


def test_input_terms_sum_to_the_controllers_input():
    """The decomposition by (task, agent read) is the controller's input, term by term."""
    for spec, sets in (("example1.yaml", {}), ("robots.yaml", {}), ("unicycles.yaml", {}), ("rooms.yaml", {"N": 40})):
        result = check(ROOT / "specs" / spec, sets)
        f = result.funnels
        terms = input_terms(result.plan, f)
        T = terms.at(start_gains(f))
        u = ClosedLoop(result.plan, f, limits=False).inputs(result.plan.x0, 0.0)
        slices = result.plan.layout.input_slices()
        total = np.zeros((len(f.active), T.shape[1]))
        np.add.at(total, terms.agent, T)
        for a, (lo, hi) in enumerate(slices):
            assert total[a, :hi - lo] == pytest.approx(u[lo:hi], rel=1e-9, abs=1e-12), (spec, a)
        assert (np.diff(terms.task * len(f.active) + terms.agent) > 0).all()  # sorted, one per pair


def test_many_pairs_warn_once_per_task_rule_with_a_count(tmp_path):
    K = 40
    text = textwrap.dedent(f"""\
        scenario: {{name: pairs}}
        communication: [{", ".join(f"[{2 * k + 1}, {2 * k + 2}]" for k in range(K))}]
        agents:
          - name: a
            ids: 1..{2 * K}
            state: {{x: 1}}
            dynamics: {{model: single_integrator}}
            initial:
              - {{for: "1..{2 * K} by 2", x: 0}}
              - {{for: "2..{2 * K} by 2", x: 0.1}}
            tasks:
              - {{for: "1..{2 * K} by 2", task: "F[0,10] G[0,5] (abs(x[i] - 1) <= 2)"}}
              - {{for: "2..{2 * K} by 2", task: "G[0,5] (abs(x[i] - 10*x[i-1]) <= 0.2 and abs(x[i]) <= 10)"}}
        """)
    (tmp_path / "pairs.yaml").write_text(text, encoding="utf-8")
    result = check(tmp_path / "pairs.yaml")
    warned = [d for d in result.diagnostics if d.code == "initial-input-bound-missed"]
    assert len(warned) == 1 and warned[0].message.startswith("agent 1: ")
    assert warned[0].message.endswith(f"({K} of {K} agents of this task rule)")
    u = norms_of(result)
    assert u[0::2] == pytest.approx(u[0], rel=1e-12)  # every pair alike
    # the narrowable version (agent 2's task with time, t* > 0): every pair within the bound
    fixed = text.replace('task: "G[0,5] (abs(x[i] - 10', 'task: "F[0,10] G[0,5] (abs(x[i] - 10').replace(
        'x: 0.1}', 'x: 0.0005}')
    (tmp_path / "pairs2.yaml").write_text(fixed, encoding="utf-8")
    result = check(tmp_path / "pairs2.yaml")
    assert "initial-input-bound-missed" not in codes(result)
    assert norms_of(result).max() <= 50 * (1 + BOUND_RTOL)
    assert_inside_intervals(result)


@pytest.mark.parametrize("spec, sets", [("example1.yaml", {}), ("robots.yaml", {}), ("unicycles.yaml", {}),
                                        ("rooms.yaml", {"N": 40})])
def test_shipped_specs_are_not_narrowed(spec, sets, monkeypatch):
    """Their bound is met by the second pass: the narrowing leaves every value as it was."""
    result = check(ROOT / "specs" / spec, sets)
    assert "initial-input-bound-missed" not in codes(result)
    assert to_json(result)["input_at_start"]["max_initial_input_met"] is True
    monkeypatch.setattr(narrowing, "NARROWING_PASSES", 0)
    plain = check(ROOT / "specs" / spec, sets)
    for p in PARAMS:
        assert np.array_equal(result.funnels.values[p], plain.funnels.values[p], equal_nan=True), p


def test_a_cancellation_undone_by_narrowing_is_narrowed_in_the_next_pass(tmp_path, monkeypatch):
    """Agent 3's task reads 2*x[2]: its term into agent 2's input cancels most of agent 2's own.
    The first narrowing pass (for agent 1, over by agent 2's term) shrinks agent 2's own term,
    which leaves agent 2 at 95 against 50; the second narrows agents 2 and 3 together."""
    text = textwrap.dedent("""\
        scenario: {name: chain}
        communication: [[1, 2], [2, 3]]
        agents:
          - name: a
            ids: 1..3
            state: {x: 1}
            dynamics: {model: single_integrator}
            initial: [{for: 1, x: 0}, {for: 2, x: 0.0005}, {for: 3, x: 0.0015}]
            tasks:
              - {for: 1, task: "F[0,10] G[0,5] (abs(x[1] - 1) <= 2)"}
              - {for: 2, task: "F[0,10] G[0,5] (abs(x[2] - 10*x[1]) <= 0.2 and abs(x[2]) <= 10)"}
              - {for: 3, task: "F[0,10] G[0,5] (abs(x[3] - 2*x[2]) <= 0.2 and abs(x[3]) <= 10)"}
        """)
    (tmp_path / "chain.yaml").write_text(text, encoding="utf-8")
    passes = []
    demand = narrowing.demand_at_start

    def recorded(plan, funnels):
        u = demand(plan, funnels)
        passes.append(input_norms(plan.layout, u))
        return u

    monkeypatch.setattr(inputs, "demand_at_start", recorded)  # the policy's first two passes
    monkeypatch.setattr(narrowing, "demand_at_start", recorded)  # the narrowing passes
    result = check(tmp_path / "chain.yaml")
    assert len(passes) == 4  # the first two passes, then two narrowing passes
    assert passes[1] == pytest.approx([500, 50, 50], rel=1e-5)  # after the second pass
    assert passes[2] == pytest.approx([50, 95, 50], rel=1e-5)  # agent 2's cancellation undone
    assert result.ok and "initial-input-bound-missed" not in codes(result)
    assert norms_of(result).max() <= 50 * (1 + BOUND_RTOL)
    assert_inside_intervals(result)


@st.composite
def chains(draw):
    """A chain of 2..6 single integrators: agent k's task reads ``x[k] - c_k x[k-1]`` (a small
    headroom often), due at t = 0 (``G[0,5]``) or later (``F[0,10] G[0,5]``)."""
    n = draw(st.integers(2, 6))
    x = [draw(st.integers(-10, 10)) / 10]
    lines = []
    for k in range(2, n + 1):
        c = draw(st.sampled_from([-10, -3, -1, 1, 2, 10]))
        offset = draw(st.sampled_from([0.0005, 0.005, 0.05, 0.15])) * draw(st.sampled_from([-1, 1]))
        x.append(round(c * x[-1] + offset, 6))
        op = draw(st.sampled_from(["F[0,10] G[0,5]", "F[0,10] G[0,5]", "G[0,5]"]))
        lines.append(f'      - {{for: {k}, task: "{op} (abs(x[{k}] - {c}*x[{k - 1}]) <= 0.2 and abs(x[{k}]) <= 20)"}}')
    bound = draw(st.sampled_from([5.0, 50.0]))
    return textwrap.dedent(f"""\
        scenario: {{name: chain}}
        options: {{funnel: {{max_initial_input: {bound}}}}}
        communication: [{", ".join(f"[{k - 1}, {k}]" for k in range(2, n + 1))}]
        agents:
          - name: a
            ids: 1..{n}
            state: {{x: 1}}
            dynamics: {{model: single_integrator}}
            initial: [{", ".join(f"{{for: {k + 1}, x: {v!r}}}" for k, v in enumerate(x))}]
            tasks:
              - {{for: 1, task: "F[0,10] G[0,5] (abs(x[1] - 1) <= 2)"}}
        """) + "\n".join(lines) + "\n", bound


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(chains())
def test_narrowing_meets_the_bound_or_the_fixed_terms_alone_miss_it(case):
    """Either every input at t = 0+ is within the bound, or the warning fires and, for each agent
    above it, the terms that cannot narrow already miss it: the controller evaluated with every
    narrowable gain at zero (gamma_0 = 2 (rho_max - rho(x0))) is above the bound there too."""
    text, bound = case
    path = TMP / f"chain-{abs(hash(text))}.yaml"
    path.write_text(text, encoding="utf-8")
    result = check(path)
    if not result.ok:  # a task due at t = 0 from outside its target: no funnel, nothing to judge
        assert set(codes(result, Severity.ERROR)) == {"empty-funnel-interval"}
        return
    assert_inside_intervals(result)
    u = norms_of(result)
    over = u > bound * (1 + BOUND_RTOL)
    warned = [d for d in result.diagnostics if d.code == "initial-input-bound-missed"]
    assert bool(warned) == bool(over.any())
    if not over.any():
        return
    event("the bound is missed")
    f = result.funnels
    v = f.values
    gain = start_gains(f)
    free = gain > 0  # no override here: the gains the policy may narrow
    zero = dict(v, gamma_0=np.where(free, 2 * (v["rho_max"] - f.rho0), v["gamma_0"]))
    fixed_only = dataclasses.replace(f, values=zero)
    fixed_loop = ClosedLoop(result.plan, fixed_only, limits=False)
    u_fixed = input_norms(result.plan.layout, fixed_loop.inputs(result.plan.x0, 0.0))
    assert (u_fixed[over] >= bound * (1 - 1e-6)).all(), (u[over], u_fixed[over])


def test_rooms_off_the_kink_meet_the_bound_in_two_narrowing_passes_at_any_length(tmp_path, monkeypatch):
    """Odd rooms 0.01 degrees apart (tests/test_assumptions.py): each room's input is its own
    term minus the term of room i-2's task, equal and cancelling but at the ends of the chain
    (2739 against 50 before). Narrowing the terms feeding an end moved the excess one room
    on per pass; one factor for the whole cluster keeps every cancellation."""
    text = (ROOT / "specs" / "rooms.yaml").read_text().replace('{for: "3..N by 2", T: 21}',
                                                               '{for: "3..N by 2", T: "21 + 0.01*i"}')
    path = tmp_path / "rooms_off_kink.yaml"
    path.write_text(text, encoding="utf-8")
    passes = []
    synthesise = narrowing.synthesise
    monkeypatch.setattr(narrowing, "synthesise", lambda *a, **k: passes.append(1) or synthesise(*a, **k))
    for n in (20, 400):
        passes.clear()
        result = check(path, {"N": n})
        assert len(passes) == 2, n
        assert "initial-input-bound-missed" not in codes(result)
        assert norms_of(result).max() <= 50 * (1 + BOUND_RTOL)
        assert_inside_intervals(result)
