"""A name that crosses modules is public: no module of the package imports another's ``_name``.

A leading underscore says "this module's own business"; a name another module needs is part
of its module's interface and is spelled without one. This walks every module's AST and
fails on ``from .x import _name`` (relative or absolute, deferred inside a function or not),
on ``import`` of a private module, and on ``x._name`` where ``x`` is a module of the package
bound by an import. A private attribute of an *object* (``self._cache``, a third-party
class's internals) is not a module's name and is not checked here.

``tests/`` is not walked: a white-box test may import the helper it pins down (a ledger's
gap formula, one cell of the report's contracts table, the campaign engine's manifest), as
a test of that module's insides rather than a caller; widening a module's interface for a
test alone would be the wrong way round.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "stlagc_cli"

#: ``(importing module, imported module, name)`` allowed to cross, each with its reason.
EXEMPT: frozenset[tuple[str, str, str]] = frozenset({
    # Copied by ``stlagc compile --emit`` into the standalone program under these very names
    # (simulation/integrate.COPIED, simulation/sampled_loop.COPIED): a public spelling would
    # change the emitted program's text.
    ("stlagc_cli.simulation.sampled_loop", "stlagc_cli.simulation.integrate", "_root"),
    ("stlagc_cli.simulation.sampled", "stlagc_cli.simulation.sampled_loop", "_Status"),
})


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def module_name(path: Path) -> str:
    """``stlagc_cli.outputs.ledger`` for ``stlagc_cli/outputs/ledger.py`` (a package: its ``__init__``)."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def private_crossings(source: str, module: str, is_package: bool = False) -> list[tuple[int, str, str]]:
    """``(line, imported module, private name)`` of every private name ``module`` takes from
    another module of the package (``is_package``: ``module`` is a package's ``__init__``)."""
    here = module.split(".") if is_package else module.split(".")[:-1]
    tree = ast.parse(source)
    out: list[tuple[int, str, str]] = []
    modules: dict[str, str] = {}  # local name -> the package module it is bound to

    def resolve(node: ast.ImportFrom) -> list[str]:
        if node.level:
            base = here[:len(here) - node.level + 1]
            return base + (node.module.split(".") if node.module else [])
        return node.module.split(".") if node.module else []

    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = resolve(node)
            if not target or target[0] != "stlagc_cli":
                continue
            source_module = ".".join(target)
            if any(_private(p) for p in target):
                out.append((node.lineno, source_module, next(p for p in target if _private(p))))
            for alias in node.names:
                if _private(alias.name):
                    out.append((node.lineno, source_module, alias.name))
                else:  # ``from . import floats``: maybe a module, whose attributes are checked below
                    modules[alias.asname or alias.name] = f"{source_module}.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] != "stlagc_cli":
                    continue
                if any(_private(p) for p in parts):
                    out.append((node.lineno, alias.name, next(p for p in parts if _private(p))))
                if alias.asname:
                    modules[alias.asname] = alias.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and _private(node.attr) and isinstance(node.value, ast.Name)
                and node.value.id in modules):
            out.append((node.lineno, modules[node.value.id], node.attr))
    return [c for c in out if c[1] != module]


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_another_modules_private_name(path):
    me = module_name(path)
    bad = [f"{path.relative_to(PACKAGE.parent)}:{line}: {me} uses {name} of {source}"
           for line, source, name in private_crossings(path.read_text(encoding="utf-8"), me, path.stem == "__init__")
           if (me, source, name) not in EXEMPT]
    assert not bad, "a name another module needs is public (drop its underscore):\n" + "\n".join(bad)


def test_every_exemption_is_still_needed():
    """An exemption whose import is gone is removed, so the list cannot grow stale."""
    used = {(module_name(p), source, name) for p in PACKAGE.rglob("*.py")
            for _, source, name in private_crossings(p.read_text(encoding="utf-8"), module_name(p),
                                                     p.stem == "__init__")}
    assert EXEMPT <= used, sorted(EXEMPT - used)


def test_the_checker_sees_each_form_of_crossing():
    """Not vacuous: each spelling of a private crossing is caught, a public or own name is not."""
    probe = ("from .floats import _part, scalar_case\n"
             "from . import floats\n"
             "import stlagc_cli.outputs.store as store\n"
             "from ..simulation._hidden import x\n"
             "def f(self):\n"
             "    from stlagc_cli.expr.lowered import _tape\n"
             "    return floats._NAMESPACE, store._chunks, self._cache, _own, floats.__doc__\n")
    found = private_crossings(probe, "stlagc_cli.expr.float_codegen")
    assert found == [(1, "stlagc_cli.expr.floats", "_part"), (4, "stlagc_cli.simulation._hidden", "_hidden"),
                     (6, "stlagc_cli.expr.lowered", "_tape"), (7, "stlagc_cli.expr.floats", "_NAMESPACE"),
                     (7, "stlagc_cli.outputs.store", "_chunks")]
    # a module's own private names (``from .sampled_loop import _x`` inside sampled_loop) are its business
    assert private_crossings("from .window_plan import _tol\n", "stlagc_cli.monitor.window_plan") == []
