"""Contracts shown (check --json, --contracts, the report) and monitored on a run, with blame.

The cascade scenario (tests/data/cascade.yaml): agent 1's input is clipped to [-1, 1] but its
task needs speed ~4, so it leaves its funnel before t = 2 (its own contract broken); the
coupling x_2' = u_2 + x_1 / 2 cannot be cancelled by |u_2| <= 1 once x_1 > 2, which (|x_1'| <= 1,
x_1(0) = 0) happens only after t = 2: agent 2 leaves later, its assumption G_1 already broken,
and agent 3 (pushed by agent 2) after it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from typer.testing import CliRunner

from stlagc_cli.cli import app
from stlagc_cli.emit import emit_program
from stlagc_cli.monitor.blame import first_exits
from stlagc_cli.outputs.check_output import text, to_json
from stlagc_cli.outputs.contract_verdict import exit_times
from stlagc_cli.outputs.contracts_text import contracts_text
from stlagc_cli.pipeline import check
from stlagc_cli.report import build_report
from stlagc_cli.run import RunOptions, SimulationOverrides, run_checked

ROOT = Path(__file__).resolve().parent.parent
CASCADE = ROOT / "tests" / "data" / "cascade.yaml"
runner = CliRunner()


def _cascade(on_funnel_exit: str):
    return run_checked(check(CASCADE), RunOptions(simulation=SimulationOverrides(on_funnel_exit=on_funnel_exit)))


def test_continuing_past_exits_blames_the_cascade_on_the_saturated_agent():
    res = _cascade("continue")
    assert res.simulation.success  # reached the horizon: exits do not stop the run
    c = res.verdict["contracts"]
    assert c["on_funnel_exit"] == "continue" and c["broken"] == 3 and c["broke_own"] == 1
    assert c["first_broken"]["agent"] == 1 and c["first_broken"]["cause"] == "own"
    assert c["first_broken"]["broken_at"] < 2.0  # agent 1 cannot reach x = 8 by t = 2 at speed 1
    by_agent = {v["agent"]: v for v in c["violations"]}
    assert sorted(by_agent) == [1, 2, 3] and c["violations_total"] == 3
    assert [s["agent"] for s in by_agent[2]["chain"]] == [2, 1]
    assert [s["agent"] for s in by_agent[3]["chain"]] == [3, 2, 1]
    assert by_agent[3]["cause"] == "assumption" and by_agent[3]["neighbour"] == 2
    assert by_agent[2]["first_broken"]["agent"] == by_agent[3]["first_broken"]["agent"] == 1
    t1, t2, t3 = (by_agent[a]["guarantee_broken_at"] for a in (1, 2, 3))
    assert t1 < 2.0 < t2 < t3  # x_1 > 2 (the push exceeds |u_2| <= 1) only after t = 2
    # the exits are also the run's events and the verdict's per-agent left_funnel_at
    left = {a["id"]: a["left_funnel_at"] for a in res.verdict["agents"]}
    assert left == {1: t1, 2: t2, 3: t3}
    assert sum("left its funnel" in e for e in res.verdict["events"]) == 3
    assert res.verdict["summary"]["first_broken_contract"]["agent"] == 1
    assert any("on_funnel_exit: continue" in w for w in res.verdict["warnings"])
    json.dumps(res.verdict.to_json(), allow_nan=False)


def test_stopping_at_the_first_exit_sees_only_the_agent_that_broke_its_own_contract():
    res = _cascade("stop")
    assert not res.simulation.success and res.simulation.left_funnel[0][0] == 1
    c = res.verdict["contracts"]
    assert c["broken"] == 1 and c["first_broken"]["agent"] == 1 and c["first_broken"]["cause"] == "own"
    # the exit located between samples counts at its own time
    assert c["first_broken"]["broken_at"] == res.simulation.left_funnel[0][1]
    # every task's window reaches past t = 0.13: unverified, none violated; the broken contract is still reported
    assert c["violations"] == [] and res.verdict["summary"]["unverified"] == 3
    assert [b["agent"] for b in c["guarantees_broken"]] == [1]
    from stlagc_cli.outputs.results_dir import verdict_text

    assert "--continue-past-exits" in verdict_text(res.verdict)


def test_a_well_behaved_run_breaks_no_contract():
    res = run_checked(check(ROOT / "specs" / "example1.yaml"))
    c = res.verdict["contracts"]
    assert c["broken"] == 0 and c["first_broken"] is None and c["violations"] == []
    from stlagc_cli.outputs.results_dir import verdict_text

    assert "contracts: every guarantee held on the samples" in verdict_text(res.verdict)


def test_cli_simulate_prints_the_blame_chain_and_the_flag_sets_the_option(tmp_path):
    res = runner.invoke(app, ["simulate", str(CASCADE), "--out", str(tmp_path / "a")])
    assert res.exit_code == 1, res.output
    assert "agent 3 (t = " in res.output and "<- agent 2 (t = " in res.output and "blame: agent 1" in res.output
    saturated = ROOT / "tests" / "data" / "saturated.yaml"
    res = runner.invoke(app, ["simulate", str(saturated), "--out", str(tmp_path / "b"), "--continue-past-exits"])
    verdict = json.loads((tmp_path / "b" / "verdict.json").read_text())
    assert verdict["contracts"]["on_funnel_exit"] == "continue"
    assert verdict["summary"]["solver"]["on_funnel_exit"] == "continue"


def test_check_json_has_one_contract_per_agent_and_the_theorems_argument():
    doc = to_json(check(ROOT / "specs" / "example1.yaml"))
    c = doc["contracts"]
    assert c["theorem"] == "thm:main_dag" and c["satisfaction"] == "weak"
    assert c["cluster_dependencies"] == [[], [1]]  # I_2 = {3} assumes G_2 of I_1
    agents = {r["id"]: r for r in c["agents"]}
    assert agents[3]["assumes"] == [2] and agents[1]["assumes"] == [] and agents[3]["cluster"] == 2
    f3 = next(f for f in doc["funnels"] if f["id"] == 3)
    assert agents[3]["guarantee"] == {k: f3[k] for k in ("rho_max", "gamma_0", "gamma_inf", "l", "r")}
    assert all(r["starts_inside"] for r in c["agents"])
    json.dumps(doc, allow_nan=False)


def test_contracts_text_is_per_cluster_and_bounded():
    r = check(ROOT / "specs" / "rooms.yaml", {"N": 40})
    out = contracts_text(r.contracts)
    assert "cluster I_1 (20 agents" in out and "cluster I_2 (20 agents" in out
    assert "... 16 more agents" in out and out.count("\n    agent ") == 8
    assert "uniform strong" in out
    cascade = check(CASCADE)
    short = contracts_text(cascade.contracts, max_clusters=2)
    assert "cluster I_2 (1 agent; assumes guarantees of I_1)" in short and "... 1 more cluster" in short
    assert "agent 1 stays inside its funnel (G_1)" in short
    assert "contracts (" not in text(cascade) and "contracts (" in text(cascade, contracts=True)


def test_cli_check_contracts_flag():
    res = runner.invoke(app, ["check", str(CASCADE), "--contracts"])
    assert res.exit_code == 0, res.output
    assert "contracts (Theorem thm:main_dag" in res.output and "A: agent 2 stays inside its funnel" in res.output


def test_report_shows_contracts_per_cluster_and_the_blame():
    res = _cascade("continue")
    html = build_report(to_json(res.check), res.verdict, res.trajectory())
    assert '<section id="contracts">' in html and 'id="contracts-cluster-3"' in html
    assert "blame: agent 1" in html and "assumption broken first (agent 2)" in html
    plain = build_report(to_json(res.check), None, None)
    assert '<section id="contracts">' in plain and "contracts-blame" not in plain


def test_the_emitted_program_honours_continue():
    result = check(CASCADE)
    assert "FUNNEL_EXITS_STOP = False" in emit_program(result)
    assert "FUNNEL_EXITS_STOP = True" in emit_program(check(ROOT / "specs" / "example1.yaml"))


def test_exit_times_maps_agent_ids_to_indices():
    ids = np.array([7, 3, 5])
    assert exit_times(ids, ((5, 1.5), (7, 0.5))).tolist() == [0.5, np.inf, 1.5]
    assert exit_times(ids, ()).tolist() == [np.inf] * 3


@settings(max_examples=100, deadline=None)
@given(hnp.arrays(float, st.tuples(st.integers(1, 12), st.integers(1, 5)), elements=st.floats(-2, 2)),
       st.lists(st.booleans(), min_size=5, max_size=5))
def test_first_exits_is_the_first_sample_outside_the_open_funnel(rho, watched):
    K, A = rho.shape
    t = np.arange(K) * 0.5
    lower, upper = np.full((K, A), -1.0), np.full((K, A), 1.0)
    w = np.array(watched[:A])
    got = first_exits(t, rho, lower, upper, w)
    for a in range(A):
        outside = [k for k in range(K) if not -1.0 < rho[k, a] < 1.0]
        want = t[outside[0]] if (w[a] and outside) else np.inf
        assert got[a] == want


def test_the_cascade_ends_at_the_saturated_agents_ledger_cause():
    # the ledger's interface, built by hand: agent 1's input limit from t = 0.05 (before its exit)
    from stlagc_cli.monitor.blame import AgentCauses
    from stlagc_cli.outputs.contract_verdict import blame_lines
    from tests.helpers.contracts import with_contracts

    res = _cascade("continue")
    robustness = np.array([a["robustness"] for a in res.verdict["agents"]], float)
    causes = AgentCauses.none(3)
    causes.code[0], causes.t_first[0], causes.label[0] = "input-limited", 0.05, "input limit"
    v = with_contracts({"summary": {}, "warnings": []}, res.check, res.simulation, robustness, causes, covered=True)
    c = v["contracts"]
    assert [s["agent"] for s in _violation(c, 3)["chain"]] == [3, 2, 1]
    assert all(s["root"] == 1 and s["root_cause"] == "input-limited" for s in _violation(c, 3)["chain"])
    assert _violation(c, 3)["root"] == {"agent": 1, "broken_at": c["first_broken"]["broken_at"],
                                        "cause": "input-limited", "label": "input limit", "mate": None,
                                        "cause_at": 0.05}
    assert c["unexplained_roots"] == 0 and not any("UNEXPLAINED" in w for w in v["warnings"])
    assert "blame: agent 1 (input limit at t = 0.05)" in "\n".join(blame_lines(c))
    # the verdict of the run itself reads the real ledger: agent 1's input limit is the root's cause
    first = res.verdict["contracts"]["first_root"]
    assert first["agent"] == 1 and first["cause"] == "input-limited" and first["cause_at"] <= first["broken_at"]
    assert res.verdict["summary"]["unexplained_roots"] == 0
    assert not any("UNEXPLAINED" in w for w in res.verdict["warnings"])
    # without the ledger (the default call) the root is unexplained; not covered: no loud warning
    bare = with_contracts({"summary": {}, "warnings": []}, res.check, res.simulation, robustness)
    assert bare["contracts"]["first_root"]["cause"] == "unexplained" and bare["summary"]["unexplained_roots"] == 1
    assert not any("UNEXPLAINED" in w for w in bare["warnings"])


def _violation(section: dict, agent: int) -> dict:
    return next(v for v in section["violations"] if v["agent"] == agent)
