"""``deployment:``: the plant differs from the controller's model, and ``stlagc simulate`` says so."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from stlagc_cli.cli import app
from stlagc_cli.pipeline import check
from stlagc_cli.run import RunOptions, SimulationOverrides, run_checked

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE1 = (ROOT / "specs" / "example1.yaml").read_text(encoding="utf-8")
ROBOTS = (ROOT / "specs" / "robots.yaml").read_text(encoding="utf-8")


def _spec(tmp_path, text, extra):
    p = tmp_path / "dep.yaml"
    p.write_text(text.split("\nsweep:")[0] + "\n" + extra, encoding="utf-8")
    return p


def test_a_plant_with_another_wheel_radius_keeps_the_nominal_controller(tmp_path):
    spec = _spec(tmp_path, ROBOTS, "deployment:\n  parameters: {R: 0.021}\n")
    result = check(spec)
    nominal = check(ROOT / "specs" / "robots.yaml")
    assert result.ok and result.deployment.parameters == {"R": 0.021}
    for name, v in nominal.funnels.values.items():  # the controller is synthesised on the scenario as written
        np.testing.assert_array_equal(result.funnels.values[name], v)
    short = SimulationOverrides(horizon=10.0)
    got = run_checked(result, RunOptions(simulation=short))
    want = run_checked(nominal, RunOptions(simulation=short))
    assert not np.array_equal(got.simulation.x, want.simulation.x)  # the plant differs ...
    np.testing.assert_array_equal(got.simulation.x[0], want.simulation.x[0])  # ... from the same start
    failed = {f.code: f for f in got.verdict.ledger.failed}
    assert "plant-mismatch" in failed and "R" in failed["plant-mismatch"].detail
    assert not got.covered and not want.verdict.ledger.failed
    assert got.verdict["guarantee"] == got.verdict.to_json()["guarantee"]  # the document view


def test_a_start_outside_the_funnels_is_a_violation_not_an_internal_error(tmp_path):
    spec = _spec(tmp_path, EXAMPLE1, "deployment:\n  initial:\n    - {family: pair, for: 1, x: [0, 0]}\n")
    res = CliRunner().invoke(app, ["simulate", str(spec), "--out", str(tmp_path / "out")])
    assert res.exit_code == 1, res.output
    assert "the initial state is outside a funnel" in res.output and "internal error" not in res.output
    assert (tmp_path / "out" / "verdict.json").is_file()
