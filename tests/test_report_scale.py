"""The report of a run too large for check.json to list its agents (issue 11, item 4).

Above ``CHECK_AGENTS_LISTED`` agents ``check.json`` ("stlagc check 2") has null ``agents``,
``funnels``, ``clusters`` and edge lists, and ``agents.parquet`` holds one row per agent.
These tests build that table form from a real small run's lists (:func:`to_table_form`, the
contract's columns) and check that the page is the list form's page, that capped tables list
the violated and plotted agents first, that the header counts come from the summaries, and
that a missing or broken ``agents.parquet`` is a located error.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.report import open_report
from stlagc_cli.limits import Limits
from stlagc_cli.outputs.store import write_table
from stlagc_cli.report import build_report, load_results, write_report
from stlagc_cli.report import report_data
from stlagc_cli.report.agents import PARAMS, as_float

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
JSON_SCRIPT = re.compile(r'<script type="application/json" id="([^"]+)">(.*?)</script>', re.S)


# ----------------------------------------------------------------------------- the converter
def _merged(agent: dict, funnel: dict | None) -> dict:
    return {**agent, **({k: v for k, v in funnel.items() if k != "id"} if funnel else {})}


def to_table_form(check: dict, verdict: dict | None, *, keep_edges: bool = False,
                  verdict_listed: int | None = None) -> tuple[dict, dict | None, dict[str, object]]:
    """``(check, verdict, columns)`` of the table form of a listed run: check.json as
    "stlagc check 2" writes it above its listing limit, verdict.json listing at most
    ``verdict_listed`` agents, and the columns of ``agents.parquet`` (the contract's names)."""
    agents, funnels = check["agents"], {f["id"]: f for f in check.get("funnels") or []}
    ventries = {e["id"]: e for e in (verdict or {}).get("agents") or []}
    n = len(agents)
    rule_of = {}
    tasks = []
    for k, t in enumerate(check.get("tasks") or []):
        members = [a for a in agents if a.get("task") == t["text"] and t["ids"][0] <= a["id"] <= t["ids"][1]]
        for a in members:
            rule_of[a["id"]] = k
        tasks.append({**t, "index": k, "first_agent": _merged(members[0], funnels.get(members[0]["id"])),
                      "last_agent": _merged(members[-1], funnels.get(members[-1]["id"])),
                      "funnels": {"active": sum(a["id"] in funnels for a in members),
                                  "relaxed": sum(bool((funnels.get(a["id"]) or {}).get("relaxed")) for a in members)}})
    cols: dict[str, object] = {
        "id": np.array([a["id"] for a in agents], np.int64),
        "family": [a["family"] for a in agents],
        "task_rule": np.array([rule_of.get(a["id"], -1) for a in agents], np.int32),
        "task": [a.get("task") or "" for a in agents],
        "cluster": np.array([a["cluster"] for a in agents], np.int32),
        "slice_start": np.array([a["slice"][0] for a in agents], np.int64),
        "slice_stop": np.array([a["slice"][1] for a in agents], np.int64),
    }
    fs = [funnels.get(a["id"]) or {} for a in agents]
    for key in ("rho0", "rho0_exact", "rho_opt"):
        cols[key] = np.array([as_float(f.get(key)) for f in fs])
    u0 = [a.get("input_at_start") or [] for a in agents]
    cols["input_at_start_norm"] = np.array([float(np.linalg.norm(np.asarray(u, float))) for u in u0])
    cols["input_at_start"] = [[as_float(v) for v in u] for u in u0]
    cols["relaxed"] = np.array([bool(f.get("relaxed")) for f in fs])
    cols["active"] = np.array([a["id"] in funnels for a in agents])
    for p in PARAMS:
        ivs = [(f.get("intervals") or {}).get(p) or [None, None, False, False] for f in fs]
        cols[p] = np.array([as_float(f.get(p)) for f in fs])
        cols[p + "_lo"] = np.array([as_float(iv[0]) for iv in ivs])
        cols[p + "_hi"] = np.array([as_float(iv[1]) for iv in ivs])
        cols[p + "_lo_closed"] = np.array([bool(iv[2]) for iv in ivs])
        cols[p + "_hi_closed"] = np.array([bool(iv[3]) for iv in ivs])
    if verdict is not None:
        vs = [ventries.get(a["id"]) or {} for a in agents]
        for key in ("robustness", "robustness_at", "funnel_margin", "left_funnel_at", "peak_input"):
            cols[key] = np.array([as_float(v.get(key)) for v in vs])
        cols["satisfied"] = np.array([bool(v.get("satisfied")) for v in vs])
    clusters = check.get("clusters") or []
    sizes = [len(c) for c in clusters]
    graphs = check["graphs"]
    table_check = dict(
        check, format="stlagc check 2", agents=None, funnels=None, clusters=None, tasks=tasks,
        graphs=graphs if keep_edges else {k: None for k in graphs},
        graph_sizes={k: len(v) for k, v in graphs.items()},
        cluster_sizes={"count": len(sizes), "min": min(sizes, default=0), "max": max(sizes, default=0)},
        summary=dict(check["summary"], agents=n, agents_listed=0, agents_table="agents.parquet"))
    table_verdict = verdict
    if verdict is not None and verdict_listed is not None and n > verdict_listed:
        rob = cols["robustness"]
        keep = np.sort(np.argsort(np.where(np.isnan(rob), -np.inf, rob), kind="stable")[:verdict_listed])
        table_verdict = dict(verdict, agents=[verdict["agents"][i] for i in keep],
                             summary=dict(verdict["summary"], agents_listed=verdict_listed,
                                          agents_table="agents.parquet"))
    return table_check, table_verdict, cols


def write_table_form(src: Path, dst: Path, **kw) -> tuple[dict, dict | None, dict]:
    """Copy the results directory ``src`` to ``dst`` in the table form; its documents."""
    check = json.loads((src / "check.json").read_text())
    verdict = json.loads((src / "verdict.json").read_text())
    tcheck, tverdict, cols = to_table_form(check, verdict, **kw)
    dst.mkdir(parents=True)
    shutil.copytree(src / "trajectory.zarr", dst / "trajectory.zarr")
    (dst / "check.json").write_text(json.dumps(tcheck))
    (dst / "verdict.json").write_text(json.dumps(tverdict))
    write_table(dst / "agents.parquet", cols)
    return tcheck, tverdict, cols


# ----------------------------------------------------------------------------- fixtures
def _simulate(spec: str, out: Path, *sets: str) -> Path:
    args = [sys.executable, "-m", "stlagc_cli", "simulate", str(SPECS / spec), "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args, check=False, capture_output=True, cwd=ROOT, timeout=300)
    assert (out / "verdict.json").is_file(), f"simulate {spec} wrote no verdict"
    return out


@pytest.fixture(scope="module")
def rooms12(tmp_path_factory) -> Path:
    return _simulate("rooms.yaml", tmp_path_factory.mktemp("r12") / "run", "N=12")


@pytest.fixture(scope="module")
def rooms40(tmp_path_factory) -> Path:
    return _simulate("rooms.yaml", tmp_path_factory.mktemp("r40") / "run", "N=40")


@pytest.fixture(scope="module")
def robots(tmp_path_factory) -> Path:
    return _simulate("robots.yaml", tmp_path_factory.mktemp("robots") / "run")


def _without_instances(check: dict) -> dict:
    """The list form as the table form knows it: agents.parquet has the rule, not each instance."""
    return dict(check, agents=[{k: v for k, v in a.items() if k != "task_instance"} for a in check["agents"]])


def _cut(html: str, *ids: str) -> str:
    """The page without the sections ``ids`` and the plane figure (the intentional differences),
    SVG element ids renumbered (a graph drawn or not shifts the counter)."""
    for i in ids:
        html = re.sub(rf'<section id="{i}">.*?</section>', f"<{i}/>", html, flags=re.S)
    html = re.sub(r'<figure class="plot plane".*?</figure>', "<plane/>", html, flags=re.S)
    return re.sub(r'(["#-])s\d+\b', r"\1s#", html)


def tables(html: str) -> dict[str, dict]:
    out = {k: json.loads(v) for k, v in JSON_SCRIPT.findall(html)}
    for t in out.values():
        t["data"] = {k: (v if isinstance(v, list) else [v["dict"][i] for i in v["idx"]]) for k, v in t["data"].items()}
    return out


# ----------------------------------------------------------------------------- the same page
@pytest.mark.parametrize("run", ["rooms12", "robots"])
def test_table_form_with_edges_gives_the_list_forms_page(run, request, tmp_path):
    src = request.getfixturevalue(run)
    check, verdict, traj = load_results(src)
    listed = build_report(_without_instances(check), verdict, traj)
    write_table_form(src, tmp_path / "t", keep_edges=True)
    tcheck, tverdict, ttraj = load_results(tmp_path / "t")
    assert tcheck["agents"] is None and tcheck.agent_table is not None
    assert build_report(tcheck, tverdict, ttraj) == listed


@pytest.mark.parametrize("run", ["rooms12", "robots"])
def test_table_form_page_differs_only_where_edges_are_missing(run, request, tmp_path):
    src = request.getfixturevalue(run)
    check, verdict, traj = load_results(src)
    listed = build_report(_without_instances(check), verdict, traj)
    write_table_form(src, tmp_path / "t")
    table = build_report(*load_results(tmp_path / "t"))
    assert _cut(table, "graphs") == _cut(listed, "graphs")
    graphs = re.search(r'<section id="graphs">.*?</section>', table, re.S).group(0)
    n_task = len(check["graphs"]["task"])
    assert "the agent graphs are not drawn" in graphs and f"G<sup>t</sup> has {n_task:,} edges" in graphs
    assert 'id="graph-task"' not in graphs and 'id="graph-cluster"' in graphs  # the cluster graph is listed
    assert 'data-plot="plane"' in table if run == "robots" else True


def test_in_memory_columns_give_the_directory_page(rooms12, tmp_path):
    """The seam for `stlagc report SPEC.yaml`: build_report(check, ..., agent_table=columns)."""
    check, verdict, traj = load_results(rooms12)
    tcheck, tverdict, cols = to_table_form(check, verdict)
    write_table_form(rooms12, tmp_path / "t")
    from_dir = build_report(*load_results(tmp_path / "t"))
    assert build_report(tcheck, tverdict, traj, agent_table=cols) == from_dir
    with pytest.raises(ValueError, match="agent_table"):
        build_report(tcheck, tverdict, traj)


# ----------------------------------------------------------------------------- capped tables
def _violate(cols: dict, ids: list[int]) -> None:
    rows = np.flatnonzero(np.isin(cols["id"], ids))
    cols["robustness"][rows] = -0.5 - 0.01 * np.arange(len(rows))
    cols["satisfied"][rows] = False


def test_capped_tables_list_violated_and_focus_first(rooms40):
    check, verdict, traj = load_results(rooms40)
    tcheck, tverdict, cols = to_table_form(check, verdict, verdict_listed=10)
    _violate(cols, [7, 21, 33])
    html = build_report(tcheck, tverdict, traj, focus=[40], agent_table=cols, limits=Limits(table_rows_max=12))
    t = tables(html)
    listed = t["table-agents-data"]["data"]["id"]
    assert len(listed) == 12 == t["table-agents-data"]["rows"]
    assert {7, 21, 33, 40} <= set(listed)
    m = report_data.ReportData.build(tcheck, tverdict, traj, [40], cols, Limits(table_rows_max=12))
    assert set(m.focus) <= set(listed)  # every plotted agent is in the tables
    first = set(m.focus) | {7, 21, 33}
    left = 12 - len(first)
    assert left > 0
    rest = np.setdiff1d(cols["id"], list(first))
    rob = cols["robustness"][np.isin(cols["id"], rest)]
    by_rob = rest[np.argsort(rob, kind="stable")][:left - left // 4]
    assert set(by_rob.tolist()) <= set(listed)  # then the smallest robustness (and the smallest margins)
    assert "This table lists 12 of 40 agents" in html and "every agent is in <code>agents.parquet</code>" in html
    funnel_ids = t["table-funnels-data"]["data"]["id"]
    assert set(funnel_ids) <= set(listed) and {7, 21, 33, 40} <= set(funnel_ids)
    assert "3 tasks not satisfied" in html  # counted over all agents, not over the 10 verdict.json lists


def test_violated_beyond_the_cap_are_all_listed_and_counted(rooms40):
    check, verdict, traj = load_results(rooms40)
    tcheck, tverdict, cols = to_table_form(check, verdict, verdict_listed=5)
    bad = list(range(1, 31))
    _violate(cols, bad)
    tverdict = dict(tverdict, summary=dict(tverdict["summary"], satisfied=10, all_satisfied=False))
    html = build_report(tcheck, tverdict, traj, agent_table=cols, limits=Limits(table_rows_max=30))
    listed = tables(html)["table-agents-data"]["data"]["id"]
    assert set(bad) <= set(listed)
    card = re.search(r'<div class="card" id="card-verdict">.*?</div>', html, re.S).group(0)
    assert ">10 / 40<" in card
    system = re.search(r'<div class="card" id="card-system">.*?</div></div>', html, re.S).group(0)
    assert "40 agents" in system and "2 clusters" in system
    assert "30 tasks not satisfied" in html


def test_header_counts_come_from_the_summaries(rooms40, tmp_path):
    write_table_form(rooms40, tmp_path / "t", verdict_listed=3)
    check, verdict, traj = load_results(tmp_path / "t")
    html = build_report(check, verdict, traj)
    n_edges = {k: len(v) for k, v in json.loads((rooms40 / "check.json").read_text())["graphs"].items()}
    assert f'{n_edges["task"]:,} task, {n_edges["communication"]:,} communication' in html
    assert "40 agents" in re.search(r'id="card-system">.*?</div>', html, re.S).group(0)
    assert f'>{verdict["summary"]["satisfied"]} / {verdict["summary"]["total"]}<' in html
    assert tables(html)["table-agents-data"]["rows"] == 40  # under TABLE_ROWS_MAX: every agent


# ----------------------------------------------------------------------------- bad tables
def _report(directory: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stlagc_cli", "report", str(directory), "-o", str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


@pytest.mark.parametrize("damage", ["missing", "garbage", "no-column", "rows"])
def test_a_missing_or_broken_agents_table_is_a_located_error(rooms12, tmp_path, damage):
    d = tmp_path / "t"
    _check, _verdict, cols = write_table_form(rooms12, d)
    table = d / "agents.parquet"
    if damage == "missing":
        table.unlink()
    elif damage == "garbage":
        table.write_bytes(b"PAR1 not really parquet")
    elif damage == "no-column":
        write_table(table, {k: v for k, v in cols.items() if k != "rho_max_hi"})
    else:
        write_table(table, {k: v[:5] for k, v in cols.items()})
    r = _report(d, tmp_path / "x.html")
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert re.search(rf"^{re.escape(str(table))}(:\d+:\d+)?: error: .*\[bad-results-file\]$", r.stderr, re.M), r.stderr
    assert "hint: rewrite the directory" in r.stderr
    want = {"missing": "it is missing", "garbage": "cannot read agents.parquet",
            "no-column": "no column 'rho_max_hi'", "rows": "5 rows, check.json 12 agents"}[damage]
    assert want in r.stderr
    assert not (tmp_path / "x.html").exists()


def test_contracts_without_agent_records_get_a_note(rooms12, tmp_path):
    check, verdict, traj = load_results(rooms12)
    tcheck, tverdict, cols = to_table_form(check, verdict)
    tcheck["contracts"] = dict(tcheck["contracts"], agents=None)
    html = build_report(tcheck, tverdict, traj, agent_table=cols)
    assert 'id="contracts-unlisted"' in html and "12 agents" in html


# ----------------------------------------------------------------------------- browser
@pytest.mark.browser
def test_browser_table_form_page_loads_and_renders(browser, rooms40, tmp_path):
    check, verdict, traj = load_results(rooms40)
    tcheck, tverdict, cols = to_table_form(check, verdict, verdict_listed=10)
    _violate(cols, [5])
    path = tmp_path / "table.html"
    write_report(path, build_report(tcheck, tverdict, traj, agent_table=cols, limits=Limits(table_rows_max=15)))
    severe, requests = open_report(browser, path)
    assert severe == [] and requests == []
    assert browser.execute_script("return window.stlagcReport.tables['table-agents'].n") == 15
    rows = browser.execute_script("return document.querySelectorAll('#table-agents tbody tr').length")
    assert rows >= 10
    first = browser.execute_script("return document.querySelector('#table-agents tbody tr td').textContent")
    assert first.strip() == "5"  # sorted by robustness: the violated agent first


# ----------------------------------------------------------------------------- the columns
def test_the_report_reads_the_synthesis_parameters():
    """outputs/columns keeps its own copy of the parameter names, which report/agents reads (the report
    imports no analysis)."""
    from stlagc_cli.analysis.synthesis import PARAMS as SYNTHESIS_PARAMS

    assert PARAMS == tuple(SYNTHESIS_PARAMS)


def test_strings_encode_lists_arrow_and_nulls():
    import pyarrow as pa

    from stlagc_cli.report.agents import Strings

    s = Strings.encode(["b", None, "a", "b"])
    assert [s[k] for k in range(4)] == ["b", "", "a", "b"] and s.take(np.array([3, 2])) == ["b", "a"]
    d = Strings.from_arrow(pa.chunked_array([pa.array(["x", "y"]).dictionary_encode(),
                                             pa.array(["y", None, "z"]).dictionary_encode()]))
    assert d.take(np.arange(5)) == ["x", "y", "y", "", "z"]


def test_a_plotted_agent_the_store_did_not_keep_says_so(rooms12, tmp_path):
    """--save kept other agents: the card says so and how to keep it, instead of an empty plot."""
    check, verdict, traj = load_results(rooms12)
    kept = {k: v for k, v in traj.items()}
    kept["agent_ids"] = np.asarray(traj["agent_ids"])[np.asarray(traj["agent_ids"]) != 3]
    html = build_report(check, verdict, kept, focus=[3])
    card = re.search(r'<article class="agent-card" id="agent-3">.*?</article>', html, re.S).group(0)
    assert "Not in <code>trajectory.zarr</code>" in card and "--save all@auto+3" in card
    assert 'data-plot="state"' not in card
    other = re.search(r'<article class="agent-card" id="agent-1">.*?</article>', html, re.S).group(0)
    assert "Not in <code>trajectory.zarr</code>" not in other


# ----------------------------------------------------------------------------- the real writer, end to end
def test_real_run_beyond_the_listing_limit_reports_the_same_from_the_directory_and_the_scenario(tmp_path,
                                                                                                 monkeypatch):
    """stlagc simulate (the real writer) with a listing limit below the run's size writes
    check.json without per-agent lists; `report DIR` (which reads agents.parquet) and
    `report SPEC.yaml` (the in-memory columns) give the same page, every agent in its tables."""
    from typer.testing import CliRunner

    from stlagc_cli.cli import app
    from stlagc_cli.outputs import check_output

    monkeypatch.setattr(check_output, "CHECK_AGENTS_LISTED", 5)
    runner = CliRunner()
    out = tmp_path / "run"
    res = runner.invoke(app, ["simulate", str(SPECS / "rooms.yaml"), "--set", "N=12", "--out", str(out)])
    assert res.exit_code == 0, res.output
    check = json.loads((out / "check.json").read_text())
    assert check["agents"] is None and check["summary"]["agents_table"] == "agents.parquet"
    from_dir, from_spec = tmp_path / "dir.html", tmp_path / "spec.html"
    assert runner.invoke(app, ["report", str(out), "-o", str(from_dir)]).exit_code == 0
    res = runner.invoke(app, ["report", str(SPECS / "rooms.yaml"), "--set", "N=12", "-o", str(from_spec)])
    assert res.exit_code == 0, res.output
    page_dir, page_spec = from_dir.read_text(), from_spec.read_text()
    tables = dict(JSON_SCRIPT.findall(page_dir))
    assert tables == dict(JSON_SCRIPT.findall(page_spec))
    assert json.loads(tables["table-agents-data"])["rows"] == 12  # every agent, from agents.parquet
    assert json.loads(tables["table-funnels-data"])["rows"] == 12
