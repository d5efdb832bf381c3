"""The dynamics ``f_i``, ``g_i`` of eq. ``eqn:subsys`` in the emitted program, one pair per family.

A library model (``thermal_room``, ``omni_robot``, ``single_integrator``, ``linear``) is
emitted as *the library's own class source* (``inspect.getsource`` of
``stlagc_cli.compiler.dynamics``, plus the module helpers it names, such as ``_col``) and one instance
per family with its parameters baked in. The program therefore runs exactly the code
``stlagc simulate`` runs, and stays in step when ``compiler/dynamics.py`` is edited. A class that
names anything beyond numpy, ``dataclasses``, ``functools``, builtins and its module's
own helpers is refused (``emit-unsupported``) rather than emitted half-working.

Expression models (``f``/``g`` written in the scenario) are generated from their lowered
trees by :class:`~.exprgen.ExprGen`, traced and checked bit for bit.
"""

from __future__ import annotations

import ast as pyast
import builtins
import dataclasses
import inspect
import textwrap
import types

import numpy as np

from ..compiler import dynamics as library
from ..compiler.dynamics import ExpressionModel
from ..compiler.plan import FamilyPlan
from .data import ArrayTable, num
from .exprgen import Block, ExprGen, check_same, unsupported

_ALLOWED = {"np", "dataclasses", "functools"} | set(dir(builtins))


def _free_names(source: str) -> set[str]:
    """Names a piece of (our own, library) source reads but never binds."""
    tree = pyast.parse(source)
    loaded: set[str] = set()
    bound: set[str] = set()
    for node in pyast.walk(tree):
        if isinstance(node, (pyast.Import, pyast.ImportFrom)):
            loaded.add("import")  # an import inside the class: never standalone-safe, refused below
        elif isinstance(node, pyast.Name):
            (loaded if isinstance(node.ctx, pyast.Load) else bound).add(node.id)
        elif isinstance(node, pyast.arg):
            bound.add(node.arg)
        elif isinstance(node, (pyast.FunctionDef, pyast.ClassDef)):
            bound.add(node.name)
    return loaded - bound


def _helpers() -> dict[str, types.FunctionType]:
    return {name: obj for name, obj in vars(library).items()
            if isinstance(obj, types.FunctionType) and obj.__module__ == library.__name__}


class ModelSources:
    """The library classes (and helpers) the emitted program needs, each written once."""

    def __init__(self):
        self.parts: list[str] = []
        self._done: set[str] = set()

    def need_class(self, cls: type) -> None:
        if cls.__name__ in self._done:
            return
        try:
            src = textwrap.dedent(inspect.getsource(cls))
        except (OSError, TypeError):
            raise unsupported(f"the source of the dynamics model {cls.__name__} is not available to embed") from None
        helpers = _helpers()
        missing = []
        for name in sorted(_free_names(src)):
            if name in _ALLOWED or name == cls.__name__:
                continue
            if name in helpers:
                self._need_helper(name, helpers)
            else:
                missing.append(name)
        if missing:
            raise unsupported(f"the dynamics model {cls.__name__} uses {', '.join(missing)}, "
                              "which a standalone program cannot provide")
        self._done.add(cls.__name__)
        self.parts.append(f"# stlagc_cli.compiler.dynamics.{cls.__name__}, verbatim\n" + src.rstrip() + "\n")

    def need_helper(self, name: str) -> None:
        self._need_helper(name, _helpers())

    def _need_helper(self, name: str, helpers: dict) -> None:
        if name in self._done:
            return
        src = textwrap.dedent(inspect.getsource(helpers[name]))
        self._done.add(name)
        for other in sorted(_free_names(src)):
            if other in helpers and other != name:
                self._need_helper(other, helpers)
            elif other not in _ALLOWED and other != name:
                raise unsupported(f"the model helper {name} uses {other}, which a standalone program cannot provide")
        self.parts.append(f"# stlagc_cli.compiler.dynamics.{name}, verbatim\n" + src.rstrip() + "\n")

    def source(self) -> str:
        return "\n\n".join(self.parts)


def _value(table: ArrayTable, base: str, v) -> str:
    if isinstance(v, (bool, np.bool_, int, np.integer, float, np.floating)):
        return num(v)
    if isinstance(v, np.ndarray):
        return table.add(base, v, "model parameter")
    if isinstance(v, tuple) and all(isinstance(e, (int, float)) for e in v):
        return "(" + ", ".join(num(e) for e in v) + ("," if len(v) == 1 else "") + ")"
    raise unsupported(f"a model parameter of type {type(v).__name__} cannot be embedded")


def emit_model(k: int, fam: FamilyPlan, table: ArrayTable, x0: np.ndarray,
               classes: ModelSources) -> tuple[str, str, str]:
    """``(functions, instance, refs)`` for family ``k``.

    ``functions`` goes with the dynamics (generated ``family{k}_f``/``_g``, or nothing for a
    library model, whose class ``classes`` collects); ``instance`` goes after the data (a
    library model's instance, its parameters baked in); ``refs`` is ``"f, g, margin"`` for
    ``Family`` (margin: the model's ``input_margin``, the signed measure of ``g``).
    """
    model = fam.model
    L = fam.layout
    head = f"# family {k} ({L.count} member(s), {L.n_state} state(s), {L.n_input} input(s) each): "
    if isinstance(model, ExpressionModel):
        classes.need_helper("g_measure")
        functions = (head + "expression model\n" + _expression_model(k, fam, model, table, x0)
                     + f"\n\ndef family{k}_margin(X):\n    return g_measure(family{k}_g(X))\n")
        return functions, "", f"family{k}_f, family{k}_g, family{k}_margin"
    cls = type(model)
    if cls.__module__ != library.__name__ or not dataclasses.is_dataclass(model):
        raise unsupported(f"the dynamics model {cls.__name__} of family '{L.name}' has no emitter")
    classes.need_class(cls)
    args = ", ".join(f"{f.name}={_value(table, f'F{k}_{f.name.upper()}', getattr(model, f.name))}"
                     for f in dataclasses.fields(model) if f.init)
    return "", head + f"{cls.__name__}\n" + f"MODEL{k} = {cls.__name__}({args})", \
        f"MODEL{k}.f, MODEL{k}.g, MODEL{k}.input_margin"


def _expression_model(k: int, fam: FamilyPlan, model: ExpressionModel, table: ArrayTable, x0: np.ndarray) -> str:
    """``family{k}_f`` and ``family{k}_g`` of ``fam``, whose model is ``model`` (an expression model)."""
    L = fam.layout
    X0 = x0[L.x_offset:L.x_offset + L.count * L.n_state].reshape(L.count, L.n_state)
    names = [table.add(f"F{k}_COLS{s}", np.asarray(c), "local leaf columns of the expression model")
             for s, c in enumerate(model.cols)]
    out = []
    for what in ("f", "g"):
        b = Block()
        b.add("flat = X.reshape(-1)")
        leaves = []
        for s, (name, c) in enumerate(zip(names, model.cols)):
            b.add(f"l{s} = flat[{name}]")
            leaves.append((f"l{s}", X0.reshape(-1)[c]))
        gen = ExprGen(b, table, leaves, 0.0)
        if what == "f":
            b.add("out = np.empty_like(X)")
            traced = np.empty_like(X0)
            for r, node in enumerate(model.f_nodes):
                src, v = gen.value(node)
                b.add(f"out[:, {r}] = {src}")
                traced[:, r] = v
            check_same(f"f of family '{L.name}'", traced, model.f(X0))
        else:
            b.add(f"out = np.empty((X.shape[0], {model.n}, {model.n_input}))")
            traced = np.empty((L.count, model.n, model.n_input))
            for r, row in enumerate(model.g_nodes):
                for j, node in enumerate(row):
                    src, v = gen.value(node)
                    b.add(f"out[:, {r}, {j}] = {src}")
                    traced[:, r, j] = v
            check_same(f"g of family '{L.name}'", traced, model.g(X0))
        b.add("return out")
        out.append(f"def family{k}_{what}(X):\n" + b.text() + "\n")
    return "\n\n".join(out)
