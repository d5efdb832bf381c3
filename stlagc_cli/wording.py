"""Counts in words, for every message people read (CLI text, diagnostics, the report)."""

from __future__ import annotations

_IRREGULAR = {"this": "these", "is": "are"}


def plural(n: int, noun: str, many: str | None = None, *, grouped: bool = False) -> str:
    """``plural(1, "agent") == "1 agent"``, ``plural(3, "cluster") == "3 clusters"``.
    ``many`` overrides the plural form; ``grouped`` separates thousands (``12,000 agents``,
    the report's style; the CLI prints plain numbers that scripts can match)."""
    if n == 1:
        word = noun
    elif many or noun in _IRREGULAR:
        word = many or _IRREGULAR[noun]
    elif noun.endswith("y") and noun[-2:-1] not in "aeiou":
        word = noun[:-1] + "ies"  # family -> families, dependency -> dependencies
    elif noun.endswith(("s", "x", "ch", "sh")):
        word = noun + "es"
    else:
        word = noun + "s"
    return f"{n:,} {word}" if grouped else f"{n} {word}"


def counted(n: int, noun: str, verb: str, verb_many: str) -> str:
    """``counted(1, "dependency", "has", "have") == "1 dependency has"``; ``"3 dependencies have"``."""
    return f"{plural(n, noun)} {verb if n == 1 else verb_many}"


def all_counted(n: int, noun: str, verb: str, verb_many: str) -> str:
    """``"the 1 coupling runs"``, ``"all 3 couplings run"``: a count that covers everything."""
    return ("the " if n == 1 else "all ") + counted(n, noun, verb, verb_many)
