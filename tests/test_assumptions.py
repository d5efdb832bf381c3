"""Assumptions checked where they matter (issue 9 item 2), and the paper departures a spec declares.

* Assumption ``assmprho2`` (ii), ``d rho_i / d x_i != 0``: ``own-state-unused`` (error, a
  task that never reads its agent's state) and ``flat-at-start`` (warning, the gradient
  vanishes at x0: the rooms start on the kink ``T_i = T_{i+2}``);
* Assumption ``assmp:lipschitz`` over the funnel's region ``{rho >= rho_max - gamma_0}``
  (``singular-input-region``), and a run that ends next to a singular g says so;
* ``scenario.departures``: notes in ``check``, ``check --json`` and the report.

Expected intervals are derived by hand: for ``|x - c| <= w`` the region is
``|x - c| <= w - (rho_max - gamma_0)``.
"""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from stlagc_cli.analysis.input_region import check_input_region
from stlagc_cli.analysis.own_gradient import analyse_own_gradient
from stlagc_cli.cli import app
from stlagc_cli.diagnostics import Collector, Severity, StlagcError
from stlagc_cli.pipeline import check
from stlagc_cli.simulation.integrate import simulate

ROOT = Path(__file__).resolve().parent.parent
SPECS, DATA = ROOT / "specs", ROOT / "tests" / "data"
runner = CliRunner()


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def _codes(result, severity=None) -> list[str]:
    return [d.code for d in result.diagnostics if severity is None or d.severity is severity]


PAIR = """\
    scenario: {{name: pair}}
    agents:
      - name: a
        ids: 1..2
        state: {{x: 1}}
        dynamics: {{model: single_integrator}}
        initial:
          - {{for: 1, x: {x1}}}
          - {{for: 2, x: 0.5}}
        tasks:
          - {{for: 1, task: "{task1}"}}
          - {{for: 2, task: "F[0,5] (abs(x[2] - 1) <= 0.5)"}}
    communication:
      - [1, 2]
    """


# ----------------------------------------------------------------------------- own-state-unused
def test_task_that_does_not_read_its_agent_is_an_error(tmp_path):
    res = check(_write(tmp_path, PAIR.format(x1=0, task1="F[0,5] (abs(x[2] - 3) <= 0.5)")))
    assert not res.ok
    errs = [d for d in res.diagnostics if d.code == "own-state-unused"]
    assert len(errs) == 1 and errs[0].severity is Severity.ERROR
    assert "agent 1" in errs[0].message and errs[0].span.line == 11
    row = next(c for c in res.conditions if c.label == "assmprho2" and "own state" in c.title)
    assert row.status == "violated"


def test_task_reading_its_agent_passes(tmp_path):
    res = check(_write(tmp_path, PAIR.format(x1=0, task1="F[0,5] (abs(x[1] - x[2]) <= 0.5)")))
    assert res.ok and "own-state-unused" not in _codes(res) and "flat-at-start" not in _codes(res)


def test_own_gradient_known_answers(tmp_path):
    """Member by member: reads own state; flat exactly where x_1 = x_2 (the kink of |x_1 - x_2|)."""
    res = check(_write(tmp_path, PAIR.format(x1=0.5, task1="F[0,5] (abs(x[1] - x[2]) <= 1) and (x[2] <= 3)")))
    own = analyse_own_gradient(res.plan, res.plan.tasks[0])
    assert own.reads_own.tolist() == [True] and own.flat.tolist() == [True] and own.on_kink.tolist() == [True]
    assert own.kink_literal.tolist() == [0]
    res = check(_write(tmp_path, PAIR.format(x1=0.25, task1="F[0,5] (abs(x[1] - x[2]) <= 1) and (x[2] <= 3)")))
    own = analyse_own_gradient(res.plan, res.plan.tasks[0])
    assert own.flat.tolist() == [False] and own.kink_literal.tolist() == [-1]


# ----------------------------------------------------------------------------- flat-at-start
def test_rooms_start_flat_on_the_kink():
    """N = 20: phi_i, i = 3..N-2 (16 agents) start at T_i = T_{i+2}; phi_1, phi_2, phi_{N-1}, phi_N do not."""
    res = check(SPECS / "rooms.yaml", {"N": 20})
    flat = [d for d in res.diagnostics if d.code == "flat-at-start"]
    assert len(flat) == 1 and flat[0].severity is Severity.WARNING
    assert flat[0].message.startswith("16 of 16 agents of this rule (first: agent 3)")
    assert "kink of 'abs(T[i] - T[i + 2]) <= 2'" in flat[0].message
    assert "rtol 1e-8" in flat[0].hint
    own = analyse_own_gradient(res.plan, res.plan.tasks[2])
    assert own.flat.all() and own.on_kink.all()
    for k in (0, 1, 3, 4):
        assert not analyse_own_gradient(res.plan, res.plan.tasks[k]).flat.any()
    row = next(c for c in res.conditions if c.code == "flat-at-start")
    assert row.status == "warning" and "16 agents (16 on a kink)" in row.details
    assert res.ok  # a warning: the verdict does not hinge on it


def test_rooms_off_the_kink_are_not_flat():
    text = (SPECS / "rooms.yaml").read_text().replace('{for: "3..N by 2", T: 21}',
                                                     '{for: "3..N by 2", T: "21 + 0.01*i"}')
    assert "0.01*i" in text
    path = ROOT / "tests" / "data" / "_rooms_off_kink.yaml"
    try:
        path.write_text(text)
        res = check(path, {"N": 20})
    finally:
        path.unlink()
    own = analyse_own_gradient(res.plan, res.plan.tasks[2])
    # odd rooms i and i+2 now differ; the even ones (27 = 27) are still on the kink
    ids = res.plan.tasks[2].ids
    assert not own.flat[ids % 2 == 1].any() and own.flat[ids % 2 == 0].all()


def test_empty_funnel_is_not_also_flat(tmp_path):
    """An agent with no funnel (rho(x0) = rho_opt, no relaxation) gets empty-funnel-interval only."""
    res = check(_write(tmp_path, """\
        scenario: {name: one}
        agents:
          - {name: a, ids: 1, state: {x: 1}, dynamics: {model: single_integrator}, initial: {x: 0},
             task: "F[0,10] (abs(x[1]) <= 1)"}
        """))
    assert "empty-funnel-interval" in _codes(res) and "flat-at-start" not in _codes(res)


# ----------------------------------------------------------------------------- g g^T on the funnel region
ROOM = """\
    scenario: {{name: room}}
    parameters: {{alpha: 0.05, alpha_e: 0.008, alpha_h: 0.12, T_e: -20, T_h: 55}}
    agents:
      - {{name: room, ids: 1, state: {{T: 1}}, dynamics: {{model: thermal_room}}, initial: {{T: {T0}}},
         task: "F[0,10] (|T[1] - {c}| <= {w})"}}
    """


def _region(res, c, w):
    f = res.funnels.values
    level = float(f["rho_max"][0] - f["gamma_0"][0])
    return c - (w - level), c + (w - level)


def test_room_region_reaching_the_heater_warns(tmp_path):
    res = check(_write(tmp_path, ROOM.format(T0=50, c=53, w=1)))
    lo, hi = _region(res, 53, 1)
    assert lo < 55 < hi  # the precondition, by hand
    warn = [d for d in res.diagnostics if d.code == "singular-input-region"]
    assert len(warn) == 1 and warn[0].severity is Severity.WARNING and res.ok
    m = re.search(r"allows T in \[([-0-9.e]+), ([-0-9.e]+)\].*near T = ([0-9.]+)", warn[0].message)
    assert m, warn[0].message
    assert float(m.group(1)) == pytest.approx(lo, abs=5e-3 * abs(lo))
    assert float(m.group(2)) == pytest.approx(hi, abs=5e-3 * abs(hi))
    assert abs(float(m.group(3)) - 55) <= (hi - lo) / 256 + 1e-9  # within one sample of T_h
    assert "T = T_h" in warn[0].message


def test_room_region_below_the_heater_is_ok(tmp_path):
    res = check(_write(tmp_path, ROOM.format(T0=20, c=23, w=0.5)))
    lo, hi = _region(res, 23, 0.5)
    assert hi < 55
    assert "singular-input-region" not in _codes(res)
    row = next(c for c in res.conditions if c.code == "singular-input-region")
    assert row.status == "ok" and "1 bounded funnel regions" in row.details


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(c=st.floats(0.0, 80.0), w=st.floats(0.2, 5.0), offset=st.floats(-10.0, 10.0))
def test_room_region_property(tmp_path, c, w, offset):
    """The warning appears exactly when the hand-computed region contains T_h = 55."""
    T0 = c + offset
    assume(abs(T0 - 55) > 0.5 and abs(offset) > 1e-3 * w)
    try:
        res = check(_write(tmp_path, ROOM.format(T0=round(T0, 6), c=round(c, 6), w=round(w, 6))))
    except StlagcError:
        assume(False)
        return
    assume(res.ok and bool(res.funnels.active[0]) and not res.funnels.failed[0])
    lo, hi = _region(res, round(c, 6), round(w, 6))
    assume(min(abs(lo - 55), abs(hi - 55)) > 1e-6 * max(1.0, abs(hi)))
    assert ("singular-input-region" in _codes(res)) == (lo < 55 < hi), (lo, hi)


MULTI = """\
    scenario: {{name: multi}}
    agents:
      - name: a
        ids: 1
        state: {{p: 1, th: 1}}
        dynamics:
          model: expression
          f: {{p: "0", th: "0"}}
          g: [["1", "0"], ["0", "cos(th)"]]
        initial: {{p: {p0}, th: {th0}}}
        task: "F[0,5] (norm([p[1] - 1, th[1] - {target}]) <= 0.2)"
    """


def test_region_with_several_components_is_sampled(tmp_path):
    """g = diag(1, cos th): singular on the line th = pi/2, which the disc around th = 2 crosses."""
    res = check(_write(tmp_path, MULTI.format(p0=0, th0=0, target=2)))
    warn = [d for d in res.diagnostics if d.code == "singular-input-region"]
    assert len(warn) == 1 and "sampled on 20 rays" in warn[0].message, res.diagnostics
    th = float(re.search(r"th = ([0-9.]+)", warn[0].message).group(1))
    assert th == pytest.approx(np.pi / 2, abs=1e-3)
    # a start next to a target at th = 0.5: the region (radius ~0.2 + gamma_0 - rho_max) stays below pi/2
    res = check(_write(tmp_path, MULTI.format(p0=0.9, th0=0.5, target=0.5)))
    assert "singular-input-region" not in _codes(res)
    row = next(c for c in res.conditions if c.code == "singular-input-region")
    assert row.status == "ok" and "1 with several state components, sampled on rays" in row.details


def test_region_not_computable_for_relative_tasks():
    res = check(SPECS / "rooms.yaml", {"N": 20})
    row = next(c for c in res.conditions if c.code == "singular-input-region")
    assert row.status == "ok" and "4 bounded funnel regions" in row.details
    assert "not computable for 16 agents whose tasks bound only differences" in row.details


def test_constant_g_needs_no_region():
    res = check(SPECS / "robots.yaml")
    row = next(c for c in res.conditions if c.code == "singular-input-region")
    assert row.status == "ok" and "does not depend on the state" in row.details
    assert check_input_region(res.plan, res.funnels, Collector()).status == "ok"


# ----------------------------------------------------------------------------- a run that ends at a singular g
@pytest.fixture(scope="module")
def cos_run():
    res = check(DATA / "singular_along_run.yaml")
    return res, simulate(res.plan, res.funnels)


def test_expression_model_singular_along_the_run_is_predicted(cos_run):
    res, _ = cos_run
    assert [d.code for d in res.diagnostics] == ["singular-input-region"]
    g = res.plan.families[0].model.g(res.plan.x0.reshape(1, 1))
    assert g[0, 0, 0] == 1.0  # the x0 check alone passes


def test_run_ending_next_to_singular_g_names_the_cause(cos_run):
    _, sim = cos_run
    assert not sim.success
    ev = [e for e in sim.events if e.startswith("agent 1 left its funnel")]
    assert len(ev) == 1 and "g g^T is singular" in ev[0] and "assmp:lipschitz" in ev[0], sim.events
    assert abs(float(sim.x[-1, 0]) - np.pi / 2) < 0.01  # it stopped next to th = pi/2


def test_summary_never_prints_none_or_nan(tmp_path):
    out = tmp_path / "out"
    res = runner.invoke(app, ["simulate", str(DATA / "singular_along_run.yaml"), "--out", str(out)])
    assert res.exit_code == 1, res.output
    assert "smallest robustness not verified" in res.stdout, res.stdout
    assert "None" not in res.stdout and "nan" not in res.stdout.lower(), res.stdout
    v = json.loads((out / "verdict.json").read_text())
    assert "agent 0" not in v["summary"]["verification"]["message"]
    html = tmp_path / "r.html"
    rep = runner.invoke(app, ["report", str(out), "-o", str(html)])
    assert rep.exit_code == 1 and html.exists(), rep.output  # 1: the task is not satisfied
    page = html.read_text()
    assert "not verified" in page and "= nan" not in page


# ----------------------------------------------------------------------------- paper departures
def test_rooms_departures_are_notes():
    res = check(SPECS / "rooms.yaml", {"N": 20})
    notes = [d for d in res.diagnostics if d.severity is Severity.NOTE]
    assert [d.code for d in notes] == ["paper-departure"] * 3
    text = " ".join(d.message for d in notes)
    assert "0.8 alpha" in text and "[0, 1]" in text and "N must be even" in text
    assert all(d.span.file.endswith("rooms.yaml") and d.span.line > 0 for d in notes)
    assert res.ok


def test_robots_departure_is_a_note():
    res = check(SPECS / "robots.yaml")
    notes = [d for d in res.diagnostics if d.severity is Severity.NOTE]
    assert len(notes) == 1 and "minus sign" in notes[0].message


def test_departures_in_check_text_json_and_report(tmp_path):
    spec = _write(tmp_path, """\
        scenario:
          name: dep
          departures:
            - {paper: room, note: "a departure worth telling"}
        agents:
          - {name: a, ids: 1, state: {x: 1}, dynamics: {model: single_integrator}, initial: {x: 0},
             task: "F[0,10] (abs(x[1] - 2) <= 1)"}
        """)
    res = runner.invoke(app, ["check", str(spec)])
    assert res.exit_code == 0, res.output  # a note never changes the exit code
    assert re.search(r"s\.yaml:4:7: note: departs from the paper \(room\): a departure worth telling  "
                     r"\[paper-departure\]", res.stdout), res.stdout
    assert "0 error(s), 0 warning(s), 1 note(s)" in res.stdout
    doc = json.loads(runner.invoke(app, ["check", str(spec), "--json"]).stdout)
    assert doc["summary"]["notes"] == 1 and doc["summary"]["warnings"] == 0
    assert [(d["code"], d["severity"]) for d in doc["diagnostics"]] == [("paper-departure", "note")]
    html = tmp_path / "r.html"
    rep = runner.invoke(app, ["report", str(spec), "-o", str(html)])
    assert rep.exit_code == 0, rep.output
    assert "a departure worth telling" in html.read_text()


def test_departure_entries_are_validated(tmp_path):
    spec = _write(tmp_path, """\
        scenario:
          name: dep
          departures:
            - {paper: room, text: "misspelt key"}
        agents:
          - {name: a, ids: 1, state: {x: 1}, dynamics: {model: single_integrator}, initial: {x: 0},
             task: "F[0,10] (abs(x[1] - 2) <= 1)"}
        """)
    with pytest.raises(StlagcError) as exc:
        check(spec)
    assert {"unknown-key", "missing-key"} & set(exc.value.codes), exc.value.codes
