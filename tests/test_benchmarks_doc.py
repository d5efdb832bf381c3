"""BENCHMARKS.md is generated from the benchmark records (``benchmarks/tables.py``), every record
parses and says its commit, date, machine and command, and every performance figure the
README quotes is in the record (or the BENCHMARKS.md section) its reference names."""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "benchmarks"


def _module(name: str, as_name: str):
    """A benchmarks/ script as a module (benchmarks/ is a folder of scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(as_name, BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[as_name] = module
    spec.loader.exec_module(module)
    return module


record = _module("_record", "_record")  # the name tables.py imports it by
tables = _module("tables", "stlagc_benchmarks_tables")
RECORD_FILES = sorted(p.relative_to(record.RECORDS).as_posix() for p in record.RECORDS.glob("*/*.json"))


def test_benchmarks_md_is_the_generated_text():
    generated = tables.generate()
    current = (ROOT / "BENCHMARKS.md").read_text(encoding="utf-8")
    assert current == generated, "BENCHMARKS.md is not what the records give: python benchmarks/tables.py --write"


@pytest.mark.parametrize("name", RECORD_FILES)
def test_every_record_parses_and_says_where_it_comes_from(name):
    data = json.loads((record.RECORDS / name).read_text(encoding="utf-8"))
    assert record.record_problems(data) == []
    assert data["benchmark"] == name.split("/")[0]


@pytest.mark.parametrize("missing", ["commit", "date", "machine", "command"])
def test_a_record_without_commit_date_machine_or_command_is_refused(tmp_path, missing):
    good = json.loads((record.RECORDS / RECORD_FILES[0]).read_text(encoding="utf-8"))
    assert record.record_problems(good) == []
    bad = {k: v for k, v in good.items() if k != missing}
    assert record.record_problems(bad) == [f"no {missing!r}"]
    (tmp_path / "bench_x").mkdir()
    (tmp_path / "bench_x" / "r.json").write_text(json.dumps(bad))
    with pytest.raises(ValueError, match=f"bench_x/r.json: no '{missing}'"):
        record.load_records(tmp_path)


def test_a_record_that_does_not_parse_is_refused(tmp_path):
    (tmp_path / "bench_x").mkdir()
    (tmp_path / "bench_x" / "r.json").write_text('{"format": "stlagc-bench 1", ')
    with pytest.raises(ValueError, match="does not parse"):
        record.load_records(tmp_path)


def test_a_measured_run_needs_its_commit_and_a_valid_date():
    good = json.loads((record.RECORDS / RECORD_FILES[0]).read_text(encoding="utf-8"))
    run = {k: v for k, v in good.items() if k != "source"}
    assert any("commit" in p for p in record.record_problems(dict(run, commit=None)))
    assert any("date" in p for p in record.record_problems(dict(run, commit="abc1234", date="yesterday")))
    assert record.record_problems(dict(run, commit="abc1234", date="2026-12-25T06:01:02Z")) == []


def test_a_written_record_is_read_back_and_printed(tmp_path, monkeypatch):
    """write_record's file (as a script writes it) loads, and BENCHMARKS.md's runs block prints
    its table in the script's formats."""
    monkeypatch.setenv("STLAGC_BENCH_RECORDS", str(tmp_path))
    path = record.write_record("bench_x", {"sizes": [{"N": 1000, "wall s": 0.0691234, "ok": "y"},
                                                     {"N": 10000, "wall s": float("inf"), "ok": "n"}]},
                               argv=["benchmarks/bench_x.py", "--sizes", "1000"], formats={"sizes": {"wall s": ".3f"}},
                               notes="a trial")
    assert path.parent == tmp_path / "bench_x"
    [(name, data)] = record.load_records(tmp_path)
    assert data["command"] == "python benchmarks/bench_x.py --sizes 1000"
    assert data["tables"]["sizes"][1]["wall s"] == "inf"
    lines = tables.render_run(name, data)
    assert "| N | wall s | ok |" in lines and "| ---: | --- | --- |" in lines
    assert "| 1000 | 0.069 | y |" in lines and "| 10000 | inf | n |" in lines
    assert lines[-1] == "a trial"


def test_the_transcribed_tables_print_back_as_they_were_written():
    """Each history table in BENCHMARKS.md is its record printed: a figure changed in a record
    changes the document (the generated text is compared above)."""
    records = dict(record.load_records())
    name = "bench_check/20261213-history-s02t1.json"
    rows = records[name]["tables"]["table"]
    assert rows[0]["wall s"] == 0.069 and rows[2]["N (rooms)"] == 100000
    changed = [dict(rows[0], **{"wall s": 0.07})] + rows[1:]
    text = "\n".join(tables.render_table(changed, records[name]["layout"]["table"]))
    assert "| 1,000 | 0.070 | 69 |" in text


# --- the README's figures ---------------------------------------------------------------------

README = (ROOT / "README.md").read_text(encoding="utf-8")
# a quoted figure: a number (or a range a-b) and its unit, then the reference [^bench-...]
FIGURE = re.compile(r"(?P<low>\d[\d,]*(?:\.\d+)?)(?:-(?P<high>\d[\d,]*(?:\.\d+)?))?"
                    r"\s?(?P<unit>s|ms|min|MiB|GiB|MB|kB|x|×| %|%)?\*{0,2}\[\^(?P<ref>bench-[\w-]+)\]")
DEFINITION = re.compile(r"^\[\^(bench-[\w-]+)\]: (.+)$", re.M)
SECTION_REF = re.compile(r'BENCHMARKS\.md section "([^"]+)"')
UNIT_SCALE = {"GiB": (1 / 1024, 1.0), "min": (1 / 60, 1.0), "ms": (1000.0, 1.0)}  # record MiB / s


def _numbers(value) -> list[float]:
    if isinstance(value, bool) or value is None:
        return []
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, dict):
        return [n for v in value.values() for n in _numbers(v)]
    if isinstance(value, list):
        return [n for v in value for n in _numbers(v)]
    return [float(m.replace(",", "")) for m in re.findall(r"\d[\d,]*(?:\.\d+)?(?:e[-+]?\d+)?", str(value))]


def _holds(figure: str, unit: str | None, numbers: list[float]) -> bool:
    """Whether a number of the source, rounded as the README writes the figure, is the figure."""
    value = float(figure.replace(",", ""))
    decimals = len(figure.split(".")[1]) if "." in figure else 0
    half = 0.5 * 10 ** -decimals + 1e-9
    return any(abs(n * k - value) <= half for n in numbers for k in UNIT_SCALE.get(unit or "", (1.0,)))


def _references() -> dict[str, list[str]]:
    return {ref: re.findall(r"benchmarks/records/([\w./-]+\.json)", text) + SECTION_REF.findall(text)
            for ref, text in DEFINITION.findall(README)}


def _source_numbers(targets: list[str]) -> list[float]:
    records = dict(record.load_records())
    headings = {p.name: p.read_text(encoding="utf-8") for p in tables.SECTIONS.glob("*.md")}
    numbers: list[float] = []
    for target in targets:
        if target.endswith(".json"):
            numbers += _numbers(records[target]["tables"])
        else:  # a section's own text (figures its prose states, no table holds)
            [text] = [t for t in headings.values() if t.startswith(f"## {target}")]
            numbers += _numbers(re.sub(r"\{\{.*?\}\}", "", text))
    return numbers


def test_every_readme_reference_names_a_record_or_section_that_exists():
    refs = _references()
    assert refs, "the README's performance figures carry [^bench-...] references"
    records = dict(record.load_records())
    for ref, targets in refs.items():
        assert targets, f"[^{ref}] names no record and no section"
        for target in targets:
            if target.endswith(".json"):
                assert target in records, f"[^{ref}]: no record {target}"
        _source_numbers(targets)  # a named section that does not exist fails here
    used = set(re.findall(r"\[\^(bench-[\w-]+)\](?!:)", README))
    assert used == set(refs), f"references without a definition or unused: {used ^ set(refs)}"


def test_every_figure_the_readme_quotes_is_in_its_record():
    refs = _references()
    figures = list(FIGURE.finditer(README))
    assert len(figures) >= 30
    wrong = []
    for m in figures:
        numbers = _source_numbers(refs[m.group("ref")])
        for figure in filter(None, (m.group("low"), m.group("high"))):
            if not _holds(figure, m.group("unit"), numbers):
                wrong.append(f"{m.group(0)!r}: {figure} is not in {refs[m.group('ref')]}")
    assert not wrong, "\n".join(wrong)


def test_the_figure_check_can_fail():
    assert _holds("0.07", "s", [0.069]) and _holds("0.9", "GiB", [918.0]) and _holds("7.3", "min", [439.1])
    assert not _holds("0.08", "s", [0.069]) and not _holds("1.5", "GiB", [918.0])
    assert FIGURE.search("in 0.07 s[^bench-check]").group("low", "unit", "ref") == ("0.07", "s", "bench-check")
    assert FIGURE.search("at 1.67-1.72x[^bench-sweep]").group("low", "high") == ("1.67", "1.72")


@pytest.mark.parametrize("script", sorted(p.name for p in BENCH.glob("bench_*.py") if p.name != "bench_cvode.py"))
def test_every_benchmark_script_writes_a_record(script):
    """Each script ends by recording what it prints (bench_cvode.py: issue 26's, rewritten there)."""
    text = (BENCH / script).read_text(encoding="utf-8")
    assert re.search(rf'write_record\("{script.removesuffix(".py")}"', text), f"{script} writes no record"


def test_a_new_run_lands_under_its_section_and_a_new_benchmark_at_the_end(monkeypatch):
    """A measured record of bench_check is printed at the end of the `stlagc check` section;
    one of a benchmark no section names gets a closing section of its own."""
    records = record.load_records()
    run = {"format": record.FORMAT, "commit": "0123456789abcdef0123456789abcdef01234567", "dirty": False,
           "date": "2026-12-25T06:01:02Z", "machine": {"cpu": "Test CPU", "cores": 2}, "notes": "",
           "tables": {"sizes": [{"N": 1000, "wall s": 0.0612}]}, "layout": {"sizes": {"formats": {"wall s": ".3f"}}}}
    extra = [("bench_check/20261225T060102Z-0123456.json", dict(run, benchmark="bench_check",
                                                                 command="python benchmarks/bench_check.py")),
             ("bench_new/20261225T060102Z-0123456.json", dict(run, benchmark="bench_new",
                                                               command="python benchmarks/bench_new.py"))]
    monkeypatch.setattr(tables, "load_records", lambda: records + extra)
    text = tables.generate()
    check = text[text.index("## `stlagc check`"):text.index("## Start-up")]
    assert "**Run of 2026-12-25T06:01:02Z** (commit `0123456`; Test CPU, 2 cores" in check
    assert check.rstrip().endswith("| 1000 | 0.061 |")
    assert text.rstrip().endswith("| 1000 | 0.061 |")
    tail = text[text.index("## Recorded runs of `bench_new` (no section text yet)"):]
    assert "`python benchmarks/bench_new.py`" in tail
    assert text.count("**Run of 2026-12-25T06:01:02Z**") == 2
