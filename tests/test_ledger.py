"""The hypotheses ledger (``stlagc_cli.outputs.ledger``): what a verdict proves.

One scenario per cause (``tests/data/``, or a shipped spec with ``--set``), each asserting
``covered``, the code and the agents; the rule behind ``saturated_fraction`` (exactly the
ledger's limited samples, against the controller's demand recomputed without limits); the
shipped specs; and a campaign on a scenario with its own input limits (every sample outside
the domain, no alarm). The report's card, the printed line and ``verdict.json`` agreeing is
``tests/test_report_e2e.py``'s, on a real browser.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from stlagc_cli import pipeline
from stlagc_cli.analysis.conditions import Theorem
from stlagc_cli.cli import app
from stlagc_cli.outputs.ledger import CAUSES, INPUT_TOLERANCE, hypotheses_ledger
from stlagc_cli.outputs.results_dir import make_verdict
from stlagc_cli.run import deployed_plant
from stlagc_cli.simulation.controller import ClosedLoop
from stlagc_cli.simulation.integrate import simulate

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
runner = CliRunner()


def _path(name: str) -> Path:
    return DATA / name if (DATA / name).is_file() else ROOT / "specs" / name


def _run(name: str, sets: dict | None = None):
    result = pipeline.check(_path(name), sets)
    assert result.ok, result.message
    sim = simulate(result.plan, result.funnels, deployment=result.deployment, plant=deployed_plant(result))
    return result, sim


#: scenario, --set, the failed causes, the agents (ids) of the first cause
CASES = [
    ("rooms.yaml", {"N": 6}, ["relaxed-funnel"], [3, 4]),
    ("narrow_funnel.yaml", None, ["uncontracted-neighbour"], [1]),
    ("ledger_start_outside.yaml", None, ["outside-funnel-at-start"], [1]),
    ("ledger_soft_blend.yaml", None, ["input-limited"], [1, 2]),
    ("saturated.yaml", None, ["input-limited"], [2]),
    ("ledger_plant.yaml", None, ["plant-mismatch"], [1, 2, 3]),
    ("ledger_disturbance.yaml", None, ["disturbance"], [1, 2, 3]),
    ("singular_along_run.yaml", None, ["singular-input-along-run"], [1]),
    ("hotter_than_heater.yaml", None, ["singular-input-along-run"], [1]),
    ("ledger_flat.yaml", None, ["flat-along-run"], [1]),
    ("cascade.yaml", None, ["input-limited", "continued-past-exit"], [1, 2, 3]),
    ("ledger_unbounded.yaml", None, ["ill-posed-unbounded"], [1]),
]


@pytest.mark.parametrize("name, sets, codes, agents", CASES, ids=[c[0] for c in CASES])
def test_each_cause_is_found_with_its_agents(name, sets, codes, agents):
    result, sim = _run(name, sets)
    ledger = hypotheses_ledger(result, sim)
    assert [f.code for f in ledger.failed] == codes
    assert not ledger.covered
    first = ledger.failed[0]
    ids = result.plan.layout.agent_ids()
    assert sorted(int(ids[a]) for a in first.agents) == agents
    assert first.detail and np.all(first.t_first >= sim.t[0]) and np.all(first.t_first <= sim.t[-1])
    assert ledger.sentence().startswith(f"no theorem covers this run (Theorem {result.theorem.label} applies")
    verdict = make_verdict(result, sim)
    g = verdict["guarantee"]
    assert g["covered"] is False and verdict["summary"]["guarantee_covered"] is False
    assert [f["code"] for f in g["failed"]] == codes
    assert sorted(g["failed"][0]["agents"]) == agents and g["failed"][0]["agents_total"] == len(agents)
    assert all(f["paper"] == CAUSES[f["code"]][0] for f in g["failed"])


def test_no_theorem_is_a_cause_of_its_own():
    result, sim = _run("example1.yaml")
    none = dataclasses.replace(result, theorem=Theorem(None, None, "a condition fails"))
    ledger = hypotheses_ledger(none, sim)
    assert [f.code for f in ledger.failed] == ["no-theorem"] and ledger.theorem is None
    assert ledger.sentence().startswith("no theorem covers this run: the check found none")


@pytest.mark.parametrize("name", ["example1.yaml", "robots.yaml"])
def test_the_shipped_examples_are_covered(name):
    result, sim = _run(name)
    ledger = hypotheses_ledger(result, sim)
    assert ledger.covered, ledger.failed
    assert ledger.sentence() == f"Theorem {result.theorem.label} covers this run: every hypothesis held"
    # their ill-posed tasks (check's warning) stayed bounded: recorded as held by the run's evidence
    assert "ill-posed-unbounded" in ledger.held and ledger.notes


def test_the_shipped_rooms_are_outside_their_theorem_for_the_relaxed_rooms():
    result, sim = _run("rooms.yaml", {"N": 20})
    ledger = hypotheses_ledger(result, sim)
    assert [f.code for f in ledger.failed] == ["relaxed-funnel"]
    assert len(ledger.failed[0].agents) == 16  # phi_i, i = 3..N-2: rho(x0) = rho_opt
    # the flat gradient at x0 is at the optimum (rho(x0) = rho_opt): not a second cause
    assert "flat-along-run" in ledger.held


def test_saturated_fraction_counts_exactly_the_samples_where_demand_and_input_differ():
    """Against the controller's demand recomputed without limits at every sample."""
    result, sim = _run("ledger_soft_blend.yaml")
    loop = ClosedLoop(result.plan, result.funnels, None, limits=False)
    demand = np.array([loop.inputs(x, t) for x, t in zip(sim.x, sim.t)])
    gap = np.abs(demand - sim.u)
    norms = np.linalg.norm(demand.reshape(len(demand), -1, 2), axis=2)
    # the issue's own case: no demand beyond the limit, and still a limited input (the blend)
    assert norms.max() < 5.0
    per_agent = (gap.reshape(len(gap), -1, 2) > INPUT_TOLERANCE * 5.0).any(axis=2)  # (K, 3)
    verdict = make_verdict(result, sim)
    frac = [a.get("saturated_fraction") for a in verdict["agents"]]
    assert frac[:2] == pytest.approx(per_agent[:, :2].mean(axis=0).tolist(), abs=0) and frac[0] > 0
    assert frac[2] is None  # agent 3 has no limit
    limited = verdict["guarantee"]["failed"][0]
    assert limited["code"] == "input-limited" and limited["count"] == int(per_agent.sum())
    assert limited["t_first"] == float(sim.t[np.flatnonzero(per_agent.any(axis=1))[0]])


def test_the_printed_line_and_verdict_json_say_the_same(tmp_path):
    for name, covered in (("example1.yaml", True), ("ledger_plant.yaml", False)):
        out = tmp_path / name
        res = runner.invoke(app, ["simulate", str(_path(name)), "--out", str(out)])
        verdict = json.loads((out / "verdict.json").read_text())
        assert verdict["guarantee"]["covered"] is covered
        assert res.stdout.splitlines()[0] == verdict["guarantee"]["statement"]
        assert ("covers this run: every hypothesis held" in res.stdout) is covered


def test_a_campaign_on_a_scenario_with_its_own_input_limits_is_outside_the_domain_without_alarm(tmp_path):
    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.engine import sequential
    from stlagc_cli.campaign.summary import summarise
    import pyarrow as pa

    text = _path("ledger_soft_blend.yaml").read_text(encoding="utf-8")
    spec = tmp_path / "limited_sweep.yaml"
    spec.write_text(text + "\nsweep:\n  samples: 4\n  seed: 1\n  batch: 2\n  initial:\n"
                    "    - {family: loner, for: 3, x: {offset: [-0.2, 0.2]}}\n", encoding="utf-8")
    ctx = prepare(spec)
    rows = sequential(ctx, range(ctx.design.samples))
    assert all(r["status"] == "ok" for r in rows)
    assert not any(r["inside_domain"] for r in rows) and all(r["failed_hypotheses"] == "input-limited" for r in rows)
    summary = summarise(pa.Table.from_pylist(rows), str(spec), [d.name for d in ctx.design.dimensions])
    assert summary["inside_domain"] == 0 and summary["alarm"] is None


def test_the_alarm_names_the_command_that_reproduces_the_violation():
    from stlagc_cli.campaign.summary import summarise
    import pyarrow as pa

    rows = [{"sample": k, "all_satisfied": k != 2, "inside_domain": True, "min_robustness": 0.1 - 0.2 * (k == 2),
             "min_robustness_agent": 1, "message": "", "wall_time_s": 0.1} for k in range(4)]
    summary = summarise(pa.Table.from_pylist(rows), "specs/x.yaml", [])
    assert summary["violations_inside_domain"] == 1
    assert "counterexample" in summary["alarm"]
    assert summary["alarm"].endswith("stlagc sweep specs/x.yaml --sample 2 -o sample.yaml && stlagc simulate "
                                     "sample.yaml --out sample")


@given(st.floats(-50, 50), st.floats(-5, 5), st.floats(0.1, 10), st.floats(0.01, 0.5))
def test_the_soft_clips_blend_is_inverted_exactly_from_the_applied_input(u, lo, span, frac):
    """The ledger reads the demand back from the applied input (module ``ledger``, ``_soft_gap``):
    exact inside the blend, at least the blend's width on the plateau beyond it."""
    from stlagc_cli.outputs.ledger import _soft_gap
    from stlagc_cli.simulation.kernel import soft_clip

    hi, w = lo + span, frac * span
    y = soft_clip(np.array([u]), lo, hi, w)
    gap = float(_soft_gap(y, np.array([lo]), np.array([hi]), np.array([w]))[0])
    true = abs(u - float(y[0]))
    if true < 0.999 * w:  # inside the blend (or the identity): the demand is recovered
        assert gap == pytest.approx(true, abs=1e-9 * (1 + abs(u)))
    else:  # on the plateau: the applied input is the bound, the demand at least w beyond
        assert gap >= 0.999 * w > 0
