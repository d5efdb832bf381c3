"""The Python API: the README's example runs as written; data scenarios; errors carry diagnostics."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

import stlagc_cli as stlagc
from stlagc_cli.diagnostics import StlagcError

ROOT = Path(__file__).resolve().parent.parent


def test_the_readme_example_runs(monkeypatch, capsys):
    pytest.importorskip("xarray")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Python API"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(ROOT)
    exec(compile(code, "README.md (Python API)", "exec"), {})  # the project's own documentation, not a spec
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "[[0, 1], [2]]"
    assert out[2] == "True 3 of 3 tasks satisfied"
    assert out[-1].startswith("phi_3 = always[0.0,10.0](")


def test_a_scenario_given_as_data_is_checked_like_a_file():
    data = yaml.safe_load((ROOT / "specs" / "example1.yaml").read_text(encoding="utf-8"))
    from_file = stlagc.load(ROOT / "specs" / "example1.yaml").check()
    from_data = stlagc.load(data, name="mine.yaml").check()
    assert from_data.ok and from_data.plan.file == "mine.yaml"
    for name in from_file.funnels.values:
        assert (from_file.funnels.values[name] == from_data.funnels.values[name]).all()


def test_errors_are_exceptions_with_the_cli_diagnostics():
    data = yaml.safe_load((ROOT / "specs" / "example1.yaml").read_text(encoding="utf-8"))
    data["agents"][0]["dynamics"]["model"] = "nope"
    with pytest.raises(StlagcError) as exc:
        stlagc.load(data, name="bad.yaml").check()
    (d,) = exc.value.diagnostics
    assert exc.value.codes == ["wrong-type"] and d.span.file == "bad.yaml" and d.span.line > 1


def test_overrides_and_one_check_for_many_runs():
    rooms = stlagc.load(ROOT / "specs" / "rooms.yaml", N=20)
    checked = rooms.check()
    assert checked.plan.layout.n_agents == 20
    a = rooms.simulate(checked=checked, horizon=5.0)
    b = rooms.simulate(checked=checked, horizon=5.0)
    assert (a.simulation.x == b.simulation.x).all()
