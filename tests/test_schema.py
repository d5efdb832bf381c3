"""The scenario's JSON Schema: generated from the models, shipped, named by every spec, and right."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stlagc_cli.language.schema import schema_text, scenario_schema, shipped_schema_text

jsonschema = pytest.importorskip("jsonschema")
ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted((ROOT / "specs").glob("*.yaml"))
GOLDEN = sorted((ROOT / "tests" / "golden").glob("*.yaml"))
MODELINE = "# yaml-language-server: $schema=../stlagc_cli/language/scenario.schema.json"


def _validator():
    cls = jsonschema.validators.validator_for(scenario_schema())
    cls.check_schema(scenario_schema())
    return cls(scenario_schema())


def _load(path: Path):
    """The file's data as stlagc reads it (plain YAML only); None when stlagc refuses the YAML itself."""
    from stlagc_cli.diagnostics import StlagcError
    from stlagc_cli.language.source import load_document

    try:
        return load_document(path).data
    except StlagcError:
        return None


def test_the_shipped_schema_is_the_generated_one():
    # regenerate with: python -c "from stlagc_cli.language.schema import schema_text; print(schema_text(), end='')" \
    #   > stlagc_cli/language/scenario.schema.json
    assert shipped_schema_text() == schema_text()


@pytest.mark.parametrize("spec", SPECS, ids=lambda p: p.name)
def test_every_shipped_spec_names_the_schema_and_satisfies_it(spec):
    first = spec.read_text(encoding="utf-8").splitlines()[0]
    assert first == MODELINE
    assert (spec.parent / first.split("$schema=", 1)[1]).resolve().is_file()
    errors = sorted(_validator().iter_errors(_load(spec)), key=str)
    assert not errors, [e.message for e in errors]


# golden scenarios whose mistake is structural: the schema must reject them too
STRUCTURAL = {"unknown_key", "wrong_type", "out_of_range", "control_bad_values"}


@pytest.mark.parametrize("case", GOLDEN, ids=lambda p: p.stem)
def test_golden_cases_fail_the_schema_exactly_where_it_can_see_the_mistake(case):
    data = _load(case)
    errors = list(_validator().iter_errors(data)) if data is not None else None
    if case.stem in STRUCTURAL:
        assert errors, f"{case.name}: the schema accepts a structurally wrong scenario"
    elif data is not None and isinstance(data, dict) and "agents" in data:
        # mistakes of meaning (unknown state, bad index, non-concave predicate, ...) are
        # invisible to a schema; it must not reject those scenarios for another reason
        messages = [e.message for e in errors]
        assert not errors, (case.name, messages)


def test_the_schema_sees_bounds_and_enumerations():
    v = _validator()
    base = _load(ROOT / "specs" / "example1.yaml")
    bad_solver = json.loads(json.dumps(base))
    bad_solver.setdefault("options", {}).setdefault("simulation", {})["solver"] = "Euler"
    bad_eta = json.loads(json.dumps(base))
    bad_eta.setdefault("options", {})["soft_min"] = -1
    assert list(v.iter_errors(bad_solver)) and list(v.iter_errors(bad_eta))
    assert not list(v.iter_errors(base))
