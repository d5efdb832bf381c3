"""What every part of the compile stage shares: one :class:`Context` (document, scenario,
parameters, layout, collected diagnostics) and the helpers that turn a YAML value into
lowered nodes for a state component.
"""

from __future__ import annotations

import numpy as np

from ..language import ast
from ..diagnostics import StlagcError
from ..expr.lowered import Const, Node, Op
from .layout import Component, FamilyLayout, Layout
from .lowering import LeafTable, Scope, ShapingCollector, eval_index, lower
from ..language.parser import parse_expr
from ..language.scenario import Scenario
from .selectors import rule_ids, value_origin
from ..language.source import Document


class Context:
    """The compile stage's state: the document (for locations), the scenario, its
    parameters, the layout once known, and the diagnostics collected so far."""

    def __init__(self, doc: Document, scenario: Scenario):
        self.doc = doc
        self.sc = scenario
        self.params = dict(scenario.parameters)
        self.col = ShapingCollector()  # also records the parameters that shape the team
        self._layout: Layout | None = None  # set once the families are laid out

    @property
    def layout(self) -> Layout:
        """The team's layout: asked for only after :func:`compile_scenario` has laid out the
        families (what comes before it, the ids and the requirements, sees no agents)."""
        assert self._layout is not None, "the layout is asked for before the families are laid out"
        return self._layout

    @layout.setter
    def layout(self, layout: Layout) -> None:
        self._layout = layout

    def expr(self, path: tuple, value) -> ast.Expr | None:
        """The YAML value at ``path`` (a number or an expression's text) parsed; ``None`` after a diagnostic."""
        origin = value_origin(self.doc, path, value)
        if isinstance(value, bool):
            self.col.error("wrong-type", "expected a number or an expression", self.doc.span_of(path))
            return None
        if isinstance(value, (int, float)):
            return ast.Num(float(value), origin.whole) if value >= 0 else \
                ast.Unary("-", ast.Num(float(-value), origin.whole), origin.whole)
        try:
            return parse_expr(str(value), origin)
        except StlagcError as exc:
            self.col.extend(exc.diagnostics)
            return None

    def lowered(self, path: tuple, value, scope: Scope, leaves: LeafTable) -> Node:
        """The YAML value at ``path`` parsed and lowered in ``scope``; NaN after a diagnostic."""
        e = self.expr(path, value)
        return lower(e, scope, leaves, self.col) if e is not None else Const(np.nan)

    def agent_id(self, path: tuple, value, what: str) -> np.ndarray | None:
        """The YAML value at ``path`` as one agent id (shape ``(1,)``), from parameters only."""
        e = self.expr(path, value)
        return eval_index(e, Scope.parameters_only(self.layout, self.params, what), self.col) if e is not None \
            else None

    def rule_ids(self, path: tuple, selector, fam: FamilyLayout, what: str) -> np.ndarray | None:
        """The ids of ``fam``'s members a rule with ``for: selector`` (at ``path``) covers."""
        return rule_ids(self.doc, path, selector, fam, self.layout, self.params, what, self.col)


def state_component(ctx: Context, fam: FamilyLayout, name: str, key_path: tuple, where: str = "") -> Component | None:
    """Component ``name`` of ``fam``; ``None``, with an ``unknown-state`` error at the key, if it has none."""
    comp = fam.component(name)
    if comp is None:
        ctx.col.error("unknown-state", f"{where}'{name}' is not a state component of '{fam.name}'",
                      ctx.doc.key_span(key_path), hint=f"components: {', '.join(c.name for c in fam.components)}")
    return comp


def component_nodes(ctx: Context, path: tuple, value, size: int, scope: Scope, leaves: LeafTable) -> list[Node]:
    """The ``size`` scalar nodes of a state component's value at ``path``: a list of
    entries, or one expression of that size (split into items); ``[]`` after a diagnostic."""
    if isinstance(value, list):
        if len(value) != size:
            ctx.col.error("shape-mismatch", f"expected {size} entries", ctx.doc.span_of(path))
            return []
        out = []
        for r, v in enumerate(value):
            node = ctx.lowered(path + (r,), v, scope, leaves)
            if node.size != 1:
                ctx.col.error("shape-mismatch", f"entry {r + 1} has size {node.size}; each entry is a scalar",
                              ctx.doc.span_of(path + (r,)))
                node = Const(np.nan)
            out.append(node)
        return out
    e = ctx.expr(path, value)
    if e is None:
        return []
    node = lower(e, scope, leaves, ctx.col)
    if node.size != size:
        ctx.col.error("shape-mismatch", f"expression has size {node.size}, the component has size {size}",
                      ctx.doc.span_of(path))
        return []
    if size == 1:
        return [node]
    if isinstance(node, Op) and node.op == "vec":
        return list(node.args)
    return [_component(node, r) for r in range(size)]


def _component(node: Node, r: int) -> Node:
    """Component ``r`` of a vector node, as a scalar node."""
    return Op("item", (node, Const(float(r))), 1, node.span)
