"""The column schema (``stlagc_cli/outputs/columns.py``) is what the files hold.

- ``agents.parquet`` of real runs, ``check --table`` and ``runs.parquet`` / ``falsify.parquet``
  of a real (small) campaign have exactly the schema's columns, in its order, with its Arrow
  types; a column with no ``when`` is always there, one with a ``when`` only where it says;
- ``verdict.json``'s agent records carry every run column of the table, each encoded by the
  column's JSON rule, equal to the table's value;
- the one JSON number encoder's two rules; the condition status is an enum written as text;
- README's column tables are the ones the schema generates (``STLAGC_UPDATE_README=1``
  rewrites them, as ``tests/test_codes.py`` does for the codes table).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from stlagc_cli.json_numbers import NonFinite, json_number, json_numbers
from stlagc_cli.outputs.columns import (CHECK_COLUMNS, FUNNEL_PARAMETERS, RUN_COLUMNS, SAMPLE_COLUMNS, TABLES,
                                        Column, column, markdown_table, names, pick)

pq = pytest.importorskip("pyarrow.parquet")

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def _conforms(schema, columns: tuple[Column, ...], extra: tuple[str, ...] = ()) -> list[str]:
    """Assert the Arrow ``schema`` is ``columns`` (those with a ``when`` may be absent) in order,
    then the names ``extra``; returns the optional columns present."""
    got = list(schema.names)
    known = [n for n in got if n in names(columns)]
    assert got[:len(known)] == known, "the schema's columns come first"
    assert got[len(known):] == list(extra), got
    assert known == [c.name for c in columns if c.name in known], "in the schema's order"
    for c in columns:
        if not c.when:
            assert c.name in known, f"{c.name} is always written"
        if c.name in known:
            assert str(schema.field(c.name).type) == c.dtype, (c.name, schema.field(c.name).type, c.dtype)
    return [c.name for c in columns if c.when and c.name in known]


def _simulate(spec: Path, out: Path) -> None:
    from stlagc_cli.run import RunOptions, run

    result = run(spec, options=RunOptions(out=out))
    assert (out / "verdict.json").is_file(), result.message


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Results directories of example1 (no options), the saturated example (input limits)
    and a sampled scenario (a control period)."""
    out = {}
    for name, spec in (("example1", ROOT / "specs" / "example1.yaml"),
                       ("saturated", ROOT / "tests" / "data" / "saturated.yaml"),
                       ("sampled", ROOT / "tests" / "data" / "ledger_sampled.yaml")):
        out[name] = tmp_path_factory.mktemp(name)
        _simulate(spec, out[name])
    return out


def test_the_parameters_are_the_synthesis_ones():
    from stlagc_cli.analysis.synthesis import PARAMS

    assert FUNNEL_PARAMETERS == tuple(PARAMS)
    assert all(c.name not in names(CHECK_COLUMNS) for c in RUN_COLUMNS), "a name says one thing"
    assert len(set(names(CHECK_COLUMNS))) == len(CHECK_COLUMNS) and len(set(names(SAMPLE_COLUMNS))) == \
        len(SAMPLE_COLUMNS)


def test_the_schema_is_what_the_commit_before_it_wrote():
    """tests/data/columns_golden.json holds the Parquet schemas of files written before the schema
    existed (check --table, agents.parquet, runs.parquet, falsify.parquet of real runs and
    campaigns); the schema reproduces each, names, order and types. With the tests above (the
    files written now are the schema) a column renamed or retyped by mistake fails here."""
    golden = json.loads((ROOT / "tests" / "data" / "columns_golden.json").read_text())
    for what, cols in golden.items():
        table = (CHECK_COLUMNS if what.startswith("check") else CHECK_COLUMNS + RUN_COLUMNS
                 if what.startswith("agents") else SAMPLE_COLUMNS)
        present = {name for name, _ in cols}
        schema = [[c.name, c.dtype] for c in table if c.name in present]
        assert cols[:len(schema)] == schema, what
        assert all(c.name in present for c in table if not c.when), what
        dims = cols[len(schema):]  # a campaign's sampled dimensions
        assert all(t == "double" for _, t in dims) and (table is SAMPLE_COLUMNS or not dims), what


def test_agents_parquet_is_the_schema(runs):
    optional = {}
    for name, d in runs.items():
        schema = pq.read_schema(d / "agents.parquet")
        check_part = [n for n in schema.names if n in names(CHECK_COLUMNS)]
        assert schema.names[:len(check_part)] == check_part, "the check's columns, then the run's"
        got = _conforms(schema, CHECK_COLUMNS + RUN_COLUMNS)
        optional[name] = set(got)
    assert optional["example1"] == {"task_instance"}
    assert optional["saturated"] == {"task_instance", "saturated_fraction"}
    assert optional["sampled"] >= {"task_instance", "max_period"}


def test_check_table_is_the_schema(tmp_path):
    from stlagc_cli.run import write_check_table
    from stlagc_cli.pipeline import check

    for spec in (ROOT / "specs" / "robots.yaml", ROOT / "specs" / "testbed.yaml"):
        path = tmp_path / (spec.stem + ".parquet")
        write_check_table(check(spec), path)
        got = _conforms(pq.read_schema(path), CHECK_COLUMNS)
        assert ("max_period" in got) == (spec.stem == "testbed")


def test_verdict_records_are_the_table_by_the_json_rules(runs):
    for d in runs.values():
        verdict = json.loads((d / "verdict.json").read_text())
        table = pq.read_table(d / "agents.parquet").to_pydict()
        row = {int(i): k for k, i in enumerate(table["id"])}
        present = [c for c in RUN_COLUMNS if c.name in table]
        for rec in verdict["agents"]:
            k = row[rec["id"]]
            for c in present:
                v = table[c.name][k]
                want = c.to_json(math.nan if v is None else v)
                assert rec[c.name] == want, (c.name, rec[c.name], want)
            keys = [key for key in rec if key in names(RUN_COLUMNS)]
            assert keys == [c.name for c in present], "every run column, in the schema's order"


def test_a_campaign_writes_the_sample_columns(tmp_path):
    pytest.importorskip("distributed")
    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.engine import run_campaign

    ctx = prepare(ROOT / "tests" / "data" / "sweep_example1.yaml")
    run_campaign(ctx, tmp_path, workers=1)
    dims = tuple(d.name for d in ctx.design.dimensions)
    assert not _conforms(pq.read_schema(tmp_path / "runs.parquet"), SAMPLE_COLUMNS, dims)


def test_a_falsification_writes_the_sample_columns(tmp_path):
    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.engine import sample_schema, sequential, write_rows

    ctx = prepare(ROOT / "tests" / "data" / "sweep_example1.yaml")
    rows = sequential(ctx, range(2))
    write_rows(tmp_path / "rows.parquet", rows)
    dims = tuple(d.name for d in ctx.design.dimensions)
    assert not _conforms(pq.read_schema(tmp_path / "rows.parquet"), SAMPLE_COLUMNS, dims)
    assert list(rows[0]) == list(sample_schema(rows[0]).names), "a sample row is the schema's columns"
    with pytest.raises(KeyError, match="steps"):
        sample_schema({k: v for k, v in rows[0].items() if k != "steps"})


def test_a_reader_cannot_ask_for_a_column_nobody_writes():
    assert names(pick(RUN_COLUMNS, "robustness", "peak_input")) == ("robustness", "peak_input")
    with pytest.raises(KeyError):
        pick(CHECK_COLUMNS, "robustnes")
    assert column(CHECK_COLUMNS, "input_at_start").arrow_type() is not None


def test_a_column_outside_the_schema_is_refused():
    from stlagc_cli.outputs.check_columns import in_schema_order

    assert list(in_schema_order({"satisfied": 1, "robustness": 2}, RUN_COLUMNS)) == ["robustness", "satisfied"]
    with pytest.raises(KeyError, match="not in the schema"):
        in_schema_order({"robustness": 1, "novel": 2}, RUN_COLUMNS)


def test_one_json_number_encoder_two_rules():
    values = [1.5, math.inf, -math.inf, math.nan, np.float64(2.0), None]
    assert [json_number(v) for v in values] == [1.5, "inf", "-inf", None, 2.0, None]
    assert [json_number(v, NonFinite.NULL) for v in values] == [1.5, None, None, None, 2.0, None]
    assert type(json_number(np.float64(2.0))) is float
    assert json_numbers(np.array([0.0, math.inf, math.nan])) == [0.0, "inf", None]
    assert json_numbers(np.array([0.0, math.inf]), NonFinite.NULL) == [0.0, None]
    assert [json_number(v, NonFinite.TEXT) for v in values] == [1.5, "inf", "-inf", "nan", 2.0, None]
    assert column(RUN_COLUMNS, "left_funnel_at").to_json(math.nan) is None
    assert column(RUN_COLUMNS, "robustness").to_json(math.inf) == "inf"
    assert column(RUN_COLUMNS, "satisfied").to_json(np.bool_(True)) is True


def test_condition_status_is_an_enum_written_as_its_text():
    from stlagc_cli.analysis.conditions import Condition, ConditionStatus

    c = Condition("task-cycle", "assmp:task", "t", ConditionStatus.NOT_APPLICABLE, "d")
    assert json.dumps(c.to_json()) == ('{"code": "task-cycle", "label": "assmp:task", "title": "t", '
                                       '"status": "not-applicable", "details": "d"}')
    assert f"{c.status}" == "not-applicable"


def _begin(name: str) -> str:
    return f"<!-- columns:{name} (generated from stlagc_cli/outputs/columns.py) -->\n"


def _end(name: str) -> str:
    return f"<!-- /columns:{name} -->"


@pytest.mark.parametrize("name", sorted(TABLES))
def test_readme_column_tables_are_the_schema(name):
    text = README.read_text(encoding="utf-8")
    begin, end = _begin(name), _end(name)
    assert text.count(begin) == 1 and text.count(end) == 1, f"README.md lost the markers of its {name} table"
    head, rest = text.split(begin)
    table, tail = rest.split(end)
    want = markdown_table(TABLES[name])
    if os.environ.get("STLAGC_UPDATE_README", "") not in ("", "0"):
        README.write_text(head + begin + want + end + tail, encoding="utf-8")
        table = want
    assert table == want, f"README.md's {name} column table differs from the schema; " \
                          "rerun with STLAGC_UPDATE_README=1 to regenerate it"


def test_solver_stats_are_typed_and_read_as_the_document():
    import dataclasses

    from stlagc_cli.run import run
    from stlagc_cli.simulation.stats import SolverStats

    res = run(ROOT / "specs" / "example1.yaml")
    st = res.simulation.stats
    assert isinstance(st, SolverStats) and st.steps > 0 and st.sampled is None and st.linear_solver is None
    assert res.verdict["summary"]["solver"] == st.to_json() == dict(st)
    assert st["steps"] == st.steps and st.get("linear_solver") is None and "control" not in st
    assert list(st)[:3] == ["method", "rhs_evaluations", "jacobian_evaluations"] and list(st)[-1] == "on_funnel_exit"
    deployed = dataclasses.replace(st, deployed={"mode": "lockstep", "gone": []})
    assert list(deployed)[-1] == "deployed" and deployed["deployed"] == {"mode": "lockstep", "gone": []}


def test_the_page_scripts_column_names_are_the_schemas():
    """``report/table.js`` is embedded verbatim in every page (editing it changes the page's
    bytes), so the few column names it spells itself are checked here against the schema:
    a renamed column fails this test rather than silently unstyling the table."""
    import re

    script = (ROOT / "stlagc_cli" / "report" / "table.js").read_text()
    spelled = set(re.findall(r"this\.data\.([a-z_]+)", script))
    spelled |= set(re.findall(r'c\.key === "([a-z_]+)"', script))
    assert spelled >= {"id", "satisfied", "robustness", "funnel_margin"}, spelled
    known = set(names(CHECK_COLUMNS)) | set(names(RUN_COLUMNS))
    assert spelled <= known, spelled - known
