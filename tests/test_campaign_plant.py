"""A campaign's perturbed plant: compiled through the front end only (pipeline.compile_plant),
as ``stlagc simulate`` builds a ``deployment:``'s plant, and a sampled value the model refuses
is that sample's refused row, not a failed campaign."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stlagc_cli.campaign import prepare
from stlagc_cli.campaign.sample import run_sample
from stlagc_cli.pipeline import check, check_text, compile_plant
from stlagc_cli.simulation.integrate import simulate

ROOT = Path(__file__).resolve().parent.parent


def test_the_front_end_plant_drives_the_run_the_fully_checked_plant_drives():
    path = ROOT / "tests" / "data" / "sweep_example1.yaml"
    nominal = check(path)
    text = path.read_text(encoding="utf-8")
    runs = []
    for plant in (compile_plant(text, str(path), {"k": 0.05}), check_text(text, str(path), {"k": 0.05}).plan):
        assert plant.parameters["k"] == 0.05
        runs.append(simulate(nominal.plan, nominal.funnels, plant=plant))
    (a, b) = runs
    assert np.array_equal(a.t, b.t) and np.array_equal(a.x, b.x)  # bit for bit
    assert not np.array_equal(a.x, simulate(nominal.plan, nominal.funnels).x)  # the plant did change


def test_a_sampled_wheel_radius_the_model_refuses_is_a_refused_row():
    ctx = prepare(ROOT / "specs" / "robots.yaml")
    names = [d.name for d in ctx.design.dimensions]
    radius = next(i for i, d in enumerate(ctx.design.dimensions) if d.kind == "plant" and d.target == "R")
    values = ctx.design.draw(0).copy()
    values[radius] = -0.02  # a falsifier or a wide box can propose it; the front end refuses it
    row = run_sample(ctx, 0, values)
    assert row["status"] == "refused" and not row["all_satisfied"] and not row["inside_domain"]
    assert row["message"] == "the perturbed scenario fails check: omni_robot: wheel_radius must be > 0, got -0.02"
    assert row[names[radius]] == -0.02  # the row still records what was sampled


def test_a_sample_of_a_campaign_with_set_compiles_its_plant_with_the_set_values():
    """``stlagc sweep specs/rooms.yaml --set N=20``: the sampled plant (its heat-transfer
    parameters drawn) has the 20 rooms the controller has; it was compiled from the file's
    N = 1000 and the run ended in an IndexError (exit 3)."""
    ctx = prepare(ROOT / "specs" / "rooms.yaml", {"N": 20})
    assert any(d.kind == "plant" for d in ctx.design.dimensions)
    assert ctx.result.plan.layout.n_agents == 20
    row = run_sample(ctx, 0)
    assert row["status"] in ("ok", "stopped") and row["total"] == 20, row
