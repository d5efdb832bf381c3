"""``solver: CVODE`` (stlagc_cli/simulation/cvode.py, SUNDIALS through scikit-sundae) against today's
LeanBDF: the shipped specs against a tight-tolerance reference, a funnel exit located as an
event, a saturated run, the step budget, the streamed samples, the float and vectorised paths,
a 10^4-state run on the band path, and the errors when CVODE cannot be used.

Skipped as a whole when scikit-sundae (the optional ``stlagc[cvode]``) is not installed, except
the test of the error a user then gets.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlagc_cli import pipeline
from stlagc_cli.diagnostics import StlagcError, UsageError
from stlagc_cli.outputs.results_dir import make_verdict
from stlagc_cli.simulation import cvode
from stlagc_cli.simulation.integrate import simulate

ROOT = Path(__file__).resolve().parents[1]
SPECS, DATA = ROOT / "specs", ROOT / "tests" / "data"

needs_cvode = pytest.mark.skipif(not cvode.available(),
                                 reason="scikit-sundae (SUNDIALS CVODE, the optional stlagc[cvode]) is not installed")

TIGHT = {"rtol": 1e-10, "atol": 1e-12}


def _options(result, **update):
    return result.plan.options.simulation.model_copy(update=update)


def _min_robustness(result, sim) -> float:
    """The smallest robustness on the samples: a CVODE run keeps no step interpolant, so its
    verdict is the sampled one, and the comparison is made on the same grid for both."""
    return min(a["robustness_sampled"] for a in make_verdict(result, sim)["agents"]
               if a["robustness_sampled"] is not None)


@pytest.fixture(scope="module")
def shipped():
    """(check result, reference run: LeanBDF at rtol 1e-10) of each shipped spec."""
    out = {}
    for name, spec, sets in [("example1", "example1.yaml", {}), ("robots", "robots.yaml", {}),
                             ("rooms20", "rooms.yaml", {"N": 20.0})]:
        result = pipeline.check(SPECS / spec, sets)
        assert result.ok
        ref = simulate(result.plan, result.funnels, options=_options(result, solver="BDF", **TIGHT))
        assert ref.success
        out[name] = (result, ref)
    return out


@needs_cvode
@pytest.mark.parametrize("name", ["example1", "robots", "rooms20"])
def test_cvode_at_tight_tolerance_matches_the_reference_within_1e_6(shipped, name):
    """Both integrators converge to the same run: CVODE at rtol 1e-10 gives the reference's
    smallest robustness within 1e-6 (measured: 4e-10, 5e-10, 2e-11) and its samples within 1e-6."""
    result, ref = shipped[name]
    sim = simulate(result.plan, result.funnels, options=_options(result, solver="CVODE", **TIGHT))
    assert sim.success, sim.message
    assert np.array_equal(sim.t, ref.t)  # the verdict's grid, as today
    assert abs(_min_robustness(result, sim) - _min_robustness(result, ref)) <= 1e-6
    assert np.max(np.abs(sim.x - ref.x)) <= 1e-6


@needs_cvode
@pytest.mark.parametrize("name", ["example1", "robots", "rooms20"])
def test_cvode_at_default_tolerance_errs_like_leanbdf(shipped, name):
    """At the default rtol 1e-6 neither solver is within 1e-6 of the reference on every spec
    (the rooms' smallest robustness moves by 3e-4 with either): the stated tolerance is 1e-3,
    and the verdict is the reference's."""
    result, ref = shipped[name]
    sim = simulate(result.plan, result.funnels, options=_options(result, solver="CVODE"))
    assert sim.success, sim.message
    assert sim.stats.method == "CVODE"
    assert sim.stats.linear_solver == ("dense" if result.plan.layout.n_state <= 64 else "band")
    assert abs(_min_robustness(result, sim) - _min_robustness(result, ref)) <= 1e-3
    got, want = make_verdict(result, sim), make_verdict(result, ref)
    assert [a["satisfied"] for a in got["agents"]] == [a["satisfied"] for a in want["agents"]]
    stats = sim.stats
    assert stats.steps > 0 and stats.rhs_evaluations > stats.steps // 2
    assert stats.lu_decompositions > 0 and stats.jacobian_evaluations > 0
    if result.plan.layout.n_state <= 64:  # the coloured Jacobian is CVODE's (dense solver)
        assert stats.colours >= 1 and stats.phases_s["jacobian"] > 0


@needs_cvode
def test_the_float_path_and_the_vectorised_path_agree_under_cvode():
    result = pipeline.check(SPECS / "example1.yaml", {})
    options = _options(result, solver="CVODE")
    a = simulate(result.plan, result.funnels, options=options)
    b = simulate(result.plan, result.funnels, options=options, float_path=False)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.t, b.t)


@needs_cvode
def test_a_funnel_exit_is_located_as_an_event_to_the_solvers_tolerance():
    """tests/data/narrow_funnel.yaml: agent 1 leaves its funnel; CVODE's root finder stops the
    run where rho_1 = 2 - |x_1| meets rho_max - gamma(t) (written out here). When is solver
    business: the exit happens because a solver resolves the funnel's edge only to its
    tolerances (the data file says so), LeanBDF's at t = 5.90, CVODE's at t = 3.23; with
    rtol 1e-8 LeanBDF resolves it and crawls along it into the step budget."""
    result = pipeline.check(DATA / "narrow_funnel.yaml", {})
    sim = simulate(result.plan, result.funnels, options=_options(result, solver="CVODE"))
    bdf = simulate(result.plan, result.funnels)
    assert not sim.success
    m = re.search(r"agent 1 left its funnel at t = ([0-9.eE+-]+)", sim.message)
    assert m, sim.message
    assert [a for a, _ in sim.left_funnel] == [1]
    te = sim.left_funnel[0][1]
    assert 0 < te < sim.horizon and sim.t[-1] == te
    assert not bdf.success and bdf.left_funnel[0][0] == 1
    v = {k: float(result.funnels.values[k][0]) for k in ("rho_max", "gamma_0", "gamma_inf", "l")}
    gamma = (v["gamma_0"] - v["gamma_inf"]) * math.exp(-v["l"] * te) + v["gamma_inf"]
    assert 2.0 - abs(sim.x[-1, 0]) == pytest.approx(v["rho_max"] - gamma, abs=1e-7)
    # the samples before the exit are the verdict's grid, and strictly inside the funnel
    assert np.array_equal(sim.t[:-1], bdf.t[:len(sim.t) - 1])
    gam = (v["gamma_0"] - v["gamma_inf"]) * np.exp(-v["l"] * sim.t[:-1]) + v["gamma_inf"]
    assert np.all(2.0 - np.abs(sim.x[:-1, 0]) > v["rho_max"] - gam)


@needs_cvode
def test_a_saturated_run():
    """tests/data/saturated.yaml (inputs clipped to [-0.5, 0.5]; an agent leaves its funnel):
    CVODE's run is LeanBDF's (rtol 1e-10) within the tolerances: the same samples up to the
    exit, the same agent leaving at the same time within 1e-4, the same saturated agents."""
    result = pipeline.check(DATA / "saturated.yaml", {})
    bdf = simulate(result.plan, result.funnels, options=_options(result, **TIGHT))
    sim = simulate(result.plan, result.funnels, options=_options(result, solver="CVODE"))
    assert sim.success == bdf.success
    assert np.array_equal(sim.t[:-1], bdf.t[:-1]) and sim.t[-1] == pytest.approx(bdf.t[-1], rel=1e-4)
    assert [a for a, _ in sim.left_funnel] == [a for a, _ in bdf.left_funnel]
    assert np.max(np.abs(sim.x[:-1] - bdf.x[:-1])) <= 1e-3 * max(1.0, np.max(np.abs(bdf.x)))
    assert np.all(sim.u >= -0.5) and np.all(sim.u <= 0.5)
    got, want = make_verdict(result, sim), make_verdict(result, bdf)
    assert got["summary"]["saturated_agents"] == want["summary"]["saturated_agents"] > 0


@needs_cvode
def test_the_step_budget_stops_a_cvode_run():
    result = pipeline.check(SPECS / "example1.yaml", {})
    sim = simulate(result.plan, result.funnels, options=_options(result, solver="CVODE", max_steps=40))
    assert not sim.success
    assert sim.stats.steps == 40
    assert "after 40 solver steps (simulation.max_steps)" in sim.message
    assert 0 < sim.t[-1] < sim.horizon


@needs_cvode
def test_streamed_samples_are_the_held_ones():
    """The sink gets every sample, in order, in chunks of chunk_rows: the same numbers as held."""
    def fun(t, x):
        return np.array([-50.0 * (x[0] - np.cos(t)), x[0] - x[1]])

    t_eval = np.linspace(0.0, 3.0, 31)
    held = cvode.integrate_cvode(fun, lambda t, x: 1.0, np.array([1.0, 0.0]), 3.0, t_eval, 1e-8, 1e-10)
    chunks = []
    streamed = cvode.integrate_cvode(fun, lambda t, x: 1.0, np.array([1.0, 0.0]), 3.0, t_eval, 1e-8, 1e-10,
                                     sink=lambda t, x: chunks.append((t.copy(), x.copy())), chunk_rows=8)
    assert streamed[1] is None and [len(t) for t, _ in chunks] == [8, 8, 8, 7]
    assert np.array_equal(np.concatenate([t for t, _ in chunks]), held[0])
    assert np.array_equal(np.concatenate([x for _, x in chunks]), held[1])
    assert np.array_equal(held[0], t_eval) and held[4].status == "finished"
    # the same problem by scipy's Radau, far tighter
    exact = solve_ivp(fun, (0.0, 3.0), [1.0, 0.0], method="Radau", t_eval=t_eval, rtol=1e-12, atol=1e-14).y.T
    assert np.max(np.abs(held[1] - exact)) < 1e-6


@needs_cvode
def test_ten_thousand_states_on_the_band_path():
    """10^4 rooms on CVODE's band solver (reverse Cuthill-McKee order, the graphs' bandwidth:
    at most 8 diagonals each side), a horizon of 1 to keep the test quick. The rooms' start
    is so sensitive (inputs of +-100 in the first 0.01 s) that two solvers' states differ by
    O(1) at rtol 1e-6 (and by 1e-2 at 1e-10, LeanBDF against itself at 1e-12; BENCHMARKS.md),
    so what is checked is the run's own contract: the grid, every robustness inside its funnel
    at every sample, CVODE's band difference quotients counted as its Jacobians."""
    result = pipeline.check(SPECS / "rooms.yaml", {"N": 10_000.0})
    assert result.plan.layout.n_state == 10_000
    pattern = _pattern(result)
    assert cvode.linear_solver(10_000, pattern) == "band"
    _, kl, ku = cvode.rcm_band(pattern)
    assert max(kl, ku) <= 8
    sim = simulate(result.plan, result.funnels, options=_options(result, solver="CVODE", horizon=1.0))
    bdf = simulate(result.plan, result.funnels, options=_options(result, horizon=1.0))
    assert sim.success and sim.stats.linear_solver == "band"
    assert np.array_equal(sim.t, bdf.t)
    active = result.funnels.active
    rho, lower, upper = sim.rho_smooth[:, active], sim.lower[:, active], sim.upper[:, active]
    assert np.all(rho > lower) and np.all(rho < upper)
    assert sim.stats.colours is None and sim.stats.jacobian_evaluations > 0
    assert sim.stats.lu_decompositions >= sim.stats.jacobian_evaluations


@needs_cvode
@pytest.mark.parametrize("linsolver", ["sparse", "dense"])
def test_the_coloured_jacobian_drives_cvodes_sparse_and_dense_solvers(monkeypatch, linsolver):
    """Rooms N = 20 on SuperLU_MT and on the dense LU, both fed the graph-coloured Jacobian
    (one right-hand side per colour): at rtol 1e-10 the smallest robustness of the reference
    within 1e-6, each Jacobian counted by the coloured difference."""
    import functools

    from stlagc_cli.simulation import integrate

    result = pipeline.check(SPECS / "rooms.yaml", {"N": 20.0})
    ref = simulate(result.plan, result.funnels, options=_options(result, **TIGHT))
    monkeypatch.setattr(integrate, "cvode_run", functools.partial(integrate.cvode_run, linsolver=linsolver))
    sim = simulate(result.plan, result.funnels, options=_options(result, solver="CVODE", **TIGHT))
    assert sim.success and sim.stats.linear_solver == linsolver
    assert sim.stats.colours >= 1 and sim.stats.jacobian_evaluations > 0
    assert sim.stats.phases_s["jacobian"] > 0
    assert abs(_min_robustness(result, sim) - _min_robustness(result, ref)) <= 1e-6


def _pattern(result):
    from stlagc_cli.simulation.jacobian import sparsity

    return sparsity(result.plan)


def test_cvode_without_scikit_sundae_is_a_located_bad_option(monkeypatch):
    monkeypatch.setattr(cvode, "available", lambda: False)
    result = pipeline.check(SPECS / "example1.yaml", {})
    with pytest.raises(UsageError) as err:
        simulate(result.plan, result.funnels, options=_options(result, solver="CVODE"))
    assert err.value.codes == ["bad-option"]
    d = err.value.diagnostics[0]
    assert "scikit-sundae" in d.message and "stlagc[cvode]" in (d.hint or "")
    assert d.span.file == result.plan.file


def test_compile_emit_refuses_cvode():
    from stlagc_cli.emit import emit_program

    result = pipeline.check(SPECS / "example1.yaml", {})
    opts = result.plan.options
    plan = dataclasses.replace(result.plan, options=opts.model_copy(
        update={"simulation": opts.simulation.model_copy(update={"solver": "CVODE"})}))
    with pytest.raises(StlagcError) as err:
        emit_program(dataclasses.replace(result, plan=plan))
    assert "emit-unsupported" in err.value.codes


@needs_cvode
def test_the_hypotheses_ledger_checks_the_same_along_a_cvode_run(shipped):
    """The ledger reads the samples (inputs, robustness, states), whatever stepped them: on the
    robots CVODE's run holds and fails the same hypotheses as LeanBDF's; only the verdict's
    semantics differ (CVODE keeps no step interpolant: the samples decide, and it says so)."""
    result, _ = shipped["robots"]
    got = make_verdict(result, simulate(result.plan, result.funnels, options=_options(result, solver="CVODE")))
    want = make_verdict(result, simulate(result.plan, result.funnels, options=_options(result, solver="BDF")))
    for key in ("covered", "theorem", "held"):
        assert got["guarantee"][key] == want["guarantee"][key]
    assert [f["code"] for f in got["guarantee"]["failed"]] == [f["code"] for f in want["guarantee"]["failed"]]
    assert got["summary"]["verification"]["semantics"] != want["summary"]["verification"]["semantics"]
