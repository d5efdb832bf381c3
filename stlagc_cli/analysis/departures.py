"""Where a scenario departs from the paper's text, as ``note:`` diagnostics (code ``paper-departure``).

A shipped spec may have to differ from what the paper prints: a model constant the paper
states differently in two places, an input range the paper's controller ignores, a parameter
a construction restricts. A YAML comment is read by nobody who runs ``check``; so the scenario
lists them under ``scenario.departures`` (``{paper: LABEL, note: TEXT}``), and every entry
becomes a note located at its entry: ``check`` prints it, ``check --json`` lists it among the
diagnostics, and the report's diagnostics table shows it. A note never changes an exit code.
"""

from __future__ import annotations

from ..diagnostics import Collector
from ..language.scenario import Scenario
from ..language.source import Document


def departure_notes(doc: Document, scenario: Scenario, col: Collector) -> int:
    """Add one ``paper-departure`` note per ``scenario.departures`` entry; return how many."""
    departures = scenario.scenario.departures
    for k, d in enumerate(departures):
        col.note("paper-departure", f"departs from the paper ({d.paper}): {d.note}",
                 doc.span_of(("scenario", "departures", k)))
    return len(departures)
