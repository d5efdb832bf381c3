"""The verdict between the samples (stlagc_cli.monitor.refine, issue 22 item 5).

The known answer: tests/data/aliased_push.yaml is pushed at 1 Hz and sampled 1 s apart, so
every sample sees the push at one phase; agent 3's G[0,10] dips between t = 0 and t = 1.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlagc_cli.monitor.refine import REFINE_TOLERANCE, refine_robustness
from stlagc_cli.monitor.temporal_robustness import (KIND_F, KIND_FG, KIND_G, TemporalSpec, sample_times,
                                                     temporal_robustness)
from stlagc_cli.outputs.results_dir import write_results
from stlagc_cli.pipeline import check
from stlagc_cli.limits import LIMITS, Limits
from stlagc_cli.run import RunOptions, SimulationOverrides, run_checked

ROOT = Path(__file__).resolve().parents[1]
PUSH = ROOT / "tests" / "data" / "aliased_push.yaml"


def _verdict(path, sets=None, limits=LIMITS, **options):
    """``(check, simulation, verdict)`` of a run as ``stlagc simulate`` does it (with its deployment)."""
    result = check(path, sets)
    assert result.ok, result.message
    run = run_checked(result, RunOptions(simulation=SimulationOverrides(**options), limits=limits))
    return result, run.simulation, run.verdict


def _by_id(verdict, key):
    return {a["id"]: a[key] for a in verdict["agents"]}


@pytest.fixture(scope="module")
def push_coarse():
    return _verdict(PUSH)


@pytest.fixture(scope="module")
def push_fine():
    return _verdict(PUSH, resolution=0.01)


def test_a_coarse_resolution_misses_the_dip_that_the_refined_verdict_finds(push_coarse, push_fine):
    coarse, fine = push_coarse[2], push_fine[2]
    sampled, refined = _by_id(coarse, "robustness_sampled"), _by_id(coarse, "robustness")
    # the samples see the push at one phase: agent 3's minimum is its start, 10 - |(22,76) - (20,80)|
    assert sampled[3] == pytest.approx(10 - np.hypot(2, 4), abs=1e-12)
    assert refined[3] < sampled[3] - 0.5  # the dip between t = 0 and t = 1
    assert 0 < _by_id(coarse, "robustness_at")[3] < 1
    # the fine run's samples see the dip too (to 1e-4), and its refinement agrees with the coarse one's
    assert _by_id(fine, "robustness_sampled")[3] == pytest.approx(refined[3], abs=2e-4)
    for i, r in _by_id(fine, "robustness").items():
        assert r == pytest.approx(refined[i], abs=10 * REFINE_TOLERANCE), i
    ref = coarse["summary"]["robustness_refinement"]
    assert ref["agent"] == 3 and ref["largest_difference"] == pytest.approx(sampled[3] - refined[3])
    assert ref["continuous"] and ref["converged"] and ref["points_added"] > 0 and ref["tolerance"] == REFINE_TOLERANCE
    assert coarse["summary"]["verification"]["semantics"].startswith("continuous time")


@pytest.mark.parametrize("resolution", [0.5, 0.25, 0.1])
def test_the_refined_robustness_converges_whatever_the_resolution(push_fine, resolution):
    """Every resolution's refined robustness is the fine run's (the same interpolant, a finer look)."""
    got = _by_id(_verdict(PUSH, resolution=resolution)[2], "robustness")
    for i, r in _by_id(push_fine[2], "robustness").items():
        assert got[i] == pytest.approx(r, abs=10 * REFINE_TOLERANCE), (i, resolution)


def test_refinement_moves_each_kind_the_right_way(push_coarse):
    """G and F G: adding points can only lower a min; F: only raise a max."""
    result, _, verdict = push_coarse
    kinds = {a["id"]: a["task"][0] for a in verdict["agents"]}
    for a in verdict["agents"]:
        if kinds[a["id"]] == "G":
            assert a["robustness"] <= a["robustness_sampled"]
        else:
            assert a["robustness"] >= a["robustness_sampled"]
    _, _, rooms = _verdict(ROOT / "specs" / "rooms.yaml", {"N": 20})
    fg = [a for a in rooms["agents"] if a["task"].startswith("F[0,5] G") or a["task"].startswith("F[0,5]G")]
    assert fg
    for a in fg:
        assert a["robustness"] <= a["robustness_sampled"]


def test_a_smooth_run_refines_to_its_sampled_robustness():
    """example1 without a push: the samples (horizon / 400) already see the extrema to 1e-4."""
    _, _, verdict = _verdict(ROOT / "specs" / "example1.yaml")
    for a in verdict["agents"]:
        assert a["robustness"] == pytest.approx(a["robustness_sampled"], abs=1e-4)
    assert verdict["summary"]["robustness_refinement"]["largest_difference"] < 1e-4


def test_without_interpolants_the_samples_decide_and_the_verdict_says_so():
    _, sim, verdict = _verdict(PUSH, limits=Limits(interpolant_bytes=7 * 8 * 6 * 10))  # ten steps of 6 states
    assert sim.between.signal is None and "exceed" in sim.between.skipped
    s = verdict["summary"]
    assert not s["robustness_refinement"]["continuous"] and s["robustness_refinement"]["points_added"] == 0
    assert "not refined between them" in s["verification"]["semantics"]
    assert s["robustness_refinement"]["largest_difference"] == 0.0
    for a in verdict["agents"]:
        assert a["robustness"] == a["robustness_sampled"]


def test_the_results_directory_carries_both_robustness_columns(tmp_path, push_coarse):
    import pyarrow.parquet as pq

    result, sim, _ = push_coarse
    write_results(tmp_path, result, sim)
    table = pq.read_table(tmp_path / "agents.parquet").to_pydict()
    verdict = json.loads((tmp_path / "verdict.json").read_text())
    assert table["robustness_sampled"] == [a["robustness_sampled"] for a in verdict["agents"]]
    assert table["robustness"] == [a["robustness"] for a in verdict["agents"]]
    assert table["robustness"][2] < table["robustness_sampled"][2]


def test_the_report_says_which_semantics_decided(tmp_path, push_coarse):
    from stlagc_cli.report.page import _semantics_text

    s = push_coarse[2]["summary"]
    assert "continuous time" in _semantics_text(s)
    off = dict(s, robustness_refinement=dict(s["robustness_refinement"], continuous=False),
               verification={"semantics": "exact ...; not refined between them: a reason"})
    assert "on the samples only (a reason)" in _semantics_text(off)


# ----------------------------------------------------------------------------- the monitor alone

def _analytic(fun):
    def signal(times, agents):
        return np.stack([fun(times, int(i)) for i in agents], axis=1)
    return signal


@settings(max_examples=40, deadline=None)
@given(vertex=st.floats(0.05, 9.95), curvature=st.floats(0.1, 20.0), offset=st.floats(-2.0, 2.0),
       kind=st.sampled_from([KIND_G, KIND_F]))
def test_a_smooth_extremum_between_samples_is_found_to_the_tolerance(vertex, curvature, offset, kind):
    """rho(t) = offset +- curvature (t - vertex)^2 on samples 1 apart: the refined G (min) or
    F (max) is offset, to the tolerance, wherever the vertex lies between the samples."""
    sign = 1.0 if kind == KIND_G else -1.0
    fun = lambda t, i: offset + sign * curvature * (np.asarray(t) - vertex) ** 2  # noqa: E731
    t = sample_times(10.0, 1.0)
    values = fun(t, 0)[:, None]
    spec = TemporalSpec.uniform(1, kind, 0.0, 10.0)
    sampled = temporal_robustness(t, values, spec)
    ref = refine_robustness(t, values, spec, sampled, _analytic(fun))
    assert ref.robustness[0] == pytest.approx(offset, abs=2 * REFINE_TOLERANCE)
    assert sign * (sampled.robustness[0] - ref.robustness[0]) >= 0
    assert ref.argtime[0] == pytest.approx(vertex, abs=1e-2 + 1e-3 / np.sqrt(curvature))


@pytest.mark.parametrize("dip, expect", [(1.75, 0.0), (1.25, 1.0)])
def test_f_g_is_the_max_over_sampled_t1_of_the_refined_inner_minima(dip, expect):
    """F[1,1.5] G[0,1] on samples 0.5 apart of 1 - a narrow dip between samples. At 1.75 the
    dip is in both inner windows ([1,2], [1.5,2.5]): refined to 0. At 1.25 it is only in
    t1 = 1's, which decides on the samples (a tie, the earliest); refined, t1 = 1.5 decides
    and the robustness stays 1."""
    fun = lambda t, i: 1.0 - np.exp(-((np.asarray(t) - dip) / 0.05) ** 2)  # noqa: E731
    t = sample_times(3.0, 0.5)
    values = fun(t, 0)[:, None]
    spec = TemporalSpec.uniform(1, KIND_FG, 1.0, 1.5, 0.0, 1.0)
    sampled = temporal_robustness(t, values, spec)
    assert sampled.robustness[0] == pytest.approx(1.0, abs=1e-9)
    ref = refine_robustness(t, values, spec, sampled, _analytic(fun))
    assert ref.robustness[0] == pytest.approx(expect, abs=1e-3) and ref.robustness[0] <= sampled.robustness[0]
    if expect == 0.0:
        assert ref.argtime[0] == pytest.approx(dip, abs=1e-3)


def test_no_signal_keeps_the_sampled_robustness():
    t = np.linspace(0.0, 1.0, 5)
    values = np.array([[1.0, 2.0], [0.5, 3.0], [0.7, 2.5], [0.9, 1.0], [1.2, 0.0]])
    spec = TemporalSpec.uniform(2, KIND_G, 0.0, 1.0)
    sampled = temporal_robustness(t, values, spec)
    ref = refine_robustness(t, values, spec, sampled, None, skipped="a reason")
    np.testing.assert_array_equal(ref.robustness, sampled.robustness)
    assert "a reason" in ref.semantics and not ref.refined.any()


def test_beyond_max_agents_those_closest_to_zero_are_refined():
    t = sample_times(4.0, 1.0)
    base = np.array([5.0, -0.1, 0.2, 3.0])
    fun = lambda tt, i: base[i] + 0.5 * np.cos(2 * np.pi * np.asarray(tt))  # noqa: E731 - dips at every half
    values = np.stack([fun(t, i) for i in range(4)], axis=1)
    spec = TemporalSpec.uniform(4, KIND_G, 0.0, 4.0)
    sampled = temporal_robustness(t, values, spec)
    ref = refine_robustness(t, values, spec, sampled, _analytic(fun), max_agents=2)
    assert ref.refined.tolist() == [False, True, True, False]
    np.testing.assert_allclose(ref.robustness[[1, 2]], base[[1, 2]] - 0.5, atol=2 * REFINE_TOLERANCE)
    np.testing.assert_array_equal(ref.robustness[[0, 3]], sampled.robustness[[0, 3]])


def test_the_interpolants_give_the_samples_at_the_sample_times(push_coarse):
    """The signal the refinement reads is the one the samples were read from: bit for bit at
    the sample times (each sample from the step that covers it)."""
    _, sim, _ = push_coarse
    agents = np.arange(sim.rho_exact.shape[1])
    np.testing.assert_array_equal(sim.between.robustness(sim.t, agents), sim.rho_exact)
    np.testing.assert_array_equal(sim.between.states(sim.t), sim.x)
