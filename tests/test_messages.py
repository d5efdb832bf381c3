"""What a user reads: the errors of ``report DIR``, override locations, hints by task kind,
empty funnel intervals flagged in the check listing, task instances, plurals, the funnel
margin's units and a plot label's place."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from stlagc_cli.cli import app
from stlagc_cli.diagnostics import StlagcError, UsageError
from stlagc_cli.outputs.check_output import text
from stlagc_cli.pipeline import check
from stlagc_cli.report import load_results
from stlagc_cli.wording import plural

SPECS = Path(__file__).resolve().parent.parent / "specs"


def invoke(*args: str):
    res = CliRunner().invoke(app, list(args))
    assert "Traceback" not in res.output and "internal error" not in res.output, res.output
    return res


def write(tmp_path: Path, body: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(body, encoding="utf-8")
    return p


ONE = """scenario: {{name: one}}
agents:
  - name: a
    ids: 1
    state: {{x: 1}}
    dynamics: {{model: single_integrator}}
    initial: {{x: {x0}}}
    task: "{task}"
{extra}"""


# ------------------------------------------------------------------ report DIR
def test_report_of_a_folder_without_check_json_is_exit_1_naming_simulate(tmp_path):
    res = invoke("report", str(tmp_path), "-o", str(tmp_path / "r.html"))
    assert res.exit_code == 1, res.output
    assert "[not-a-results-dir]" in res.output and "no check.json" in res.output
    assert "stlagc simulate SPEC.yaml --out DIR" in res.output
    assert "check --json" not in res.output  # that command writes no folder
    assert not (tmp_path / "r.html").exists()


def test_report_of_a_folder_with_broken_check_json_is_located(tmp_path):
    (tmp_path / "check.json").write_text('{"agents": [1,\n  oops]}', encoding="utf-8")
    res = invoke("report", str(tmp_path), "-o", str(tmp_path / "r.html"))
    assert res.exit_code == 1, res.output
    assert "check.json:2:3: error:" in res.output and "[bad-results-file]" in res.output
    with pytest.raises(StlagcError) as exc:
        load_results(tmp_path)
    assert exc.value.codes == ["bad-results-file"]


def test_report_of_a_folder_with_a_broken_trajectory_is_exit_1(tmp_path):
    shutil.copy(SPECS / "example1.yaml", tmp_path)
    out = tmp_path / "out"
    assert invoke("simulate", str(tmp_path / "example1.yaml"), "--out", str(out)).exit_code == 0
    (out / "trajectory.zarr" / "zarr.json").write_bytes(b"not a zarr group")
    res = invoke("report", str(out), "-o", str(tmp_path / "r.html"))
    assert res.exit_code == 1 and "[bad-results-file]" in res.output, res.output


def test_report_of_a_folder_refuses_set(tmp_path):
    (tmp_path / "check.json").write_text("{}", encoding="utf-8")
    res = invoke("report", str(tmp_path), "--set", "x=1", "-o", str(tmp_path / "r.html"))
    assert res.exit_code == 2, res.output
    assert "[set-with-results]" in res.output and "--set x=1" in res.output
    with pytest.raises(UsageError):
        load_results(tmp_path, sets=["N=3"])
    assert load_results(tmp_path, sets=[])[0] == {}


# ------------------------------------------------------------------ overrides and hints
def test_two_overrides_of_one_parameter_are_each_located_at_their_entry(tmp_path):
    p = write(tmp_path, """scenario: {name: two}
agents:
  - name: a
    ids: 1..3
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 3}
    task: "F[0,10] (abs(x[i]) <= 1)"
    funnel:
      - {for: 3, r: 7}
      - {for: 2, r: 0.1}
      - {for: 1, r: 5}
""")
    r = check(p)
    got = sorted((d.span.line, d.message.split(" for ")[1].split()[1]) for d in r.diagnostics
                 if d.code == "override-out-of-interval")
    assert got == [(10, "3"), (12, "1")]


@pytest.mark.parametrize("task, extra, wanted, unwanted", [
    ("G[0,10] (abs(x[1]) <= 1)", "", "G[a,b] with a > 0", "t* move off 0"),
    ("F[0,10] (abs(x[1]) <= 1)", "    funnel: {t_star: 0}", "t* move off 0: it may lie in [0, 10]", "G[a,b]"),
    ("F[0,0] (abs(x[1]) <= 1)", "", "F[a,b] with b > 0", "G[a,b]"),
    ("F[0,0] G[0,5] (abs(x[1]) <= 1)", "", "F[a,b] G[c,d] with b + c > 0", "G[a,b] with"),
    ("F[0,4] G[0,5] (abs(x[1]) <= 1)", "    funnel: {t_star: 0}", "it may lie in [0, 4]", "G[a,b] with"),
])
def test_due_at_time_zero_hint_depends_on_the_task_kind(tmp_path, task, extra, wanted, unwanted):
    r = check(write(tmp_path, ONE.format(x0=3, task=task, extra=extra)))
    d = [d for d in r.diagnostics if d.code == "empty-funnel-interval"]
    assert len(d) == 1 and "t* = 0" in d[0].message, [x.message for x in r.diagnostics]
    assert wanted in d[0].hint and unwanted not in d[0].hint, d[0].hint


# ------------------------------------------------------------------ the listing
def test_listing_flags_empty_intervals_and_says_why(tmp_path):
    # r = 5 >= rho_max: the interval of gamma_inf, (0, min(gamma_0, rho_max - r)], is empty
    r = check(write(tmp_path, ONE.format(x0=3, task="F[0,10] (abs(x[1]) <= 1)", extra="    funnel: {r: 5}")))
    out = text(r)
    row = next(line for line in out.splitlines() if "gamma_inf=" in line)
    assert "r=5 in (0, 0.9) OUTSIDE" in row
    assert "in (0, -4.1] EMPTY (no valid value: gamma_0 <= 0 or r >= rho_max)" in row
    assert "l=" in row and row.count("EMPTY") == 2


def test_listing_of_a_valid_funnel_has_no_flag():
    out = text(check(SPECS / "example1.yaml"))
    assert "EMPTY" not in out and "OUTSIDE" not in out


def test_plurals_in_the_check_listing(tmp_path):
    out = text(check(write(tmp_path, ONE.format(x0=0.5, task="G[0,10] (abs(x[1]) <= 1)", extra=""))))
    assert out.startswith("scenario one: 1 agent in 1 family, 1 task rule\n")
    assert "graphs: 0 task dependencies, 0 communication links, 0 couplings" in out
    assert "(0 edges)" in out
    assert "clusters (1):\n  I_1 = {1}\n" in out


def test_plural():
    assert [plural(n, "agent") for n in (0, 1, 2, 12000)] == ["0 agents", "1 agent", "2 agents", "12000 agents"]
    assert plural(12000, "agent", grouped=True) == "12,000 agents"
    assert plural(1, "family") == "1 family" and plural(2, "family") == "2 families"
    assert plural(3, "task dependency") == "3 task dependencies" and plural(2, "key") == "2 keys"
    assert plural(2, "agent", "robots") == "2 robots"


# ------------------------------------------------------------------ instantiated tasks
def test_task_instances_substitute_and_wrap_the_index():
    from stlagc_cli.compiler.task_instances import task_instances
    from stlagc_cli.language.parser import parse_task
    from stlagc_cli.language.source import TextOrigin

    r = check(SPECS / "rooms.yaml", {"N": 8})
    inst = task_instances(r.plan)
    ids = r.plan.layout.agent_ids().tolist()
    by_id = {ids[a]: text for a, text in inst.items()}
    assert by_id[1] == "F[0, 5] G[10, 20] abs(T[1] - T[7]) <= 2 and abs(T[1] - T[3]) <= 2 and abs(T[1] - 23) <= 0.5"
    assert by_id[3] == "F[0, 5] G[10, 20] abs(T[3] - T[5]) <= 2"
    assert by_id[6] == "F[0, 5] G[10, 20] abs(T[6] - T[8]) <= 2"     # i + 2 = 8: no wrap needed
    assert by_id[8] == "F[0, 25] abs(T[8] - 29) <= 0.5"
    for instance in by_id.values():  # each instance is a task of the grammar again
        parse_task(instance, TextOrigin("<instance>", ((1, 1),), instance))


def test_task_instances_of_an_own_component_and_of_a_ring(tmp_path):
    from stlagc_cli.compiler.task_instances import task_instances

    p = write(tmp_path, """scenario: {name: ring}
agents:
  - name: a
    ids: 1..4
    ring: true
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "G[0,5] (abs(x - x[i+1]) <= 1 + i)"
communication: [[1, 2], [2, 3], [3, 4], [4, 1]]
""")
    r = check(p)
    texts = [task_instances(r.plan)[a] for a in range(4)]
    assert texts[0] == "G[0, 5] abs(x[1] - x[2]) <= 1 + 1"
    assert texts[3] == "G[0, 5] abs(x[4] - x[1]) <= 1 + 4"   # ring: agent 5 is agent 1


# ------------------------------------------------------------------ funnel margin: one definition
def test_funnel_margin_is_in_robustness_units_gamma_times_the_normalised_one():
    from stlagc_cli.outputs.results_dir import make_verdict
    from stlagc_cli.outputs.verdict import sampled_funnel_margin
    from stlagc_cli.simulation.integrate import simulate

    r = check(SPECS / "example1.yaml")
    sim = simulate(r.plan, r.funnels)
    v = make_verdict(r, sim)
    f = r.funnels
    gamma = f.gamma(sim.t)                                  # (K, A)
    e = (sim.rho_smooth - f.values["rho_max"]) / gamma      # eq. eq:epsilon's normalised error
    by_hand = (gamma * np.minimum(e + 1.0, -e)).min(axis=0)
    got = np.array([a["funnel_margin"] for a in v["agents"]])
    np.testing.assert_allclose(got, by_hand, rtol=1e-9, atol=1e-12)
    assert v["summary"]["min_funnel_margin"] == pytest.approx(by_hand.min(), rel=1e-12)
    normalised = np.minimum(e + 1.0, -e).min()
    assert not np.isclose(v["summary"]["min_funnel_margin"], normalised)  # the other units are not reported
    rho = np.array([[1.0, 2.0], [1.5, 0.5]])
    np.testing.assert_allclose(sampled_funnel_margin(rho, rho - [[0.5, 1.0], [0.1, 0.2]], rho + 0.3),
                                  [0.1, 0.2])
    assert np.isnan(sampled_funnel_margin(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)))).all()


# ------------------------------------------------------------------ plot labels
def test_vline_label_near_the_right_edge_stays_inside_the_frame():
    import re

    from stlagc_cli.report.svg import Axes

    ax = Axes(uid="p1", title="t")
    ax.line(np.array([0.0, 10.0]), np.array([0.0, 1.0]), color="#000")
    ax.vline(9.9, color="#f00", text="left its funnel", text_at="top")
    ax.vline(1.0, color="#00f", text="t*")
    svg = ax.render()
    right = re.search(r'<text x="([\d.]+)" y="[\d.]+" font-size="[\d.]+" text-anchor="end" fill="#f00">', svg)
    assert right, svg[-800:]
    left = re.search(r'<text x="[\d.]+" y="[\d.]+" font-size="[\d.]+" fill="#00f">', svg)
    assert left
