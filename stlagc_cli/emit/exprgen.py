"""Lowered expression trees (``stlagc_cli.expr.lowered``) as straight-line numpy source.

:class:`ExprGen` writes one statement per tree node into a :class:`Block`, for the
value (mirroring ``exprs.evaluate``) and, on request, for the reverse-mode adjoints
(mirroring ``exprs.gradient`` and ``exprs._adjoints`` step by step, in the same order). The emitted program must
reproduce the library's trajectory to 1e-6, and BDF amplifies round-off through its step
size control, so the goal is the *same floating-point operations in the same order*, not
merely the same mathematics.

Every statement is also carried out here on the plan's initial state (a concrete trace):
its value fixes the array shapes the emitted code is specialised to (``x`` of shape
``(n,)``), and the traced gradient is compared bit for bit with ``exprs.gradient`` before
any program is written (:func:`check_same`).

Spec content is data: every name in the output is ours (``l0``, ``v3``, ``K2``), every
number is printed with ``repr``; nothing from the scenario is ever evaluated here.
"""

from __future__ import annotations

import numpy as np

from ..diagnostics import StlagcError, error
from ..expr.lowered import Const, Leaf, Node, Op, _apply, _bcast, is_constant
from .data import ArrayTable, num

_FUNCS = {"sin", "cos", "tan", "exp", "log", "sqrt"}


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
        self.values: dict[int, tuple[str, object]] = {}  # id(node) -> (source, traced value)
        self.grads: list[tuple[str, np.ndarray] | None] = [None] * len(leaves)

    # ------------------------------------------------------------------ helpers
    def _const(self, node: Const) -> tuple[str, object]:
        v = node.value
        if np.ndim(v) == 0:
            return num(v), v
        return self.table.add("K#", np.asarray(v, dtype=float), "constant of a lowered expression"), v

    def _let(self, code: str, value, prefix: str = "v") -> tuple[str, object]:
        name = self.b.fresh(prefix)
        self.b.add(f"{name} = {code}")
        return name, value

    def _sq(self) -> str:
        return f"{self.smooth_name} * {self.smooth_name}"

    @staticmethod
    def _bcast_src(src: str, value, a_size: int, out_size: int) -> tuple[str, object]:
        """``exprs._bcast``: a trailing axis on scalar-valued operands of a vector op."""
        if a_size == 1 and out_size > 1:
            if np.ndim(value) == 0:  # a 0-d constant broadcasts by itself, to the same values
                return src, value
            return f"{src}[..., None]", _bcast(value, a_size, out_size)
        return src, value

    # ------------------------------------------------------------------ value
    def value(self, node: Node) -> tuple[str, object]:
        """Source text (a name or a literal) of ``node``'s value, emitting what it needs."""
        key = id(node)
        if key in self.values:
            return self.values[key]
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

    def _op(self, node: Op) -> tuple[str, object]:
        args = [self.value(a) for a in node.args]
        srcs, vals = [s for s, _ in args], [v for _, v in args]
        op, s = node.op, node.size
        with np.errstate(all="ignore"):
            value = _apply(node, vals, self.smooth)
        if op == "vec":
            return self._let(f"_vec({', '.join(srcs)})", value)
        if op == "item":
            return self._let(f"{srcs[0]}[..., {int(float(vals[1]))}]", value)
        if op in ("add", "sub", "mul", "div", "pow", "min", "max"):
            a, _ = self._bcast_src(srcs[0], vals[0], node.args[0].size, s)
            b, _ = self._bcast_src(srcs[1], vals[1], node.args[1].size, s)
            sym = {"add": "+", "sub": "-", "mul": "*", "div": "/"}.get(op)
            if sym:
                return self._let(f"{a} {sym} {b}", value)
            fn = {"pow": "np.power", "min": "np.minimum", "max": "np.maximum"}[op]
            return self._let(f"{fn}({a}, {b})", value)
        (a,) = srcs
        if op == "neg":
            return self._let(f"-{a}", value)
        if op == "abs" or (op == "norm" and node.args[0].size == 1):
            if self.smooth > 0:
                return self._let(f"np.sqrt({a} * {a} + {self._sq()})", value)
            return self._let(f"np.abs({a})", value)
        if op == "norm":
            extra = f" + {self._sq()}" if self.smooth > 0 else ""
            return self._let(f"np.sqrt(np.sum({a} * {a}, axis=-1){extra})", value)
        if op == "deg":
            return self._let(f"{a} * (180.0 / np.pi)", value)
        if op == "rad":
            return self._let(f"{a} * (np.pi / 180.0)", value)
        if op in _FUNCS:
            return self._let(f"np.{op}({a})", value)
        raise unsupported(f"the expression operation '{op}' has no emitter")

    # ------------------------------------------------------------------ gradient
    def gradient(self, node: Node) -> tuple[tuple[str, object], list[tuple[str, np.ndarray] | None]]:
        """Value and, per leaf slot, ``d value / d leaf`` (``exprs.gradient``)."""
        self.grads = [None] * len(self.leaves)
        src, value = self.value(node)
        value = np.asarray(value, dtype=float)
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
        let = self._let
        if op == "vec":
            for k, a in enumerate(args):
                if not is_constant(a):
                    self._backward(a, let(f"{asrc}[..., {k}]", av[..., k], "a"))
            return
        if op == "item":
            r = int(float(vals[1][1]))
            src0, v0 = vals[0]
            full = np.zeros(np.shape(v0))
            full[..., r] = av
            name = self.b.fresh("a")
            self.b.add(f"{name} = np.zeros(np.shape({src0}))")
            self.b.add(f"{name}[..., {r}] = {asrc}")
            self._backward(args[0], (name, full))
            return
        if op in ("add", "sub", "mul", "div", "pow", "min", "max"):
            a_src, a = self._bcast_src(vals[0][0], vals[0][1], args[0].size, node.size)
            b_src, b = self._bcast_src(vals[1][0], vals[1][1], args[1].size, node.size)
            need_a, need_b = not is_constant(args[0]), not is_constant(args[1])
            if op in ("min", "max"):
                cmp = "<=" if op == "min" else ">="
                pick = let(f"{a_src} {cmp} {b_src}", (a <= b) if op == "min" else (a >= b), "k")
            if need_a:
                if op in ("add", "sub"):
                    da = (asrc, av)
                elif op == "mul":
                    da = let(f"{asrc} * {b_src}", av * b, "a")
                elif op == "div":
                    da = let(f"{asrc} / {b_src}", av / b, "a")
                elif op == "pow":
                    da = let(f"{asrc} * {b_src} * np.power({a_src}, {b_src} - 1)", av * b * np.power(a, b - 1), "a")
                else:
                    da = let(f"{asrc} * {pick[0]}", av * pick[1], "a")
                self._backward(args[0], self._reduce_to(da, node.size, args[0].size, vals[0][1]))
            if need_b:
                if op == "add":
                    db = (asrc, av)
                elif op == "sub":
                    db = let(f"-{asrc}", -av, "a")
                elif op == "mul":
                    db = let(f"{asrc} * {a_src}", av * a, "a")
                elif op == "div":
                    db = let(f"-{asrc} * {a_src} / ({b_src} * {b_src})", -av * a / (b * b), "a")
                elif op == "pow":
                    db = let(f"{asrc} * np.asarray({osrc}) * np.log(np.where({a_src} > 0, {a_src}, 1.0))",
                             av * np.asarray(out) * np.log(np.where(a > 0, a, 1.0)), "a")
                else:
                    db = let(f"{asrc} * (~{pick[0]})", av * (~pick[1]), "a")
                self._backward(args[1], self._reduce_to(db, node.size, args[1].size, vals[1][1]))
            return
        ((x_src, x),) = vals
        (arg,) = args
        if is_constant(arg):
            return
        if op == "neg":
            da = let(f"-{asrc}", -av, "a")
        elif op == "abs" or (op == "norm" and arg.size == 1):
            if self.smooth > 0:
                s2 = self.smooth * self.smooth
                da = let(f"{asrc} * ({x_src} / np.sqrt({x_src} * {x_src} + {self._sq()}))",
                         av * (x / np.sqrt(x * x + s2)), "a")
            else:
                da = let(f"{asrc} * np.sign({x_src})", av * np.sign(x), "a")
        elif op == "norm":
            n = np.asarray(out)[..., None]
            nn = let(f"np.asarray({osrc})[..., None]", n, "n")[0]
            safe = np.where(n > 0, n, 1.0)
            sname = let(f"np.where({nn} > 0, {nn}, 1.0)", safe, "n")[0]
            da = let(f"{asrc}[..., None] * np.where({nn} > 0, {x_src} / {sname}, 0.0)",
                     av[..., None] * np.where(n > 0, x / safe, 0.0), "a")
        elif op == "deg":
            da = let(f"{asrc} * (180.0 / np.pi)", av * (180.0 / np.pi), "a")
        elif op == "rad":
            da = let(f"{asrc} * (np.pi / 180.0)", av * (np.pi / 180.0), "a")
        elif op == "sin":
            da = let(f"{asrc} * np.cos({x_src})", av * np.cos(x), "a")
        elif op == "cos":
            da = let(f"-{asrc} * np.sin({x_src})", -av * np.sin(x), "a")
        elif op == "tan":
            da = let(f"{asrc} / np.cos({x_src}) ** 2", av / np.cos(x) ** 2, "a")
        elif op == "exp":
            da = let(f"{asrc} * {osrc}", av * out, "a")
        elif op == "log":
            da = let(f"{asrc} / {x_src}", av / x, "a")
        elif op == "sqrt":
            da = let(f"{asrc} * 0.5 / np.where({osrc} > 0, {osrc}, np.inf)",
                     av * 0.5 / np.where(out > 0, out, np.inf), "a")
        else:
            raise unsupported(f"the expression operation '{op}' has no emitted gradient")
        self._backward(arg, da)


def same(a, b) -> bool:
    """Bit-for-bit equality of traced and library values (NaN equal to NaN, -0.0 to 0.0)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def check_same(what: str, traced, library) -> None:
    """Refuse to emit a program whose arithmetic differs from the library's on the trace."""
    if not same(traced, library):
        raise unsupported(f"the emitted code for {what} does not reproduce the library's values bit for bit "
                          "(an expression form the emitter does not mirror)")
