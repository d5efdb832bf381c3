"""Closed-loop simulation, verdict and results files on the shipped specs and on scenarios
built to fail (``tests/data``): ``stlagc_cli.simulation.integrate``, ``stlagc_cli.outputs.results_dir`` and the
``simulate`` command.

The expensive runs (robots: the bulk of the time) happen once, in module-scoped fixtures.
The robots and the rooms runs used for the rtamt comparison are sampled on a *uniform*
grid (``resolution`` dividing every task bound), because rtamt's discrete-time monitor
works on sample indices (see ``tests/helpers/rtamt_oracle.py``); the default grid is a uniform
grid of ``horizon / 400`` *merged with the task end points* (``verify.sample_times``),
which is not uniform in general.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import types
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from stlagc_cli import results
from stlagc_cli.outputs import results_dir as results_mod
from stlagc_cli.simulation import integrate as simulate_mod
from stlagc_cli.cli import app
from stlagc_cli.pipeline import CheckResult, check
from stlagc_cli.simulation.integrate import SimulationResult, default_horizon, simulate
from stlagc_cli.outputs.results_dir import make_verdict, write_results

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
DATA = Path(__file__).resolve().parent / "data"

runner = CliRunner()


@dataclasses.dataclass
class Run:
    result: CheckResult
    sim: SimulationResult
    verdict: dict
    out: Path


def _run(tmp_path_factory, name: str, spec: Path, sets=None, csv=False, **options) -> Run:
    result = check(spec, sets)
    assert result.ok, result.message
    opts = result.plan.options.simulation.model_copy(update=options) if options else None
    sim = simulate(result.plan, result.funnels, options=opts)
    out = tmp_path_factory.mktemp(name)
    verdict = write_results(out, result, sim, csv=csv)
    return Run(result, sim, verdict, out)


@pytest.fixture(scope="module")
def example1(tmp_path_factory) -> Run:
    return _run(tmp_path_factory, "example1", SPECS / "example1.yaml", csv=True)


@pytest.fixture(scope="module")
def robots(tmp_path_factory) -> Run:
    # resolution 0.25 divides every bound of F[0,40]G[0,20] and the horizon 65: a uniform grid
    return _run(tmp_path_factory, "robots", SPECS / "robots.yaml", resolution=0.25)


@pytest.fixture(scope="module")
def rooms20(tmp_path_factory) -> Run:
    return _run(tmp_path_factory, "rooms20", SPECS / "rooms.yaml", {"N": 20})


@pytest.fixture(scope="module")
def rooms20_uniform(tmp_path_factory) -> Run:
    # 0.125 (exact in binary) divides 5, 10, 20, 25 and the horizon 30
    return _run(tmp_path_factory, "rooms20u", SPECS / "rooms.yaml", {"N": 20}, resolution=0.125)


@pytest.fixture(scope="module")
def unicycles(tmp_path_factory) -> Run:
    # 0.125 divides 5, 10, 20, 25 and the horizon 35: a uniform grid, for rtamt
    return _run(tmp_path_factory, "unicycles", SPECS / "unicycles.yaml", resolution=0.125)


@pytest.fixture(scope="module")
def narrow(tmp_path_factory) -> Run:
    return _run(tmp_path_factory, "narrow", DATA / "narrow_funnel.yaml")


# ----------------------------------------------------------------------------- end to end
SHIPPED = [("example1", 3), ("robots", 5), ("rooms20", 20), ("rooms20_uniform", 20), ("unicycles", 4)]


@pytest.mark.parametrize("name,total", SHIPPED)
def test_shipped_spec_is_satisfied(request, name, total):
    run: Run = request.getfixturevalue(name)
    sim, v = run.sim, run.verdict
    assert sim.success, sim.message
    assert sim.left_funnel == () and sim.events == ()
    assert np.isfinite(sim.x).all() and np.isfinite(sim.u).all()
    s = v["summary"]
    assert (s["satisfied"], s["total"], s["all_satisfied"]) == (total, total, True)
    assert s["simulation_complete"] is True
    for agent in v["agents"]:
        assert agent["satisfied"] is True, agent
        assert agent["robustness"] > 0, agent
        assert agent["funnel_margin"] >= 0, agent
        assert agent["left_funnel_at"] is None
    assert s["min_funnel_margin"] >= 0
    assert s["min_robustness"] == min(a["robustness"] for a in v["agents"])


@pytest.mark.parametrize("name", [n for n, _ in SHIPPED])
def test_robustness_stays_inside_its_funnel_at_every_sample(request, name):
    """eq. goalineq on the samples: rho_max - gamma(t) < rho_psi(t) < rho_max, gamma written out here."""
    run: Run = request.getfixturevalue(name)
    sim, f = run.sim, run.result.funnels
    act = f.active
    v = f.values
    gamma = (v["gamma_0"] - v["gamma_inf"]) * np.exp(-np.outer(sim.t, v["l"])) + v["gamma_inf"]
    np.testing.assert_allclose(sim.lower[:, act], (v["rho_max"] - gamma)[:, act], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sim.upper[:, act], np.broadcast_to(v["rho_max"], sim.upper.shape)[:, act])
    rho = sim.rho_smooth[:, act]
    assert np.all(rho > sim.lower[:, act]) and np.all(rho < sim.upper[:, act])
    # the smooth robustness is conservative: it never exceeds the exact one
    assert np.all(sim.rho_smooth[:, act] <= sim.rho_exact[:, act] + 1e-12)


def test_cli_simulate_example1_exit_code_and_files(tmp_path, example1):
    out = tmp_path / "cli"
    res = runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "3 of 3 tasks satisfied" in res.stdout
    assert "Traceback" not in res.output
    for name in ("verdict.json", "agents.parquet", "check.json"):
        assert (out / name).is_file(), name
    assert (out / "trajectory.zarr" / "zarr.json").is_file()
    assert not (out / "trajectory.csv").exists()  # only with --csv
    v = json.loads((out / "verdict.json").read_text())
    # the CLI run is the library run
    assert [a["robustness"] for a in v["agents"]] == pytest.approx(
        [a["robustness"] for a in example1.verdict["agents"]], rel=1e-9, abs=1e-12)


def test_cli_json_summary_and_silent_progress(tmp_path, monkeypatch):
    """--json: stdout is the JSON summary and the progress bar is off even on a terminal."""
    seen = []
    real = simulate_mod.simulate

    def spy(*args, **kwargs):
        seen.append(kwargs.get("progress"))
        return real(*args, **kwargs)

    class TTY:
        def isatty(self):
            return True

    import stlagc_cli.cli as cli_mod

    monkeypatch.setattr(simulate_mod, "simulate", spy)
    monkeypatch.setattr(cli_mod, "sys", types.SimpleNamespace(stderr=TTY()))
    res = runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(tmp_path / "a"), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["satisfied"] == 3 and summary["total"] == 3
    assert "simulating" not in res.stderr and res.stderr.strip() == ""
    res = runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    assert seen == [False, True]  # off with --json, on for a terminal without it


def test_progress_bar_writes_only_when_enabled(capsys):
    on, off = simulate_mod.ProgressBar(10.0, True), simulate_mod.ProgressBar(10.0, False)
    for bar in (on, off):
        bar.start -= 5.0  # as if the run had taken 5 s already
    off.update(4.0)
    off.close()
    assert capsys.readouterr().err == ""
    on.update(4.0)
    on.close()
    err = capsys.readouterr().err
    assert "simulating" in err and "t =    4.000 / 10" in err and err.endswith("\n")


# ----------------------------------------------------------------------------- results files
AGENT_KEYS = {"id", "task", "state", "slice", "robustness", "funnel_margin", "r", "funnel", "satisfied"}
FUNNEL_KEYS = {"t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l"}


@pytest.mark.parametrize("name", ["example1", "robots"])
def test_verdict_json_fields(request, name):
    run: Run = request.getfixturevalue(name)
    v = json.loads((run.out / "verdict.json").read_text())
    plan, f = run.result.plan, run.result.funnels
    L = plan.layout
    texts = {int(i): t.text for t in plan.tasks for i in t.ids}
    assert [a["id"] for a in v["agents"]] == list(L.agent_ids())
    for a, agent in enumerate(v["agents"]):
        assert AGENT_KEYS <= set(agent), set(agent)
        assert agent["task"] == texts[agent["id"]]
        fam = L.agent_family(a)
        assert agent["state"] == fam.state_names()
        assert agent["slice"] == [int(s) for s in L.agent_slices()[a]]
        assert agent["slice"][1] - agent["slice"][0] == fam.n_state
        assert set(agent["funnel"]) == FUNNEL_KEYS
        for k in FUNNEL_KEYS:
            assert agent["funnel"][k] == pytest.approx(float(f.values[k][a]), rel=1e-12)
        assert agent["r"] == pytest.approx(float(f.values["r"][a]))
        assert isinstance(agent["satisfied"], bool)
    s = v["summary"]
    assert s["satisfied"] == sum(a["satisfied"] for a in v["agents"]) and s["total"] == L.n_agents
    worst = min(v["agents"], key=lambda a: a["robustness"])
    assert s["min_robustness"] == worst["robustness"] and s["min_robustness_agent"] == worst["id"]
    st = s["solver"]
    assert st["rhs_evaluations"] > 0 and st["steps"] > 0 and st["wall_time_s"] > 0
    assert st["method"] == "BDF"
    assert s["horizon"] == run.sim.horizon and s["samples"] == len(run.sim.t)


def test_verdict_robustness_is_the_exact_stl_robustness_of_the_samples(example1):
    """Recomputed here from the trajectory with the semantics of Sec. II-A (brute force)."""
    sim = example1.sim
    t, x = sim.t, sim.x
    d12 = np.linalg.norm(x[:, 0:2] - x[:, 2:4], axis=1)
    d2 = np.linalg.norm(x[:, 2:4] - np.array([50.0, 20.0]), axis=1)
    d3 = np.linalg.norm(x[:, 4:6] - np.array([20.0, 80.0]), axis=1)
    w010, w510 = t <= 10 + 1e-9, (t >= 5 - 1e-9) & (t <= 10 + 1e-9)
    expect = [np.min(3 - d12[w010]), np.max(5 - d2[w510]), np.min(10 - d3[w010])]
    got = [a["robustness_sampled"] for a in example1.verdict["agents"]]
    np.testing.assert_allclose(got, expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sim.rho_exact, np.column_stack([3 - d12, 5 - d2, 10 - d3]), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["example1", "robots"])
def test_trajectory_store_layout(request, name):
    run: Run = request.getfixturevalue(name)
    L = run.result.plan.layout
    store = results.open(run.out)
    assert store.attrs["saved_agents"] == L.n_agents
    d = {k: np.asarray(v) for k, v in store.trajectory().items()}
    if True:
        t, x, u = d["t"], d["x"], d["u"]
        K = t.shape[0]
        assert t.shape == (K,) and x.shape == (K, L.n_state) and u.shape == (K, L.n_input)
        assert np.all(np.diff(t) > 0) and t[0] == 0.0 and t[-1] == run.sim.horizon
        np.testing.assert_array_equal(x, run.sim.x)
        np.testing.assert_array_equal(u, run.sim.u)
        np.testing.assert_array_equal(x[0], run.result.plan.x0)
        np.testing.assert_array_equal(d["agent_ids"], L.agent_ids())
        np.testing.assert_array_equal(d["x_slices"], L.agent_slices())
        np.testing.assert_array_equal(d["u_slices"], L.input_slices())
        for key in ("rho_psi", "funnel_lower", "funnel_upper"):
            assert d[key].shape == (K, L.n_agents), key
        # each agent's slice is its own state: agent 1's x0 sits where the slice says
        s = d["x_slices"][0]
        np.testing.assert_array_equal(x[0, s[0]:s[1]], run.result.plan.x0[s[0]:s[1]])
        np.testing.assert_array_equal(d["rho_psi"], run.sim.rho_exact)


def test_trajectory_csv(example1):
    path = example1.out / "trajectory.csv"
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    assert header == ["t", "pair1.x[0]", "pair1.x[1]", "pair2.x[0]", "pair2.x[1]", "loner3.x[0]", "loner3.x[1]"]
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (len(example1.sim.t), 7)
    np.testing.assert_allclose(table[:, 0], example1.sim.t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(table[:, 1:], example1.sim.x, rtol=1e-9, atol=1e-12)


def test_cli_csv_flag(tmp_path):
    res = runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(tmp_path), "--csv"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "trajectory.csv").read_text().startswith("t,pair1.x[0],")


def _failing_write(real, victim: str):
    def wrapper(path, write):
        if Path(path).name == victim:
            def partial(fh):
                fh.write(b'{"summary": {"satisfied": ')  # half a file ...
                raise OSError("disk full")  # ... and the write fails

            return real(path, partial)
        return real(path, write)

    return wrapper


@pytest.mark.parametrize("victim", ["verdict.json", "agents.parquet", "check.json"])
def test_no_verdict_json_after_a_failed_write(tmp_path, monkeypatch, example1, victim):
    """verdict.json is removed first and written last, atomically: a failure anywhere leaves none."""
    out = tmp_path / "res"
    write_results(out, example1.result, example1.sim)  # a complete earlier run in the same directory
    assert (out / "verdict.json").is_file()
    monkeypatch.setattr(results_mod, "write_atomic", _failing_write(results_mod.write_atomic, victim))
    with pytest.raises(OSError, match="disk full"):
        write_results(out, example1.result, example1.sim)
    assert not (out / "verdict.json").exists()


# ----------------------------------------------------------------------------- horizon
@pytest.mark.parametrize("spec,sets,longest", [("example1.yaml", None, 10.0), ("robots.yaml", None, 60.0),
                                              ("rooms.yaml", {"N": 20}, 25.0), ("unicycles.yaml", None, 30.0)])
def test_default_horizon_is_longest_task_plus_margin(spec, sets, longest):
    result = check(SPECS / spec, sets)
    opts = result.plan.options.simulation
    assert opts.horizon is None
    assert default_horizon(result.plan, opts) == longest + opts.margin
    assert default_horizon(result.plan, opts.model_copy(update={"margin": 0.5})) == longest + 0.5
    assert default_horizon(result.plan, opts.model_copy(update={"horizon": 7.0})) == 7.0


def test_runs_use_the_default_horizon(example1, robots, rooms20):
    for run, h in ((example1, 15.0), (robots, 65.0), (rooms20, 30.0)):
        assert run.sim.horizon == h and run.sim.t[-1] == h and run.verdict["summary"]["horizon"] == h


def test_cli_horizon_option_overrides(tmp_path):
    out = tmp_path / "long"
    res = runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(out), "--horizon", "20"])
    assert res.exit_code == 0, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert v["summary"]["horizon"] == 20.0
    assert results.open(out).array("time")[-1] == 20.0
    # shorter than the tasks (G[0,10]): the windows cannot be verified, never a silent verdict
    out = tmp_path / "short"
    res = runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(out), "--horizon", "8"])
    assert res.exit_code == 1, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert v["summary"]["horizon"] == 8.0 and v["summary"]["all_satisfied"] is False
    by_id = {a["id"]: a for a in v["agents"]}
    assert by_id[1]["robustness"] is None and by_id[1]["satisfied"] is False  # G[0,10] reaches past t = 8


# ----------------------------------------------------------------------------- funnel exit
def test_narrow_funnel_stops_at_the_exit(narrow):
    sim, f = narrow.sim, narrow.result.funnels
    assert not sim.success
    m = re.search(r"agent 1 left its funnel at t = ([0-9.eE+-]+)", sim.message)
    assert m, sim.message
    assert len(sim.left_funnel) >= 1 and sim.left_funnel[0][0] == 1
    te = sim.left_funnel[0][1]
    assert float(m.group(1)) == pytest.approx(te, rel=1e-5)
    assert 0 < te < sim.horizon and sim.t[-1] == te
    assert np.all(np.isfinite(sim.x)) and np.all(np.isfinite(sim.u))
    assert np.all(np.isfinite(sim.rho_smooth[:, [0, 2]]))
    # the exit is where rho_1 = 2 - |x_1| meets the lower bound rho_max - gamma(te), written out here
    v = {k: float(f.values[k][0]) for k in ("rho_max", "gamma_0", "gamma_inf", "l")}
    gamma = (v["gamma_0"] - v["gamma_inf"]) * math.exp(-v["l"] * te) + v["gamma_inf"]
    rho = 2.0 - abs(sim.x[-1, 0])
    assert rho == pytest.approx(v["rho_max"] - gamma, abs=1e-7)
    # ... and not before: strictly inside at every earlier sample
    gam = (v["gamma_0"] - v["gamma_inf"]) * np.exp(-v["l"] * sim.t[:-1]) + v["gamma_inf"]
    rho_t = 2.0 - np.abs(sim.x[:-1, 0])
    assert np.all(rho_t > v["rho_max"] - gam) and np.all(rho_t < v["rho_max"])


def test_narrow_funnel_reports_only_the_agent_that_left(narrow):
    """Agent 3 (its own task rule) is deep inside its funnel at the exit time; it did not leave."""
    sim = narrow.sim
    k = -1
    rho3, lo3, hi3 = sim.rho_smooth[k, 2], sim.lower[k, 2], sim.upper[k, 2]
    assert lo3 + 0.1 < rho3 < hi3 - 0.1  # the precondition: agent 3 is well inside
    assert [a for a, _ in sim.left_funnel] == [1], sim.left_funnel
    assert not any("agent 3" in e for e in sim.events), sim.events
    by_id = {a["id"]: a for a in narrow.verdict["agents"]}
    assert by_id[3]["left_funnel_at"] is None


def test_narrow_funnel_verdict_and_cli(tmp_path, narrow):
    v = json.loads((narrow.out / "verdict.json").read_text())  # valid JSON: no NaN
    assert v["summary"]["all_satisfied"] is False and v["summary"]["simulation_complete"] is False
    by_id = {a["id"]: a for a in v["agents"]}
    assert by_id[1]["satisfied"] is False
    assert by_id[1]["left_funnel_at"] == pytest.approx(narrow.sim.left_funnel[0][1])
    assert any(re.fullmatch(r"agent 1 left its funnel at t = [0-9.]+", e) for e in v["events"]), v["events"]
    res = runner.invoke(app, ["simulate", str(DATA / "narrow_funnel.yaml"), "--out", str(tmp_path)])
    assert res.exit_code == 1, res.output
    assert re.search(r"event: agent 1 left its funnel at t = [0-9.]+", res.stdout), res.stdout
    assert "Traceback" not in res.output and "nan" not in res.stdout.lower()


def test_room_cannot_get_warmer_than_its_heater():
    """g(T) = alpha_h (T_h - T) vanishes at T_h and the drift is negative there, so the exact
    closed loop keeps T < T_h and rho = 2 - |T - 58| < -1, while the funnel's lower bound
    reaches r > 0 at t* = 5: the run must stop at a funnel exit before t = 5, and never
    report the physically impossible task as satisfied."""
    result = check(DATA / "hotter_than_heater.yaml")
    assert result.ok, result.message
    sim = simulate(result.plan, result.funnels)
    T_h = result.plan.parameters["T_h"]
    # the run may stop exactly on T = T_h (the root of g's sign change), never beyond
    assert np.max(sim.x) <= T_h + 1e-9, f"the room reached T = {np.max(sim.x):.4f} > T_h = {T_h} ({sim.message})"
    assert not sim.success, sim.message
    # the funnel exit (about t = 2.28), or a stop where g g^T became singular (T = T_h)
    singular = any("singular" in e for e in sim.events)
    assert singular or (sim.left_funnel and sim.left_funnel[0][0] == 1 and sim.left_funnel[0][1] < 5.0), sim.message
    verdict = make_verdict(result, sim)
    assert verdict["agents"][0]["satisfied"] is False


# ----------------------------------------------------------------------------- saturation
def test_saturation_is_applied_and_reported_as_outside_the_guarantee(tmp_path):
    result = check(DATA / "saturated.yaml")
    assert result.ok, result.message
    assert result.plan.options.simulation.saturation == (-0.5, 0.5)
    sim = simulate(result.plan, result.funnels)
    assert np.all(sim.u >= -0.5) and np.all(sim.u <= 0.5)
    assert np.any(np.abs(sim.u) == 0.5)  # the clipping binds (example1 needs |u| ~ 3 unclipped)
    v = write_results(tmp_path, result, sim)
    assert any(w.startswith("input-limited:") and "outside Theorem thm:main_dag" in w for w in v["warnings"]), \
        v["warnings"]
    assert [f["code"] for f in v["guarantee"]["failed"]] == ["input-limited"] and not v["summary"]["guarantee_covered"]
    res = runner.invoke(app, ["simulate", str(DATA / "saturated.yaml"), "--out", str(tmp_path / "cli")])
    assert res.stdout.startswith("no theorem covers this run (Theorem thm:main_dag applies to the model, but input "
                                 "limit (input-limited, 1 agent))"), res.stdout
    assert re.search(r"warning: input-limited: .*hard clip", res.stdout), res.stdout


@pytest.mark.parametrize("spec", ["narrow_funnel.yaml", "saturated.yaml"])
def test_every_agent_reported_as_leaving_is_at_its_funnel_bound(spec):
    """An agent named in "agent i left its funnel at t = te" has rho(te) on (or past) a bound."""
    result = check(DATA / spec)
    sim = simulate(result.plan, result.funnels)
    assert sim.left_funnel, sim.message  # both scenarios leave a funnel
    ids = list(result.plan.layout.agent_ids())
    for agent, te in sim.left_funnel:
        a = ids.index(agent)
        assert sim.t[-1] == te
        rho, lo, hi = sim.rho_smooth[-1, a], sim.lower[-1, a], sim.upper[-1, a]
        assert min(rho - lo, hi - rho) <= 1e-6 * max(1.0, hi - lo), (agent, rho, lo, hi, sim.message)


def test_saturation_passed_to_simulate_is_reported(example1):
    """Saturation given through the simulation options (the library API, a future sweep) must be
    reported too, not only when the scenario file sets it."""
    result = example1.result
    opts = result.plan.options.simulation.model_copy(update={"saturation": (-0.5, 0.5), "horizon": 3.0})
    sim = simulate(result.plan, result.funnels, options=opts)
    assert np.all(np.abs(sim.u) <= 0.5)
    v = make_verdict(result, sim)
    assert any(w.startswith("input-limited:") for w in v["warnings"]), v["warnings"]
    assert not v["guarantee"]["covered"]


# ----------------------------------------------------------------------------- rtamt on real runs
@pytest.fixture(scope="module")
def rtamt_mod():
    return pytest.importorskip("rtamt")


@pytest.mark.parametrize("name", ["robots", "rooms20_uniform", "unicycles"])
def test_robustness_agrees_with_rtamt_on_the_closed_loop_trajectory(rtamt_mod, request, name):
    from tests.helpers.rtamt_oracle import plan_robustness, task_formula, uniform_step

    run: Run = request.getfixturevalue(name)
    plan, sim = run.result.plan, run.sim
    uniform_step(sim.t)  # the precondition of rtamt's discrete-time monitor
    theirs = plan_robustness(plan, sim.t, sim.x)
    ours = {a["id"]: a["robustness_sampled"] for a in run.verdict["agents"]}
    assert sorted(theirs) == sorted(ours) == list(plan.layout.agent_ids())
    for i in ours:
        assert abs(ours[i] - theirs[i]) <= 1e-6, (i, ours[i], theirs[i])
    # the comparison is not vacuous: rtamt reads raw states (robot 1: p_1, p_2, p_3; room 1: T_1, T_19, T_3;
    # unicycle 1: the two entries q[1][0], q[1][1] of its look-ahead point, one column each)
    task = plan.tasks[0]
    formula, cols = task_formula(plan, task, int(task.ids[0]))
    assert len(cols) >= (2 if name == "unicycles" else 3) and formula.startswith("eventually[0.0,")
