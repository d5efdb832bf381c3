"""A benchmark run kept as data: every benchmark script ends by writing one JSON record,
``benchmarks/records/<benchmark>/<UTC date>-<commit>.json``, and ``BENCHMARKS.md``'s tables
are generated from those records (``benchmarks/tables.py``), so a figure quoted anywhere
can be traced to the run, the commit and the machine that produced it.

A record (format ``stlagc-bench 1``)::

    {"format": "stlagc-bench 1",
     "benchmark": "bench_cvode",            # the script's stem
     "commit": "16021ab...", "dirty": false, # HEAD of the checkout that ran, and whether it had changes
     "date": "2026-12-25T06:01:02Z",         # UTC, when the record was written
     "machine": {"cpu": "...", "cores": 2, "memory_gib": 23.4, "python": "3.11.7",
                 "numpy": "2.4.6", "scipy": "1.17.1", "platform": "Linux-...", "load_average": [...]},
     "command": "python benchmarks/bench_cvode.py --sizes 1000",
     "tables": {"<table name>": [{"<column>": value, ...}, ...]},   # the printed figures, row by row
     "layout": {"<table name>": {"formats": {"<column>": ".3f"}}},  # optional: how BENCHMARKS.md prints them
     "notes": "free text: load average, what was idle"}

Numbers are JSON numbers; a non-finite value is the string ``"inf"``, ``"-inf"`` or ``"nan"``
(JSON has none). A cell may also be text (``"5/5"``, ``"yes"``) or null (printed empty).

``layout`` (optional, per table) says how ``benchmarks/tables.py`` prints a table:
``columns`` (their order; default the rows' keys in order), ``align`` (one markdown marker
per column, ``---`` or ``---:``; default right for numeric columns) and ``formats`` (a Python
format spec per column, applied to its numbers; default: integers as they are, other numbers
to 4 significant digits) and ``cell_formats`` (row index -> column -> spec, for a cell the
column's spec does not fit). A script passes ``formats`` equal to those it prints with.

A record transcribed from the hand-written history (``benchmarks/transcribe_history.py``)
has ``"source": "transcribed from BENCHMARKS.md at <commit>"`` (or ``from benchmarks/<file>.json``
for the output a script wrote before records existed); its ``date`` is the day the
text states (``2026-12-15``) or, where it states none, the range of days its machine was in
use (``2026-12-13..2026-12-15``); ``commit`` is the one the text names (several, comma
separated, when its rows name several) or null when it names none; ``machine`` is
``{"description": ..., "cores": 2}``, the text's words; ``dirty`` is null (not known); its
cells are the markdown's, a number wherever the column's format prints it back exactly.

``write_record`` writes into ``$STLAGC_BENCH_RECORDS/<benchmark>/`` when that variable is
set (a trial run that should not land in the repository), else into ``benchmarks/records``.
``load_records`` reads every record; ``record_problems`` says what a record lacks.
"""

from __future__ import annotations

import json
import math
import os
import platform
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
RECORDS = ROOT / "benchmarks" / "records"
FORMAT = "stlagc-bench 1"


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def machine() -> dict[str, Any]:
    """What ran the benchmark: CPU model, cores, memory, interpreter and numerics versions."""
    import numpy
    import scipy

    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                memory = round(int(line.split()[1]) / 2**20, 1)
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": memory, "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__, "platform": platform.platform(),
            "load_average": [round(v, 2) for v in os.getloadavg()]}


def _plain(value: Any) -> Any:
    """JSON for a figure: numpy scalars as Python numbers, non-finite floats as strings."""
    if hasattr(value, "item") and not isinstance(value, (list, tuple, dict)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def write_record(benchmark: str, tables: dict[str, list[dict[str, Any]]], *, notes: str = "",
                 argv: list[str] | None = None, directory: Path | None = None,
                 formats: dict[str, dict[str, str]] | None = None) -> Path:
    """Write one run's record and return its path (the module docstring says the format).

    Parameters
    ----------
    benchmark : the script's stem, e.g. ``"bench_cvode"``.
    tables : each printed table as a list of rows (column name -> value).
    notes : what the figures cannot say themselves (load, what else ran).
    argv : the command's arguments; default ``sys.argv``.
    directory : where records go; default ``$STLAGC_BENCH_RECORDS/<benchmark>`` when that is set,
        else ``benchmarks/records/<benchmark>``.
    formats : per table, a format spec per column (as the script prints it), kept as the
        record's ``layout`` for BENCHMARKS.md.
    """
    argv = sys.argv if argv is None else argv
    script = Path(argv[0])
    try:
        shown = str(script.resolve().relative_to(ROOT))
    except ValueError:
        shown = str(script)
    commit = _git("rev-parse", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    date = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    record = {"format": FORMAT, "benchmark": benchmark, "commit": commit, "dirty": dirty, "date": date,
              "machine": machine(), "command": shlex.join(["python", shown, *argv[1:]]),
              "tables": _plain(tables), "notes": notes}
    if formats:
        record["layout"] = {name: {"formats": spec} for name, spec in formats.items()}
    base = Path(os.environ["STLAGC_BENCH_RECORDS"]) if os.environ.get("STLAGC_BENCH_RECORDS") else RECORDS
    out = directory or base / benchmark
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{date.replace(':', '').replace('-', '')}-{commit[:7] or 'nogit'}.json"
    path.write_text(json.dumps(record, indent=1, allow_nan=False) + "\n")
    print(f"record: {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}", file=sys.stderr)
    return path


REQUIRED = ("format", "benchmark", "commit", "date", "machine", "command", "tables")
DATE = re.compile(r"\d{4}-\d{2}-\d{2}(T\d{2}:\d{2}:\d{2}Z)?(\.\.\d{4}-\d{2}-\d{2})?")
COMMIT = re.compile(r"[0-9a-f]{7,40}(, [0-9a-f]{7,40})*")


def record_problems(record: Any) -> list[str]:
    """What keeps a parsed record from being one (empty: it is one)."""
    if not isinstance(record, dict):
        return ["not a JSON object"]
    problems = [f"no {key!r}" for key in REQUIRED if key not in record]
    if problems:
        return problems
    if record["format"] != FORMAT:
        problems.append(f"format {record['format']!r}, not {FORMAT!r}")
    transcribed = str(record.get("source", "")).startswith("transcribed from ")
    commit = record["commit"]
    if not (commit is None and transcribed) and not (isinstance(commit, str) and COMMIT.fullmatch(commit)):
        problems.append(f"commit {commit!r} is not a git commit" + ("" if transcribed else " (a run needs one)"))
    if not isinstance(record["date"], str) or not DATE.fullmatch(record["date"]):
        problems.append(f"date {record['date']!r} is not YYYY-MM-DD[THH:MM:SSZ][..YYYY-MM-DD]")
    machine = record["machine"]
    if not isinstance(machine, dict) or not (machine.get("cpu") or machine.get("description")):
        problems.append("machine names no CPU (or description)")
    if not isinstance(record["command"], str) or not record["command"].strip():
        problems.append("no command")
    tables = record["tables"]
    if not isinstance(tables, dict) or not tables:
        problems.append("no tables")
    else:
        for name, rows in tables.items():
            if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
                problems.append(f"table {name!r} is not a non-empty list of rows")
    return problems


def load_records(directory: Path | None = None) -> list[tuple[str, dict[str, Any]]]:
    """Every record under ``directory`` (default ``benchmarks/records``) as (``<benchmark>/<file>``, record),
    sorted by name; a record that does not parse or lacks a field stops with the reason."""
    base = directory or RECORDS
    out = []
    for path in sorted(base.glob("*/*.json")):
        name = f"{path.parent.name}/{path.name}"
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ValueError(f"{name}: does not parse: {exc}") from exc
        problems = record_problems(record)
        if problems:
            raise ValueError(f"{name}: " + "; ".join(problems))
        out.append((name, record))
    return out
