"""Inputs are first-class (issue 9 item 1): the input at t = 0+ in ``check``, the bounded funnel
policy, ``small-headroom``, and the peak input of a run in ``verdict.json``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlagc_cli.compiler.layout import input_norms
from stlagc_cli.policy.initial_inputs import SMALL_HEADROOM
from stlagc_cli.analysis.synthesis import bounded_gamma_0, initial_gain
from stlagc_cli.outputs.check_output import text, to_json
from stlagc_cli.outputs.results_dir import make_verdict
from stlagc_cli.pipeline import check
from stlagc_cli.simulation.controller import ClosedLoop
from stlagc_cli.simulation.integrate import simulate

THREE = """\
scenario: {{name: three}}
options: {{funnel: {{policy: {policy}}}}}
agents:
  - name: a
    ids: 1..3
    state: {{x: 1}}
    dynamics: {{model: single_integrator}}
    initial:
      - {{for: 1, x: 1.0005}}
      - {{for: 2, x: 1.05}}
      - {{for: 3, x: 0}}
    task: "F[0,10] G[0,5] (abs(x[i] - 1) <= 0.2)"
"""


def three(tmp_path: Path, policy: str):
    path = tmp_path / f"three-{policy}.yaml"
    path.write_text(THREE.format(policy=policy), encoding="utf-8")
    return check(path)


def peak_inputs(result) -> np.ndarray:
    sim = simulate(result.plan, result.funnels)
    assert sim.success
    return np.max(input_norms(result.plan.layout, sim.u), axis=0), sim


def test_bounded_policy_keeps_every_peak_input_within_100(tmp_path):
    result = three(tmp_path, "bounded")
    assert result.ok
    peak, sim = peak_inputs(result)
    assert np.all(peak <= 100.0), peak
    # the capped agent demands max_initial_input (50) at t = 0+, the others are untouched
    assert peak[0] == pytest.approx(50.0, rel=1e-6)
    verdict = make_verdict(result, sim)
    assert verdict["summary"]["all_satisfied"]
    assert [a["peak_input"] for a in verdict["agents"]] == pytest.approx(peak.tolist())
    assert verdict["summary"]["max_peak_input"] == pytest.approx(peak.max())
    assert verdict["summary"]["max_peak_input_agent"] == 1


def test_fraction_policy_kicks_the_agent_next_to_its_target(tmp_path):
    """The policy before issue 9, still selectable: the agent 5e-4 from its target gets 13,681."""
    result = three(tmp_path, "fraction")
    peak, _ = peak_inputs(result)
    assert peak[0] == pytest.approx(13681, rel=1e-3)
    assert peak[1] == pytest.approx(36.09, rel=1e-3) and peak[2] == pytest.approx(0.7906, rel=1e-3)
    bounded = three(tmp_path, "bounded")
    # only the kicked agent's gamma_0 changes; every other parameter is the fraction policy's
    for p, v in result.funnels.values.items():
        same = np.isclose(v, bounded.funnels.values[p], rtol=1e-12)
        assert same[1:].all(), p
    assert bounded.funnels.values["gamma_0"][0] < result.funnels.values["gamma_0"][0]


def test_input_at_start_is_the_controller_at_x0(tmp_path):
    result = three(tmp_path, "fraction")
    u0 = ClosedLoop(result.plan, result.funnels).inputs(result.plan.x0, 0.0)
    doc = to_json(result)
    assert [a["input_at_start"] for a in doc["agents"]] == [[float(v)] for v in u0]
    assert doc["input_at_start"] == {"max_norm": pytest.approx(13681, rel=1e-3), "agent": 1, "policy": "fraction",
                                     "max_initial_input": 50.0, "max_initial_input_met": False}
    # the own term by hand: u = -d rho/dx eps J, d rho/dx = -1 above the target
    v = result.funnels.values
    eps, J = initial_gain(v["rho_max"][:1] - result.funnels.rho0[:1], v["gamma_0"][:1])
    assert u0[0] == pytest.approx(float(eps[0] * J[0]), rel=1e-9)
    assert "inputs at t = 0+ (largest; policy fraction): agent 1: |u| = 1.368e+04" in text(result)


def test_small_headroom_warns_under_both_policies(tmp_path):
    for policy in ("bounded", "fraction"):
        result = three(tmp_path, policy)
        warned = [d for d in result.diagnostics if d.code == "small-headroom"]
        assert len(warned) == 1 and warned[0].message.startswith("agent 1: rho_max - rho(x0) = 0.00045"), policy
        f = result.funnels
        small = (f.values["rho_max"] - f.rho0) < SMALL_HEADROOM * (f.values["rho_max"] - f.values["r"])
        assert small.tolist() == [True, False, False]


def test_shipped_room_spec_is_not_changed_by_the_bounded_policy():
    """The rooms start at the kink T_i = T_{i+2}: d rho/dx = 0, no input at t = 0+, nothing to cap."""
    root = Path(__file__).resolve().parents[1]
    bounded = check(root / "specs" / "rooms.yaml", {"N": 20})
    assert to_json(bounded)["input_at_start"]["max_norm"] == 0.0
    assert bounded.plan.options.funnel.policy == "bounded"


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-9, 10.0), st.floats(1e-3, 30.0))
def test_bounded_gamma_0_meets_its_cap_and_never_passes_zero_effort(headroom, target):
    """``target = cap * headroom`` is ``f(nu*)`` (``synthesis.bounded_gamma_0``); beyond ~30,
    ``nu* < e^-30`` and the cap is wider than any width the fraction policy picks."""
    cap = target / headroom
    gamma_0 = bounded_gamma_0(np.array([headroom]), np.array([cap]))[0]
    assert gamma_0 >= 2 * headroom * (1 - 1e-15)
    eps, J = initial_gain(np.array([headroom]), np.array([gamma_0]))
    assert abs(eps[0] * J[0]) * headroom <= target + 1e-12  # f(nu) = eps J headroom, rounding of nu
    # the widest such gamma_0: a little wider breaks the cap
    eps2, J2 = initial_gain(np.array([headroom]), np.array([gamma_0 * (1 + 1e-6)]))
    assert abs(eps2[0] * J2[0]) * headroom > target - 1e-6 * max(1.0, target)


def test_no_cap_is_no_change():
    assert bounded_gamma_0(np.array([0.1]), np.array([np.inf]))[0] == np.inf


def test_verdict_json_of_the_cli_has_peak_input(tmp_path):
    from typer.testing import CliRunner

    from stlagc_cli.cli import app

    spec = tmp_path / "three.yaml"
    spec.write_text(THREE.format(policy="bounded"), encoding="utf-8")
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["simulate", str(spec), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "largest input 50 (agent 1)" in res.output
    verdict = json.loads((out / "verdict.json").read_text())
    assert all(a["peak_input"] <= 100 for a in verdict["agents"])
    html = tmp_path / "report.html"
    res = CliRunner().invoke(app, ["report", str(out), "-o", str(html)])
    assert res.exit_code == 0, res.output
    page = html.read_text(encoding="utf-8")
    assert "Peak |u|" in page  # the agents table's column
    assert "peak |u| = 50" in page  # the marker on agent 1's input plot


# ---------------------------------------------------------------------- input limits
from stlagc_cli.simulation.kernel import soft_clip  # noqa: E402


@settings(max_examples=300, deadline=None)
@given(st.floats(-50, 50), st.floats(-5, 5), st.floats(0.1, 10), st.one_of(st.just(0.0), st.floats(0.01, 0.5)))
def test_soft_clip_is_within_a_quarter_width_of_the_clip(u, lo, span, frac):
    hi = lo + span
    w = frac * span
    s = float(soft_clip(np.array([u]), lo, hi, w)[0])
    assert lo - 1e-12 <= s <= hi + 1e-12
    assert abs(s - min(max(u, lo), hi)) <= w / 4 + 1e-12
    # beyond a bound exactly when the output is within w/4 of it
    if w > 0 and abs(u - hi) > 1e-9 and abs(u - lo) > 1e-9:
        assert (u > hi) == (s > hi - w / 4) and (u < lo) == (s < lo + w / 4)


def test_soft_clip_is_c1_and_monotone():
    u = np.linspace(-3, 4, 70001)
    s = soft_clip(u, 0.0, 1.0, 0.25)
    slope = np.diff(s) / np.diff(u)
    assert np.all(slope >= -1e-12) and np.all(slope <= 1 + 1e-9)
    assert np.max(np.abs(np.diff(slope))) < 1e-3  # no jump in the slope (a hard clip jumps by 1)
    assert np.array_equal(soft_clip(u, 0.0, 1.0, 0.0), np.clip(u, 0.0, 1.0))  # width 0: the hard clip


ROOMS_LIMITED = "    inputs: {lower: [0], upper: [1]}          # the valve nu in [0, 1] (Sec. V-A)\n"


def rooms_with_limits(tmp_path: Path) -> Path:
    root = Path(__file__).resolve().parents[1]
    text = (root / "specs" / "rooms.yaml").read_text(encoding="utf-8")
    marker = "    dynamics: {model: thermal_room}"
    i = text.index(marker)
    j = text.index("\n", i) + 1
    path = tmp_path / "rooms_limited.yaml"
    path.write_text(text[:j] + ROOMS_LIMITED + text[j:], encoding="utf-8")
    return path


def test_rooms_with_the_valve_in_0_1_saturate_and_say_so(tmp_path):
    result = check(rooms_with_limits(tmp_path), {"N": 20})
    assert result.ok
    lim = result.plan.families[0].limits
    assert lim.lower.tolist() == [0.0] and lim.upper.tolist() == [1.0]
    sim = simulate(result.plan, result.funnels)
    assert sim.success
    assert sim.u.min() >= 0.0 and sim.u.max() <= 1.0  # saturated, never outside the valve's range
    verdict = make_verdict(result, sim)
    assert verdict["summary"]["all_satisfied"]
    frac = [a["saturated_fraction"] for a in verdict["agents"]]
    assert all(0.0 <= f <= 1.0 for f in frac) and max(frac) > 0
    assert verdict["summary"]["saturated_agents"] == sum(f > 0 for f in frac)
    limited = {f["code"]: f for f in verdict["guarantee"]["failed"]}["input-limited"]
    assert limited["agents_total"] == sum(f > 0 for f in frac)
    assert any(w.startswith("input-limited:") and "outside Theorem thm:main" in w for w in verdict["warnings"])
    assert not verdict["summary"]["guarantee_covered"]
    # check's input_at_start is the demand, not the saturated input
    unlimited = check(Path(__file__).resolve().parents[1] / "specs" / "rooms.yaml", {"N": 20})
    assert np.array_equal(result.inputs_at_start, unlimited.inputs_at_start)


def test_norm_limit_bounds_the_euclidean_norm(tmp_path):
    spec = tmp_path / "norm.yaml"
    spec.write_text("""\
scenario: {name: norm}
agents:
  - name: a
    ids: 1
    state: {x: 2}
    dynamics: {model: single_integrator}
    inputs: {norm: 0.5}
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[1] - [3, 4]) <= 1)"
""", encoding="utf-8")
    result = check(spec)
    assert result.ok
    sim = simulate(result.plan, result.funnels)
    norms = input_norms(result.plan.layout, sim.u)[:, 0]
    assert norms.max() <= 0.5 + 1e-12
    assert make_verdict(result, sim)["agents"][0]["saturated_fraction"] > 0
