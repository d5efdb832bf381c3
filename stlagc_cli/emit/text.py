"""Scenario text inside emitted comments and strings, made inert.

Task texts, names and descriptions come from the scenario (user data). They only ever
appear in ``#`` comments or as ``repr`` string literals, and :func:`clean` first removes
everything that could end a comment line (newlines, carriage returns, other line and
paragraph separators, control characters), so no scenario text can become code.
"""

from __future__ import annotations

MAX = 160


def clean(text: object, limit: int = MAX) -> str:
    """One printable line, at most ``limit`` characters."""
    s = "".join(ch if ch.isprintable() else " " for ch in str(text))
    s = " ".join(s.split())
    return s if len(s) <= limit else s[:limit - 3] + "..."
