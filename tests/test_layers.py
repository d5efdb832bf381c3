"""The import layers of ARCHITECTURE.md, enforced: data flows down the pipeline, never back up.

Every import between the package's units (a folder such as ``compiler/``, or a top-level
module such as ``pipeline.py``) must go to a unit of a strictly lower layer in
:data:`LAYERS`; an import inside ``if TYPE_CHECKING:`` (a type annotation only, never run) is
exempt. Imports inside functions count like any other: a deferred import is still a
dependency. A circle between units, or an upward import, fails here with the file and the
line that made it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "stlagc_cli"

#: Bottom to top; a unit may import units of lower layers only (ARCHITECTURE.md, "Layers").
LAYERS: tuple[tuple[str, ...], ...] = (
    ("codes", "wording", "unique", "atomic", "json_numbers", "limits", "monitor"),  # monitor/: nothing of the package
    ("diagnostics",),
    ("language",),
    ("expr",),
    ("compiler",),
    ("analysis",),
    ("simulation",),
    ("policy",),
    ("pipeline",),
    ("outputs",),
    ("results",),
    ("report", "campaign", "emit"),
    ("run",),
    ("deploy",),  # the processes of a deployment over Zenoh, above the run they record
    ("api", "cli"),
    ("__init__", "__main__"),
)
LAYER_OF = {unit: k for k, layer in enumerate(LAYERS) for unit in layer}


def unit_of(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _type_checking_lines(tree: ast.AST) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for inner in node.body:
                lines.update(range(inner.lineno, (inner.end_lineno or inner.lineno) + 1))
    return lines


def imported_units(path: Path, module: tuple[str, ...] | None = None) -> list[tuple[str, int]]:
    """``(unit, line)`` of every import of another unit of the package in ``path`` (``module``:
    its dotted name as parts, ``("stlagc_cli", "outputs", "ledger")``; default from its place)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _type_checking_lines(tree)
    package = module or path.relative_to(PACKAGE.parent).with_suffix("").parts
    here = package[:-1]  # the package the module sits in
    out: list[tuple[str, int]] = []
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(here[:len(here) - node.level + 1])
                target = base + (node.module.split(".") if node.module else [])
            else:
                target = node.module.split(".") if node.module else []
            if not target or target[0] != "stlagc_cli":
                continue
            names = target[1:] or [a.name for a in node.names]
            out.append((names[0], node.lineno))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "stlagc_cli" and len(parts) > 1:
                    out.append((parts[1], node.lineno))
    return out


def test_every_unit_has_a_layer():
    units = {unit_of(p) for p in PACKAGE.rglob("*.py")}
    assert units - set(LAYER_OF) == set(), "a new folder or module: give it a layer in LAYERS (and ARCHITECTURE.md)"


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_go_down_the_layers(path):
    me = unit_of(path)
    bad = [f"{path.relative_to(PACKAGE.parent)}:{line}: {me} (layer {LAYER_OF[me]}) imports {unit} "
           f"(layer {LAYER_OF.get(unit)})"
           for unit, line in imported_units(path)
           if unit != me and unit in LAYER_OF and LAYER_OF[unit] >= LAYER_OF[me]]
    assert not bad, "\n".join(bad)


def test_the_checker_sees_an_upward_import(tmp_path):
    """The rule is not vacuous: a module of ``analysis`` importing ``simulation`` is refused."""
    assert "compiler" in dict(imported_units(PACKAGE / "analysis" / "psi_robustness.py"))  # relative imports resolved
    probe = tmp_path / "probe.py"
    probe.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..report import page\n"
                     "def f():\n    from ..simulation.controller import ClosedLoop\n", encoding="utf-8")
    units = imported_units(probe, ("stlagc_cli", "analysis", "probe"))
    assert units == [("simulation", 5)]  # the deferred import counts, the annotation-only one does not
    assert LAYER_OF["simulation"] > LAYER_OF["analysis"]
