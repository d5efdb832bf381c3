"""`stlagc report`: the HTML page, as a program sees it and as a person sees it (headless
Chromium, marked ``browser``; screenshots go to ``artifacts/``)."""

from __future__ import annotations

import json
import math
import re
import stat
import time
import xml.etree.ElementTree as ET
from html.parser import HTMLParser

import numpy as np
import pytest

from tests.helpers.report import (ARTIFACTS, example1_check, full_screenshot, open_report, robots_result,
                                     rooms_result)
from stlagc_cli.diagnostics import StlagcError
from stlagc_cli.report import build_report, load_results, write_report
from stlagc_cli.report.graphs_view import VIEW_MAX
from stlagc_cli.report.report_data import TABLE_ROWS_MAX
from stlagc_cli.report.svg import MAX_POINTS, decimate, nice_ticks, path_d

SECTIONS = ("summary", "graphs", "conditions", "funnels", "contracts", "agents", "plots")
JSON_SCRIPT = re.compile(r'<script type="application/json" id="([^"]+)">(.*?)</script>', re.S)
SVG = re.compile(r"<svg\b.*?</svg>", re.S)


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def robots():
    return robots_result()


@pytest.fixture(scope="module")
def robots_html(robots):
    return build_report(*robots, focus=[1])


@pytest.fixture(scope="module")
def rooms():
    return rooms_result(1000, 400, fail=(17,))


@pytest.fixture(scope="module")
def rooms_html(rooms):
    return build_report(*rooms)


def unpack(col):
    """A column as table.js sees it: plain, or dictionary-encoded {dict, idx}."""
    return col if isinstance(col, list) else [col["dict"][i] for i in col["idx"]]


def tables(html: str, raw: bool = False) -> dict[str, dict]:
    out = {k: json.loads(v) for k, v in JSON_SCRIPT.findall(html)}
    if not raw:
        for t in out.values():
            t["data"] = {k: unpack(v) for k, v in t["data"].items()}
    return out


# ----------------------------------------------------------------------------- structure
def test_all_sections_and_plots_present(robots_html, robots):
    check, verdict, _traj = robots
    for sec in SECTIONS:
        assert f'<section id="{sec}">' in robots_html
    for pid in ("graph-task", "graph-communication", "graph-coupling", "graph-cluster"):
        assert f'id="{pid}"' in robots_html
    assert 'data-plot="plane"' in robots_html
    # focus 1 plus the four smallest robustness (4, 3, 2, 5): each has region, state, input
    for aid in (1, 4, 3, 2, 5):
        for kind in ("funnel", "state", "input"):
            assert f'data-plot="{kind}" data-agent="{aid}"' in robots_html
    assert robots_html.index('id="agent-1"') < robots_html.index('id="agent-4"')
    for tid in ("table-agents", "table-funnels", "table-diagnostics", "conditions-table"):
        assert f'id="{tid}"' in robots_html


def test_summary_says_theorem_verdict_solver_and_warnings(rooms_html):
    summary = rooms_html[rooms_html.index('<section id="summary">'):rooms_html.index('<section id="graphs">')]
    assert "thm:main" in summary and "uniform strong" in summary
    assert "999 / 1,000" in summary and "tasks satisfied" in summary  # satisfied of total
    assert "agent 17" in summary                         # smallest robustness and where
    assert "BDF" in summary and "rhs evaluations" in summary and "wall time" in summary
    assert "996 relaxed funnels" in summary              # relaxed funnels are a warning
    assert "rho-max-relaxed" in summary and "× 996" in summary  # diagnostics grouped by code
    assert "1 task not satisfied" in summary


def test_no_reference_to_any_other_host(robots_html, rooms_html):
    for html in (robots_html, rooms_html, build_report(example1_check(), None, None)):
        assert not re.search(r"""\b(?:src|href|xlink:href|action|poster|data)\s*="""
                             r"""\s*["']?\s*(?:[a-z]+:)?//""", html, re.I)
        assert not re.search(r"url\(\s*['\"]?\s*(?:[a-z]+:)?//", html, re.I)
        assert "@import" not in html
        assert "http://" not in html and "https://" not in html
        assert "Content-Security-Policy" in html and "default-src 'none'" in html


def test_every_svg_is_well_formed_xml(robots_html, rooms_html):
    for html in (robots_html, rooms_html):
        svgs = SVG.findall(html)
        assert len(svgs) >= 10
        for s in svgs:
            ET.fromstring(s)


def test_html_tags_balance(robots_html):
    class P(HTMLParser):
        VOID = {"meta", "br", "input", "img", "hr", "link", "circle", "line", "path", "rect", "polygon",
                "stop", "use"}

        def __init__(self):
            super().__init__()
            self.stack: list[str] = []

        def handle_starttag(self, tag, attrs):
            if tag not in self.VOID:
                self.stack.append(tag)

        def handle_startendtag(self, tag, attrs):
            pass

        def handle_endtag(self, tag):
            if tag in self.VOID:
                return
            assert self.stack and self.stack[-1] == tag, (tag, self.stack[-5:])
            self.stack.pop()

    p = P()
    p.feed(robots_html)
    assert p.stack == []


def test_table_json_parses_and_matches_the_inputs(rooms_html, rooms):
    check, verdict, _ = rooms
    t = tables(rooms_html)
    agents = t["table-agents-data"]
    n = len(check["agents"])
    assert agents["rows"] == n
    for col in agents["columns"]:
        assert len(agents["data"][col["key"]]) == n
    assert agents["sort"] == {"key": "robustness", "dir": 1}   # worst robustness first
    by_id = {a["id"]: a for a in verdict["agents"]}
    for k in (0, 16, 999):
        aid = agents["data"]["id"][k]
        assert math.isclose(agents["data"]["robustness"][k], by_id[aid]["robustness"], rel_tol=1e-5)
        assert agents["data"]["satisfied"][k] == int(by_id[aid]["satisfied"])
    funnels = t["table-funnels-data"]
    assert funnels["rows"] == n
    ivs = funnels["intervals"]
    assert len(ivs) < 20                                       # identical intervals stored once
    raw = tables(rooms_html, raw=True)["table-funnels-data"]["data"]
    assert isinstance(raw["rho_max"], dict)                    # few distinct values: dictionary-encoded
    for col in raw.values():
        assert isinstance(col, list) or len(col["idx"]) == n and max(col["idx"]) < len(col["dict"])
    k = funnels["data"]["id"].index(5)                         # a relaxed room: rho_max outside (2, 2)
    lo, hi, lc, hc = ivs[funnels["data"]["rho_max@"][k]]
    assert funnels["data"]["relaxed"][k] == 1 and not (lo < funnels["data"]["rho_max"][k] < hi)
    gam0 = ivs[funnels["data"]["gamma_0@"][k]]
    assert gam0[1] == "inf"                                    # infinite bounds survive JSON
    diags = t["table-diagnostics-data"]
    assert diags["rows"] == len(check["diagnostics"]) == 996


def test_funnel_plot_draws_bounds_level_tstar_and_robustness(robots_html):
    fig = re.search(r'<figure class="plot" data-plot="funnel" data-agent="3">(.*?)</figure>', robots_html, re.S)
    svg = fig.group(1)
    assert svg.count('stroke-dasharray="6 4"') >= 2          # rho_max and rho_max - gamma(t), dashed
    assert 'stroke-dasharray="1.5 2.5"' in svg                # level r, dotted
    assert ">t*<" in svg                                      # t* marked
    assert 'stroke="#1f5fa8"' in svg                          # robustness curve, solid
    assert "r = 0.027" in svg


def test_plots_are_decimated_and_rounded(robots_html):
    for d in re.findall(r' d="([^"]+)"', robots_html):
        nums = re.findall(r"-?\d+(?:\.\d+)?", d)
        assert all(len(x.split(".")[1]) <= 1 for x in nums if "." in x), d[:80]
        assert len(nums) <= 2 * (MAX_POINTS + 2) * 2


def test_state_plot_shades_target_regions(rooms_html):
    fig = re.search(r'<figure class="plot" data-plot="state" data-agent="1000">(.*?)</figure>', rooms_html, re.S)
    assert fig and "target region" in fig.group(1) and "<rect" in fig.group(1)


def test_plane_plot_has_orientation_links_and_goals(robots_html):
    plane = re.search(r'<figure class="plot plane" data-plot="plane">(.*?)</figure>', robots_html, re.S).group(1)
    assert plane.count("<polygon") >= 5 * 5                   # heading triangles
    assert "communication link" in plane and "dynamical coupling" in plane
    assert "goal region" in plane
    for aid in range(1, 6):
        assert f"agent {aid}" in plane


def test_check_only_report_has_graphs_conditions_and_funnel_bounds():
    html = build_report(example1_check(), None, None)
    assert "not simulated" in html and "check failed" in html
    assert html.count('data-plot="funnel"') == 3
    assert 'data-plot="state"' not in html and 'data-plot="plane"' not in html
    t = tables(html)
    assert {c["key"] for c in t["table-agents-data"]["columns"]} >= {"id", "cluster", "task"}
    assert "violated" in html and "g-singular" in html


def test_focus_is_validated():
    with pytest.raises(ValueError, match="not an agent"):
        build_report(example1_check(), None, None, focus=[42])


def test_default_focus_is_the_four_worst_by_robustness_and_by_margin(rooms_html, rooms):
    _c, verdict, _t = rooms
    worst = [a["id"] for a in sorted(verdict["agents"], key=lambda a: a["robustness"])[:4]]
    by_margin = [a["id"] for a in sorted(verdict["agents"], key=lambda a: (a["funnel_margin"], a["id"]))[:4]]
    cards = [int(c) for c in re.findall(r'<article class="agent-card" id="agent-(\d+)"', rooms_html)]
    assert cards == worst + [i for i in by_margin if i not in worst]
    assert cards[0] == 17 and len(cards) > 4
    assert "left its funnel" in rooms_html
    # the agent with the smallest funnel margin is plotted and linked from the summary
    summary = rooms_html[rooms_html.index('<section id="summary">'):rooms_html.index('<section id="graphs">')]
    assert f'<a href="#agent-{by_margin[0]}">agent {by_margin[0]}</a>' in summary
    assert "--focus ID" in rooms_html and 'id="plot-other"' in rooms_html


def test_thousands_of_agents_draw_a_neighbourhood_not_a_hairball(rooms_html):
    for gid in ("graph-task", "graph-communication", "graph-coupling"):
        fig = re.search(rf'<figure class="graph" id="{gid}">(.*?)</figure>', rooms_html, re.S).group(1)
        nodes = re.findall(r'data-node="(\d+)"', fig)
        assert 4 <= len(nodes) <= VIEW_MAX
        assert "17" in nodes
    cluster = re.search(r'<figure class="graph" id="graph-cluster">(.*?)</figure>', rooms_html, re.S).group(1)
    assert len(re.findall(r'data-node="', cluster)) == 2 and "500 agents" in cluster
    assert "marker-end" in cluster                            # directed edges get arrows


def test_report_is_deterministic(robots):
    assert build_report(*robots) == build_report(*robots)


def test_non_finite_values_do_not_break_the_page(robots):
    check, verdict, traj = (json.loads(json.dumps(robots[0])), json.loads(json.dumps(robots[1])),
                            {k: np.array(v, copy=True) for k, v in robots[2].items()})
    traj["rho_psi"][100:120, 2] = np.nan
    traj["x"][50:60, 6] = np.inf
    verdict["agents"][2]["robustness"] = float("nan")
    verdict["summary"]["min_robustness"] = float("nan")
    html = build_report(check, verdict, traj)
    for s in SVG.findall(html):
        ET.fromstring(s)
    assert not re.search(r"\bnan\b|\binf\b", re.sub(r"<script.*?</script>", "", html, flags=re.S), re.I)
    t = tables(html)["table-agents-data"]
    assert None in t["data"]["robustness"]


def test_missing_optional_keys(robots):
    check, verdict, traj = robots
    slim = {k: v for k, v in traj.items() if k not in ("u", "u_slices", "funnel_lower", "funnel_upper")}
    html = build_report(check, verdict, slim)
    assert 'data-plot="input"' not in html and html.count('data-plot="funnel"') == 5  # N <= 12: every agent
    bare = {"scenario": {"name": "bare", "file": "x.yaml", "description": ""}, "agents": [],
            "graphs": {}, "clusters": [], "summary": {"agents": 0, "clusters": 0, "ok": False}}
    assert "<section id=\"summary\">" in build_report(bare, None, None)


# ----------------------------------------------------------------------------- svg primitives
def test_decimate_keeps_extremes_and_ends():
    x = np.linspace(0, 10, 5000)
    y = np.sin(7 * x) + (x > 6.123) * 3.0
    y[2345] = 50.0
    xd, yd = decimate(x, y)
    assert len(xd) <= MAX_POINTS
    assert xd[0] == 0 and xd[-1] == 10 and yd.max() == 50.0 and math.isclose(yd.min(), y.min())
    small = np.arange(10.0)
    assert decimate(small, small)[0].tolist() == small.tolist()


def test_path_breaks_at_non_finite_values():
    d = path_d(np.array([0.0, 1.04, np.nan, 3.0, 4.0]), np.array([0.0, 1.0, 2.0, np.nan, 5.0]))
    assert d == "M0,0 1,1M4,5"


def test_nice_ticks():
    assert nice_ticks(0, 25) == [0, 5, 10, 15, 20, 25]
    for lo, hi in ((-2.6, 0.5), (0.001, 0.0013), (-1e6, 3e6), (27, 29.4)):
        ticks = nice_ticks(lo, hi)
        assert 3 <= len(ticks) <= 11 and lo <= ticks[0] and ticks[-1] <= hi + 1e-12
        steps = np.diff(ticks)
        mant = steps[0] / 10 ** math.floor(math.log10(steps[0]))
        assert np.allclose(steps, steps[0]) and any(math.isclose(mant, m) for m in (1, 2, 2.5, 5))


# ----------------------------------------------------------------------------- files
def test_write_report_is_atomic(tmp_path):
    out = tmp_path / "sub" / "report.html"
    write_report(out, "<p>one</p>")
    write_report(out, "<p>two</p>")
    assert out.read_text() == "<p>two</p>"
    assert [p.name for p in out.parent.iterdir()] == ["report.html"]
    assert stat.S_IMODE(out.stat().st_mode) & 0o044  # readable by others, not 0600 of mkstemp

    with pytest.raises(TypeError):
        write_report(out, 12345)  # type: ignore[arg-type]
    assert out.read_text() == "<p>two</p>" and len(list(out.parent.iterdir())) == 1


@pytest.mark.parametrize("compressed", [False, True])
def test_load_results_round_trip(tmp_path, robots, compressed):
    check, verdict, traj = robots
    (tmp_path / "check.json").write_text(json.dumps(check))  # writes Infinity for open bounds
    (tmp_path / "verdict.json").write_text(json.dumps(verdict))
    (np.savez_compressed if compressed else np.savez)(tmp_path / "trajectory.npz", **traj)
    c, v, t = load_results(tmp_path)
    assert c["funnels"][0]["intervals"]["gamma_0"][1] == math.inf
    assert v == json.loads(json.dumps(verdict))
    assert set(t) == set(traj)
    for k in traj:
        np.testing.assert_array_equal(np.asarray(t[k]), traj[k])
    if not compressed:
        assert isinstance(t["x"], np.memmap)
    assert build_report(c, v, t) == build_report(check, verdict, traj)


def test_load_results_optional_files(tmp_path):
    with pytest.raises(StlagcError, match="check.json"):
        load_results(tmp_path)
    (tmp_path / "check.json").write_text(json.dumps(example1_check()))
    c, v, t = load_results(tmp_path)
    assert c["scenario"]["name"] == "example1" and v is None and t is None


@pytest.mark.slow
def test_hundred_thousand_agents_build_fast_and_small():
    res = rooms_result(100_000, 60, diag_per_agent=False)
    t0 = time.perf_counter()
    html = build_report(*res)
    dt = time.perf_counter() - t0
    assert dt < 30, dt
    assert len(html) < 40e6
    # above TABLE_ROWS_MAX agents the tables list a selection, and say so (tests/test_report_scale.py)
    assert tables(html)["table-agents-data"]["rows"] == TABLE_ROWS_MAX
    assert f"lists {TABLE_ROWS_MAX:,} of 100,000 agents" in html


# ----------------------------------------------------------------------------- browser
def page_facts(drv) -> dict:
    return drv.execute_script("""
        var f = {};
        f.ready = window.stlagcReport.ready;
        f.sections = Array.from(document.querySelectorAll('main > section')).map(s => s.id);
        f.plots = Array.from(document.querySelectorAll('figure.plot svg')).filter(s => s.getBoundingClientRect().width > 100).length;
        f.graphs = Array.from(document.querySelectorAll('figure.graph svg')).filter(s => s.getBoundingClientRect().width > 100).length;
        f.tables = {};
        document.querySelectorAll('div.jstable').forEach(t => f.tables[t.id] = t.querySelectorAll('tbody tr').length);
        f.conditions = document.querySelectorAll('#conditions-table tbody tr').length;
        f.overflowX = document.documentElement.scrollWidth > window.innerWidth + 1;
        return f;""")  # noqa: E501 (browser JavaScript: wrapping its lines would change the script's text)


@pytest.mark.browser
def test_browser_robots_report_renders_cleanly(browser, robots_html, tmp_path):
    path = tmp_path / "robots.html"
    write_report(path, robots_html)
    severe, requests = open_report(browser, path)
    assert severe == [], severe
    assert requests == [], requests
    f = page_facts(browser)
    assert f["ready"] and f["sections"] == list(SECTIONS)
    assert f["graphs"] == 4
    assert f["plots"] == 1 + 5 * 3                            # plane + (region, state, input) x 5 agents
    assert f["tables"]["table-agents"] == 5 and f["tables"]["table-funnels"] == 5
    assert f["conditions"] == 8 and not f["overflowX"]
    full_screenshot(browser, ARTIFACTS / "report_robots.png")


@pytest.mark.browser
def test_browser_agents_table_sorts_filters_and_pages(browser, rooms_html, tmp_path):
    from selenium.webdriver.common.by import By

    path = tmp_path / "rooms.html"
    write_report(path, rooms_html)
    severe, requests = open_report(browser, path)
    assert severe == [] and requests == []
    root = browser.find_element(By.ID, "table-agents")
    first = lambda: root.find_element(By.CSS_SELECTOR, "tbody tr td").text  # noqa: E731
    assert first() == "17"                                    # worst robustness first
    assert root.get_attribute("data-rows-matching") == "1000"
    root.find_element(By.CSS_SELECTOR, 'input[data-toggle="0"]').click()   # only violated tasks
    assert root.get_attribute("data-rows-matching") == "1"
    root.find_element(By.CSS_SELECTOR, 'input[data-toggle="0"]').click()
    box = root.find_element(By.CSS_SELECTOR, "input.tbl-filter")
    box.send_keys("robustness<0.15 cluster=1")
    time.sleep(0.4)
    n = int(root.get_attribute("data-rows-matching"))
    assert 0 < n < 1000
    box.clear()
    box.send_keys("T[999]")
    time.sleep(0.4)
    assert int(root.get_attribute("data-rows-matching")) >= 1
    box.clear()
    box.send_keys(" ")
    time.sleep(0.4)
    root.find_element(By.CSS_SELECTOR, 'th button[data-key="id"]').click()
    assert first() == "1"
    root.find_element(By.CSS_SELECTOR, 'th button[data-key="id"]').click()
    assert first() == "1000"
    root.find_element(By.CSS_SELECTOR, 'button[data-go="next"]').click()
    assert first() == "975" and "page 2 of 40" in root.text
    f = page_facts(browser)
    cards = len(re.findall(r'<article class="agent-card"', rooms_html))
    assert f["graphs"] == 4 and f["plots"] == cards * 3 and cards > 4   # worst by robustness and by margin
    # an unknown filter column is said, not silently 0 rows; a valid token beside it still filters
    box.clear()
    box.send_keys("robustnes<0.15 cluster=1")
    time.sleep(0.4)
    problem = root.find_element(By.CSS_SELECTOR, ".tbl-problem")
    assert root.get_attribute("data-filter-problems") == "1"
    assert "unknown column" in problem.text and "robustnes" in problem.text and "robustness" in problem.text
    assert root.get_attribute("data-rows-matching") == "500"
    box.clear()
    box.send_keys("robustness<abc")
    time.sleep(0.4)
    assert "not a number" in problem.text and root.get_attribute("data-rows-matching") == "1000"
    box.clear()
    box.send_keys(" ")
    time.sleep(0.4)
    assert problem.text == "" and root.get_attribute("data-filter-problems") == "0"
    # every agent id in the table is a link: to its plots, or to how to plot it
    links = root.find_elements(By.CSS_SELECTOR, "tbody tr td:first-child a")
    assert len(links) == int(root.get_attribute("data-rows-shown"))
    hrefs = {a.get_attribute("href").rsplit("#", 1)[1] for a in links}
    assert "plot-other" in hrefs
    assert browser.execute_script("return window.stlagcReport.firstRenderMs") < 2000
    browser.execute_script("window.scrollTo(0, 0)")
    full_screenshot(browser, ARTIFACTS / "report_rooms.png")


@pytest.mark.browser
def test_browser_check_only_report(browser, tmp_path):
    path = tmp_path / "example1.html"
    write_report(path, build_report(example1_check(), None, None))
    severe, requests = open_report(browser, path)
    assert severe == [] and requests == []
    f = page_facts(browser)
    assert f["plots"] == 3 and f["graphs"] == 4 and f["tables"]["table-funnels"] == 3
    full_screenshot(browser, ARTIFACTS / "report_example1.png")


@pytest.mark.browser
@pytest.mark.slow
def test_browser_hundred_thousand_agents(browser, tmp_path):
    path = tmp_path / "big.html"
    write_report(path, build_report(*rooms_result(100_000, 60, diag_per_agent=False)))
    severe, requests = open_report(browser, path)
    assert severe == [] and requests == []
    assert browser.execute_script("return window.stlagcReport.tables['table-agents'].n") == TABLE_ROWS_MAX
    assert browser.execute_script("return window.stlagcReport.firstRenderMs") < 15000
    full_screenshot(browser, ARTIFACTS / "report_100k_top.png", max_height=3000)


def test_many_clusters_and_planar_agents_stay_readable():
    from stlagc_cli.report.graphs_view import FULL_MAX
    from stlagc_cli.report.plots import PLANE_MAX

    from tests.helpers.report import swarm_result

    check, verdict, traj = swarm_result(2000, 100)
    html = build_report(check, verdict, traj, focus=[1234])
    assert "thm:main_dag" in html and "<strong>weak</strong>" in html
    cluster = re.search(r'<figure class="graph" id="graph-cluster">(.*?)</figure>', html, re.S).group(1)
    nodes = re.findall(r'data-node="(\d+)"', cluster)
    assert 1 <= len(nodes) <= FULL_MAX and str((1234 - 1) // 5) in nodes
    assert "400 clusters" in html
    plane = re.search(r'data-plot="plane">(.*?)</figure>', html, re.S).group(1)
    shown = set(re.findall(r">agent (\d+)<", plane))
    assert "1234" in shown and len(shown) <= PLANE_MAX
    assert len(html) < 3e6
    for s in SVG.findall(html):
        ET.fromstring(s)


# ----------------------------------------------------------------------------- plane time slider
def _plane_slider(html: str) -> tuple[str, dict]:
    fig = re.search(r'data-plot="plane">(.*?)</figure>', html, re.S).group(1)
    src = re.search(r'<script type="application/json" class="plane-time-data" id="(plane-time-data-[^"]+)">'
                    r'(.*?)</script>', fig, re.S)
    return fig, json.loads(src.group(2))


def test_plane_time_slider_embeds_each_agents_pixels_and_headings(robots_html, robots):
    from stlagc_cli.report.plots import SLIDER_TIMES_MAX

    fig, data = _plane_slider(robots_html)
    uid = data["svg"]
    slider = re.search(rf'<input type="range" id="plane-time-{uid}"[^>]*max="(\d+)"', fig)
    assert slider and int(slider.group(1)) == len(data["t"]) - 1
    assert f'id="plane-time-readout-{uid}"' in fig and "t = " in fig
    t = np.asarray(robots[2]["t"], float)
    assert 2 <= len(data["t"]) <= min(len(t), SLIDER_TIMES_MAX)
    assert data["t"][0] == pytest.approx(t[0]) and data["t"][-1] == pytest.approx(t[-1], rel=1e-5)
    assert len(data["agents"]) == 5
    for a in data["agents"]:
        assert len(a["x"]) == len(a["y"]) == len(data["t"])
        marker = re.search(rf'id="plane-marker-{uid}-{a["id"]}"[^>]*cx="([^"]+)" cy="([^"]+)"', fig)
        assert (float(marker.group(1)), float(marker.group(2))) == (a["x"][0], a["y"][0])
        # the unicycles of robots.yaml have a heading state: a heading line per agent
        assert len(a["theta"]) == len(data["t"]) and f'id="plane-heading-{uid}-{a["id"]}"' in fig
        # the pixels are the plot's own transform: the last sample sits on the filled end marker
        # that Axes drew for this agent
        end = f'<circle cx="{a["x"][-1]:g}" cy="{a["y"][-1]:g}"'
        assert any(abs(float(cx) - a["x"][-1]) <= 0.06 and abs(float(cy) - a["y"][-1]) <= 0.06
                   for cx, cy in re.findall(r'<circle cx="([^"]+)" cy="([^"]+)" r="4.6"', fig)), end
    # moving agents: the slider's positions are not all the same
    assert any(len(set(a["x"])) > 1 for a in data["agents"])


@pytest.mark.browser
def test_browser_plane_time_slider_moves_the_markers(browser, robots_html, tmp_path):
    path = tmp_path / "robots.html"
    path.write_text(robots_html, encoding="utf-8")
    severe, requests = open_report(browser, path)
    assert severe == [] and requests == []
    _, data = _plane_slider(robots_html)
    uid, k = data["svg"], len(data["t"]) * 2 // 3
    a = data["agents"][0]
    assert (a["x"][k], a["y"][k]) != (a["x"][0], a["y"][0])
    got = browser.execute_script(f"""
        var s = document.getElementById('plane-time-{uid}');
        s.value = '{k}'; s.dispatchEvent(new Event('input'));
        var c = document.getElementById('plane-marker-{uid}-{a["id"]}');
        var h = document.getElementById('plane-heading-{uid}-{a["id"]}');
        return [+c.getAttribute('cx'), +c.getAttribute('cy'), +h.getAttribute('x2'), +h.getAttribute('y2'),
                document.getElementById('plane-time-readout-{uid}').textContent];""")
    assert got[:2] == [pytest.approx(a["x"][k]), pytest.approx(a["y"][k])]
    th = a["theta"][k]
    assert got[2:4] == [pytest.approx(a["x"][k] + data["heading_px"] * math.cos(th)),
                        pytest.approx(a["y"][k] - data["heading_px"] * math.sin(th))]
    assert got[4].startswith("t = ") and float(got[4][4:]) == pytest.approx(data["t"][k], rel=1e-3)
