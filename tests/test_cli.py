"""The command-line contract (DESIGN.md, "Command line"): output and exit codes.

Exit codes: 0 success, 1 the scenario has errors, 2 a usage error (missing file,
``--set`` of an unknown parameter, a malformed ``--set``, an unknown option). A user
mistake never prints a Python traceback. Most tests drive ``stlagc_cli.cli.app`` in
process with typer's ``CliRunner``; one runs ``python -m stlagc_cli`` for real.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlagc_cli.cli import app

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
GOLDEN = Path(__file__).resolve().parent / "golden"
EXAMPLE1 = str(SPECS / "example1.yaml")

runner = CliRunner()


def invoke(*args: str):
    result = runner.invoke(app, list(args))
    assert "Traceback" not in result.output, result.output
    assert not isinstance(result.exception, Exception) or isinstance(result.exception, SystemExit), \
        repr(result.exception)
    return result


# ----------------------------------------------------------------------------- check: shipped specs
SHIPPED = {
    # spec: (agents, clusters as printed, theorem label)
    "example1.yaml": (3, ["I_1 = {1, 2}", "I_2 = {3}"], "thm:main_dag"),
    "robots.yaml": (5, ["I_1 = {1, 2, 3}", "I_2 = {4, 5}"], "thm:main"),
    "unicycles.yaml": (4, ["I_1 = {1, 2, 3, 4}"], "thm:main_dag"),
    "testbed.yaml": (5, ["I_1 = {1, 2, 3}", "I_2 = {4, 5}"], "thm:main_dag"),
    "rooms.yaml": (1000, ["I_1 = {1, 3, ..., 999 (step 2); 500 agents}",
                          "I_2 = {2, 4, ..., 1000 (step 2); 500 agents}"], "thm:main"),
}


def test_every_shipped_spec_is_listed() -> None:
    assert sorted(p.name for p in SPECS.glob("*.yaml")) == sorted(SHIPPED)


@pytest.mark.parametrize("spec", sorted(SHIPPED))
def test_check_shipped_spec(spec: str) -> None:
    agents, clusters, theorem = SHIPPED[spec]
    res = invoke("check", str(SPECS / spec))
    assert res.exit_code == 0, res.output
    out = res.output
    assert re.search(rf"^scenario \S+: {agents} agents", out, re.M), out
    assert f"clusters ({len(clusters)}):" in out
    for c in clusters:
        assert c in out
    assert re.search(rf"^theorem: {re.escape(theorem)} - ", out, re.M), out
    assert re.search(r"^ok: 0 error\(s\)", out, re.M), out


JSON_KEYS = {"scenario", "parameters", "options", "agents", "graphs", "clusters", "cluster_graph", "theorem",
             "conditions", "funnels", "contracts", "tasks", "diagnostics", "report_focus", "timings", "summary"}


def test_check_json() -> None:
    res = invoke("check", EXAMPLE1, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert JSON_KEYS <= set(doc), sorted(JSON_KEYS - set(doc))
    assert doc["summary"] == {"agents": 3, "clusters": 2, "ok": True, "errors": 0,
                              "warnings": doc["summary"]["warnings"], "notes": 0, "agents_without_task": 0,
                              "agents_listed": 3, "agents_table": None, "agents_table_hint": None}
    assert doc["clusters"] == [[1, 2], [3]]
    assert doc["graphs"]["task"] == [[1, 2]]
    assert doc["theorem"]["label"] == "thm:main_dag" and doc["theorem"]["satisfaction"] == "weak"
    assert {"code", "label", "title", "status", "details"} <= set(doc["conditions"][0])
    for f in doc["funnels"]:
        assert {"id", "t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l", "rho0", "rho_opt", "intervals"} <= set(f)
    for d in doc["diagnostics"]:
        assert {"code", "severity", "message", "file", "line", "column", "hint"} <= set(d)


def test_check_set_overrides_a_parameter() -> None:
    res = invoke("check", EXAMPLE1, "--json", "--set", "k=0.002")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["parameters"]["k"] == 0.002


# ----------------------------------------------------------------------------- exit code 1
@pytest.mark.parametrize("case", ["fragment_disjunction", "task_cycle"])
def test_check_scenario_with_errors_exits_1(case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(GOLDEN)
    res = invoke("check", f"{case}.yaml")
    assert res.exit_code == 1, res.output
    assert f"{case}.yaml:" in res.output and "error:" in res.output
    assert "FAILED" in res.output


def test_check_json_with_errors_is_valid_json(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(GOLDEN)
    for case, stage in (("fragment_disjunction", "front end"), ("missing_link", "analysis")):
        res = invoke("check", f"{case}.yaml", "--json")
        assert res.exit_code == 1, (stage, res.output)
        doc = json.loads(res.stdout)
        assert doc["summary"]["ok"] is False and doc["summary"]["errors"] >= 1
        assert any(d["severity"] == "error" and d["file"] == f"{case}.yaml" for d in doc["diagnostics"])


def _golden_cases():
    for p in sorted(GOLDEN.glob("*.yaml")):
        text = p.read_text(encoding="utf-8")
        sets = re.findall(r"^#\s*SET:\s*(\S+=\S+)\s*$", text, re.M)
        errors = re.findall(r"#\s*E:\d*\s*([a-z][a-z0-9-]*)", text)
        yield pytest.param(p.name, sets, errors, id=p.stem)


@pytest.mark.parametrize("name, sets, errors", list(_golden_cases()))
def test_golden_cases_through_the_cli(name: str, sets: list[str], errors: list[str],
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Every golden scenario: diagnostics, no traceback, exit 0 / 1 / 2 as the contract says."""
    monkeypatch.chdir(GOLDEN)
    args = ["check", name] + [a for s in sets for a in ("--set", s)]
    res = invoke(*args)
    expected = 0 if not errors else 2 if set(errors) & {"unknown-parameter", "file-not-found"} else 1
    assert res.exit_code == expected, res.output
    for code in errors:
        assert f"[{code}]" in res.output
    assert str(GOLDEN) not in res.output


# ----------------------------------------------------------------------------- exit code 2
def test_missing_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    res = invoke("check", "nonexist.yaml")
    assert res.exit_code == 2, res.output
    first = res.output.splitlines()[0]
    assert first == "nonexist.yaml: error: no such file or directory  [file-not-found]", first
    assert ":0:0" not in res.output


def test_missing_file_json(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    res = invoke("check", "nonexist.yaml", "--json")
    assert res.exit_code == 2
    doc = json.loads(res.stdout)
    assert [d["code"] for d in doc["diagnostics"]] == ["file-not-found"]


def test_directory_instead_of_file(tmp_path: Path) -> None:
    res = invoke("check", str(tmp_path))
    assert res.exit_code == 2, res.output
    assert "[file-unreadable]" in res.output


def test_set_unknown_parameter() -> None:
    res = invoke("check", EXAMPLE1, "--set", "bogus=1")
    assert res.exit_code == 2, res.output
    assert "[unknown-parameter]" in res.output and "'bogus'" in res.output
    assert "parameters of this scenario: k" in res.output


@pytest.mark.parametrize("item", ["X", "k=abc", "=3"])
def test_set_malformed(item: str) -> None:
    res = invoke("check", EXAMPLE1, "--set", item)
    assert res.exit_code == 2, res.output
    assert "[bad-set]" in res.output
    assert "<unknown>" not in res.output and ":0:0" not in res.output


@pytest.mark.parametrize("args", [["check", EXAMPLE1, "--bogus"], ["check"], ["frobnicate", EXAMPLE1],
                                  ["simulate", EXAMPLE1]])
def test_bad_usage(args: list[str]) -> None:
    res = invoke(*args)
    assert res.exit_code == 2, res.output


@pytest.mark.parametrize("flag,value", [("--horizon", "-3"), ("--rtol", "0")])
def test_bad_simulation_option(tmp_path: Path, flag: str, value: str) -> None:
    res = invoke("simulate", EXAMPLE1, "--out", str(tmp_path / "out"), flag, value)
    assert res.exit_code == 2, res.output
    assert "[bad-option]" in res.output and flag in res.output and "Traceback" not in res.output


def test_unknown_solver(tmp_path: Path) -> None:
    res = invoke("simulate", EXAMPLE1, "--out", str(tmp_path / "out"), "--solver", "FOO")
    assert res.exit_code == 2, res.output
    assert "[bad-option]" in res.output and "--solver 'FOO'" in res.output


# ----------------------------------------------------------------------------- simulate
def test_simulate_example1(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = invoke("simulate", EXAMPLE1, "--out", str(out))
    assert res.exit_code == 0, res.output
    assert "3 of 3 tasks satisfied" in res.output
    verdict = json.loads((out / "verdict.json").read_text())
    assert verdict["summary"]["all_satisfied"] is True
    assert verdict["summary"]["total"] == 3
    from stlagc_cli import results

    traj = results.open(out).trajectory()
    assert traj is not None and traj["x"].shape[0] == len(traj["t"]) > 0


# ----------------------------------------------------------------------------- a real process
def test_python_dash_m() -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-m", "stlagc_cli", "check", "specs/example1.yaml", "--json"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["scenario"]["file"] == "specs/example1.yaml"
    assert doc["clusters"] == [[1, 2], [3]]
