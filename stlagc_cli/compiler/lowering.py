"""Lowering AST expressions for a whole family at once (see ``stlagc_cli.expr.lowered``).

Name resolution, in order: the index variables (``i``, and ``j`` inside a coupling sum
over neighbours), the scenario's parameters, the constants ``pi`` and ``e``, and the
state components of the agent the expression belongs to (``T`` means ``T[i]``).
``comp[idx]`` names component ``comp`` of the agent whose id is ``idx``; ``idx`` is
evaluated for every member at once, wraps around a ring family, and must land on an
existing agent that has that component. ``comp[idx][k]`` is entry ``k`` (0-based) of that
vector component: a scalar leaf reading one state column per member.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..language import ast
from ..language.printer import format_expr
from ..diagnostics import Collector, Span
from ..expr.lowered import Const, Leaf, Node, Op, evaluate, is_constant
from .layout import FamilyLayout, Layout

CONSTANTS = {"pi": np.pi, "e": np.e}
#: Largest agent id or index an expression may evaluate to (exact in a float, far inside int64).
MAX_INDEX = 2 ** 53


@dataclasses.dataclass(frozen=True, eq=False)
class Scope:
    """What names mean while lowering one expression for ``M`` members of a family."""

    layout: Layout
    params: dict[str, float]
    family: FamilyLayout | None  # owner family; None for index rules / parameter-only exprs
    positions: np.ndarray  # (M,) member positions in the owner family
    index_vars: dict[str, np.ndarray]  # 'i' -> ids (M,), maybe 'j'
    allow_state: bool = True
    what: str = "expression"

    @classmethod
    def parameters_only(cls, layout: Layout, params: dict[str, float], what: str) -> Scope:
        """One value that may read parameters and constants only (no ``i``, no state):
        an index selector's bounds, a matrix entry, a communication link's end."""
        return cls(layout, params, None, np.zeros(1, np.int64), {}, False, what)

    @classmethod
    def of_members(cls, layout: Layout, params: dict[str, float], family: FamilyLayout, positions: np.ndarray,
                   what: str, allow_state: bool = True, j: np.ndarray | None = None) -> Scope:
        """The members of ``family`` at ``positions`` (shape ``(M,)``): ``i`` is each member's id
        and, inside a coupling sum, ``j`` its neighbour's id (shape ``(M,)``)."""
        index_vars = {"i": family.first_id + positions} | ({} if j is None else {"j": j})
        return cls(layout, params, family, positions, index_vars, allow_state, what)

    @property
    def members(self) -> int:
        return len(self.positions)


class LeafTable:
    """Leaf slots shared by the expressions of one group (a task's literals, say)."""

    def __init__(self) -> None:
        self.cols: list[np.ndarray] = []
        self.keys: dict[tuple, int] = {}

    def slot(self, key: tuple, cols: np.ndarray) -> int:
        if key in self.keys:
            return self.keys[key]
        self.keys[key] = len(self.cols)
        self.cols.append(cols)
        return self.keys[key]


class ShapingCollector(Collector):
    """The compile stage's diagnostics, and the parameters that shape the team.

    A parameter read where an integer is needed (an agent id or a range of ids, a ``for:``
    selector, a neighbour, a link, the agent index of ``T[i+k]``, a component index) decides
    which agents exist and who reads whom: a deployment or a campaign that changed it would
    run a plant of another shape than the controller's. ``shaping`` maps each such parameter
    to the first place it is read that way.
    """

    def __init__(self) -> None:
        super().__init__()
        self.shaping: dict[str, Span] = {}

    def read_as_integer(self, expr: ast.Expr, scope: Scope) -> None:
        for node in ast.walk(expr):
            if isinstance(node, ast.Name) and node.name in scope.params and node.name not in scope.index_vars:
                self.shaping.setdefault(node.name, node.span)


def _nan(span: Span) -> Const:
    return Const(np.nan, 1, span)


def lower(expr: ast.Expr, scope: Scope, leaves: LeafTable, col: Collector) -> Node:
    """Lower ``expr``; problems are added to ``col`` and lowered to NaN so lowering goes on."""
    if isinstance(expr, ast.Num):
        return Const(float(expr.value), 1, expr.span)
    if isinstance(expr, ast.Name):
        return _lower_name(expr, scope, leaves, col)
    if isinstance(expr, ast.StateRef):
        return _lower_ref(expr.component, expr.index, expr.span, scope, leaves, col)
    if isinstance(expr, ast.ComponentRef):
        return _lower_ref(expr.ref.component, expr.ref.index, expr.span, scope, leaves, col, expr.item)
    if isinstance(expr, ast.Vector):
        items = [lower(e, scope, leaves, col) for e in expr.items]
        for it, e in zip(items, expr.items):
            if it.size != 1:
                col.error("shape-mismatch", "vector literals hold scalars only", e.span)
                return _nan(expr.span)
        consts = [it for it in items if isinstance(it, Const)]
        if len(consts) == len(items):  # every item a constant: fold the vector
            vals = [np.asarray(it.value, float) for it in consts]
            shape = np.broadcast_shapes(*(v.shape for v in vals))
            return Const(np.stack([np.broadcast_to(v, shape) for v in vals], axis=-1), len(items), expr.span)
        return Op("vec", tuple(items), len(items), expr.span)
    if isinstance(expr, ast.Unary):
        operand = lower(expr.operand, scope, leaves, col)
        if expr.op == "+":
            return operand
        return _fold(col, Op("neg", (operand,), operand.size, expr.span))
    if isinstance(expr, ast.Binary):
        a = lower(expr.left, scope, leaves, col)
        b = lower(expr.right, scope, leaves, col)
        op = {"+": "add", "-": "sub", "*": "mul", "/": "div", "^": "pow", "mod": "mod"}[expr.op]
        if op == "mod":
            if not (is_constant(a) and is_constant(b)):
                col.error("mod-of-state", "'mod' is for index arithmetic, not for states", expr.span)
                return _nan(expr.span)
            return Const(np.mod(np.asarray(evaluate(a, []), float), np.asarray(evaluate(b, []), float)), 1, expr.span)
        if a.size != b.size and 1 not in (a.size, b.size):
            col.error("shape-mismatch", f"cannot combine a vector of size {a.size} with one of size {b.size}",
                      expr.span)
            return _nan(expr.span)
        if op in ("pow", "div") and b.size != 1:
            col.error("shape-mismatch", f"'{expr.op}' needs a scalar on its right", expr.right.span)
            return _nan(expr.span)
        if op == "mul" and a.size > 1 and b.size > 1:
            col.error("shape-mismatch", "'*' of two vectors is ambiguous; write the components out", expr.span)
            return _nan(expr.span)
        return _fold(col, Op(op, (a, b), max(a.size, b.size), expr.span))
    if isinstance(expr, ast.Call):
        args = [lower(a, scope, leaves, col) for a in expr.args]
        f = expr.func
        if ast.FUNCTIONS.get(f) == 2:  # min, max, atan2: scalars
            if any(a.size != 1 for a in args):
                col.error("shape-mismatch", f"{f}() takes scalars", expr.span)
                return _nan(expr.span)
            return _fold(col, Op(f, tuple(args), 1, expr.span))
        (a,) = args
        if f in ("norm",):
            return _fold(col, Op("norm", (a,), 1, expr.span))
        if f == "abs":
            return _fold(col, Op("abs", (a,), a.size, expr.span))
        return _fold(col, Op(f, (a,), a.size, expr.span))
    raise TypeError(expr)  # pragma: no cover


def _fold(col: Collector, node: Op) -> Node:
    """Fold constant sub-trees so curvature analysis and evaluation see plain constants.

    A constant that becomes non-finite from finite operands (``1/0``, ``exp(1000)``) is
    reported as ``[non-finite]`` instead of flowing on as inf/NaN (or raising).
    """
    if not is_constant(node):
        return node
    try:
        with np.errstate(all="ignore"):
            value = evaluate(node, [])
    except (ZeroDivisionError, OverflowError):
        value = np.nan
    finite_args = all(np.all(np.isfinite(a.value)) for a in node.args if isinstance(a, Const))
    if finite_args and not np.all(np.isfinite(value)):
        col.error("non-finite", "this constant expression is not a finite number (division by zero, "
                  "overflow or a value outside the function's domain)", node.span)
        return Const(np.nan, node.size, node.span)
    return Const(value, node.size, node.span)


def _lower_name(expr: ast.Name, scope: Scope, leaves: LeafTable, col: Collector) -> Node:
    name = expr.name
    if name in scope.index_vars:
        return Const(scope.index_vars[name].astype(float), 1, expr.span)
    if name in scope.params:
        return Const(float(scope.params[name]), 1, expr.span)
    if name in CONSTANTS:
        return Const(CONSTANTS[name], 1, expr.span)
    fam = scope.family
    if fam is not None and scope.allow_state and fam.component(name) is not None:
        return _lower_ref(name, ast.Name("i", expr.span), expr.span, scope, leaves, col)
    known = sorted(scope.index_vars) + sorted(scope.params)
    if fam is not None and scope.allow_state:
        known += [c.name for c in fam.components]
    col.error("unknown-name", f"unknown name '{name}' in {scope.what}", expr.span,
              hint=f"known names here: {', '.join(known) or 'none'}")
    return _nan(expr.span)


def _integers(expr: ast.Expr, scope: Scope, col: Collector, what: str, name: str):
    """``(value, rounded)`` of an integer-valued expression of ``i`` and the parameters for every
    member (``(M,)`` each); None, with a diagnostic at ``expr``, when it reads a state, is not a
    scalar, or is not an integer."""
    if isinstance(col, ShapingCollector):
        col.read_as_integer(expr, scope)
    before = len(col.errors)
    node = lower(expr, dataclasses.replace(scope, allow_state=False, what=what), LeafTable(), col)
    if len(col.errors) > before:
        return None
    if not isinstance(node, Const) or node.size != 1:
        col.error("bad-index", f"{'an' if name[0] in 'aeiou' else 'a'} {name} must be a scalar expression of i and "
                  "parameters", expr.span)
        return None
    value = np.broadcast_to(np.asarray(node.value, dtype=float), (scope.members,))
    rounded = np.rint(value)
    bad = np.flatnonzero(~np.isfinite(value) | (np.abs(value - rounded) > 1e-9))
    if bad.size:
        col.error("non-integer-index", f"{name} evaluates to {value[bad[0]]:g}, not an integer", expr.span)
        return None
    return value, rounded


def eval_index(expr: ast.Expr, scope: Scope, col: Collector) -> np.ndarray | None:
    """Evaluate an index expression for every member; ``None`` (and a diagnostic) if invalid."""
    found = _integers(expr, scope, col, "an index expression", "agent index")
    if found is None:
        return None
    value, rounded = found
    huge = np.flatnonzero(np.abs(rounded) > MAX_INDEX)  # would overflow int64 (and no family is this large)
    if huge.size:
        col.error("index-out-of-range", f"agent index evaluates to {value[huge[0]]:g}, beyond any family "
                  f"(at most {MAX_INDEX:.0e})", expr.span)
        return None
    return rounded.astype(np.int64)


def _lower_ref(component: str, index: ast.Expr, span: Span, scope: Scope, leaves: LeafTable, col: Collector,
               item: ast.Expr | None = None) -> Node:
    """A leaf reading ``component[index]`` for every member, or entry ``item`` of it (a scalar leaf)."""
    if not scope.allow_state:
        col.error("state-not-allowed", f"{scope.what} cannot read agent states", span)
        return _nan(span)
    layout = scope.layout
    candidates = layout.families_with(component)
    if not candidates:
        names = sorted({c.name for f in layout.families for c in f.components})
        col.error("unknown-state", f"no agent has a state component '{component}'", span,
                  hint=f"state components in this scenario: {', '.join(names)}")
        return _nan(span)
    ids = eval_index(index, scope, col)
    if ids is None:
        return _nan(span)
    if len(candidates) == 1:
        ids = candidates[0].wrap(ids)
    agents = layout.agent_index(ids)
    missing = np.flatnonzero(agents < 0)
    if missing.size:
        owner = scope.index_vars.get("i")
        who = f" for i = {owner[missing[0]]}" if owner is not None and len(scope.index_vars) else ""
        ranges = ", ".join(f"{f.name} {f.first_id}..{f.last_id}" for f in candidates)
        if any(f.ring for f in candidates):
            fix = ""
        elif "j" in scope.index_vars:  # a coupling summed over neighbours
            fix = "; mark the family 'ring: true' to wrap, or 'chain: true' to skip the neighbours past its ends"
        elif scope.what == "a coupling term":
            fix = ("; mark the family 'ring: true' to wrap, or write the term on x[j] with neighbours: ['i-1', "
                   "'i+1'] and 'chain: true' to skip the neighbours past its ends")
        else:
            fix = "; mark the family 'ring: true' to wrap, or restrict the rule with 'for:' to the members it fits"
        col.error("index-out-of-range", f"{component}[{ids[missing[0]]}]{who}: no agent with id {ids[missing[0]]}",
                  span, hint=f"agents with '{component}': {ranges}" + fix)
        return _nan(span)
    size = None
    cols = np.zeros((scope.members, 1), dtype=np.int64)
    for f in candidates:
        inside = (ids >= f.first_id) & (ids <= f.last_id)
        if not inside.any():
            continue
        comp = f.component(component)
        assert comp is not None  # candidates are layout.families_with(component)
        if size is not None and comp.size != size:
            col.error("shape-mismatch", f"component '{component}' has different sizes across families", span)
            return _nan(span)
        size = comp.size
        if cols.shape[1] != size:
            cols = np.zeros((scope.members, size), dtype=np.int64)
        cols[inside] = f.columns(component, ids[inside] - f.first_id)
    wrong = np.flatnonzero(~np.isin(agents, np.concatenate(
        [np.arange(f.agent_offset, f.agent_offset + f.count) for f in candidates])))
    if wrong.size:
        col.error("unknown-state", f"agent {ids[wrong[0]]} has no state component '{component}'", span)
        return _nan(span)
    # every member's agent is in a candidate family (``wrong`` is empty) and a scope has at
    # least one member (a selector or a chain's present neighbours are never empty), so a
    # family's component set the size
    assert size is not None
    if item is not None:
        k = _item_index(item, f"{component}[{format_expr(index)}]", size, scope, col)
        if k is None:
            return _nan(span)
        cols, size = cols[np.arange(scope.members), k][:, None], 1
    slot_cols = cols[:, 0] if size == 1 else cols
    key = (component, cols.tobytes(), cols.shape)
    return Leaf(leaves.slot(key, slot_cols), size, span)


def _item_index(item: ast.Expr, ref: str, size: int, scope: Scope, col: Collector) -> np.ndarray | None:
    """The entry ``item`` of ``ref[item]`` (``ref`` as written, e.g. ``p[i+1]``) for every
    member, ``(M,)``, 0-based as in numpy (no negative indices: ``p[j][-1]`` would read like
    agent arithmetic); None, with a diagnostic at the index, when it is not an integer in
    ``0..size-1``."""
    component = ref.split("[", 1)[0]
    if size == 1:
        col.error("component-of-scalar", f"'{component}' is a scalar state component: it has no entries to index",
                  item.span, hint=f"write '{ref}' with the agent index only")
        return None
    found = _integers(item, scope, col, "a component index", "component index")
    if found is None:
        return None
    value, rounded = found
    out = np.flatnonzero((rounded < 0) | (rounded >= size))
    if out.size:
        col.error("component-out-of-range", f"entry {rounded[out[0]]:g} of '{component}' does not exist: "
                  f"'{component}' has {size} entries, numbered 0..{size - 1}", item.span,
                  hint=f"entries are numbered from 0, as in numpy: '{ref}[0]' is the first, '{ref}[{size - 1}]' "
                       "the last")
        return None
    return rounded.astype(np.int64)
