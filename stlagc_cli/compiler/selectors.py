"""Index selectors: which members of a family a rule applies to.

``for: 3``, ``for: "1..N"``, ``for: "3..N-2"``, ``for: "1..N by 2"``, ``for: "1, 2, N-1"``.
Bounds are expressions of the parameters; ranges are inclusive. A rule written under a
family (an initial state, a task, a coupling, a funnel override) covers every member
without ``for:``, else the members its selector picks (:func:`rule_ids`).
"""

from __future__ import annotations

import re

import numpy as np

from ..diagnostics import Collector, Span, StlagcError
from ..language.parser import parse_expr
from .budget import DEFAULT_SAMPLES, refuse_if_too_large
from .layout import FamilyLayout, Layout
from .lowering import Scope, eval_index
from ..language.source import Document, TextOrigin
from ..unique import unique_values

_RANGE = re.compile(r"\.\.")
_BY = re.compile(r"\bby\b")


def _parts(text: str) -> list[tuple[int, int]]:
    out, start, depth = [], 0, 0
    for k, ch in enumerate(text):
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append((start, k))
            start = k + 1
    out.append((start, len(text)))
    return out


def parse_ids(origin: TextOrigin, scope: Scope, col: Collector) -> np.ndarray | None:
    """Evaluate a selector to a sorted array of ids (``None`` after a diagnostic)."""
    text = origin.text
    ids: list[np.ndarray] = []
    one = Scope.parameters_only(scope.layout, scope.params, "an index selector")

    def value(a: int, b: int) -> int | None:
        while a < b and text[a].isspace():
            a += 1
        while b > a and text[b - 1].isspace():
            b -= 1
        if a >= b:
            col.error("bad-selector", "empty bound in index selector", origin.span(a, a + 1),
                      hint="write e.g. '1..N', '3..N-2', '1..N by 2' or '1, 2, N'")
            return None
        try:
            expr = parse_expr(text[a:b], origin.sub(a, b))
        except StlagcError as exc:
            col.extend(exc.diagnostics)
            return None
        v = eval_index(expr, one, col)
        return None if v is None else int(v[0])

    for a, b in _parts(text):
        piece = text[a:b]
        m = _RANGE.search(piece)
        if m is None:
            v = value(a, b)
            if v is not None:
                ids.append(np.array([v], np.int64))
            continue
        lo = value(a, a + m.start())
        rest_a = a + m.end()
        mb = _BY.search(text, rest_a, b)
        hi = value(rest_a, mb.start() if mb else b)
        step = value(mb.end(), b) if mb else 1
        if lo is None or hi is None or step is None:
            continue
        if step <= 0:
            col.error("bad-selector", f"step must be positive, got {step}", origin.span(a, b))
            continue
        if hi < lo:
            col.error("empty-selector", f"'{piece.strip()}' is the range {lo}..{hi}, which selects no agent",
                      origin.span(a, b), hint="a range runs upwards, 'lo..hi' with lo <= hi"
                      + ("; check the value of the parameters it uses" if any(c.isalpha() for c in piece) else ""))
            continue
        # One estimate before allocating: a range of 10^12 ids must not reach np.arange.
        refuse_if_too_large(f"'{piece.strip()}'", (hi - lo) // step + 1, 0, 0, DEFAULT_SAMPLES, origin.span(a, b))
        ids.append(np.arange(lo, hi + 1, step, dtype=np.int64))
    if not ids:
        return None
    return unique_values(np.concatenate(ids))


def value_origin(doc: Document, path: tuple, value) -> TextOrigin:
    """The text of the scalar YAML value at ``path``: a string's own characters, or a
    number printed at the number's position (so diagnostics point into the file)."""
    if isinstance(value, str):
        return doc.origin_of(path)
    span = doc.span_of(path)
    return TextOrigin(span.file, ((span.line, span.column),), str(value))


def members_only(col: Collector, ids: np.ndarray, fam: FamilyLayout, what: str, span: Span) -> bool:
    """False, with an ``index-out-of-range`` error at ``span``, when a ``for:`` selector picks
    ids outside the family it is written under (a rule never reaches another family)."""
    outside = ids[(ids < fam.first_id) | (ids > fam.last_id)]
    if outside.size:
        col.error("index-out-of-range", f"{what} for id {outside[0]}, which is not in '{fam.name}' "
                  f"({fam.first_id}..{fam.last_id})", span, hint="write the rule under the family the agent belongs to")
        return False
    return True


def rule_ids(doc: Document, path: tuple, selector, fam: FamilyLayout, layout: Layout, params: dict[str, float],
             what: str, col: Collector) -> np.ndarray | None:
    """The ids of the members of ``fam`` that a rule covers, sorted, shape ``(M,)``.

    ``selector`` is the rule's ``for:`` value, at ``path`` in ``doc``; ``None`` (no ``for:``)
    covers the whole family. ``None`` is returned after a diagnostic: a malformed selector,
    or one that picks ids outside ``fam`` (``what`` names the rule in that message).
    """
    if selector is None:
        return fam.ids
    scope = Scope.parameters_only(layout, params, "an index selector")
    ids = parse_ids(value_origin(doc, path, selector), scope, col)
    if ids is None or not members_only(col, ids, fam, what, doc.span_of(path)):
        return None
    return ids
