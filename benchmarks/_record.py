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
                 "numpy": "2.4.6", "scipy": "1.17.1", "platform": "Linux-..."},
     "command": "python benchmarks/bench_cvode.py --sizes 1000",
     "tables": {"<table name>": [{"<column>": value, ...}, ...]},   # the printed figures, row by row
     "notes": "free text: load average, what was idle"}

Numbers are JSON numbers; a non-finite value is the string ``"inf"``, ``"-inf"`` or ``"nan"``
(JSON has none).
"""

from __future__ import annotations

import json
import math
import os
import platform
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
                 argv: list[str] | None = None, directory: Path | None = None) -> Path:
    """Write one run's record and return its path (the module docstring says the format).

    Parameters
    ----------
    benchmark : the script's stem, e.g. ``"bench_cvode"``.
    tables : each printed table as a list of rows (column name -> value).
    notes : what the figures cannot say themselves (load, what else ran).
    argv : the command's arguments; default ``sys.argv``.
    directory : where records go; default ``benchmarks/records/<benchmark>``.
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
    out = (directory or RECORDS / benchmark)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{date.replace(':', '').replace('-', '')}-{commit[:7] or 'nogit'}.json"
    path.write_text(json.dumps(record, indent=1, allow_nan=False) + "\n")
    print(f"record: {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}", file=sys.stderr)
    return path
