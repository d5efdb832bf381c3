"""The static checks CI runs through the test command: ruff and mypy, at the rule set and
strictness ``pyproject.toml`` states (``[tool.ruff]``, ``[tool.mypy]``).

- ruff: pycodestyle errors and warnings (E, W; lines up to 120 characters), pyflakes (F),
  bugbear (B) and pyupgrade (UP) on the package, the tests and the benchmarks; E741 is off
  (the paper's funnel decay is called ``l``), B905 (``zip(..., strict=)``) and B008
  (typer's ``Option(...)`` defaults, the library's idiom) too.
- mypy: the package with ``check_untyped_defs`` (every function body is checked, typed or
  not), ``no_implicit_optional``, ``strict_equality``, unused ignores reported.

Each runs as its own process on the checkout, as a developer would, and the test shows its
findings when it fails.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_ruff_finds_nothing():
    res = _run("ruff", "check", "--no-cache", "stlagc_cli", "tests", "benchmarks")
    assert res.returncode == 0, res.stdout + res.stderr


def test_mypy_finds_nothing(tmp_path):
    res = _run("mypy", "--cache-dir", str(tmp_path / "mypy-cache"))
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Success: no issues found" in res.stdout
