"""The report of real runs, end to end: ``stlagc simulate`` then ``stlagc report DIR``, and
``stlagc report SPEC`` directly, opened in headless Chromium as a person would.

``tests/test_report.py`` covers the page builder on synthetic results; here every number
on the page comes from the pipeline (check, simulation, verdict).
"""

from __future__ import annotations

import json
from html import escape as html_escape
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.helpers.report import ARTIFACTS, full_screenshot, open_report
from stlagc_cli.cli import app

SPECS = Path(__file__).resolve().parent.parent / "specs"
SECTIONS = ["summary", "graphs", "conditions", "funnels", "contracts", "agents", "plots"]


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
          conditions: document.querySelectorAll('#conditions-table tbody tr').length};""")  # noqa: E501 (browser JavaScript: wrapping would change the script's text)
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


# ---------------------------------------------------------------- issue 10.2: report polish
def _agents_table(text: str) -> dict:
    raw = re.search(r'<script type="application/json" id="table-agents-data">(.*?)</script>', text, re.S).group(1)
    data = json.loads(raw.replace("<\\/", "</"))
    unpack = lambda c: [c["dict"][i] for i in c["idx"]] if isinstance(c, dict) else c  # noqa: E731
    return {k: unpack(v) for k, v in data["data"].items()}


def test_real_rooms_report_polish(rooms_run):
    out, html = rooms_run
    text = html.read_text(encoding="utf-8")
    check = json.loads((out / "check.json").read_text())
    verdict = json.loads((out / "verdict.json").read_text())
    # clusters numbered from 1 in the table and the legend, as `stlagc check` prints I_1, I_2
    table = _agents_table(text)
    assert set(table["cluster"]) == {1, 2} and "I<sub>1</sub> = " in text and "I<sub>0</sub>" not in text
    # each agent's task as instantiated for it (ring wrap included), the rule as written beside it
    assert table["task"][0] == check["agents"][0]["task_instance"]
    assert "T[1] - T[11]" in table["task"][0] and "T[N-1]" in check["agents"][0]["task"]
    assert "abs(T[5] - T[7]) &lt;= 2" in text and "rule as written" in text
    # N = 12 <= 12: every agent is plotted, and the min-margin agent is linked from the summary
    cards = set(re.findall(r'<article class="agent-card" id="agent-(\d+)"', text))
    assert cards == {str(i) for i in range(1, 13)}
    margins = {a["id"]: a["funnel_margin"] for a in verdict["agents"]}
    worst = min(margins, key=lambda i: (margins[i], i))
    summary = text[text.index('<section id="summary">'):text.index('<section id="graphs">')]
    assert f'<a href="#agent-{worst}">agent {worst}</a>' in summary
    assert "(every agent of the scenario)" in text
    # no errors: no red box; each warning once (verdict.json repeats the check's warnings)
    assert 'id="errors"' not in text
    warnings = re.search(r'<div class="warnings" id="warnings">(.*?)</div>', summary, re.S).group(1)
    for d in check["diagnostics"]:
        if d["severity"] == "note":  # paper departures: in the diagnostics table, not among the warnings
            continue
        assert warnings.count(html_escape(d["message"])) == 1, d["message"]
    assert "1 clusters" not in text and "1 agents" not in text


def test_real_report_errors_box_and_plurals(tmp_path):
    spec = tmp_path / "one.yaml"
    spec.write_text("""scenario: {name: one}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 3}
    task: "G[0,10] (abs(x[1]) <= 1)"
""", encoding="utf-8")
    html = tmp_path / "one.html"
    res = _cli("report", str(spec), "-o", str(html))
    assert res.exit_code == 1, res.output
    text = html.read_text(encoding="utf-8")
    errors = re.search(r'<div class="warnings errors" id="errors">(.*?)</div>', text, re.S).group(1)
    assert "empty-funnel-interval" in errors and "1 agent without a valid funnel" in errors  # violated condition
    assert 'id="warnings"' not in text or "empty-funnel-interval" not in re.search(
        r'<div class="warnings" id="warnings">(.*?)</div>', text, re.S).group(1)
    assert ">1 agent<" in text and "1 cluster ·" in text and "· 1 agent</div>" in text


def test_real_chain_graph_is_drawn_on_a_line(example1_html):
    text = example1_html.read_text(encoding="utf-8")
    # example1's links (1 -> 2 task, 1 - 2 link, 2 -> 3 coupling) form the path 1 - 2 - 3
    layouts = dict(re.findall(r'data-graph="(\w+)" data-layout="(\w+)"', text))
    assert layouts == {"task": "line", "communication": "line", "coupling": "line", "cluster": "line"}


def test_report_focus_option_plots_any_agent(tmp_path):
    out = tmp_path / "out"
    assert _cli("simulate", str(SPECS / "rooms.yaml"), "--set", "N=20", "--out", str(out)).exit_code == 0
    html = tmp_path / "r.html"
    res = _cli("report", str(out), "--focus", "7", "-o", str(html))
    assert res.exit_code == 0, res.output
    text = html.read_text(encoding="utf-8")
    cards = re.findall(r'<article class="agent-card" id="agent-(\d+)"', text)
    assert cards[0] == "7" and 4 < len(cards) < 20
    assert "--focus ID" in text and 'href="#plot-other"' in text
    res = _cli("report", str(out), "--focus", "99", "-o", str(html))
    assert res.exit_code == 2 and "[unknown-agent]" in res.output, res.output


@pytest.mark.browser
def test_browser_real_rooms_worst_agents_reachable_and_filter_message(browser, tmp_path):
    from selenium.webdriver.common.by import By

    out = tmp_path / "out"
    assert _cli("simulate", str(SPECS / "rooms.yaml"), "--set", "N=20", "--out", str(out)).exit_code == 0
    html = tmp_path / "r.html"
    assert _cli("report", str(out), "-o", str(html)).exit_code == 0
    f = _open(browser, html)
    assert f["severe"] == [] and f["requests"] == []
    verdict = json.loads((out / "verdict.json").read_text())
    margins = {a["id"]: a["funnel_margin"] for a in verdict["agents"]}
    worst = min(margins, key=lambda i: (margins[i], i))
    # the min-margin agent's plots are drawn and reachable from the summary link
    link = browser.find_element(By.CSS_SELECTOR, f'#card-verdict a[href="#agent-{worst}"]')
    link.click()
    card = browser.find_element(By.ID, f"agent-{worst}")
    assert len(card.find_elements(By.CSS_SELECTOR, "figure.plot svg")) == 3
    assert browser.execute_script("return arguments[0].getBoundingClientRect().top", card) < 200
    # every id in the agents table is a link: to the plots, or to how to plot the agent
    root = browser.find_element(By.ID, "table-agents")
    links = root.find_elements(By.CSS_SELECTOR, "tbody tr td:first-child a")
    assert len(links) == int(root.get_attribute("data-rows-shown"))
    other = [a for a in links if a.get_attribute("href").endswith("#plot-other")]
    assert other and "--focus" in other[0].get_attribute("title")
    # an unknown filter column is said
    box = root.find_element(By.CSS_SELECTOR, "input.tbl-filter")
    box.send_keys("clustr=1")
    import time
    time.sleep(0.4)
    assert "unknown column" in root.find_element(By.CSS_SELECTOR, ".tbl-problem").text
    assert root.get_attribute("data-rows-matching") == "20"
    full_screenshot(browser, ARTIFACTS / "report_rooms_N20_focus.png")


# ---------------------------------------------------------------- the hypotheses ledger (issue 22)
@pytest.mark.browser
@pytest.mark.parametrize("spec, covered", [("example1.yaml", True), ("rooms.yaml", False)])
def test_browser_theorem_card_summary_line_and_verdict_agree(browser, tmp_path, spec, covered):
    """What the page's theorem card says, what ``stlagc simulate`` printed first and
    ``verdict.json``'s ``guarantee`` are one statement, from one ledger."""
    out = tmp_path / "out"
    res = _cli("simulate", str(SPECS / spec), "--set", "N=8", "--out", str(out)) if spec == "rooms.yaml" else \
        _cli("simulate", str(SPECS / spec), "--out", str(out))
    verdict = json.loads((out / "verdict.json").read_text())
    g = verdict["guarantee"]
    assert g["covered"] is covered and verdict["summary"]["guarantee_covered"] is covered
    assert res.output.splitlines()[0] == g["statement"]
    html = tmp_path / "page.html"
    assert _cli("report", str(out), "-o", str(html)).exit_code == 0
    browser.get(html.as_uri())
    card = browser.find_element("id", "card-theorem").text
    statement = browser.find_element("id", "guarantee-statement").text
    assert statement == g["statement"]
    if covered:
        assert "covers this run" in card and "no theorem covers" not in card
    else:
        assert "no theorem covers this run" in card and "relaxed-funnel" in card
        assert browser.find_element("id", "guarantee-failed").text.startswith("relaxed-funnel (para:rhomax)")
