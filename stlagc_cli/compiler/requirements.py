"""``requires:``: conditions on the parameters that a scenario states for itself.

A scenario written for a range of its parameters says so, e.g. the rooms' tasks name rooms
1, 2, N-1, N and i+2 for i = 3..N-2, which needs ``N >= 5``::

    requires: ["N >= 5"]

Each entry is ``expr OP expr`` with OP one of ``<=, <, >=, >`` over the parameters; one
that does not hold is ``[unmet-requirement]`` at the entry, before any family is laid out
(so ``--set N=4`` gets that message, not a cascade of empty selections).
"""

from __future__ import annotations

import re

import numpy as np

from ..diagnostics import Collector, StlagcError
from ..expr.lowered import Const
from ..language.source import Document
from .lowering import LeafTable, Scope, lower

_COMPARISON = re.compile(r"<=|>=|<|>")
_HOLDS = {"<=": np.less_equal, "<": np.less, ">=": np.greater_equal, ">": np.greater}


def check_requirements(doc: Document, requires: list[str], params: dict[str, float], layout, col: Collector) -> None:
    """Add ``[unmet-requirement]`` (or a syntax error) to ``col`` for every entry that fails."""
    from ..language.parser import parse_expr

    scope = Scope(layout, params, None, np.zeros(1, np.int64), {}, False, "a requirement")
    for n, text in enumerate(requires):
        path = ("requires", n)
        origin = doc.origin_of(path)
        ops = list(_COMPARISON.finditer(text))
        if len(ops) != 1:
            col.error("bad-requirement", "a requirement compares two expressions of the parameters once, "
                      "e.g. 'N >= 5'", doc.span_of(path))
            continue
        m = ops[0]
        values = []
        for a, b in ((0, m.start()), (m.end(), len(text))):
            try:
                expr = parse_expr(text[a:b], origin.sub(a, b))
            except StlagcError as exc:
                col.extend(exc.diagnostics)
                break
            node = lower(expr, scope, LeafTable(), col)
            if not isinstance(node, Const) or node.size != 1:
                break
            values.append(float(np.asarray(node.value).reshape(-1)[0]))
        if len(values) != 2:
            continue
        if not _HOLDS[m.group()](values[0], values[1]):
            names = sorted(p for p in params if re.search(rf"\b{re.escape(p)}\b", text))
            now = ", ".join(f"{p} = {params[p]:g}" for p in names)
            col.error("unmet-requirement", f"this scenario requires {text.strip()}" + (f", but {now}" if now else ""),
                      doc.span_of(path), hint="choose parameter values that satisfy it (under parameters: or with "
                      "--set NAME=VALUE)")
