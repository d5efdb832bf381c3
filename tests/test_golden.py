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
3. compares the fully rendered output (message, source line, caret, hint, and the last
   line pointing at ``stlagc explain``) with ``tests/golden/<name>.out`` exactly.

Cases without a YAML file (``NO_SCENARIO``) check a path that does not exist, or a directory.

Every code registered in :mod:`stlagc_cli.codes` has a case here, except the codes the
registry documents as impossible to trigger from a scenario file (``Code.no_golden``;
``tests/test_codes.py`` triggers those), and every case uses registered codes only.

Regenerate the ``.out`` files after an intended change of wording with::

    STLAGC_UPDATE_GOLDEN=1 python -m pytest tests/test_golden.py

(the annotations in the ``.yaml`` files are never rewritten; review ``git diff tests/golden``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from stlagc_cli.codes import CODES
from stlagc_cli.diagnostics import Diagnostic, Severity, StlagcError, render_all
from stlagc_cli.outputs.check_output import error_sources
from stlagc_cli.pipeline import check

GOLDEN = Path(__file__).resolve().parent / "golden"
UPDATE = os.environ.get("STLAGC_UPDATE_GOLDEN", "") not in ("", "0")

_ANNOTATION = re.compile(r"#\s*([EWN]):(\d+)?\s*([a-z][a-z0-9-]*)")
_SET = re.compile(r"^#\s*SET:\s*(\S+?)=(\S+)\s*$")
_SEVERITY = {"E": Severity.ERROR, "W": Severity.WARNING, "N": Severity.NOTE}

#: Cases with no scenario file: name -> (path passed to check, expected (line, col, code, severity)).
NO_SCENARIO = {
    "file_not_found": ("does_not_exist.yaml", {(0, None, "file-not-found", Severity.ERROR)}),
    "file_is_directory": (".", {(0, None, "file-unreadable", Severity.ERROR)}),  # tests/golden itself
}

CASES = sorted(p.stem for p in GOLDEN.glob("*.yaml")) + sorted(NO_SCENARIO)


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
    if name in NO_SCENARIO:
        path, expected = NO_SCENARIO[name]
        assert not (GOLDEN / path).is_file()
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


#: Codes that another always brings along: an agent relaxed at rho(x0) = rho_opt starts at a
#: maximiser of rho, where the gradient vanishes (Assumption assmprho2 (ii) fails at x0).
IMPLIED = {"funnel-relaxed": {"flat-at-start"}}


def test_every_case_has_one_code() -> None:
    """One diagnostic code per file keeps a failing case easy to read (plus the codes it implies)."""
    for name in CASES:
        if name in NO_SCENARIO:
            continue
        expected, _ = _annotations((GOLDEN / f"{name}.yaml").read_text(encoding="utf-8"))
        codes = {code for _, _, code, _ in expected}
        codes -= {c for k in codes for c in IMPLIED.get(k, ())}
        assert len(codes) == 1, name


def _covered() -> dict[str, set[tuple[str, Severity]]]:
    """Case name -> the (code, severity) pairs its annotations expect."""
    out = {name: {(code, sev) for _, _, code, sev in exp} for name, (_, exp) in NO_SCENARIO.items()}
    for p in GOLDEN.glob("*.yaml"):
        out[p.stem] = {(code, sev) for _, _, code, sev in _annotations(p.read_text(encoding="utf-8"))[0]}
    return out


def test_every_registered_code_has_a_case() -> None:
    """A code the registry does not exempt (``Code.no_golden``) needs a scenario that triggers it."""
    covered = {code for pairs in _covered().values() for code, _ in pairs}
    required = {name for name, code in CODES.items() if code.no_golden is None}
    assert not required - covered, f"registered codes without a tests/golden case: {sorted(required - covered)}"


def test_exempt_codes_have_no_case() -> None:
    """An exemption that a golden case contradicts is stale: drop ``no_golden`` from the registry."""
    covered = {code for pairs in _covered().values() for code, _ in pairs}
    stale = sorted(name for name, code in CODES.items() if code.no_golden is not None and name in covered)
    assert not stale, f"codes marked no_golden in stlagc_cli/codes.py, yet triggered by a golden case: {stale}"


def test_cases_use_registered_codes_and_severities() -> None:
    """An annotation naming an unregistered code (or the wrong letter E/W/N) is a typo in the case."""
    bad = sorted(f"{name}: {sev.value} {code}" for name, pairs in _covered().items() for code, sev in pairs
                 if code not in CODES or CODES[code].severity != sev.value)
    assert not bad, f"annotations that disagree with stlagc_cli/codes.py: {bad}"
