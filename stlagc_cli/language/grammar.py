"""Locating the grammar files: inside the installed wheel, or ``grammar/`` of a source checkout."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def grammar_text(name: str) -> str:
    """Text of ``grammar/<name>``; the wheel ships it as ``stlagc_cli/grammar/<name>``."""
    packaged = resources.files("stlagc_cli").joinpath("grammar", name)
    if packaged.is_file():
        return packaged.read_text(encoding="utf-8")
    checkout = Path(__file__).resolve().parents[2] / "grammar" / name
    return checkout.read_text(encoding="utf-8")
