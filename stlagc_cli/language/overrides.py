"""``--set NAME=VALUE``: parameter overrides as the command line writes them.

:func:`parse_sets` turns the strings into a ``{name: value}`` mapping, which every library
entry point accepts as ``sets`` (``stlagc_cli.pipeline.check``, ``stlagc_cli.run.run``);
``stlagc_cli.language.scenario.apply_overrides`` applies it to a loaded document, where an
unknown name is a located usage error.
"""

from __future__ import annotations

from collections.abc import Iterable

from ..diagnostics import UsageError, error

__all__ = ["parse_sets"]


def parse_sets(items: Iterable[str]) -> dict[str, float]:
    """``["N=100", "alpha=0.1"]`` -> ``{"N": 100.0, ...}``; a malformed item is a usage error."""
    out = {}
    for item in items:
        name, eq, value = item.partition("=")
        try:
            if not eq or not name.strip():
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise UsageError(error("bad-set", f"--set expects NAME=NUMBER, got '{item}'",
                                   hint="for example --set N=100000")) from None
    return out
