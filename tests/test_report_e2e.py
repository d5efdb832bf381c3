"""The report of real runs, end to end: ``stlagc simulate`` then ``stlagc report DIR``, and
``stlagc report SPEC`` directly, opened in headless Chromium as a person would.

``tests/test_report.py`` covers the page builder on synthetic results; here every number
on the page comes from the pipeline (check, simulation, verdict).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from conftest_report_helpers import ARTIFACTS, full_screenshot, open_report
from stlagc_cli.cli import app

SPECS = Path(__file__).resolve().parent.parent / "specs"
SECTIONS = ["summary", "graphs", "conditions", "funnels", "agents", "plots"]


def _cli(*args: str):
    res = CliRunner().invoke(app, list(args))
    assert "Traceback" not in res.output, res.output
    return res


@pytest.fixture(scope="module")
def rooms_run(tmp_path_factory):
    """rooms at N = 12: simulate into a results directory, then report from it."""
    d = tmp_path_factory.mktemp("rooms")
    res = _cli("simulate", str(SPECS / "rooms.yaml"), "--set", "N=12", "--out", str(d / "out"))
    assert res.exit_code == 0, res.output
    html = d / "rooms.html"
    res = _cli("report", str(d / "out"), "-o", str(html))
    assert res.exit_code == 0, res.output
    return d / "out", html


@pytest.fixture(scope="module")
def example1_html(tmp_path_factory):
    html = tmp_path_factory.mktemp("ex1") / "example1.html"
    res = _cli("report", str(SPECS / "example1.yaml"), "-o", str(html))
    assert res.exit_code == 0, res.output
    return html


def test_report_from_results_shows_the_runs_own_numbers(rooms_run):
    out, html = rooms_run
    verdict = json.loads((out / "verdict.json").read_text())
    text = html.read_text(encoding="utf-8")
    assert len(text.encode()) < 5e6
    s = verdict["summary"]
    assert f"{s['satisfied']} / {s['total']}" in text or f"{s['satisfied']}/{s['total']}" in text
    assert "thm:main" in text                                  # cyclic cluster graph: Theorem thm:main
    assert "relax" in text.lower()                             # the relaxed funnels are a warning
    # the focus rooms of the spec (1, 2, N-1, N) are plotted
    for room in (1, 2, 11, 12):
        assert re.search(rf"Agent {room}\b", text), room
    assert not re.search(r"https?://(?!www\.w3\.org)", text)   # no other host (SVG namespaces aside)


def test_report_of_a_spec_runs_the_simulation(example1_html):
    text = example1_html.read_text(encoding="utf-8")
    assert "thm:main_dag" in text and "3 / 3" in text.replace("3/3", "3 / 3")


def _open(drv, path: Path) -> dict:
    severe, requests = open_report(drv, path)
    facts = drv.execute_script("""
        return {
          ready: !!(window.stlagcReport && window.stlagcReport.ready),
          sections: Array.from(document.querySelectorAll('main > section')).map(s => s.id),
          plots: Array.from(document.querySelectorAll('figure.plot svg')).filter(s => s.getBoundingClientRect().width > 100).length,
          graphs: Array.from(document.querySelectorAll('figure.graph svg')).filter(s => s.getBoundingClientRect().width > 100).length,
          agents: document.querySelectorAll('#table-agents tbody tr').length,
          conditions: document.querySelectorAll('#conditions-table tbody tr').length};""")
    return {"severe": severe, "requests": requests, **facts}


@pytest.mark.browser
def test_browser_real_rooms_report(browser, rooms_run):
    _, html = rooms_run
    f = _open(browser, html)
    assert f["severe"] == [] and f["requests"] == [], (f["severe"], f["requests"])
    assert f["ready"] and f["sections"] == SECTIONS
    assert f["graphs"] == 4 and f["conditions"] >= 8
    assert f["plots"] >= 4 * 3                      # region, state, input for each focus room
    assert f["agents"] >= 10                        # first page of the 12 rooms
    full_screenshot(browser, ARTIFACTS / "report_rooms_N12.png")


@pytest.mark.browser
def test_browser_real_example1_report(browser, example1_html):
    f = _open(browser, example1_html)
    assert f["severe"] == [] and f["requests"] == []
    assert f["ready"] and f["sections"] == SECTIONS and f["agents"] == 3
    full_screenshot(browser, ARTIFACTS / "report_example1.png")
