"""Issue 23 changed how the outputs are built (one column schema, one JSON number encoder,
the typed verdict built in one place), not what they say. ``tests/data/outputs_before/`` holds
what commit 16021ab, the last before that work, wrote for ``stlagc simulate --out`` on
example1 and the robots: ``verdict.json``, ``check.json``, ``agents.parquet`` (its schema and
values as JSON) and the printed summary. Today's outputs must be the same document: the same
keys in the same order, the same strings, the same JSON types and the same numbers.

Not compared: wall times and phase timings (they are the machine's), the results directory's
path, and the solver's counters, since another CPU may take a step more (the number of
samples and the end time are compared). Numbers are compared to 1e-9 relative for the same
reason; on one machine they are bit for bit (the closing note of issue 23 says so).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from stlagc_cli.cli import app

ROOT = Path(__file__).resolve().parent.parent
BEFORE = ROOT / "tests" / "data" / "outputs_before"
TIMING = {"wall_time_s", "phases_s", "timings", "checked_in_s"}
COUNTERS = {"rhs_evaluations", "jacobian_evaluations", "lu_decompositions", "steps"}


def _same(before, now, where: str = "") -> None:
    if isinstance(before, dict):
        assert isinstance(now, dict), where
        assert list(before) == list(now), f"{where}: keys {list(before)} != {list(now)}"
        for key in before:
            if key in TIMING or (where.endswith(".solver") and key in COUNTERS):
                continue
            _same(before[key], now[key], f"{where}.{key}")
    elif isinstance(before, list):
        assert isinstance(now, list) and len(before) == len(now), f"{where}: {before!r} != {now!r}"
        for k, (b, n) in enumerate(zip(before, now)):
            _same(b, n, f"{where}[{k}]")
    elif isinstance(before, float) and not isinstance(before, bool):
        assert type(now) is float, f"{where}: {now!r} is not a float"
        if math.isnan(before):
            assert math.isnan(now), where
        else:
            assert now == pytest.approx(before, rel=1e-9, abs=1e-12), f"{where}: {now!r} != {before!r}"
    else:
        assert type(now) is type(before) and now == before, f"{where}: {now!r} != {before!r}"


def _parquet(path: Path) -> dict:
    table = pq.read_table(path)

    def plain(v):
        if isinstance(v, float) and not math.isfinite(v):
            return repr(v)
        return [plain(x) for x in v] if isinstance(v, list) else v

    return {"schema": [[f.name, str(f.type)] for f in table.schema],
            "columns": {k: plain(v) for k, v in table.to_pydict().items()}}


@pytest.mark.parametrize("spec", ["example1", "robots"])
def test_a_run_writes_what_the_commit_before_the_schema_wrote(spec: str, tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)  # the documents name the spec as given: specs/<name>.yaml
    out = tmp_path / spec
    result = CliRunner().invoke(app, ["simulate", f"specs/{spec}.yaml", "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("verdict", "check"):
        before = json.loads((BEFORE / f"{spec}.{name}.json").read_text())
        _same(before, json.loads((out / f"{name}.json").read_text()), name)
    _same(json.loads((BEFORE / f"{spec}.agents.json").read_text()), _parquet(out / "agents.parquet"), "agents")
    printed = [line for line in result.output.splitlines()
               if not line.startswith(("results written", "solver "))]
    assert printed == (BEFORE / f"{spec}.summary.txt").read_text().splitlines()
