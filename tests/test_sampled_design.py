"""Funnels a sampled loop can hold (analysis/sampled_funnels.py, policy/sampled.py): the
sampled policy's values inside their intervals, the predicted slowest period against runs
just above and below it, and the shipped specs' findings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st

from stlagc_cli import pipeline
from stlagc_cli.analysis.sampled_funnels import (decay_lower_end, edge_rate, max_period, sampled_gamma_inf,
                                                 tracking_decay)
from stlagc_cli.analysis.synthesis import PARAMS, ParameterInterval, l_interval
from stlagc_cli.compiler.control import with_control
from stlagc_cli.simulation.integrate import simulate

ROOT = Path(__file__).resolve().parent.parent

# A single integrator x' = u whose robustness 10 - x is linear: the held input moves the
# normalised error by exactly the forward-Euler step of the module docstring, and the funnel
# is constant (gamma_0 = gamma_inf, l = 0), so the prediction is exact. It starts on the
# band's edge, e(0) = (5.4 - 9) / 4 = -0.9 = -1 + m.
EDGE = """
scenario: {name: held_integrator}
options:
  control: {period: 0.5}
  simulation: {horizon: 12}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: linear, A: [[0]], B: [[1]]}
    initial: {x: 4.6}
    task: "G[0,10] (x[1] <= 10)"
    funnel: {rho_max: 9, r: 1, gamma_0: 4, gamma_inf: 4, l: 0}
"""


def _spec(tmp_path: Path, name: str, control: dict | None) -> Path:
    data = yaml.safe_load((ROOT / "specs" / name).read_text())
    data.pop("sweep", None)
    if control is not None:
        data.setdefault("options", {})["control"] = control
        data["options"].setdefault("funnel", {})["sampled"] = True
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_predicted_slowest_period_is_sharp(tmp_path):
    """1 % below the prediction the run holds its funnel to the end; 1 % above it leaves."""
    path = tmp_path / "edge.yaml"
    path.write_text(EDGE)
    result = pipeline.check(path)
    assert result.ok
    P = float(result.funnels.max_period[0])
    assert P == pytest.approx(0.8 * 16 / edge_rate(0.1), rel=1e-12)  # (1 - 2m) gamma_inf^2 / (q H(-1 + m)), q = 1
    below = simulate(with_control(result.plan, period=0.99 * P), result.funnels)
    assert below.left_funnel == () and below.success
    above = simulate(with_control(result.plan, period=1.01 * P), result.funnels)
    assert above.left_funnel and above.left_funnel[0][1] < 3 * P  # within two periods of the first step


def test_the_check_warns_when_the_period_exceeds_the_prediction(tmp_path):
    path = tmp_path / "edge.yaml"
    path.write_text(EDGE.replace("period: 0.5", "period: 0.6"))
    codes = [d.code for d in pipeline.check(path).diagnostics]
    assert "sampled-period-too-slow" in codes
    path.write_text(EDGE.replace("period: 0.5", "period: 0.5, delay: 0.05"))  # hold 0.55 > 0.524
    assert "sampled-period-too-slow" in [d.code for d in pipeline.check(path).diagnostics]


@pytest.mark.parametrize("name,period", [("robots.yaml", 0.033), ("example1.yaml", 0.05), ("rooms.yaml", 0.1)])
def test_the_sampled_policy_keeps_every_value_in_its_interval(tmp_path, name, period):
    result = pipeline.check(_spec(tmp_path, name, {"period": period}))
    f = result.funnels
    ok = f.active & ~f.failed
    assert ok.any() and f.max_period is not None
    for p in PARAMS:
        iv = ParameterInterval(f.lo[p], f.hi[p], f.lo_closed[p], f.hi_closed[p])
        assert iv.contains(f.values[p])[ok].all(), p
    assert np.all(f.values["t_star"][ok] == f.hi["t_star"][ok])  # the end of its interval


def test_shipped_specs_without_control_are_unchanged():
    """No period: no prediction, and the policy's values are today's (the fraction policy)."""
    result = pipeline.check(ROOT / "specs" / "robots.yaml")
    f = result.funnels
    assert f.max_period is None
    iv = f.hi["gamma_inf"]
    assert np.allclose(f.values["gamma_inf"], 0.9 * iv, rtol=0, atol=0)
    assert np.all(f.values["t_star"] == 20.0)


@settings(max_examples=60, deadline=None)
@given(st.floats(1e-4, 1e3), st.floats(0.1, 40), st.floats(0.05, 5), st.floats(0.05, 0.9), st.floats(1.01, 40),
       st.floats(0.02, 0.45))
def test_sampled_gamma_inf_lies_in_its_interval(q, t_star, rho_max, r_frac, width, margin):
    r = r_frac * rho_max
    gamma_0 = width * (rho_max - r)
    hi = min(gamma_0, rho_max - r)
    args = [np.array([v]) for v in (q, t_star, rho_max, r, gamma_0, hi)]
    g = sampled_gamma_inf(*args, margin)
    assert 0 < g[0] <= hi
    l_lo = decay_lower_end(np.array([t_star]), np.array([rho_max]), np.array([r]), np.array([gamma_0]), g)
    iv = l_interval(np.array([t_star]), np.array([rho_max]), np.array([r]), np.array([gamma_0]), g)
    assert l_lo[0] == pytest.approx(iv.lo[0], rel=1e-12) or (np.isinf(l_lo[0]) and np.isinf(iv.lo[0]))
    assert np.isfinite(l_lo[0])  # a candidate below the cap rho_max - r always has a finite l
    # the prediction falls as the gain grows and as the decay grows
    assert max_period(np.array([2 * q]), g, l_lo, margin)[0] <= max_period(np.array([q]), g, l_lo, margin)[0]
    assert tracking_decay(np.array([q]), np.array([gamma_0]), g, margin)[0] >= 0


def test_the_robots_cannot_hold_30_hz_inside_the_intervals(tmp_path):
    """The finding of README 'Funnels a sampled loop can hold': robot 4 must cover 9.6 m, the
    smallest decay inside eqs. funnelpara1-funnelpara2 is ln(9.59/0.09)/40 = 0.117 /s (the
    policy's: 0.2178 /s), and its controller follows at most 1.55e-5 /s at the margin
    (q = 2.1e-4: wheel radius 0.02 m): check says so, and the run leaves the funnel."""
    result = pipeline.check(_spec(tmp_path, "robots.yaml", {"period": 0.033}))
    untracked = [d for d in result.diagnostics if d.code == "sampled-funnel-untracked"]
    four = next(d for d in untracked if "agent 4:" in d.message)
    assert four.hint.startswith("no choice inside eqs. funnelpara1-funnelpara2")  # 0.114 /s against 6.3e-5 /s
    sim = simulate(result.plan, result.funnels)
    assert sim.left_funnel and sim.left_funnel[0][0] == 4


# ----------------------------------------------------------------------------- sweep.find
def test_bisection_brackets_a_known_break():
    """A fake sample function that holds up to 0.3137: the bracket contains it, is narrower
    than the tolerance, and every point tried is listed (the ends first)."""
    from stlagc_cli.campaign.find import bisect_largest, point_record

    def evaluate(v):
        return point_record(v, [{"all_satisfied": v <= 0.3137, "min_robustness": 0.3137 - v}] * 3)

    found = bisect_largest(evaluate, 0.001, 0.5, 0.005, "control.period")
    assert found["holds"] <= 0.3137 < found["breaks"] and found["breaks"] - found["holds"] <= 0.005
    assert [p["value"] for p in found["points"][:2]] == [0.001, 0.5]
    assert all(p["holds"] == (p["value"] <= 0.3137) for p in found["points"])
    assert found["points"][0]["satisfaction_rate"] == 1.0 and found["points"][1]["satisfied"] == 0
    whole = bisect_largest(evaluate, 0.001, 0.2, 0.005)
    assert whole["holds"] == 0.2 and whole["breaks"] is None and len(whole["points"]) == 2
    none = bisect_largest(evaluate, 0.4, 0.5, 0.005)
    assert none["holds"] is None and none["breaks"] == 0.4 and len(none["points"]) == 1


def test_a_real_campaign_finds_the_predicted_period(tmp_path):
    """The integrator above under `find: control.period` on a Dask LocalCluster: the bracket
    holds the prediction 0.5243 s, and --samples 0 runs the search alone."""
    pytest.importorskip("distributed")
    path = tmp_path / "edge.yaml"
    path.write_text(EDGE + "sweep:\n  samples: 1\n  find: {dimension: control.period, range: [0.1, 1.0], samples: 2, "
                    "tolerance: 0.02}\n")
    from typer.testing import CliRunner

    from stlagc_cli.cli import app

    res = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "out"), "--samples", "0",
                                   "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "find control.period: holds at" in res.output
    summary = __import__("json").loads((tmp_path / "out" / "summary.json").read_text())
    found = summary["find"]
    assert found["dimension"] == "control.period"
    assert found["holds"] < 0.8 * 16 / edge_rate(0.1) < found["breaks"] <= found["holds"] + 0.02
    assert summary["samples"] == 0 and len(found["points"]) >= 5
    assert all(p["samples"] == 2 for p in found["points"])
    from stlagc_cli.report.campaign import build_campaign_report

    page = build_campaign_report(tmp_path / "out")
    assert 'id="find"' in page and "Satisfaction rate against control.period" in page
    assert page.count("<svg") >= 3  # the histogram and the two plots of the search


# ----------------------------------------------------------------------------- specs/testbed.yaml
def test_the_testbed_holds_at_30_hz_end_to_end(tmp_path):
    """`stlagc simulate specs/testbed.yaml`: every task satisfied at the Robotarium's 33 ms, the
    inputs inside their limits, and the sampled policy's t* at the end of its interval."""
    import json

    from typer.testing import CliRunner

    from stlagc_cli.cli import app

    res = CliRunner().invoke(app, ["simulate", str(ROOT / "specs" / "testbed.yaml"), "--out", str(tmp_path / "run")])
    assert res.exit_code == 0, res.output
    verdict = json.loads((tmp_path / "run" / "verdict.json").read_text())
    assert verdict["summary"]["all_satisfied"] is True and verdict["summary"]["total"] == 5
    assert verdict["summary"]["solver"]["control"]["period"] == [0.033]
    from stlagc_cli import results

    u = results.open(tmp_path / "run").trajectory()["u"]
    assert np.all(np.abs(u[:, 0::2]) <= 0.2 + 1e-9) and np.all(np.abs(u[:, 1::2]) <= 3.81 + 1e-9)


def test_the_testbed_breaks_with_50_ms_delay_and_without_the_sampled_policy(tmp_path):
    """README's findings: 50 ms of delay, or the continuous policy's funnels, leave the funnel."""
    result = pipeline.check(ROOT / "specs" / "testbed.yaml")
    sim = simulate(with_control(result.plan, delay=0.05), result.funnels)
    assert sim.left_funnel
    data = yaml.safe_load((ROOT / "specs" / "testbed.yaml").read_text())
    data.pop("sweep")
    data["options"]["funnel"]["sampled"] = False
    path = tmp_path / "testbed.yaml"
    path.write_text(yaml.safe_dump(data))
    plain = pipeline.check(path)
    assert plain.funnels.values["t_star"][0] < result.funnels.values["t_star"][0]
    assert simulate(plain.plan, plain.funnels).left_funnel


def test_sweep_samples_the_deployment_clock(tmp_path):
    """control.period and network.loss are dimensions: drawn per sample, applied with
    with_control, written into the sample's scenario; a draw outside the range is refused."""
    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.sample import run_sample
    from stlagc_cli.campaign.scenario_out import sample_scenario
    from stlagc_cli.diagnostics import StlagcError

    data = yaml.safe_load((ROOT / "specs" / "example1.yaml").read_text())
    data["options"] = {"control": {"period": 0.05}, "simulation": {"horizon": 3}}
    data["sweep"] = {"samples": 2, "seed": 4, "control": {"period": {"uniform": [0.02, 0.04]}},
                     "network": {"loss": {"uniform": [0.0, 0.2]}}}
    path = tmp_path / "clock.yaml"
    path.write_text(yaml.safe_dump(data))
    ctx = prepare(path)
    names = [d.name for d in ctx.design.dimensions]
    assert names == ["control.period", "network.loss"]
    values = ctx.design.draw(1)
    assert 0.02 <= values[0] <= 0.04 and 0 <= values[1] <= 0.2
    row = run_sample(ctx, 1)
    assert row["status"] == "ok" and row["control.period"] == values[0] and row["network.loss"] == values[1]
    written = yaml.safe_load(sample_scenario(ctx, 1, values))
    assert written["options"]["control"]["period"] == values[0] and written["network"]["loss"] == values[1]
    data["sweep"]["control"] = {"period": {"uniform": [-0.1, 0.1]}}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(StlagcError) as err:
        prepare(path)
    assert [d.code for d in err.value.diagnostics if d.severity.name == "ERROR"] == ["bad-control"]
    data["sweep"]["control"] = {"period": 0.03}
    data["sweep"]["find"] = {"dimension": "network.loss", "range": [0.0, 1.5], "tolerance": 0.1}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(StlagcError) as err:
        prepare(path)
    assert [d.code for d in err.value.diagnostics if d.severity.name == "ERROR"] == ["bad-find"]


@settings(max_examples=80, deadline=None)
@given(st.floats(-50, -0.01), st.floats(0.01, 5), st.floats(0.01, 0.99), st.floats(0.01, 0.99), st.floats(1.0001, 20),
       st.floats(0.01, 1.0), st.floats(0.1, 40), st.floats(0.02, 0.45), st.floats(1e-6, 1e3))
def test_the_bounds_over_every_funnel_hold(rho0, rho_opt, f_max, f_r, width, f_inf, t_star, margin, q):
    """For any funnel inside eqs. funnelpara1-funnelpara2 (drawn by fractions of each interval),
    its decay is at least ``smallest_decay`` and the loop follows at most ``largest_tracking``:
    what lets sampled-funnel-untracked say that no choice does better."""
    from types import SimpleNamespace

    from stlagc_cli.policy.sampled import largest_tracking, smallest_decay

    rho_max = f_max * rho_opt
    r = f_r * rho_max
    gamma_0 = width * (rho_max - rho0)
    gamma_inf = f_inf * min(gamma_0, rho_max - r)
    if gamma_inf >= (rho_max - r) * (1 - 1e-9):
        return  # the cap: an infinite l, no funnel
    arr = lambda v: np.array([float(v)])  # noqa: E731
    l = decay_lower_end(arr(t_star), arr(rho_max), arr(r), arr(gamma_0), arr(gamma_inf))[0]
    funnels = SimpleNamespace(rho0=arr(rho0), rho_opt=arr(rho_opt), hi={"t_star": arr(t_star)})
    assert l >= smallest_decay(funnels)[0] * (1 - 1e-9)
    follows = tracking_decay(arr(q), arr(gamma_0), arr(gamma_inf), margin)[0]
    assert follows <= largest_tracking(arr(q), funnels, margin)[0] * (1 + 1e-9)


def test_the_predicted_period_reaches_the_report_and_the_agent_table(tmp_path):
    """check --json's max_period, agents.parquet's column and the report's funnel table agree;
    a scenario without a control period has none of them."""
    from stlagc_cli.outputs.check_columns import check_columns
    from stlagc_cli.run import make_report

    spec = Path(__file__).resolve().parent.parent / "specs" / "testbed.yaml"
    result = pipeline.check(spec)
    cols = check_columns(result)
    want = np.where(result.funnels.active, result.funnels.max_period, np.nan)
    np.testing.assert_array_equal(cols["max_period"], want)
    html = tmp_path / "testbed.html"
    assert make_report(spec, html, simulate=False).success
    page = html.read_text(encoding="utf-8")
    assert '"key":"max_period"' in page and "slowest period (s)" in page
    assert f"{want[np.isfinite(want)][0]:.6g}" in page
    robots = tmp_path / "robots.html"
    make_report(spec.parent / "robots.yaml", robots, simulate=False)
    assert "max_period" not in robots.read_text(encoding="utf-8")
    assert "max_period" not in check_columns(pipeline.check(spec.parent / "robots.yaml"))
