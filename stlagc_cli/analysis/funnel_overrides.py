"""A scenario's ``funnel:`` entries resolved to per-agent values of the funnel parameters.

The synthesis (``synthesis.py``) validates each value against the interval
of its equation; this module only says which agents an entry's ``for:`` selects.
"""

from __future__ import annotations

import numpy as np

from ..compiler.compile import members_only
from ..compiler.lowering import Scope
from ..compiler.plan import Plan
from ..compiler.selectors import parse_ids
from ..diagnostics import Collector, Span
from ..language.scenario import Scenario
from ..language.source import Document, TextOrigin
from .synthesis import PARAMS, OverrideSpans

__all__ = ["funnel_overrides"]


def funnel_overrides(doc: Document, scenario: Scenario, plan: Plan,
                     col: Collector) -> tuple[dict[str, np.ndarray], dict[str, OverrideSpans]]:
    """The user's funnel parameters, per agent.

    Returns
    -------
    arrays : ``{name: (A,) values}`` for each parameter of ``PARAMS`` some entry sets; NaN
        where no entry sets it for that agent (the synthesis picks the value).
    spans : ``{name: OverrideSpans}``: per agent, which entry set the parameter, and each
        entry's span, so a diagnostic points at the line of the entry that set the value.

    A bad selector is reported in ``col`` and its entry skipped.
    """
    A = plan.layout.n_agents
    arrays: dict[str, np.ndarray] = {}
    spans: dict[str, tuple[np.ndarray, list[Span]]] = {}  # name -> (entry per agent, each entry's span)
    for k, (spec, fam) in enumerate(zip(scenario.agents, plan.layout.families)):
        if spec.funnel is None:
            continue
        items = spec.funnel if isinstance(spec.funnel, list) else [spec.funnel]
        for n, ov in enumerate(items):
            base = ("agents", k, "funnel") + ((n,) if isinstance(spec.funnel, list) else ())
            if ov.for_ is None:
                ids = fam.ids
            else:
                scope = Scope(plan.layout, plan.parameters, None, np.zeros(1, np.int64), {}, False, "a selector")
                value = ov.for_
                origin = doc.origin_of(base + ("for",)) if isinstance(value, str) else None
                if origin is None:
                    span = doc.span_of(base + ("for",))
                    origin = TextOrigin(span.file, ((span.line, span.column),), str(value))
                selected = parse_ids(origin, scope, col)
                if selected is None:
                    continue
                ids = selected
                if not members_only(col, ids, fam, "funnel override", doc.span_of(base + ("for",))):
                    continue
            agents = plan.layout.agent_index(ids)
            for name in PARAMS:
                v = getattr(ov, name)
                if v is None:
                    continue
                arr = arrays.setdefault(name, np.full(A, np.nan))
                arr[agents[agents >= 0]] = float(v)
                # Keyed by (override entry, parameter): a later entry setting the same
                # parameter must not move an earlier entry's diagnostic to its own line.
                entry, where = spans.setdefault(name, (np.full(A, -1, np.int64), []))
                entry[agents[agents >= 0]] = len(where)
                where.append(doc.span_of(base + (name,)))
    return arrays, {name: OverrideSpans(entry, tuple(where)) for name, (entry, where) in spans.items()}
