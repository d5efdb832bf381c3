"""The JSON Schema of the scenario format, generated from the pydantic models of ``scenario``.

``stlagc schema`` prints it; the wheel ships it as ``stlagc_cli/language/scenario.schema.json``
(kept equal to the generated one by ``tests/test_schema.py``), and every shipped spec names
it in a modeline so that editors with the YAML language server complete and validate keys::

    # yaml-language-server: $schema=../stlagc_cli/language/scenario.schema.json

The schema sees structure (keys, types, enumerations, numeric bounds); what needs the
scenario's meaning (an unknown state component, an index outside a family, a
non-concave predicate) only ``stlagc check`` can tell.
"""

from __future__ import annotations

import json
from importlib import resources

from .scenario import Scenario

SCHEMA_FILE = "scenario.schema.json"
SCHEMA_ID = "https://stlagc.invalid/schema/scenario.schema.json"  # an identifier, never fetched


def scenario_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a scenario file, from :class:`Scenario`."""
    schema = Scenario.model_json_schema(by_alias=True, mode="validation")
    head = {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA_ID,
            "title": "stlagc scenario",
            "description": "A multi-agent STL scenario for stlagc: agents, dynamics, couplings, "
                           "communication and one STL task per agent (see the README's Scenario format)."}
    return head | {k: v for k, v in schema.items() if k not in ("title", "description")}


def schema_text() -> str:
    """The schema as the shipped file holds it (sorted keys, two-space indent, final newline)."""
    return json.dumps(scenario_schema(), indent=2, sort_keys=True) + "\n"


def shipped_schema_text() -> str:
    """The schema file inside the package (what editors read through the modeline)."""
    return resources.files("stlagc_cli.language").joinpath(SCHEMA_FILE).read_text(encoding="utf-8")
