"""``stlagc check`` at scale (issue 11, item 3): check.json grouped by task rule, per-agent
lists only up to ``CHECK_AGENTS_LISTED``, every agent's values in a Parquet table
(``check --table``, a results directory's ``agents.parquet``).

The limit is monkeypatched to 5 on rooms N = 12 so that the tests cross it without
10^4 agents. The golden files ``tests/data/check_v1_*.json`` are the ``agents``,
``funnels``, ``graphs``, ``clusters`` and ``cluster_graph`` of check.json as the format
before ``stlagc check 2`` wrote them (regenerate with ``STLAGC_UPDATE_GOLDEN=1`` only when
the synthesis itself changes on purpose).
"""

from __future__ import annotations

import errno
import json
import math
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings, strategies as st
from typer.testing import CliRunner

from stlagc_cli import results
from stlagc_cli.analysis.synthesis import PARAMS
from stlagc_cli.cli import app
from stlagc_cli.outputs import check_output
from stlagc_cli.outputs import store as store_mod
from stlagc_cli.outputs.check_columns import check_columns
from stlagc_cli.outputs.check_output import (_flag, agent_records, empty_intervals, interval_is_empty,
                                             outside_intervals, text, to_json)
from stlagc_cli.pipeline import check
from stlagc_cli.unique import is_in, unique_rows, unique_values

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
DATA = ROOT / "tests" / "data"
runner = CliRunner()
SERIES = PARAMS + ("rho0", "rho0_exact", "rho_opt")


def _invoke(*args: str):
    res = runner.invoke(app, [str(a) for a in args])
    assert "Traceback" not in res.output, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    return res


def _table(path: Path) -> dict[str, np.ndarray]:
    t = pq.read_table(path)
    return {name: t.column(name).to_numpy(zero_copy_only=False) for name in t.column_names}


def _json_number(v) -> float:
    """A number as check.json writes it ("inf"/"-inf" strings, null for NaN) back to a float."""
    return math.nan if v is None else float(v)


@pytest.fixture
def small_limit(monkeypatch):
    monkeypatch.setattr(check_output, "CHECK_AGENTS_LISTED", 5)
    return 5


# ----------------------------------------------------------------------------- below the limit
@pytest.mark.parametrize("name", ["example1", "robots"])
def test_below_the_limit_the_per_agent_lists_are_unchanged(name):
    doc = to_json(check(SPECS / f"{name}.yaml"))
    golden = DATA / f"check_v1_{name}.json"
    keys = ("agents", "funnels", "graphs", "clusters", "cluster_graph")
    if os.environ.get("STLAGC_UPDATE_GOLDEN"):
        golden.write_text(json.dumps({k: doc[k] for k in keys}, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    expected = json.loads(golden.read_text(encoding="utf-8"))
    for k in keys:
        assert doc[k] == expected[k], k
    assert doc["format"] == "stlagc check 2"
    n = len(doc["agents"])
    assert doc["summary"]["agents_listed"] == n and doc["summary"]["agents_table"] is None
    assert doc["summary"]["agents_table_hint"] is None
    assert doc["contracts"]["agents"] is not None and len(doc["contracts"]["agents"]) == n
    json.dumps(doc, allow_nan=False)  # valid JSON, no NaN


def test_rule_examples_are_the_listed_records():
    result = check(SPECS / "robots.yaml")
    doc = to_json(result)
    by_id = {a["id"]: a for a in doc["agents"]}
    funnels = {f["id"]: f for f in doc["funnels"]}
    for rule in doc["tasks"]:
        for key, agent_id in (("first_agent", rule["ids"][0]), ("last_agent", rule["ids"][-1])):
            rec = rule[key]
            assert rec == {**by_id[agent_id], **funnels.get(agent_id, {}), "active": agent_id in funnels}


# ----------------------------------------------------------------------------- above the limit
def test_above_the_limit_lists_are_null_and_rule_summaries_equal_the_table(small_limit, tmp_path):
    path = tmp_path / "agents.parquet"
    res = _invoke("check", SPECS / "rooms.yaml", "--set", "N=12", "--json", "--table", path)
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["format"] == "stlagc check 2"
    assert doc["agents"] is None and doc["funnels"] is None and doc["clusters"] is None
    assert doc["graphs"] == {"task": None, "communication": None, "coupling": None}
    assert doc["contracts"]["agents"] is None
    # known answers for the ring of 12 rooms: one dependency and one link per room, two
    # couplings per room, the odd and the even rooms as clusters
    assert doc["graph_sizes"] == {"task": 12, "communication": 12, "coupling": 24}
    assert doc["cluster_sizes"] == {"count": 2, "min": 6, "max": 6}
    assert doc["cluster_graph"]["edges"] == [[0, 1], [1, 0]]  # 2 clusters <= 5: listed
    s = doc["summary"]
    assert s["agents"] == 12 and s["agents_listed"] == 0 and s["agents_table"] == str(path)
    assert s["agents_without_task"] == 0 and s["agents_table_hint"] is None
    assert [r["count"] for r in doc["tasks"]] == [1, 1, 8, 1, 1]
    assert [r["index"] for r in doc["tasks"]] == [0, 1, 2, 3, 4]

    table = _table(path)
    assert len(table["id"]) == 12 and "task_instance" not in table  # 12 > 5: no per-agent instance text
    for rule in doc["tasks"]:
        rows = table["task_rule"] == rule["index"]
        act = rows & table["active"]
        f = rule["funnels"]
        assert f["active"] == int(act.sum()) and f["relaxed"] == int((rows & table["relaxed"]).sum())
        for p in SERIES:
            assert f[p] == {"min": float(np.nanmin(table[p][act])), "max": float(np.nanmax(table[p][act]))}, p
        for p in PARAMS:
            lo, hi = table[p + "_lo"], table[p + "_hi"]
            both = table[p + "_lo_closed"] & table[p + "_hi_closed"]
            empty = (lo > hi) | ((lo == hi) & ~both)
            below = (table[p] < lo) | ((table[p] == lo) & ~table[p + "_lo_closed"])
            above = (table[p] > hi) | ((table[p] == hi) & ~table[p + "_hi_closed"])
            assert f["empty"][p] == int((act & empty).sum())
            assert f["outside"][p] == int((act & ~empty & (below | above) & ~table["relaxed"]).sum())
        norms = table["input_at_start_norm"][rows]
        assert rule["input_at_start"] == {"max_norm": float(norms.max()),
                                          "agent": int(table["id"][rows][norms.argmax()])}
        first, last = table["id"][rows][0], table["id"][rows][-1]
        assert rule["first_agent"]["id"] == first == rule["ids"][0]
        assert rule["last_agent"]["id"] == last == rule["ids"][1]
        row = int(np.flatnonzero(table["id"] == first)[0])
        assert rule["first_agent"]["rho_max"] == table["rho_max"][row]
        assert rule["first_agent"]["task_instance"]  # the examples keep the instantiated text
    # the rooms' own numbers: the middle rule's 8 agents all start at rho_opt and are relaxed
    middle = doc["tasks"][2]["funnels"]
    assert middle["relaxed"] == 8 and middle["rho_opt"]["min"] == middle["rho_opt"]["max"] == pytest.approx(1.95)
    json.dumps(doc, allow_nan=False)


def test_above_the_limit_without_a_table_says_how_to_get_one(small_limit):
    res = _invoke("check", SPECS / "rooms.yaml", "--set", "N=12", "--json")
    doc = json.loads(res.stdout)
    assert doc["summary"]["agents_table"] is None and "--table" in doc["summary"]["agents_table_hint"]
    res = _invoke("check", SPECS / "rooms.yaml", "--set", "N=20")
    assert "--table FILE.parquet has all" in res.output and "--json lists all" not in res.output
    assert "task rules (5):" in res.output and "room 3..18 (16 agents): rho_opt 1.95" in res.output


def test_above_the_limit_no_per_agent_instance_text_is_built(small_limit, monkeypatch):
    """The per-agent task instances are a Python loop over the agents: not above the limit;
    the rule examples instantiate only their own agent, with the same text."""
    import stlagc_cli.outputs.check_columns as columns_mod

    result = check(SPECS / "rooms.yaml", {"N": 12})
    every = {a["id"]: a["task_instance"] for a in agent_records(result)}
    assert every[3] == "F[0, 5] G[10, 20] abs(T[3] - T[5]) <= 2"
    assert every[10] == "F[0, 5] G[10, 20] abs(T[10] - T[12]) <= 2"

    def refuse(plan):
        raise AssertionError("task_instances called above the limit")

    monkeypatch.setattr(check_output, "task_instances", refuse)
    monkeypatch.setattr(columns_mod, "task_instances", refuse)
    doc = to_json(result)
    assert doc["agents"] is None
    for rule in doc["tasks"]:
        for key in ("first_agent", "last_agent"):
            assert rule[key]["task_instance"] == every[rule[key]["id"]]
    assert "task_instance" not in check_columns(result)


def test_vectorised_interval_flags_agree_with_the_per_agent_ones():
    source = (SPECS / "rooms.yaml").read_text(encoding="utf-8")
    assert "funnel: {relax_rho_max: 0.05}" in source
    strict = source.replace("funnel: {relax_rho_max: 0.05}", "funnel: {}")  # the paper's rule (6) as written
    for result in (check(SPECS / "rooms.yaml", {"N": 12}), check("rooms.yaml", {"N": 12}, text=strict),
                   check(SPECS / "robots.yaml")):
        f = result.funnels
        for p in PARAMS:
            empty, outside = empty_intervals(f, p), outside_intervals(f, p)
            for a in range(result.plan.layout.n_agents):
                assert empty[a] == interval_is_empty(f, p, a)
                assert outside[a] == (_flag(f, p, a) == " OUTSIDE")
    # known answer (DESIGN.md): without the relaxation rho_max's interval is empty for i = 3..N-2
    doc = to_json(check("rooms.yaml", {"N": 12}, text=strict))
    assert [r["funnels"]["empty"]["rho_max"] for r in doc["tasks"]] == [0, 0, 8, 0, 0]


# ----------------------------------------------------------------------------- check --table
@pytest.mark.parametrize("spec, sets", [("example1", []), ("rooms", ["--set", "N=1000"])])
def test_check_table_columns_equal_the_json_lists(spec, sets, tmp_path):
    path = tmp_path / "t.parquet"
    res = _invoke("check", SPECS / f"{spec}.yaml", *sets, "--json", "--table", path)
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["summary"]["agents_table"] == str(path)
    schema = pq.read_schema(path)
    types = {name: str(schema.field(name).type) for name in schema.names}
    assert types["id"] == "int64" and types["family"] == "string" and types["task_rule"] == "int32"
    assert types["cluster"] == "int32" and types["slice_start"] == "int64" and types["task"] == "string"
    assert types["input_at_start"] == "list<element: double>" and types["active"] == "bool"
    for p in PARAMS:
        assert types[p] == types[p + "_lo"] == types[p + "_hi"] == "double"
        assert types[p + "_lo_closed"] == types[p + "_hi_closed"] == "bool"
    for p in ("rho0", "rho0_exact", "rho_opt", "input_at_start_norm"):
        assert types[p] == "double"
    t = _table(path)
    agents = doc["agents"]
    assert len(t["id"]) == len(agents) == doc["summary"]["agents"]
    assert t["id"].tolist() == [a["id"] for a in agents]
    assert t["family"].tolist() == [a["family"] for a in agents]
    assert t["task"].tolist() == [a["task"] for a in agents]
    assert t["task_instance"].tolist() == [a["task_instance"] for a in agents]
    assert t["cluster"].tolist() == [a["cluster"] for a in agents]
    assert [[int(x), int(y)] for x, y in zip(t["slice_start"], t["slice_stop"])] == [a["slice"] for a in agents]
    assert [None if u is None else [_json_number(v) for v in u] for u in (a["input_at_start"] for a in agents)] \
        == [None if u is None else u.tolist() for u in t["input_at_start"]]
    rules = {r["text"]: r["index"] for r in doc["tasks"]}
    assert t["task_rule"].tolist() == [rules.get(a["task"], -1) for a in agents]
    funnels = {f["id"]: f for f in doc["funnels"]}
    assert t["active"].tolist() == [a["id"] in funnels for a in agents]
    for row, agent_id in enumerate(t["id"].tolist()):
        f = funnels.get(agent_id)
        if f is None:
            assert all(np.isnan(t[p][row]) for p in SERIES)
            continue
        assert bool(t["relaxed"][row]) == f["relaxed"]
        for p in SERIES:
            assert t[p][row] == _json_number(f[p]), (agent_id, p)
        for p in PARAMS:
            lo, hi, lo_closed, hi_closed = f["intervals"][p]
            assert (t[p + "_lo"][row], t[p + "_hi"][row]) == (_json_number(lo), _json_number(hi))
            assert (bool(t[p + "_lo_closed"][row]), bool(t[p + "_hi_closed"][row])) == (lo_closed, hi_closed)


def test_check_table_without_json_and_the_columns_function(tmp_path):
    path = tmp_path / "t.parquet"
    res = _invoke("check", SPECS / "robots.yaml", "--table", path)
    assert res.exit_code == 0 and f"agents table written to {path}" in res.output
    result = check(SPECS / "robots.yaml")
    cols = check_columns(result)
    t = _table(path)
    assert list(t) == list(cols)
    for name, v in cols.items():
        got = t[name]
        if isinstance(v, pa.Array):
            assert [list(x) for x in got] == v.to_pylist()
        elif v.dtype == object:
            assert got.tolist() == v.tolist()
        else:
            np.testing.assert_array_equal(got, v)
    assert t["task_instance"].tolist() == [a["task_instance"] for a in agent_records(result)]


@pytest.mark.parametrize("as_json", [False, True])
def test_check_table_unwritable_is_a_located_usage_error(tmp_path, as_json):
    bad = tmp_path / "no" / "such" / "dir" / "t.parquet"
    args = ["check", SPECS / "example1.yaml", "--table", bad] + (["--json"] if as_json else [])
    res = _invoke(*args)
    assert res.exit_code == 2, res.output
    if as_json:
        doc = json.loads(res.stdout)
        assert doc["summary"]["ok"] is False and doc["diagnostics"][0]["code"] == "file-unwritable"
    else:
        assert "error: cannot write" in res.output and "[file-unwritable]" in res.output and "hint:" in res.output
    assert not bad.parent.exists()
    res = _invoke("check", SPECS / "example1.yaml", "--table", tmp_path)  # a directory
    assert res.exit_code == 2 and "[file-unwritable]" in res.output
    res = _invoke("check", SPECS / "example1.yaml", SPECS / "robots.yaml", "--table", tmp_path / "x.parquet")
    assert res.exit_code == 2 and "[bad-option]" in res.output


def test_check_table_full_disk_is_exit_4(tmp_path, monkeypatch):
    def no_space(path, columns, writer=None):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store_mod, "write_table", no_space)
    path = tmp_path / "t.parquet"
    res = _invoke("check", SPECS / "example1.yaml", "--table", path)
    assert res.exit_code == 4 and "[disk-full]" in res.output and not path.exists()


# ----------------------------------------------------------------------------- results directory
def test_results_directory_table_has_check_and_verdict_columns(tmp_path):
    out = tmp_path / "run"
    res = _invoke("simulate", SPECS / "example1.yaml", "--out", out)
    assert res.exit_code == 0, res.output
    r = results.open(out)
    t = r.agents
    result = check(SPECS / "example1.yaml")
    assert list(t)[:len(check_columns(result))] == list(check_columns(result))
    assert {"robustness", "robustness_at", "funnel_margin", "satisfied", "left_funnel_at", "peak_input"} <= set(t)
    assert t["id"].tolist() == [a["id"] for a in r.verdict["agents"]]
    np.testing.assert_array_equal(t["robustness"], [a["robustness"] for a in r.verdict["agents"]])
    np.testing.assert_array_equal(t["peak_input"], [a["peak_input"] for a in r.verdict["agents"]])
    np.testing.assert_array_equal(t["rho_max"], [f["rho_max"] for f in r.check["funnels"]])
    assert r.check["format"] == "stlagc check 2" and r.check["summary"]["agents_table"] == "agents.parquet"


def test_results_directory_above_the_limit(small_limit, tmp_path):
    out = tmp_path / "run"
    res = _invoke("simulate", SPECS / "rooms.yaml", "--set", "N=12", "--out", out)
    assert res.exit_code == 0, res.output
    r = results.open(out)
    assert r.check["agents"] is None and r.check["summary"]["agents_table"] == "agents.parquet"
    assert r.check["summary"]["agents_listed"] == 0
    t = r.agents
    assert len(t["id"]) == 12 and t["satisfied"].all()
    mid = r.check["tasks"][2]["funnels"]["rho_max"]
    rows = (t["task_rule"] == 2) & t["active"]
    assert mid == {"min": float(t["rho_max"][rows].min()), "max": float(t["rho_max"][rows].max())}
    json.loads((out / "check.json").read_text(encoding="utf-8"))


def test_text_summary_has_one_line_per_task_rule():
    out = text(check(SPECS / "example1.yaml"))
    assert ("task rules (3):\n  line 33: pair 1 (1 agent): rho_opt 3\n  line 34: pair 2 (1 agent): rho_opt 5\n"
            "  line 44: loner 3 (1 agent): rho_opt 10\n") in out


# ----------------------------------------------------------------------------- unique by sorting
@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(-5, 5), st.integers(-3, 3)), max_size=40),
       st.lists(st.integers(-6, 6), max_size=10))
def test_sorting_unique_equals_numpy(pairs, probe):
    rows = np.array(pairs, np.int64).reshape(-1, 2)
    np.testing.assert_array_equal(unique_rows(rows), np.unique(rows, axis=0))
    assert unique_rows(rows).dtype == rows.dtype
    flat = rows.ravel()
    np.testing.assert_array_equal(unique_values(flat), np.unique(flat))
    probe = np.array(probe, np.int64)
    np.testing.assert_array_equal(is_in(probe, flat), np.isin(probe, flat))
