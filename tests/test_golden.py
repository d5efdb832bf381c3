"""Data-driven diagnostic tests in the style of mypy's test-data files.

Every ``tests/golden/<name>.yaml`` is a small scenario with the diagnostics it must
produce written as comments next to the offending line::

    task: "G[0,10] (x[1] <= 1 or x[1] >= -1)"   # E: fragment-disjunction
    funnel: {r: 5}                              # E:17 override-out-of-interval
    task: "F[0,10] (abs(x[1]) <= 1)"            # W: funnel-relaxed

``# E:`` is an error, ``# W:`` a warning, ``# N:`` a note; an optional number after the
letter is the expected column (1-based, in the YAML file). Several annotations may share
a line. A header line ``# SET: NAME=VALUE`` (repeatable) passes ``--set NAME=VALUE``.

For each case the test

1. runs :func:`stlagc_cli.pipeline.check` (from inside ``tests/golden`` so file names are
   relative) and collects the diagnostics, whether they were raised as one
   :class:`~stlagc_cli.diagnostics.StlagcError` by a front-end stage or collected in the
   :class:`~stlagc_cli.pipeline.CheckResult` by an analysis stage;
2. asserts that the set of ``(line, column, code, severity)`` equals the annotations
   (the column only where the annotation gives one);
3. compares the fully rendered output (message, source line, caret, hint) with
   ``tests/golden/<name>.out`` exactly.

A case without a YAML file, ``file_not_found``, checks a path that does not exist.

Regenerate the ``.out`` files after an intended change of wording with::

    STLAGC_UPDATE_GOLDEN=1 python -m pytest tests/test_golden.py

(the annotations in the ``.yaml`` files are never rewritten; review ``git diff tests/golden``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from stlagc_cli.diagnostics import Diagnostic, Severity, StlagcError, render_all
from stlagc_cli.outputs.check_output import error_sources
from stlagc_cli.pipeline import check

GOLDEN = Path(__file__).resolve().parent / "golden"
UPDATE = os.environ.get("STLAGC_UPDATE_GOLDEN", "") not in ("", "0")

_ANNOTATION = re.compile(r"#\s*([EWN]):(\d+)?\s*([a-z][a-z0-9-]*)")
_SET = re.compile(r"^#\s*SET:\s*(\S+?)=(\S+)\s*$")
_SEVERITY = {"E": Severity.ERROR, "W": Severity.WARNING, "N": Severity.NOTE}

#: Cases with no scenario file: name -> (path passed to check, expected (line, col, code, severity)).
MISSING = {"file_not_found": ("does_not_exist.yaml", {(0, None, "file-not-found", Severity.ERROR)})}

CASES = sorted(p.stem for p in GOLDEN.glob("*.yaml")) + sorted(MISSING)


def _annotations(text: str) -> tuple[set[tuple], dict[str, float]]:
    expected: set[tuple] = set()
    sets: dict[str, float] = {}
    for n, line in enumerate(text.splitlines(), start=1):
        m = _SET.match(line.strip())
        if m:
            sets[m.group(1)] = float(m.group(2))
            continue
        for sev, col, code in _ANNOTATION.findall(line):
            expected.add((n, int(col) if col else None, code, _SEVERITY[sev]))
    return expected, sets


def _run(path: str, sets: dict[str, float]) -> tuple[tuple[Diagnostic, ...], str]:
    try:
        diagnostics = check(path, sets).diagnostics
    except StlagcError as exc:
        diagnostics = exc.diagnostics
    return diagnostics, render_all(diagnostics, error_sources(path)) + "\n"


def _actual(diagnostics, expected: set[tuple]) -> set[tuple]:
    """Diagnostics as (line, col, code, severity); col dropped where the annotation omits it."""
    no_column = {(line, code, sev) for line, col, code, sev in expected if col is None}
    out = set()
    for d in diagnostics:
        key = (d.span.line, d.code, d.severity)
        out.add((d.span.line, None if key in no_column else d.span.column, d.code, d.severity))
    return out


def _show(items: set[tuple]) -> list[str]:
    return sorted(f"{line}:{'' if col is None else col}: {sev.value} {code}" for line, col, code, sev in items)


@pytest.mark.parametrize("name", CASES)
def test_golden(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(GOLDEN)
    if name in MISSING:
        path, expected = MISSING[name]
        assert not (GOLDEN / path).exists()
        sets: dict[str, float] = {}
    else:
        path = f"{name}.yaml"
        expected, sets = _annotations((GOLDEN / path).read_text(encoding="utf-8"))
        assert expected, f"{path} has no '# E:' / '# W:' annotation"
    diagnostics, rendered = _run(path, sets)

    assert _show(_actual(diagnostics, expected)) == _show(expected), rendered

    assert str(GOLDEN) not in rendered and "Traceback" not in rendered
    out = GOLDEN / f"{name}.out"
    if UPDATE:
        out.write_text(rendered, encoding="utf-8")
    assert out.exists(), f"{out.name} missing; run with STLAGC_UPDATE_GOLDEN=1 to create it"
    assert rendered == out.read_text(encoding="utf-8"), f"rendered output differs from {out.name}"


def test_no_stale_golden_outputs() -> None:
    """Every .out belongs to a case (a renamed case must not leave its old output behind)."""
    stale = sorted(p.name for p in GOLDEN.glob("*.out") if p.stem not in CASES)
    assert not stale, f"stale golden outputs: {stale}"


def test_every_case_has_one_code() -> None:
    """One diagnostic code per file keeps a failing case easy to read."""
    for name in CASES:
        if name in MISSING:
            continue
        expected, _ = _annotations((GOLDEN / f"{name}.yaml").read_text(encoding="utf-8"))
        assert len({code for _, _, code, _ in expected}) == 1, name


REQUIRED_CODES = {
    "yaml-syntax", "unknown-key", "wrong-type", "unknown-state", "index-out-of-range", "stl-syntax",
    "fragment-disjunction", "fragment-until", "fragment-nesting", "fragment-negation", "fragment-implication",
    "bad-interval", "task-cycle", "missing-link", "coupling-in-cluster", "non-concave", "unsatisfiable",
    "empty-funnel-interval", "override-out-of-interval", "singular-input", "unknown-parameter", "file-not-found",
    "funnel-relaxed",
}


def test_required_codes_are_covered() -> None:
    covered = {code for _, (_, exp) in MISSING.items() for _, _, code, _ in exp}
    for p in GOLDEN.glob("*.yaml"):
        covered |= {code for _, _, code, _ in _annotations(p.read_text(encoding="utf-8"))[0]}
    assert REQUIRED_CODES <= covered, sorted(REQUIRED_CODES - covered)
