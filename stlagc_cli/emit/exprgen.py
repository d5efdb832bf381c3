"""Lowered expression trees (``stlagc_cli.expr.lowered``) as straight-line numpy source.

:class:`ExprGen` writes one statement per tree node into a :class:`Block`, for the
value (mirroring ``exprs.evaluate``) and, on request, for the reverse-mode adjoints
(mirroring ``exprs.gradient`` and ``exprs._adjoints`` step by step, in the same order). The emitted program must
reproduce the library's trajectory to 1e-6, and BDF amplifies round-off through its step
size control, so the goal is the *same floating-point operations in the same order*, not
merely the same mathematics: every statement is the numpy source template of the
operator's rule in :data:`stlagc_cli.expr.ops.OPS`, the very text the library's numpy path
runs, and the traced values are the library's own (``lowered.apply_op``/``_adjoints``).

Every statement is also carried out here on the plan's initial state (a concrete trace):
its value fixes the array shapes the emitted code is specialised to (``x`` of shape
``(n,)``), and the traced gradient is compared bit for bit with ``exprs.gradient`` before
any program is written (:func:`check_same`).

Spec content is data: every name in the output is ours (``l0``, ``v3``, ``K2``), every
number is printed with ``repr``; nothing from the scenario is ever evaluated here.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

from ..diagnostics import StlagcError, error
from ..expr.lowered import Const, Leaf, Node, Op, apply_op, broadcast_operand, rule_of
from .data import ArrayTable, num

#: A traced value: what a node evaluates to on the plan's initial state (a float for a
#: scalar constant, else an array)
Value = np.ndarray | float
_T = TypeVar("_T")


class Block:
    """The statements of one emitted function body, with fresh temporaries."""

    def __init__(self, indent: str = "    "):
        self.indent = indent
        self.lines: list[str] = []
        self._count: dict[str, int] = {}

    def fresh(self, prefix: str) -> str:
        k = self._count.get(prefix, 0)
        self._count[prefix] = k + 1
        return f"{prefix}{k}"

    def add(self, line: str) -> None:
        self.lines.append(self.indent + line)

    def comment(self, text: str) -> None:
        self.add("# " + text)

    def text(self) -> str:
        return "\n".join(self.lines)


def unsupported(message: str) -> StlagcError:
    return StlagcError(error("emit-unsupported", message,
                             hint="simulate this scenario with 'stlagc simulate' instead of a compiled program"))


class ExprGen:
    """Emit the value (and adjoints) of lowered trees that share one leaf table.

    Parameters
    ----------
    block : Block
        Receives the statements.
    table : ArrayTable
        Receives non-scalar constants (named ``K0``, ``K1``, ...).
    leaves : list of (name, value)
        For every leaf slot, the emitted variable holding it and its value in the trace.
    smooth : float
        The ``abs``/``norm`` smoothing of ``exprs.evaluate`` for these trees (emitted as
        ``smooth_name``, whose value must equal ``smooth``).
    """

    def __init__(self, block: Block, table: ArrayTable, leaves: list[tuple[str, np.ndarray]], smooth: float = 0.0,
                 smooth_name: str = "DELTA"):
        self.b = block
        self.table = table
        self.leaves = leaves
        self.smooth = float(smooth)
        self.smooth_name = smooth_name
        self.values: dict[int, tuple[str, Value]] = {}  # id(node) -> (source, traced value)
        self.grads: list[tuple[str, np.ndarray] | None] = [None] * len(leaves)

    # ------------------------------------------------------------------ helpers
    def _const(self, node: Const) -> tuple[str, Value]:
        v = node.value
        if np.ndim(v) == 0:
            return num(v), v
        return self.table.add("K#", np.asarray(v, dtype=float), "constant of a lowered expression"), v

    def _let(self, code: str, value: _T, prefix: str = "v") -> tuple[str, _T]:
        name = self.b.fresh(prefix)
        self.b.add(f"{name} = {code}")
        return name, value

    let = _let  # the structural rules of the operator table emit through this

    @staticmethod
    def _bcast_src(src: str, value, a_size: int, out_size: int) -> tuple[str, object]:
        """``exprs.broadcast_operand``: a trailing axis on scalar-valued operands of a vector op."""
        if a_size == 1 and out_size > 1:
            if np.ndim(value) == 0:  # a 0-d constant broadcasts by itself, to the same values
                return src, value
            return f"{src}[..., None]", broadcast_operand(value, a_size, out_size)
        return src, value

    # ------------------------------------------------------------------ value
    def value(self, node: Node) -> tuple[str, Value]:
        """Source text (a name or a literal) of ``node``'s value, emitting what it needs."""
        key = id(node)
        if key in self.values:
            return self.values[key]
        out: tuple[str, Value]
        if isinstance(node, Const):
            out = self._const(node)
        elif isinstance(node, Leaf):
            out = self.leaves[node.slot]
        elif isinstance(node, Op):
            out = self._op(node)
        else:  # pragma: no cover
            raise unsupported(f"unknown expression node {type(node).__name__}")
        self.values[key] = out
        return out

    def _op(self, node: Op) -> tuple[str, Value]:
        args = [self.value(a) for a in node.args]
        srcs, vals = [s for s, _ in args], [v for _, v in args]
        if node.rules is None:
            raise unsupported(f"the expression operation '{node.op}' has no emitter")
        rule = rule_of(node, self.smooth)
        with np.errstate(all="ignore"):
            value = apply_op(node, vals, self.smooth)
        if rule.structural is not None:
            return self._let(rule.structural["emit_value"](srcs, vals), value)
        names = {"d": self.smooth_name, "a": srcs[0]}
        if rule.arity == 2:
            names["a"] = self._bcast_src(srcs[0], vals[0], node.args[0].size, node.size)[0]
            names["b"] = self._bcast_src(srcs[1], vals[1], node.args[1].size, node.size)[0]
        return self._let(rule.value.format(**names), value)

    # ------------------------------------------------------------------ gradient
    def gradient(self, node: Node) -> tuple[tuple[str, np.ndarray], list[tuple[str, np.ndarray] | None]]:
        """Value and, per leaf slot, ``d value / d leaf`` (``exprs.gradient``)."""
        self.grads = [None] * len(self.leaves)
        src, traced = self.value(node)
        value = np.asarray(traced, dtype=float)
        seed = self._let(f"np.ones_like(np.asarray({src}, dtype=float))", np.ones_like(value), "a")
        self._backward(node, seed)
        return (src, value), list(self.grads)

    def _reduce_to(self, adj: tuple[str, np.ndarray], size_from: int, size_to: int, like) -> tuple[str, np.ndarray]:
        """``exprs._reduce_to``, decided on the traced shapes."""
        src, a = adj[0], np.asarray(adj[1])
        if size_to == 1 and size_from > 1:
            src, a = self._let(f"{src}.sum(axis=-1)", a.sum(axis=-1), "a")
        like = np.asarray(like)
        if a.shape != like.shape:
            while a.ndim > like.ndim:
                src, a = self._let(f"{src}.sum(axis=0)", a.sum(axis=0), "a")
            for ax, (m, n) in enumerate(zip(a.shape, like.shape)):
                if n == 1 and m != 1:
                    src, a = self._let(f"{src}.sum(axis={ax}, keepdims=True)", a.sum(axis=ax, keepdims=True), "a")
        return src, a

    def _backward(self, node: Node, adj: tuple[str, np.ndarray]) -> None:
        if isinstance(node, Const):
            return
        asrc, av = adj
        if isinstance(node, Leaf):
            lname, lval = self.leaves[node.slot]
            shape = np.shape(lval)
            if np.shape(av) != shape:
                asrc, av = self._let(f"np.broadcast_to({asrc}, {lname}.shape)", np.broadcast_to(av, shape), "a")
            g = self.grads[node.slot]
            if g is None:
                self.grads[node.slot] = (asrc, np.array(av))
            else:
                self.grads[node.slot] = self._let(f"{g[0]} + {asrc}", g[1] + av, "a")
            return
        op, args = node.op, node.args
        vals = [self.values[id(a)] for a in args]
        osrc, out = self.values[id(node)]
        with np.errstate(all="ignore"):
            self._backward_op(node, op, args, vals, osrc, out, asrc, av)

    def _backward_op(self, node, op, args, vals, osrc, out, asrc, av) -> None:
        """The rule's adjoint templates, each operand's subtree finished before the next."""
        rule = rule_of(node, self.smooth)
        if rule.structural is not None:
            for k, adj in rule.structural["emit_adjoints"](self, node, asrc, av, vals, osrc, out):
                self._backward(args[k], adj)
            return
        need = tuple(not a.constant for a in args)
        if not any(need):
            return
        names = {"g": asrc, "out": osrc, "d": self.smooth_name, "a": vals[0][0]}
        # the traced adjoints are the library's own rule on the traced values (before the
        # sum over broadcast axes, which _reduce_to emits)
        if rule.arity == 2:
            names["a"] = self._bcast_src(vals[0][0], vals[0][1], args[0].size, node.size)[0]
            names["b"] = self._bcast_src(vals[1][0], vals[1][1], args[1].size, node.size)[0]
            traced = rule.np_adjoint(av, broadcast_operand(vals[0][1], args[0].size, node.size),
                                     broadcast_operand(vals[1][1], args[1].size, node.size), out, self.smooth, need)
        else:
            traced = (rule.np_adjoint(av, vals[0][1], out, self.smooth),)
        for let_name, template in rule.lets:
            names[let_name] = self._let(template.format(**names), None, "k")[0]
        for k, needed in enumerate(need):
            if not needed:
                continue
            src = rule.adjoints[k].format(**names)
            if src != asrc:  # a pass-through adjoint needs no statement
                src = self._let(src, None, "a")[0]
            adj = (src, np.asarray(traced[k]))
            self._backward(args[k], self._reduce_to(adj, node.size, args[k].size, vals[k][1]))


def same(a, b) -> bool:
    """Bit-for-bit equality of traced and library values (NaN equal to NaN, -0.0 to 0.0)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def check_same(what: str, traced, library) -> None:
    """Refuse to emit a program whose arithmetic differs from the library's on the trace."""
    if not same(traced, library):
        raise unsupported(f"the emitted code for {what} does not reproduce the library's values bit for bit "
                          "(an expression form the emitter does not mirror)")
