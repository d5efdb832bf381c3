"""The sampled-data loop (simulation/sampled.py): held inputs, delays, a seeded lossy network."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from stlagc_cli import pipeline
from stlagc_cli.diagnostics import StlagcError
from stlagc_cli.outputs.ledger import hypotheses_ledger
from stlagc_cli.simulation.controller import ClosedLoop
from stlagc_cli.simulation.integrate import simulate
from stlagc_cli.simulation.sampled import link_draws

ROOT = Path(__file__).resolve().parent.parent
LINEAR = """
scenario: {name: held_linear}
options:
  control: {period: 0.1}
  simulation: {horizon: 4, resolution: 0.025}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: linear, A: [[-0.5]], B: [[2]]}
    initial: {x: 0}
    task: "F[0,3] (x[1] >= 1)"
"""


def _spec(tmp_path: Path, name: str, edit) -> Path:
    """A shipped spec with ``edit(data)`` applied, written to ``tmp_path``."""
    data = yaml.safe_load((ROOT / "specs" / name).read_text())
    data.pop("sweep", None)
    edit(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _with(control=None, network=None, simulation=None):
    def edit(data):
        opts = data.setdefault("options", {})
        if control is not None:
            opts["control"] = control
        if simulation is not None:
            opts.setdefault("simulation", {}).update(simulation)
        if network is not None:
            data["network"] = network
    return edit


def _run(path: Path, **kwargs):
    result = pipeline.check(path)
    assert result.ok
    return result, simulate(result.plan, result.funnels, **kwargs)


def _intervals(t, instants):
    """Index of the control interval [t_k, t_k+1) each sample lies in, and whether it lies
    clear of both ends (a sample within 1e-9 of an instant is ambiguous: left out)."""
    k = np.searchsorted(instants, t, side="right") - 1
    clear = (np.abs(t - instants[k]) > 1e-9) & (np.abs(t - instants[np.minimum(k + 1, len(instants) - 1)]) > 1e-9)
    return k, clear


def test_no_control_no_change():
    for name in ("example1.yaml", "robots.yaml"):
        result = pipeline.check(ROOT / "specs" / name)
        assert result.plan.control is None
    sim = simulate(result.plan, result.funnels)
    assert sim.setup.control is None and sim.stats.sampled is None
    assert "sampled-control" in hypotheses_ledger(result, sim).held


def test_known_answer_linear_plant_under_held_input(tmp_path):
    path = tmp_path / "held_linear.yaml"
    path.write_text(LINEAR)
    result, sim = _run(path)  # it leaves its funnel at t = 0.96 (the gain at the edge), which is fine here
    a, b, P = -0.5, 2.0, 0.1
    instants = np.arange(0, 41) * P
    k, clear = _intervals(sim.t, instants)
    u = sim.u[:, 0]
    K = int(k.max())  # the intervals the run reached
    assert K >= 5
    # the held input: one value per interval, the same at every sample in it
    for kk in range(K + 1):
        vals = u[clear & (k == kk)]
        assert len(vals) and np.all(vals == vals[0])
    held = np.array([u[clear & (k == kk)][0] for kk in range(K + 1)])
    # the exact discrete-time solution x_{k+1} = e^{aP} x_k + (e^{aP} - 1)/a b u_k
    xk = np.zeros(K + 2)
    for kk in range(K + 1):
        xk[kk + 1] = np.exp(a * P) * xk[kk] + (np.exp(a * P) - 1) / a * b * held[kk]
    s = sim.t - instants[k]
    exact = np.exp(a * s) * xk[k] + (np.exp(a * s) - 1) / a * b * held[k]
    assert np.max(np.abs(sim.x[:, 0] - exact)) < 1e-6
    # and the held value is the library's controller on the state measured at the instant
    loop = ClosedLoop(result.plan, result.funnels)
    demand = np.array([loop.inputs(np.array([xk[kk]]), instants[kk])[0] for kk in range(K + 1)])
    assert np.allclose(held, demand, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("period", [0.01, 0.002])
def test_converges_to_the_continuous_run(tmp_path, period):
    """The smallest exact robustness on the samples of every agent is within 0.5 period of the
    continuous run's (first order in the period: 1.8e-3 at 0.01 s, 2e-4 at 0.001 s)."""
    _, cont = _run(ROOT / "specs" / "example1.yaml")
    _, samp = _run(_spec(tmp_path, "example1.yaml", _with({"period": period})))
    assert samp.success, samp.message
    err = np.max(np.abs(samp.rho_exact.min(axis=0) - cont.rho_exact.min(axis=0)))
    assert 0 < err <= 0.5 * period


def test_a_delay_shifts_the_inputs_by_exactly_the_delay(tmp_path):
    P, d = 0.1, 0.03
    result, sim = _run(_spec(tmp_path, "example1.yaml", _with({"period": P, "delay": d},
                                                              simulation={"resolution": 0.01, "horizon": 3})))
    assert np.all(sim.u[sim.t < d - 1e-9] == 0.0)  # before the first actuation: no input
    loop = ClosedLoop(result.plan, result.funnels)
    instants = np.arange(0, 31) * P
    k, clear = _intervals(sim.t - d, instants)
    checked = 0
    for kk in range(29):
        at = np.flatnonzero(np.abs(sim.t - instants[kk]) < 1e-9)  # the measurement at t_k (a sample)
        rows = np.flatnonzero(clear & (k == kk) & (sim.t > d))
        if not len(at) or not len(rows):
            continue
        expected = loop.inputs(sim.x[at[0]], instants[kk])
        assert np.allclose(sim.u[rows], expected, rtol=1e-7, atol=1e-9)
        checked += 1
    assert checked > 10  # the run leaves a funnel at t = 2.01


def test_loss_one_freezes_every_neighbour_at_its_start(tmp_path):
    P = 0.05
    result, sim = _run(_spec(tmp_path, "example1.yaml", _with(
        {"period": P}, {"delay": 0.0, "loss": 1.0, "seed": 4}, {"resolution": 0.025, "horizon": 2})))
    assert sim.stats.sampled.messages_sent > 0 and sim.stats.sampled.messages_lost == sim.stats.sampled.messages_sent
    loop = ClosedLoop(result.plan, result.funnels)
    x0 = result.plan.x0
    instants = np.arange(0, 41) * P
    k, clear = _intervals(sim.t, instants)
    own = {1: [0, 1], 2: [2, 3]}  # agents 1 and 2 (linked) read each other; their state columns
    checked = 0
    for kk in range(0, 39, 2):
        at = np.flatnonzero(np.abs(sim.t - instants[kk]) < 1e-9)
        rows = np.flatnonzero(clear & (k == kk))
        if not len(at) or not len(rows):
            continue
        for cols in own.values():
            view = x0.copy()
            view[cols] = sim.x[at[0], cols]
            expected = loop.inputs(view, instants[kk])[cols]
            assert np.allclose(sim.u[rows][:, cols], expected, rtol=1e-7, atol=1e-9)
            checked += 1
    assert checked >= 6, sim.message


def _networked(tmp_path, seed, name="robots.yaml"):
    return _spec(tmp_path, name, _with({"period": 0.05, "delay": 0.01},
                                       {"delay": 0.02, "jitter": 0.01, "loss": 0.3, "seed": seed},
                                       {"horizon": 3}))


def test_same_seed_same_run_on_both_paths_and_another_seed_another_run(tmp_path):
    result = pipeline.check(_networked(tmp_path, 3))
    a = simulate(result.plan, result.funnels)
    b = simulate(result.plan, result.funnels, float_path=False)
    assert a.stats.sampled.messages_lost > 0
    assert np.array_equal(a.t, b.t) and np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    other = pipeline.check(_networked(tmp_path, 4))
    c = simulate(other.plan, other.funnels)
    assert not np.array_equal(a.x, c.x[:len(a.x)]) or len(a.x) != len(c.x)


def test_a_perfect_network_is_no_network(tmp_path):
    r1 = pipeline.check(_spec(tmp_path, "robots.yaml", _with({"period": 0.05}, simulation={"horizon": 2})))
    a = simulate(r1.plan, r1.funnels)
    (tmp_path / "n").mkdir()
    r2 = pipeline.check(_spec(tmp_path / "n", "robots.yaml", _with({"period": 0.05}, {"delay": 0.0},
                                                                  {"horizon": 2})))
    b = simulate(r2.plan, r2.funnels)
    assert b.stats.sampled.messages_sent > 0
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)


def test_link_draws_are_a_function_of_seed_link_message():
    links, msgs = np.arange(50) % 7, np.arange(50) // 7
    u1, j1 = link_draws(3, links, msgs)
    u2, j2 = link_draws(3, links[::-1], msgs[::-1])
    assert np.array_equal(u1, u2[::-1]) and np.array_equal(j1, j2[::-1])
    assert not np.array_equal(u1, link_draws(4, links, msgs)[0])
    big = link_draws(1, np.arange(20000) % 100, np.arange(20000) // 100)[0]
    assert 0 <= big.min() and big.max() < 1 and abs(big.mean() - 0.5) < 0.01


def test_the_ledger_says_a_sampled_run_is_outside_the_theorem():
    result = pipeline.check(ROOT / "tests" / "data" / "ledger_sampled.yaml")
    sim = simulate(result.plan, result.funnels)
    ledger = hypotheses_ledger(result, sim)
    failure = next(f for f in ledger.failed if f.code == "sampled-control")
    assert list(failure.agents) == [0, 1, 2] and np.all(failure.t_first == 0)
    assert not ledger.covered
    assert sim.setup.control is not None and sim.stats.sampled.control["period"] == [0.05]


@pytest.mark.parametrize("snippet, code, line", [
    ("options:\n  control: {period: -0.1}\n", "out-of-range", 3),
    ("network: {loss: 1.5}\noptions:\n  control: {period: 0.1}\n", "out-of-range", 2),
    ("options:\n  control: {period: 0.1, phase: 'x[i][1]'}\n", "state-not-allowed", 3),
])
def test_bad_control_values_are_located(tmp_path, snippet, code, line):
    base = (ROOT / "specs" / "example1.yaml").read_text()
    path = tmp_path / "bad.yaml"
    path.write_text("scenario: {name: bad}\n" + snippet + base.split("scenario:", 1)[1].split("\n", 3)[3])
    with pytest.raises(StlagcError) as exc:
        pipeline.check(path)
    found = [(d.code, d.span.line) for d in exc.value.diagnostics]
    assert (code, line) in found, found


def test_streamed_run_is_the_held_run(tmp_path):
    from typer.testing import CliRunner

    from stlagc_cli.cli import app
    path = _networked(tmp_path, 3, "example1.yaml")
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["simulate", str(path), "--out", str(out)])
    assert res.exit_code in (0, 1), res.output
    import zarr
    store = zarr.open_group(str(out / "trajectory.zarr"), mode="r")
    result = pipeline.check(path)
    sim = simulate(result.plan, result.funnels)
    assert np.array_equal(np.asarray(store["x"]), sim.x) and np.array_equal(np.asarray(store["u"]), sim.u)


def test_with_control_is_the_scenario_entry(tmp_path):
    """What a campaign sample calls (compiler.control.with_control) runs what the YAML says."""
    from stlagc_cli.compiler.control import with_control
    base = pipeline.check(ROOT / "specs" / "example1.yaml")
    plan = with_control(base.plan, period=0.05, delay=0.01, network={"delay": 0.02, "loss": 0.2, "seed": 7})
    a = simulate(plan, base.funnels)
    written = pipeline.check(_spec(tmp_path, "example1.yaml", _with({"period": 0.05, "delay": 0.01},
                                                                   {"delay": 0.02, "loss": 0.2, "seed": 7})))
    b = simulate(written.plan, written.funnels)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u) and a.stats.sampled.messages_lost > 0


def test_a_deployment_runs_sampled(tmp_path):
    """A plant that differs from the model (deployment:) under a sampled controller: both causes."""
    data = yaml.safe_load((ROOT / "tests" / "data" / "ledger_plant.yaml").read_text())
    data.setdefault("options", {})["control"] = {"period": 0.05}
    path = tmp_path / "plant.yaml"
    path.write_text(yaml.safe_dump(data))
    result = pipeline.check(path)
    plant = pipeline.compile_plant(result.source_text, result.plan.file,
                                   dict(result.plan.parameters) | result.deployment.parameters)
    sim = simulate(result.plan, result.funnels, deployment=result.deployment, plant=plant)
    codes = {f.code for f in hypotheses_ledger(result, sim).failed}
    assert {"plant-mismatch", "sampled-control"} <= codes
    nominal = simulate(result.plan, result.funnels)
    assert not np.array_equal(sim.x[:10], nominal.x[:10])


@pytest.mark.parametrize("name", ["delayed", "networked"])
def test_the_emitted_program_reproduces_a_sampled_run_bit_for_bit(tmp_path, name):
    import subprocess
    import sys

    from stlagc_cli.emit import emit_program
    blocker = ("import runpy, sys; sys.modules['stlagc_cli'] = None; prog = sys.argv[1]; sys.argv = sys.argv[1:]; "
               "runpy.run_path(prog, run_name='__main__')")
    path = ROOT / "tests" / "data" / "ledger_sampled.yaml" if name == "delayed" else _networked(tmp_path, 3)
    result = pipeline.check(path)
    program = tmp_path / "program.py"
    program.write_text(emit_program(result), encoding="utf-8")
    proc = subprocess.run([sys.executable, "-c", blocker, str(program), "--out", str(tmp_path / "r.npz")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr  # 1: a funnel was left (the networked robots)
    emitted = dict(np.load(tmp_path / "r.npz"))
    reference = simulate(result.plan, result.funnels)
    if name == "networked":
        assert reference.stats.sampled.messages_lost > 0
    for key in ("t", "x", "u"):
        np.testing.assert_array_equal(emitted[key], getattr(reference, key), err_msg=key)


def test_a_phase_expression_staggers_the_clocks(tmp_path):
    """phase: "0.01*(i-1)": robot i's input changes only at 0.01 (i-1) + k 0.05."""
    result, sim = _run(_spec(tmp_path, "robots.yaml", _with({"period": 0.05, "phase": "0.01*(i-1)"},
                                                            simulation={"horizon": 1, "resolution": 0.0025})))
    assert np.allclose(result.plan.control.phase, 0.01 * np.arange(5))
    assert sim.stats.sampled.instants > 60  # five clocks, distinct instants
    for agent in range(5):
        cols = [3 * agent, 3 * agent + 1, 3 * agent + 2]
        instants = 0.01 * agent + 0.05 * np.arange(0, 21)
        change = np.flatnonzero(np.any(sim.u[1:, cols] != sim.u[:-1, cols], axis=1)) + 1  # first sample after
        for c in change:  # each change of the held input lies at one of the agent's own instants
            assert np.any((instants > sim.t[c - 1] - 1e-12) & (instants <= sim.t[c] + 1e-12)), (agent, sim.t[c])
        assert len(change) >= 10
