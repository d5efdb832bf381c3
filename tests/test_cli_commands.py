"""The commands added for interop: --version, several files to check, export, schema."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from stlagc_cli import __version__
from stlagc_cli.cli import app
from stlagc_cli.language.schema import shipped_schema_text

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
GOLDEN = ROOT / "tests" / "golden"
runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(app, list(args))


def test_version():
    res = invoke("--version")
    assert res.exit_code == 0 and res.output.strip() == f"stlagc {__version__}"


def test_check_of_every_shipped_spec_is_one_line_each():
    specs = sorted(str(p) for p in SPECS.glob("*.yaml"))
    res = invoke("check", *specs)
    assert res.exit_code == 0, res.output
    lines = [l for l in res.output.splitlines() if l]
    assert len(lines) == len(specs) and all(l.startswith(s + ": ok: ") for l, s in zip(lines, specs))


def test_several_files_combine_their_exit_codes():
    good, bad = str(SPECS / "example1.yaml"), str(GOLDEN / "task_cycle.yaml")
    res = invoke("check", good, bad)
    assert res.exit_code == 1
    assert f"{good}: ok: " in res.output and f"{bad}: FAILED" in res.output and "[task-cycle]" in res.output
    res = invoke("check", good, str(ROOT / "no-such-file.yaml"), bad)
    assert res.exit_code == 2 and "[file-not-found]" in res.output


def test_several_files_as_json_are_keyed_by_file():
    good, bad = str(SPECS / "example1.yaml"), str(GOLDEN / "yaml_syntax.yaml")
    res = invoke("check", good, bad, "--json")
    doc = json.loads(res.stdout)
    assert res.exit_code == 1 and set(doc) == {good, bad}
    assert doc[good]["summary"]["ok"] and doc[bad]["diagnostics"][0]["code"] == "yaml-syntax"


def test_export_rtamt_and_json(tmp_path):
    res = invoke("export", str(SPECS / "robots.yaml"), "--to", "rtamt")
    assert res.exit_code == 0 and res.output.count("output float phi_") == 5
    out = tmp_path / "tasks.json"
    res = invoke("export", str(SPECS / "rooms.yaml"), "--to", "json", "-o", str(out), "--set", "N=10")
    doc = json.loads(out.read_text())
    assert res.exit_code == 0 and doc["parameters"]["N"] == 10 and sum(len(r["ids"]) for r in doc["rules"]) == 10


def test_export_to_an_unknown_format_is_a_usage_error():
    res = invoke("export", str(SPECS / "example1.yaml"), "--to", "breach")
    assert res.exit_code == 2 and "[bad-option]" in res.output


def test_schema_prints_the_shipped_schema(tmp_path):
    res = invoke("schema")
    assert res.exit_code == 0 and res.output == shipped_schema_text()
    invoke("schema", "-o", str(tmp_path / "s.json"))
    assert json.loads((tmp_path / "s.json").read_text())["title"] == "stlagc scenario"
