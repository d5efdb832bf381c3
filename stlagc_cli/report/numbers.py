"""The page's one number formatter: a number from a results directory as people read it.

:func:`fmt` writes ``digits`` significant digits (``%g``), a missing value (None, NaN, a text
that is no number) as a dash, and by default the typographic minus and infinity of the page
(``\u2212``, ``\u221e``). The places that read a number differently say which rule with the
keywords: an agent card's verdict numbers keep the ASCII minus and show an infinite value as
a dash (``plain=True``). An axis tick is a different thing (its decimals follow the tick
step: :func:`stlagc_cli.report.svg.fmt_tick`), and the agents and funnels tables are
formatted in the browser (``table.js``) from the 6-digit JSON of ``report/tables``.
"""

from __future__ import annotations

import math

from .agents import as_float

__all__ = ["fmt", "DASH"]

DASH = "\u2014"


def fmt(v, digits: int = 4, *, plain: bool = False) -> str:
    """``v`` (a JSON value: a number, None, ``"inf"``) with ``digits`` significant digits.

    Parameters
    ----------
    v : number, str or None
    digits : int
    plain : bool
        False (the page's text): minus as ``\u2212``, +-infinity as ``\u221e`` / ``\u2212\u221e``.
        True (an agent card's verdict): ASCII minus, an infinite value a dash like a missing one.
    """
    x = as_float(v)
    if math.isnan(x) or (plain and math.isinf(x)):
        return DASH
    if math.isinf(x):
        return "\u221e" if x > 0 else "\u2212\u221e"
    text = f"{x:.{digits}g}"
    return text if plain else text.replace("-", "\u2212")
