"""Lowered expressions: AST expressions compiled to vectorised numpy, with exact gradients.

An expression written once for a whole indexed family (``2 - |T[i] - T[i+2]|``) is
*lowered* for that family: every state reference becomes a :class:`Leaf` whose column
indices into the global state vector ``x`` are an integer array with one row per family
member, and every parameter or index variable becomes a :class:`Const` (a float or an
array with one entry per member). Evaluating the lowered tree on ``x`` of shape ``(n,)``
or ``(K, n)`` evaluates all members at once: leaf values are ``x[..., cols]``.

Shapes: a scalar node has value shape ``(..., M)`` for ``M`` members; a vector node of
size ``k`` has ``(..., M, k)``.

:func:`gradient` is reverse-mode differentiation over the lowered tree and returns, for
every leaf, ``d value / d leaf`` of the leaf's shape: the exact ``drho/dx`` the
controller of eq. ``controller`` needs, as sparse (column, value) pairs.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Union

import numpy as np

from ..diagnostics import UNKNOWN_SPAN, Span


@dataclasses.dataclass(frozen=True, eq=False)
class Const:
    value: np.ndarray | float  # scalar, (M,), (k,) or (M, k)
    size: int = 1
    span: Span = UNKNOWN_SPAN


@dataclasses.dataclass(frozen=True, eq=False)
class Leaf:
    slot: int  # index into the owning LoweredFunction's ``cols`` list
    size: int = 1
    span: Span = UNKNOWN_SPAN


@dataclasses.dataclass(frozen=True, eq=False)
class Op:
    op: str  # neg, add, sub, mul, div, pow, norm, abs, sin, ... min, max, vec
    args: tuple[Node, ...]
    size: int = 1
    span: Span = UNKNOWN_SPAN


Node = Union[Const, Leaf, Op]

UNARY = {"neg", "abs", "norm", "sin", "cos", "tan", "exp", "log", "sqrt", "deg", "rad", "sabs", "snorm"}


@functools.lru_cache(maxsize=None)
def is_constant(node: Node) -> bool:
    """True when ``node`` reads no leaf. Memoised per node: the reverse pass asks it of every
    operand at every evaluation (nodes hash by identity; they live as long as the plan)."""
    if isinstance(node, Const):
        return True
    if isinstance(node, Leaf):
        return False
    return all(is_constant(a) for a in node.args)


# --------------------------------------------------------------------------- evaluation
def _bcast(a: np.ndarray, a_size: int, out_size: int) -> np.ndarray:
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
    return _apply(node, [evaluate(a, leaves, smooth) for a in node.args], smooth)


def _apply(node: Op, vals: list, smooth: float):
    op, s = node.op, node.size
    if op == "vec":
        parts = [np.asarray(v, dtype=float) for v in vals]
        shape = np.broadcast_shapes(*(p.shape for p in parts))
        return np.stack([np.broadcast_to(p, shape) for p in parts], axis=-1)
    if op == "item":
        return vals[0][..., int(vals[1])]
    if op in ("add", "sub", "mul", "div", "pow", "min", "max"):
        a = _bcast(vals[0], node.args[0].size, s)
        b = _bcast(vals[1], node.args[1].size, s)
        if op == "add":
            return a + b
        if op == "sub":
            return a - b
        if op == "mul":
            return a * b
        if op == "div":
            return a / b
        if op == "pow":
            return np.power(a, b)
        return np.minimum(a, b) if op == "min" else np.maximum(a, b)
    (a,) = vals
    if op == "neg":
        return -a
    if op == "abs":
        return np.sqrt(a * a + smooth * smooth) if smooth > 0 else np.abs(a)
    if op == "norm":
        if node.args[0].size == 1:
            return np.sqrt(a * a + smooth * smooth) if smooth > 0 else np.abs(a)
        return np.sqrt(np.sum(a * a, axis=-1) + smooth * smooth)
    if op == "deg":
        return a * (180.0 / np.pi)
    if op == "rad":
        return a * (np.pi / 180.0)
    return getattr(np, {"sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp", "log": "log", "sqrt": "sqrt"}[op])(a)


# --------------------------------------------------------------------------- gradients
def gradient(node: Node, leaves: list[np.ndarray], smooth: float = 0.0) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """Value and reverse-mode gradient of a scalar node with respect to every leaf slot.

    Returns ``(value, grads)`` where ``grads[slot]`` has the shape of ``leaves[slot]``
    (or is ``None`` when the node does not depend on that slot).

    The tree is flattened once into a tape (:func:`_tape`); the forward pass fills one value
    per tape entry and the reverse pass walks the tree depth first, left to right, with an
    explicit stack. The controller calls this for every task group at every evaluation, so
    the bookkeeping per node matters as much as numpy's work on small teams.
    """
    nodes, args_of = _tape(node)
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
    long as the plan; transient nodes use :func:`evaluate` (the tape cache would keep them)."""
    return _tape_values(*_tape(node), leaves, smooth)[-1]


def _tape_values(nodes, args_of, leaves, smooth: float) -> list:
    vals: list = [None] * len(nodes)
    for k, nd in enumerate(nodes):
        if isinstance(nd, Op):
            vals[k] = _apply(nd, [vals[i] for i in args_of[k]], smooth)
        elif isinstance(nd, Leaf):
            vals[k] = leaves[nd.slot]
        else:
            vals[k] = nd.value
    return vals


@functools.lru_cache(maxsize=None)
def _tape(root: Node) -> tuple[tuple[Node, ...], tuple[tuple[int, ...], ...]]:
    """Post-order list of the distinct nodes under ``root`` (root last) and, per entry, the
    tape positions of its operands (empty for leaves and constants).

    Distinct means structurally: ``p - p[j]`` written twice in one coupling term is one
    entry, computed once. Equal subtrees have equal values, so this changes no number; the
    reverse pass still visits an entry once per use, in the tree's order."""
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
    op, args = node.op, node.args
    if op == "vec":
        return [(k, adj[..., k]) for k, a in enumerate(args) if not is_constant(a)]
    if op == "item":
        full = np.zeros(np.shape(vals[0]))
        full[..., int(vals[1])] = adj
        return [(0, full)]
    if op in ("add", "sub", "mul", "div", "pow", "min", "max"):
        a = _bcast(vals[0], args[0].size, node.size)
        b = _bcast(vals[1], args[1].size, node.size)
        if op == "add":
            da, db = adj, adj
        elif op == "sub":
            da, db = adj, -adj
        elif op == "mul":
            da, db = adj * b, adj * a
        elif op == "div":
            da, db = adj / b, -adj * a / (b * b)
        elif op == "pow":
            da = adj * b * np.power(a, b - 1)
            db = adj * np.asarray(out) * np.log(np.where(a > 0, a, 1.0)) if not is_constant(args[1]) else None
        else:
            pick = (a <= b) if op == "min" else (a >= b)
            da, db = adj * pick, adj * (~pick)
        res = []
        if not is_constant(args[0]):
            res.append((0, _reduce_to(np.asarray(da), node.size, args[0].size, vals[0])))
        if db is not None and not is_constant(args[1]):
            res.append((1, _reduce_to(np.asarray(db), node.size, args[1].size, vals[1])))
        return res
    (a,) = vals
    (arg,) = args
    if is_constant(arg):
        return []
    if op == "neg":
        da = -adj
    elif op == "abs" or (op == "norm" and arg.size == 1):
        da = adj * (a / np.sqrt(a * a + smooth * smooth) if smooth > 0 else np.sign(a))
    elif op == "norm":
        n = np.asarray(out)[..., None]
        safe = np.where(n > 0, n, 1.0)
        da = adj[..., None] * np.where(n > 0, a / safe, 0.0)
    elif op == "deg":
        da = adj * (180.0 / np.pi)
    elif op == "rad":
        da = adj * (np.pi / 180.0)
    elif op == "sin":
        da = adj * np.cos(a)
    elif op == "cos":
        da = -adj * np.sin(a)
    elif op == "tan":
        da = adj / np.cos(a) ** 2
    elif op == "exp":
        da = adj * out
    elif op == "log":
        da = adj / a
    elif op == "sqrt":
        da = adj * 0.5 / np.where(out > 0, out, np.inf)
    else:  # pragma: no cover - lowering only emits the ops above
        raise ValueError(op)
    return [(0, da)]


# --------------------------------------------------------------------------- curvature
CONST, AFFINE, CONVEX, CONCAVE, UNKNOWN = "constant", "affine", "convex", "concave", "unknown"


def _sign_of(node: Node) -> int:
    """+1 / -1 / 0 when a constant node is >= 0 / <= 0 for every member, else 2 (mixed)."""
    v = np.asarray(evaluate(node, []), dtype=float)
    if np.all(v >= 0):
        return 1
    if np.all(v <= 0):
        return -1
    return 2


def _scale(c: str, sign: int) -> str:
    if c in (CONST, AFFINE):
        return c
    if sign == 1:
        return c
    if sign == -1:
        return {CONVEX: CONCAVE, CONCAVE: CONVEX}.get(c, UNKNOWN)
    return UNKNOWN


def _add(a: str, b: str) -> str:
    if a == CONST:
        return b
    if b == CONST:
        return a
    if a == AFFINE:
        return b
    if b == AFFINE:
        return a
    return a if a == b and a in (CONVEX, CONCAVE) else UNKNOWN


def _same(a: Node, b: Node) -> bool:
    """Whether two trees compute the same thing (same operators, leaf slots and constants)."""
    if isinstance(a, Leaf) and isinstance(b, Leaf):
        return a.slot == b.slot and a.size == b.size
    if isinstance(a, Const) and isinstance(b, Const):
        return np.array_equal(np.asarray(a.value), np.asarray(b.value))
    if isinstance(a, Op) and isinstance(b, Op):
        return a.op == b.op and len(a.args) == len(b.args) and all(_same(x, y) for x, y in zip(a.args, b.args))
    return False


def curvature(node: Node) -> tuple[str, Span | None]:
    """Disciplined-convex curvature of ``node`` and, if unknown/offending, the span to blame."""
    if isinstance(node, Const):
        return CONST, None
    if isinstance(node, Leaf):
        return AFFINE, None
    op, args = node.op, node.args
    cs = [curvature(a) for a in args]
    kinds = [c for c, _ in cs]
    blame = next((s for c, s in cs if s is not None), None)
    if all(k == CONST for k in kinds):
        return CONST, None
    if op == "vec":
        if all(k in (CONST, AFFINE) for k in kinds):
            return AFFINE, None
        if all(k in (CONST, AFFINE, CONVEX) for k in kinds):
            return CONVEX, None
        if all(k in (CONST, AFFINE, CONCAVE) for k in kinds):
            return CONCAVE, None
        return UNKNOWN, blame or node.span
    if op == "add":
        out = _add(kinds[0], kinds[1])
    elif op == "sub":
        out = _add(kinds[0], _scale(kinds[1], -1))
    elif op == "neg":
        out = _scale(kinds[0], -1)
    elif op in ("deg", "rad", "item"):
        out = kinds[0]
    elif op == "mul":
        if kinds[0] == CONST:
            out = _scale(kinds[1], _sign_of(args[0]))
        elif kinds[1] == CONST:
            out = _scale(kinds[0], _sign_of(args[1]))
        elif kinds[0] == AFFINE and _same(args[0], args[1]) and node.size == 1:
            out = CONVEX  # a square, a*a: 'x[1]*x[1] <= 4' is a concave predicate
        else:
            out = UNKNOWN
    elif op == "div":
        out = _scale(kinds[0], _sign_of(args[1])) if kinds[1] == CONST else UNKNOWN
    elif op in ("abs", "norm"):
        out = CONVEX if kinds[0] == AFFINE else UNKNOWN
    elif op == "pow":
        if kinds[1] == CONST and kinds[0] == AFFINE:
            p = np.asarray(evaluate(args[1], []), dtype=float)
            if np.all(p == 1):
                out = AFFINE
            elif np.all((p >= 1) & (np.mod(p, 2) == 0)):
                out = CONVEX
            else:
                out = UNKNOWN
        else:
            out = UNKNOWN
    elif op == "exp":
        out = CONVEX if kinds[0] in (AFFINE, CONVEX) else UNKNOWN
    elif op in ("log", "sqrt"):
        out = CONCAVE if kinds[0] in (AFFINE, CONCAVE) else UNKNOWN
    elif op == "min":
        out = CONCAVE if all(k in (CONST, AFFINE, CONCAVE) for k in kinds) else UNKNOWN
    elif op == "max":
        out = CONVEX if all(k in (CONST, AFFINE, CONVEX) for k in kinds) else UNKNOWN
    else:  # sin, cos, tan of a non-constant
        out = UNKNOWN
    if out == UNKNOWN:
        return UNKNOWN, blame or node.span
    return out, blame


def convex_atoms(node: Node) -> list[Op]:
    """The ``abs``/``norm`` nodes of a tree (their arguments are the affine maps that bound it)."""
    out: list[Op] = []
    if isinstance(node, Op):
        if node.op in ("abs", "norm"):
            out.append(node)
        for a in node.args:
            out.extend(convex_atoms(a))
    return out
