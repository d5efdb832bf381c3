"""Lowered expressions: AST expressions compiled to vectorised numpy, with exact gradients.

An expression written once for a whole indexed family (``2 - |T[i] - T[i+2]|``) is
*lowered* for that family: every state reference becomes a :class:`Leaf` whose column
indices into the global state vector ``x`` are an integer array with one row per family
member, and every parameter or index variable becomes a :class:`Const` (a float or an
array with one entry per member). Evaluating the lowered tree on ``x`` of shape ``(n,)``
or ``(K, n)`` evaluates all members at once: leaf values are ``x[..., cols]``.

Shapes: a scalar node has value shape ``(..., M)`` for ``M`` members; a vector node of
size ``k`` has ``(..., M, k)``.

What each operator computes (value, adjoints, curvature) is its rule in the operator
table, :data:`stlagc_cli.expr.ops.OPS`; this module is the numpy backend of that table.

:func:`gradient` is reverse-mode differentiation over the lowered tree and returns, for
every leaf, ``d value / d leaf`` of the leaf's shape: the exact ``drho/dx`` the
controller of eq. ``controller`` needs, as sparse (column, value) pairs.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np

from ..diagnostics import UNKNOWN_SPAN, Span
from .ops import AFFINE, CONCAVE, CONST, CONVEX, UNKNOWN, OPS, Rule, resolve  # noqa: F401 - re-exported


class _Cached:
    """Per-node caches (the tape of :func:`tape_of`) live in the node's ``__dict__``, so they
    die with the node: a process that compiles many plans keeps no old plan alive. They are
    left out of pickles (a plan stays a plain value) and rebuilt on demand."""

    # Declarations only (a plain base class: the dataclass decorator of a subclass reads
    # its own annotations, so neither becomes a field). Every subclass is a dataclass.
    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]
    #: reads no leaf: a class attribute of Const and Leaf, set per node by Op.__post_init__
    constant: bool

    def __getstate__(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __setstate__(self, state: dict) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)
        self.__post_init__()

    def __post_init__(self) -> None:
        pass


@dataclasses.dataclass(frozen=True, eq=False)
class Const(_Cached):
    value: np.ndarray | float  # scalar, (M,), (k,) or (M, k)
    size: int = 1
    span: Span = UNKNOWN_SPAN

    constant = True  # reads no leaf (a class attribute, not a field)


@dataclasses.dataclass(frozen=True, eq=False)
class Leaf(_Cached):
    slot: int  # index into the owning LoweredFunction's ``cols`` list
    size: int = 1
    span: Span = UNKNOWN_SPAN

    constant = False


class _Resolved(_Cached):
    """Declares what :meth:`Op.__post_init__` derives (outside the dataclass, so not a field)."""

    #: (exact, smoothed) rules of :func:`stlagc_cli.expr.ops.resolve`; None: an unknown operator
    rules: tuple[Rule, Rule] | None


@dataclasses.dataclass(frozen=True, eq=False)
class Op(_Resolved):
    """An operator node; what ``op`` means is its :data:`stlagc_cli.expr.ops.OPS` rule.

    ``constant`` (reads no leaf) and ``rules`` (the exact and the smoothed rule, see
    :func:`stlagc_cli.expr.ops.resolve`) are derived once, at construction: the reverse pass
    asks them of every node at every evaluation."""

    op: str  # a key of ops.OPS: neg, add, sub, mul, div, pow, norm, abs, sin, ... min, max, vec, item
    args: tuple[Node, ...]
    size: int = 1
    span: Span = UNKNOWN_SPAN

    def __post_init__(self) -> None:
        object.__setattr__(self, "constant", all(a.constant for a in self.args))
        object.__setattr__(self, "rules", resolve(self.op, tuple(a.size for a in self.args)))


Node = Const | Leaf | Op


def is_constant(node: Node) -> bool:
    """True when ``node`` reads no leaf (decided when the node was built)."""
    return node.constant


# --------------------------------------------------------------------------- evaluation
def broadcast_operand(a: np.ndarray, a_size: int, out_size: int) -> np.ndarray:
    """Give a scalar-valued array a trailing axis so it broadcasts against vectors."""
    if a_size == 1 and out_size > 1:
        return np.asarray(a)[..., None]
    return a


def evaluate(node: Node, leaves: list[np.ndarray], smooth: float = 0.0):
    """Value of ``node`` given leaf values (``x[..., cols]`` for each slot).

    ``smooth > 0`` evaluates ``abs``/``norm`` as ``sqrt(s^2 + smooth^2)`` (the conservative
    smoothing: it can only lower a concave predicate).
    """
    if isinstance(node, Const):
        return node.value
    if isinstance(node, Leaf):
        return leaves[node.slot]
    return apply_op(node, [evaluate(a, leaves, smooth) for a in node.args], smooth)


def rule_of(node: Op, smooth: float) -> Rule:
    rules = node.rules
    if rules is None:  # pragma: no cover - lowering only builds operators of the table
        raise ValueError(f"unknown expression operator {node.op!r}")
    return rules[1] if smooth > 0 else rules[0]


def apply_op(node: Op, vals: list, smooth: float):
    """The value of one operator node from its operands' values (the table's numpy rule)."""
    rule = rule_of(node, smooth)
    if rule.structural is not None:
        return rule.np_value(vals)
    if rule.arity == 2:
        s = node.size
        return rule.np_value(broadcast_operand(vals[0], node.args[0].size, s),
                             broadcast_operand(vals[1], node.args[1].size, s), smooth)
    return rule.np_value(vals[0], smooth)


# --------------------------------------------------------------------------- gradients
def gradient(node: Node, leaves: list[np.ndarray], smooth: float = 0.0) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """Value and reverse-mode gradient of a scalar node with respect to every leaf slot.

    Returns ``(value, grads)`` where ``grads[slot]`` has the shape of ``leaves[slot]``
    (or is ``None`` when the node does not depend on that slot).

    The tree is flattened once into a tape (:func:`tape_of`); the forward pass fills one value
    per tape entry and the reverse pass walks the tree depth first, left to right, with an
    explicit stack. The controller calls this for every task group at every evaluation, so
    the bookkeeping per node matters as much as numpy's work on small teams.
    """
    nodes, args_of = tape_of(node)
    vals = _tape_values(nodes, args_of, leaves, smooth)
    value = vals[-1]
    grads: list[np.ndarray | None] = [None] * len(leaves)
    stack = [(len(nodes) - 1, np.ones_like(np.asarray(value, dtype=float)))]
    while stack:
        k, adj = stack.pop()
        nd = nodes[k]
        if isinstance(nd, Leaf):
            g = grads[nd.slot]
            shape = np.shape(leaves[nd.slot])
            if np.shape(adj) != shape:
                adj = np.broadcast_to(adj, shape)
            # Adjoints are never modified in place (sums make new arrays), so the first one
            # is stored as it is; a broadcast view is copied to own its memory.
            grads[nd.slot] = (adj.copy() if not adj.flags.writeable else adj) if g is None else g + adj
            continue
        if isinstance(nd, Const):
            continue  # a constant root: no gradient
        idx = args_of[k]
        children = _adjoints(nd, adj, [vals[i] for i in idx], vals[k], smooth)
        # pushed in reverse so the first operand's subtree is finished first
        stack.extend((idx[j], da) for j, da in reversed(children))
    return np.asarray(value, dtype=float), grads


def evaluate_taped(node: Node, leaves: list[np.ndarray], smooth: float = 0.0):
    """:func:`evaluate` over the node's memoised tape: no recursion, each shared node once,
    the same values. For the hot paths (coupling, robustness, models) whose nodes live as
    long as the plan; a node evaluated once is cheaper with :func:`evaluate` (no tape built)."""
    return _tape_values(*tape_of(node), leaves, smooth)[-1]


def _tape_values(nodes, args_of, leaves, smooth: float) -> list:
    vals: list = [None] * len(nodes)
    for k, nd in enumerate(nodes):
        if isinstance(nd, Op):
            vals[k] = apply_op(nd, [vals[i] for i in args_of[k]], smooth)
        elif isinstance(nd, Leaf):
            vals[k] = leaves[nd.slot]
        else:
            vals[k] = nd.value
    return vals


def tape_of(root: Node) -> tuple[tuple[Node, ...], tuple[tuple[int, ...], ...]]:
    """Post-order list of the distinct nodes under ``root`` (root last) and, per entry, the
    tape positions of its operands (empty for leaves and constants).

    Distinct means structurally: ``p - p[j]`` written twice in one coupling term is one
    entry, computed once. Equal subtrees have equal values, so this changes no number; the
    reverse pass still visits an entry once per use, in the tree's order.

    Memoised on the root itself (its ``__dict__``), so the tape lives exactly as long as the
    tree: no process-wide cache keeps old plans alive."""
    tape = root.__dict__.get("_tape")
    if tape is None:
        tape = _build_tape(root)
        object.__setattr__(root, "_tape", tape)
    return tape


def _build_tape(root: Node) -> tuple[tuple[Node, ...], tuple[tuple[int, ...], ...]]:
    pos: dict[int, int] = {}
    by_structure: dict[tuple, int] = {}
    nodes: list[Node] = []
    args_of: list[tuple[int, ...]] = []

    def visit(nd: Node) -> int:
        if id(nd) in pos:
            return pos[id(nd)]
        idx = tuple(visit(a) for a in nd.args) if isinstance(nd, Op) else ()
        if isinstance(nd, Leaf):
            key: tuple = ("leaf", nd.slot, nd.size)
        elif isinstance(nd, Const):
            v = np.asarray(nd.value)
            key = ("const", nd.size, v.shape, v.dtype.str, v.tobytes())
        else:
            key = ("op", nd.op, nd.size, idx)
        if key not in by_structure:
            by_structure[key] = len(nodes)
            nodes.append(nd)
            args_of.append(idx)
        pos[id(nd)] = by_structure[key]
        return pos[id(nd)]

    visit(root)
    return tuple(nodes), tuple(args_of)


def _reduce_to(adj: np.ndarray, size_from: int, size_to: int, like) -> np.ndarray:
    """Sum an adjoint back to the shape of an operand that was broadcast."""
    if size_from == size_to and adj.shape == np.shape(like):
        return adj  # the common case: nothing was broadcast
    if size_to == 1 and size_from > 1:
        adj = adj.sum(axis=-1)
    like = np.asarray(like)
    if adj.shape != like.shape:
        # sum over leading axes introduced by broadcasting (constants have no gradient anyway)
        while adj.ndim > like.ndim:
            adj = adj.sum(axis=0)
        for ax, (m, n) in enumerate(zip(adj.shape, like.shape)):
            if n == 1 and m != 1:
                adj = adj.sum(axis=ax, keepdims=True)
    return adj


def _adjoints(node: Op, adj: np.ndarray, vals: list, out, smooth: float) -> list[tuple[int, np.ndarray]]:
    """The adjoints ``node`` passes to its non-constant operands, ``[(operand index, adj)]``."""
    rule = rule_of(node, smooth)
    if rule.structural is not None:
        return rule.np_adjoint(node, adj, vals, out)
    args = node.args
    if rule.arity == 2:
        a = broadcast_operand(vals[0], args[0].size, node.size)
        b = broadcast_operand(vals[1], args[1].size, node.size)
        need = (not args[0].constant, not args[1].constant)
        da, db = rule.np_adjoint(adj, a, b, out, smooth, need)
        res = []
        if need[0]:
            res.append((0, _reduce_to(np.asarray(da), node.size, args[0].size, vals[0])))
        if need[1]:
            res.append((1, _reduce_to(np.asarray(db), node.size, args[1].size, vals[1])))
        return res
    if args[0].constant:
        return []
    return [(0, rule.np_adjoint(adj, vals[0], out, smooth))]


# --------------------------------------------------------------------------- curvature
def _constant_value(node: Node) -> np.ndarray:
    return np.asarray(evaluate(node, []), dtype=float)


def curvature(node: Node) -> tuple[str, Span | None]:
    """Disciplined-convex curvature of ``node`` and, if unknown/offending, the span to blame
    (the table's curvature rule of each operator, composed bottom-up)."""
    if isinstance(node, Const):
        return CONST, None
    if isinstance(node, Leaf):
        return AFFINE, None
    cs = [curvature(a) for a in node.args]
    kinds = tuple(c for c, _ in cs)
    blame = next((s for c, s in cs if s is not None), None)
    if all(k == CONST for k in kinds):
        return CONST, None
    out = node.rules[0].curvature(kinds, node.args, _constant_value) if node.rules else UNKNOWN
    if out == UNKNOWN:
        return UNKNOWN, blame or node.span
    return out, blame


def convex_atoms(node: Node) -> list[Op]:
    """The ``abs``/``norm`` nodes of a tree (their arguments are the affine maps that bound it)."""
    out: list[Op] = []
    if isinstance(node, Op):
        if node.rules is not None and node.rules[0].convex_atom:
            out.append(node)
        for a in node.args:
            out.extend(convex_atoms(a))
    return out
