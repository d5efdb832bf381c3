"""The library entry points (``stlagc_cli.run``) that the commands are a thin layer over:
the same trajectory as calling the stages by hand, results objects with ``success`` and
``message``, user mistakes as located diagnostics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from stlagc_cli.cli import app
from stlagc_cli.diagnostics import StlagcError, UsageError
from stlagc_cli.outputs.check_output import CheckSummary, to_json
from stlagc_cli.outputs.results_dir import make_verdict
from stlagc_cli.outputs.verdict import Verdict
from stlagc_cli.pipeline import STAGES, check
from stlagc_cli.run import RunOptions, SimulationOverrides, compile_program, make_report, run, run_checked
from stlagc_cli.simulation.integrate import simulate

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
GOLDEN = Path(__file__).resolve().parent / "golden"
EXAMPLE1 = SPECS / "example1.yaml"


@pytest.fixture(scope="module")
def example1():
    return check(EXAMPLE1)


def test_stages_in_order_and_timed(example1):
    names = [name for name, _ in STAGES]
    assert names == ["load", "compile", "graphs", "conditions", "predicates", "synthesis", "assumptions",
                     "contracts", "deployment"]
    assert list(example1.timings) == names and all(v >= 0 for v in example1.timings.values())


def test_run_is_the_stages_by_hand(example1, tmp_path):
    """Same trajectory, bit for bit, and the same verdict as check -> simulate -> make_verdict."""
    sim = simulate(example1.plan, example1.funnels)
    by_hand = make_verdict(example1, sim)
    result = run(EXAMPLE1, options=RunOptions(out=tmp_path / "res"))
    assert result.success and result.message == "3 of 3 tasks satisfied"
    np.testing.assert_array_equal(result.simulation.x, sim.x)
    np.testing.assert_array_equal(result.simulation.t, sim.t)
    assert result.simulation.stats.steps == sim.stats.steps
    strip = lambda v: {**v, "summary": {**v["summary"],  # noqa: E731
                                        "solver": {**v["summary"]["solver"], "wall_time_s": 0, "phases_s": 0}}}
    assert strip(result.verdict) == strip(by_hand)
    assert result.results_dir == tmp_path / "res"
    written = json.loads((tmp_path / "res" / "verdict.json").read_text())
    assert written == json.loads(json.dumps(result.verdict.to_json()))
    # typed: the summary's fields are the document's values
    assert isinstance(result.verdict, Verdict) and result.covered is result.verdict.ledger.covered
    assert result.verdict.summary.min_robustness == result.verdict["summary"]["min_robustness"] == \
        by_hand["summary"]["min_robustness"]
    traj = result.trajectory()
    assert traj["x"].shape == (len(sim.t), example1.plan.layout.n_state)


def test_run_checked_reuses_one_check(example1):
    """One check serves many runs (a sweep), and a run's options never leak into the next."""
    a = run_checked(example1, RunOptions(simulation=SimulationOverrides(horizon=12.0)))
    b = run_checked(example1)
    c = run_checked(example1, RunOptions(simulation=SimulationOverrides(horizon=12.0)))
    assert a.simulation.horizon == 12.0 == c.simulation.horizon and b.simulation.horizon == 15.0
    np.testing.assert_array_equal(a.simulation.x, c.simulation.x)
    assert example1.plan.options.simulation.horizon is None


def test_check_only_and_failed_check(example1):
    only = run_checked(example1, RunOptions(simulate=False))
    assert only.success and only.simulation is None and only.verdict is None and only.trajectory() is None
    assert only.message == example1.message
    failed = run(GOLDEN / "missing_link.yaml")
    assert not failed.check.ok and not failed.success and failed.simulation is None
    assert failed.message == "1 error(s); first: agent 1's task reads agent 2, but they cannot communicate"


def test_unsatisfied_run_is_a_result_not_an_exception():
    res = run(EXAMPLE1, options=RunOptions(simulation=SimulationOverrides(horizon=8.0)))  # windows reach past t = 8
    assert not res.success and res.verdict["summary"]["all_satisfied"] is False
    assert res.message == "0 of 3 tasks satisfied; 3 not verified (their windows reach past t = 8.0)"


@pytest.mark.parametrize("overrides, name", [({"rtol": 0.0}, "rtol"), ({"solver": "FOO"}, "solver"),
                                             ({"horizon": -1.0}, "horizon")])
def test_bad_simulation_option_is_a_usage_error(example1, overrides, name):
    with pytest.raises(UsageError) as err:
        run_checked(example1, RunOptions(simulation=SimulationOverrides(**overrides)))
    assert err.value.codes == ["bad-option"] and name in err.value.diagnostics[0].message


def test_unwritable_results_directory(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(StlagcError) as err:
        run(EXAMPLE1, options=RunOptions(out=blocker / "out"))
    assert err.value.codes == ["file-unwritable"]


def test_make_report_from_a_scenario_and_from_its_results(tmp_path):
    res = run(EXAMPLE1, options=RunOptions(out=tmp_path / "res"))
    from_dir = make_report(tmp_path / "res", tmp_path / "a.html")
    assert from_dir.success and from_dir.run is None and from_dir.message == "3 of 3 tasks satisfied"
    assert from_dir.size == (tmp_path / "a.html").stat().st_size > 0
    assert from_dir.verdict["summary"]["satisfied"] == res.verdict["summary"]["satisfied"]
    assert from_dir.check == CheckSummary.from_json(to_json(res.check, table="agents.parquet")["summary"])
    assert from_dir.check.ok and from_dir.check.agents == 3 and from_dir.check.agents_table == "agents.parquet"
    checked = make_report(EXAMPLE1, tmp_path / "b.html", simulate=False)
    assert checked.success and checked.verdict is None and checked.run.simulation is None
    assert checked.check == CheckSummary.from_json(to_json(checked.run.check)["summary"])
    failing = make_report(GOLDEN / "missing_link.yaml", tmp_path / "c.html")
    assert not failing.success and (tmp_path / "c.html").is_file()


def test_report_of_a_directory_without_check_json(tmp_path):
    # a user mistake about the scenario's results (exit 1), not a usage error: the folder exists
    with pytest.raises(StlagcError) as err:
        make_report(tmp_path, tmp_path / "r.html")
    assert err.value.codes == ["not-a-results-dir"] and not isinstance(err.value, UsageError)
    res = CliRunner().invoke(app, ["report", str(tmp_path), "-o", str(tmp_path / "r.html")])
    assert res.exit_code == 1 and "[not-a-results-dir]" in res.output and "internal error" not in res.output
    assert not (tmp_path / "r.html").exists()


def test_compile_program(tmp_path):
    ok = compile_program(EXAMPLE1, tmp_path / "sim.py", simulation=SimulationOverrides(rtol=1e-7))
    assert ok.success and ok.size == (tmp_path / "sim.py").stat().st_size
    assert "RTOL, ATOL = 1e-07, 1e-08" in (tmp_path / "sim.py").read_text()
    bad = compile_program(GOLDEN / "missing_link.yaml", tmp_path / "bad.py")
    assert not bad.success and bad.path is None and not (tmp_path / "bad.py").exists()


def test_a_funnel_exit_is_in_the_message():
    res = run(Path(__file__).resolve().parent / "data" / "narrow_funnel.yaml")
    assert not res.success and not res.simulation.success
    assert res.message.endswith(res.simulation.message) and "agent 1 left its funnel at t = " in res.message


def test_initial_state_override(example1):
    """A sampled start (issue 12's sweeps) without re-checking: the scenario's own x0 gives the
    nominal trajectory bit for bit, another one starts there."""
    x0 = example1.plan.x0
    same = run_checked(example1, RunOptions(x0=x0.copy()))
    np.testing.assert_array_equal(same.simulation.x, run_checked(example1).simulation.x)
    moved = run_checked(example1, RunOptions(x0=x0 + 0.05))
    np.testing.assert_array_equal(moved.simulation.x[0], x0 + 0.05)
    assert not np.array_equal(moved.simulation.x[-1], same.simulation.x[-1])
    assert example1.plan.x0 is x0 and np.array_equal(example1.plan.x0, x0)  # the plan is untouched


def test_the_module_docstring_example(monkeypatch, capsys):
    import stlagc_cli.run as run_mod

    doc = run_mod.__doc__
    block = doc[doc.index("::\n") + 3:doc.index("\n\nA user mistake")]
    code = "\n".join(line[4:] for line in block.splitlines())
    monkeypatch.chdir(ROOT)
    exec(compile(code, "stlagc_cli.run docstring", "exec"), {})  # the package's own example, not a scenario
    assert capsys.readouterr().out == "True 3 of 3 tasks satisfied\n"


def test_simulation_overrides_name_every_simulation_option():
    """One override per field of the scenario's ``options.simulation``, in its order; an
    unknown name given as data is a usage error, not a TypeError."""
    import dataclasses

    from stlagc_cli.language.scenario import SimulationOptions

    assert [f.name for f in dataclasses.fields(SimulationOverrides)] == list(SimulationOptions.model_fields)
    assert SimulationOverrides.from_mapping({"rtol": 1e-7, "horizon": None}).changes() == {"rtol": 1e-7}
    with pytest.raises(UsageError) as err:
        SimulationOverrides.from_mapping({"rtoll": 1e-7})
    assert err.value.codes == ["bad-option"] and "rtoll" in err.value.diagnostics[0].message
