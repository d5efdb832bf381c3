"""The one JSON number encoder: a float as a JSON value, under a stated rule for inf and NaN.

JSON has no infinity and no NaN. Every document the package writes encodes its numbers
through :func:`json_number`, by one of three rules, named by :class:`NonFinite`:

``NonFinite.STRING``
    NaN is ``null``; +-infinity is the string ``"inf"`` / ``"-inf"``. For values where an
    infinity means something (an interval's open end, the robustness of ``true``, an
    unbounded parameter): ``check.json``, ``verdict.json``'s summary, agent records and
    contract violations.
``NonFinite.NULL``
    NaN and +-infinity are both ``null``: the value does not exist (a cause without a time,
    a refused falsification candidate's score, a campaign's robustness of a refused sample):
    ``verdict.json``'s blame roots (``cause_at``), ``summary.json`` of a campaign, the page's
    pixel coordinates.
``NonFinite.TEXT``
    Every non-finite value as its text, ``"inf"``, ``"-inf"``, ``"nan"``: a number constant of
    a task's AST in ``stlagc export --to json`` (the literal, whatever it is).

Which rule a column uses is stated once, in its :class:`~stlagc_cli.outputs.columns.Column`
(``json``); a document's other numbers name the rule where they are encoded. The page's
numbers are formatted by :func:`stlagc_cli.report.numbers.fmt` (one formatter, not JSON).
"""

from __future__ import annotations

import enum
import math
from typing import Literal, overload

import numpy as np

__all__ = ["NonFinite", "json_number", "json_numbers"]


class NonFinite(enum.Enum):
    """How :func:`json_number` writes a non-finite float (module docstring)."""

    STRING = "string"  # NaN -> null, inf -> "inf", -inf -> "-inf"
    NULL = "null"      # NaN, inf, -inf -> null
    TEXT = "text"      # NaN -> "nan", inf -> "inf", -inf -> "-inf"


@overload
def json_number(v, rule: Literal[NonFinite.NULL]) -> float | None: ...


@overload
def json_number(v, rule: NonFinite = ...) -> float | str | None: ...


def json_number(v, rule: NonFinite = NonFinite.STRING) -> float | str | None:
    """``v`` as a JSON value: a Python float when finite, else by ``rule``; ``None`` stays ``None``.

    Parameters
    ----------
    v : float-like or None
    rule : NonFinite
        What a non-finite value becomes (module docstring).
    """
    if v is None:
        return None
    v = float(v)
    if math.isfinite(v):
        return v
    if math.isnan(v):
        return "nan" if rule is NonFinite.TEXT else None
    if rule is NonFinite.NULL:
        return None
    return "inf" if v > 0 else "-inf"


def json_numbers(values, rule: NonFinite = NonFinite.STRING) -> list:
    """:func:`json_number` of every element of a 1-D array, the finite ones in one ``tolist``."""
    a = np.asarray(values, dtype=float)
    out = a.tolist()
    for k in np.flatnonzero(~np.isfinite(a)).tolist():
        out[k] = json_number(out[k], rule)
    return out
