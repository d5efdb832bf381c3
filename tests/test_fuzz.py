"""A property-based fuzzer of the command line over mutants of the shipped specs.

The contract (issue 10, item 3): whatever a scenario file holds, ``stlagc check`` exits
0, 1 or 2, never 3 (an internal error); prints no traceback and no Python warning; and
returns in bounded time. Each example takes a shipped spec (the rooms at N = 12, so one
check is quick), applies one to three mutations at random paths - a value replaced by a
number (0, -1, 1e308, nan, inf, ...), another type, a formula string, an index selector;
a key deleted, misspelt or duplicated; a list item repeated - and runs the CLI in process.

``STLAGC_FUZZ_EXAMPLES=5000`` runs a longer campaign (random seeds); CI runs 150
derandomized examples.
"""

from __future__ import annotations

import copy
import math
import os
import time
import warnings
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from stlagc_cli.cli import app

SPECS = Path(__file__).resolve().parent.parent / "specs"
EXAMPLES = int(os.environ.get("STLAGC_FUZZ_EXAMPLES", "150"))


def _base(name: str) -> Any:
    data = yaml.safe_load((SPECS / name).read_text(encoding="utf-8"))
    if name == "rooms.yaml":
        data["parameters"]["N"] = 12  # the same structure, a quick check
    return data


BASES = {name: _base(name) for name in ("example1.yaml", "robots.yaml", "rooms.yaml")}

NUMBERS = st.sampled_from([0, -1, 1, 2, 0.5, 1e308, -1e308, 1e-308, math.nan, math.inf, -math.inf, 10 ** 30,
                           2 ** 63, 10 ** 400, 1e12, 3.5])
FORMULAS = st.sampled_from([
    "F[0,10] (x[1] >= 1)", "G[0,10] true", "F[0,10] (1 <= 2)", "G[0,1e400] (x[1] <= 1)", "F[5,1] (x[i] <= 0)",
    "G[0,10] (x[1] >= 1) or (x[1] <= 0)", "F[0,10] G[0,5] F[0,1] (x[1] <= 1)", "((((", "x[1] <= ", "", " ",
    "F[0,10] (norm(p[i] - p[i+1]) <= 1)", "F[0,10] (|T[i] - T[i+2]| <= 2)", "F[0,10] (x[1]*x[1] <= 4)",
    "F[0,10] (" + "-" * 150 + "x[1] <= 1)", "F[0,10] (log(x[1]) >= 0)", "F[0,10] (T[N+5] <= 1)",
    "F[0,10] (sqrt(-1) <= x[1])", "F[0,10] (1/0 <= x[1])", "G[0,10] (T[i] <= 1e308*10)", "F[0,10] (p <= 1)",
    "1..N", "3..2", "1..N by 0", "1..N by -1", "N-1", "i+1", "i*1e300", "0..0", "1, 2, N", "1..1e12", "..",
])
TEXT = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12)
SHAPES = st.sampled_from(["linear", "omni_robot", "thermal_room", "expression", "single_integrator", [[0], [0, 0]],
                          [[1, 2], [3, 4]], [[1]], [1, [2]], {"x": [1, 2, 3]}, {"p": 2, "theta": 1}, {"x": 0},
                          {"T": "x[1]"}, ["[1, 2]", 0], [[1, 2, 3]], {"f": {"x": "u"}, "g": [[1]]}])
VALUES = st.one_of(NUMBERS, FORMULAS, SHAPES, TEXT, st.booleans(), st.none(), st.just([]), st.just({}),
                   st.lists(NUMBERS, max_size=3), st.dictionaries(st.sampled_from(["x", "for", "T", "p"]), NUMBERS,
                                                                  max_size=2))


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out.extend(_paths(v, prefix + (k,)))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            out.extend(_paths(v, prefix + (k,)))
    return out


def _parent(data: Any, path: tuple) -> Any:
    for key in path[:-1]:
        data = data[key]
    return data


@st.composite
def mutants(draw) -> tuple[str, str]:
    """``(spec name, YAML text)`` of a mutated shipped spec."""
    name = draw(st.sampled_from(sorted(BASES)))
    data = yaml.safe_load(yaml.safe_dump(BASES[name]))  # a deep copy
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(data) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _parent(data, path), path[-1]
        action = draw(st.sampled_from(["replace", "replace", "replace", "delete", "rename", "repeat"]))
        if action == "replace":
            parent[key] = copy.deepcopy(draw(VALUES))  # never share (and so mutate) a sampled constant
        elif action == "delete":
            del parent[key]
        elif action == "rename" and isinstance(parent, dict):
            new = draw(st.sampled_from([str(key)[:-1], str(key) + "s", str(key).upper(), "x[1]", "for", "agents"]))
            parent[new or "k"] = parent.pop(key)
        elif action == "repeat" and isinstance(parent, list):
            parent.insert(key, copy.deepcopy(parent[key]))
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    if draw(st.booleans()) and draw(st.booleans()):  # raw text damage on top: a YAML-level mutant
        cut = draw(st.integers(0, len(text)))
        text = text[:cut] + draw(st.sampled_from(["\x00", "\t", "{", "]", "&a ", "*a", "!!int ", "? ", ": :", "'",
                                                  "\n  x: 1\n", "\x85"])) + text[cut:]
    return name, text


runner = CliRunner()


@settings(max_examples=EXAMPLES, deadline=None, derandomize="STLAGC_FUZZ_EXAMPLES" not in os.environ,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                 HealthCheck.data_too_large])
@given(mutant=mutants(), sets=st.sampled_from([[], ["--set", "N=0"], ["--set", "N=1e12"], ["--set", "k=nan"],
                                               ["--set", "N=3"], ["--set", "N=7.5"]]))
def test_every_mutant_keeps_the_contract(mutant: tuple[str, str], sets: list[str], tmp_path_factory) -> None:
    name, text = mutant
    path = tmp_path_factory.mktemp("fuzz") / name
    path.write_text(text, encoding="utf-8")
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = runner.invoke(app, ["check", str(path), *sets])
    seconds = time.perf_counter() - t0
    out = result.output
    assert result.exit_code in (0, 1, 2), f"exit {result.exit_code}\n{out}\n--- mutant ---\n{text}"
    assert "Traceback" not in out and "internal error" not in out, f"{out}\n--- mutant ---\n{text}"
    assert not caught, f"{[str(w.message) for w in caught]}\n--- mutant ---\n{text}"
    assert seconds < 20, f"{seconds:.1f} s\n--- mutant ---\n{text}"


# ------------------------------------------------------------------ sweep: and deployment:
#: example1 with both sections, and a parameter that shapes the team (``last``, the loner's id)
CAMPAIGN = yaml.safe_load(yaml.safe_dump(BASES["example1.yaml"]))
CAMPAIGN["parameters"]["last"] = 3
CAMPAIGN["agents"][1]["ids"] = "last"
CAMPAIGN["sweep"] = {
    "samples": 2, "seed": 1, "initial": [{"family": "pair", "for": 1, "x": {"offset": [-0.5, 0.5]}}],
    "plant": {"k": {"relative": 0.5}}, "disturbance": {"state": "x", "bound": 0.01, "hold": 1.0},
    "saturation": [-5, 5], "falsify": {"budget": 4}}
CAMPAIGN["deployment"] = {
    "initial": [{"family": "loner", "x": [22, 75]}], "parameters": {"k": 0.002},
    "disturbance": {"state": "x", "bound": 0.01, "seed": 3, "sample": 0}, "saturation": [-5, 5]}
CAMPAIGN_EXAMPLES = int(os.environ.get("STLAGC_FUZZ_CAMPAIGN_EXAMPLES", "60"))

DISTRIBUTIONS = st.sampled_from([
    {"uniform": [2, 1]}, {"uniform": [0, math.inf]}, {"uniform": [True, 2]}, {"normal": [0, -1]}, {"normal": [0, 0.1]},
    {"offset": [0.5, -0.5]}, {"offset": [-math.nan, 1]}, {"offset_normal": 0}, {"relative": 2}, {"relative": 0.1},
    {"unifrom": [0, 1]}, {"uniform": [0, 1], "relative": 0.1}, {"uniform": [0, 1, 2]}, {"uniform": "0..1"},
    {"lower": 1, "upper": 0}, {"lower": {"normal": [0, 1]}, "upper": 2}, {"lower": -1, "upper": {"uniform": [0, 1]}},
    [1, 0], [-math.inf, 1], [0, 1, 2],
])
CAMPAIGN_KEYS = st.sampled_from(["k", "last", "nope", "x", "for", "family", "state", "bound", "seed", "sample",
                                 "saturation", "lower", "upper", "uniform", "samples", "batch", "budget"])
CAMPAIGN_VALUES = st.one_of(NUMBERS, DISTRIBUTIONS, st.booleans(), st.none(), st.just([]), st.just({}),
                            st.sampled_from(["pair", "loner", "ghost", "x", "y", "1..2", "3", "0..9", "last", "i+1"]),
                            st.lists(NUMBERS, max_size=3))


@st.composite
def campaign_mutants(draw) -> str:
    """The YAML text of CAMPAIGN with one to three mutations under ``sweep:`` or ``deployment:``."""
    data = yaml.safe_load(yaml.safe_dump(CAMPAIGN))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(data) if p and p[0] in ("sweep", "deployment") and len(p) > 1]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _parent(data, path), path[-1]
        action = draw(st.sampled_from(["replace", "replace", "replace", "delete", "rename", "add"]))
        if action == "replace":
            parent[key] = copy.deepcopy(draw(CAMPAIGN_VALUES))
        elif action == "delete":
            del parent[key]
        elif action == "rename" and isinstance(parent, dict):
            parent[draw(CAMPAIGN_KEYS)] = parent.pop(key)
        elif action == "add" and isinstance(parent, dict):
            parent[draw(CAMPAIGN_KEYS)] = copy.deepcopy(draw(CAMPAIGN_VALUES))
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


@settings(max_examples=CAMPAIGN_EXAMPLES, deadline=None,
          derandomize="STLAGC_FUZZ_CAMPAIGN_EXAMPLES" not in os.environ,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(text=campaign_mutants())
def test_every_campaign_mutant_is_clean_or_located(text: str, tmp_path_factory) -> None:
    """Mutants of the ``sweep:`` and ``deployment:`` sections (issue 23): ``check`` either passes
    or prints located errors only (``file:line:col``), never a traceback; and a deployment it
    passes runs (``simulate`` exits 0 or 1, no traceback), so check refuses what simulate would
    fail on."""
    path = tmp_path_factory.mktemp("campaign") / "campaign.yaml"
    path.write_text(text, encoding="utf-8")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = runner.invoke(app, ["check", str(path)])
    out = result.output
    assert result.exit_code in (0, 1), f"exit {result.exit_code}\n{out}\n--- mutant ---\n{text}"
    assert "Traceback" not in out and "internal error" not in out, f"{out}\n--- mutant ---\n{text}"
    assert not caught, f"{[str(w.message) for w in caught]}\n--- mutant ---\n{text}"
    for line in out.splitlines():
        if ": error: " in line:
            where = line.split(": error: ", 1)[0]
            assert where.startswith(f"{path}:") and where[len(str(path)) + 1:].replace(":", "").isdigit() \
                and where.count(":") == 2, f"unlocated error: {line}\n--- mutant ---\n{text}"
    if result.exit_code == 0:
        run = runner.invoke(app, ["simulate", str(path), "--out", str(path.parent / "out"), "--horizon", "1"])
        assert run.exit_code in (0, 1), f"simulate: exit {run.exit_code}\n{run.output}\n--- mutant ---\n{text}"
        assert "Traceback" not in run.output, f"{run.output}\n--- mutant ---\n{text}"
