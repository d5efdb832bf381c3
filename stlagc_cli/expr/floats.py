"""Task groups of one member evaluated on Python floats, bit for bit as the numpy path.

Why this exists: for a team of a few agents (the five robots of Sec. V-B) every task group
has one member, and every numpy call of :func:`stlagc_cli.expr.lowered.gradient` works on arrays
of one element. numpy's overhead per call (about 1 us) is then the whole cost: a robot's
robustness gradient took ~80 us for well under 1 us of arithmetic, and the closed loop is
evaluated ~5,000 times per run. Here the same tape (:func:`stlagc_cli.expr.lowered.tape_of`) is
walked on floats (vectors as tuples of floats) in the same order, with the same
operations: ``+ - * /`` and ``sqrt`` are IEEE-exact in both, sums of fewer than 8
components are left to right in both, and ``exp``/``log``/``sin``/... are numpy's own
ufuncs called on floats (``math``'s differ from them in the last bit). The values are
therefore identical to those of :func:`stlagc_cli.analysis.psi_robustness.smooth` and
:func:`~stlagc_cli.analysis.psi_robustness.smooth_with_gradient` (tested bitwise), so the choice of
path never changes a trajectory, and the batched Jacobian (numpy) agrees with the
single-state vector field (floats) exactly.

What each operator computes on floats is its float template in the operator table
(:data:`stlagc_cli.expr.ops.OPS`), compiled here per tape entry with the tape positions in
place (vectors unrolled component by component), so a tape entry costs one closure call.

Anything outside that envelope (a division by zero, which numpy turns into ``inf`` and
Python into an exception; a vector of 8 or more components, which numpy sums pairwise;
``pow``, whose numpy result depends on the operands' memory layout by one ulp) is left to
the numpy path: :func:`prepare` returns None, or evaluation raises
:class:`ArithmeticError` and the caller falls back.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
from typing import TYPE_CHECKING, Any
from collections.abc import Callable

import numpy as np

from .float_codegen import task_functions
from .lowered import Const, Leaf, Op, tape_of
from .ops import Rule, compile_own_source

if TYPE_CHECKING:  # a task group of the plan; the IR itself sits below the compiler
    from ..compiler.plan import TaskGroup

#: numpy reduces fewer than 8 elements left to right, more pairwise: stay below.
MAX_COMPONENTS = 8
_DEG = 180.0 / np.pi
_RAD = np.pi / 180.0
_NAN = float("nan")
_INF = float("inf")

# One tape entry: (kind, payload, arg positions, rule, size, arg sizes, constant args)
ENTRY_LEAF, ENTRY_CONST, ENTRY_OP = 0, 1, 2
_Entry = tuple[int, Any, tuple[int, ...], Rule | None, int, tuple[int, ...], tuple[bool, ...]]


def minimum(a: float, b: float) -> float:
    """``np.minimum`` exactly: NaN if either operand is NaN, and ``b`` on a tie (which
    decides the sign of ``min(0.0, -0.0)``, and so of a later ``1 / x``)."""
    return a if a < b or a != a else b


def maximum(a: float, b: float) -> float:
    """``np.maximum`` exactly (``b`` on a tie)."""
    return a if a > b or a != a else b


def clip(v: float, lo: float, hi: float) -> float:
    """``np.clip``: ``minimum(maximum(v, lo), hi)``."""
    return minimum(maximum(v, lo), hi)


def _total(v):
    """``np.sum(v, axis=-1)`` for fewer than 8 components: left to right."""
    s = v[0]
    for p in v[1:]:
        s += p
    return s


def _sqrt(s: float) -> float:
    """``np.sqrt``: IEEE sqrt is correctly rounded in both; NaN below zero, as numpy."""
    return math.sqrt(s) if s >= 0 else _NAN


def _sign(s: float) -> float:
    return 1.0 if s > 0 else -1.0 if s < 0 else s  # np.sign: 0 at 0, NaN at NaN


def _square(s: float) -> float:
    return s * s


#: what the float templates of :data:`stlagc_cli.expr.ops.OPS` may call
FLOAT_NAMESPACE = {"np": np, "_minimum": minimum, "_maximum": maximum, "_total": _total, "_sqrt": _sqrt,
              "_sign": _sign, "_square": _square, "_mul": operator.mul, "_DEG": _DEG, "_RAD": _RAD, "_INF": _INF}


@dataclasses.dataclass(frozen=True, eq=False)
class ScalarLiteral:
    """One literal's tape, compiled to closures once (smoothing baked in).

    ``template`` holds the constants at their tape positions; ``leaf_at`` says where the
    leaf values go; ``ops`` computes the remaining entries in tape order. ``reverse`` is the
    reverse pass of :func:`stlagc_cli.expr.lowered.gradient` unrolled: its stack visits the tree
    depth first, left to right, whatever the values, so the visits are listed once as
    ``(parent visit, adjoint of this operand given the parent's, leaf slot or -1, leaf size)``.
    """

    template: tuple
    leaf_at: tuple[tuple[int, int], ...]
    ops: tuple[tuple[int, Callable[[list], Any]], ...]  # (tape position, values -> its value)
    reverse: tuple[tuple[int, Callable[[Any, list], Any], int, int], ...]
    root_slot: int  # the slot when the literal is a bare leaf, else -1
    n_slots: int
    tape: tuple = ()  # the entries, for :mod:`stlagc_cli.expr.float_codegen`


@dataclasses.dataclass(frozen=True, eq=False)
class ScalarTask:
    """One member's literals ready for float evaluation.

    ``cols[s]`` are slot s's state columns (an int for a scalar slot, a tuple for a vector);
    ``readers[s]`` the literals whose gradient reaches slot s (static: the reverse pass
    visits the same leaves whatever the values).
    """

    literals: tuple[ScalarLiteral, ...]
    cols: tuple[tuple[int, ...] | int, ...]
    readers: tuple[tuple[int, ...], ...]
    getters: tuple  # operator.itemgetter per slot: x -> the slot's value(s)
    #: the task written out (:func:`stlagc_cli.expr.float_codegen.task_functions`), or None:
    #: ``gradient(x, eta) -> (rho, flat)``, ``value(x, eta) -> rho``, the columns of ``flat``
    gradient: Callable[[list[float], float], tuple[float, tuple[float, ...]]] | None = None
    value: Callable[[list[float], float], float] | None = None
    flat_cols: tuple[int, ...] = ()

    def leaves(self, x: list[float]) -> list:
        return [get(x) for get in self.getters]


def _const_value(node: Const):
    v = np.asarray(node.value)
    if v.dtype.kind != "f" or v.size != node.size:
        return None
    flat = tuple(float(p) for p in v.reshape(-1))
    return flat[0] if node.size == 1 else flat


def _prepare_literal(root, cols: tuple[np.ndarray, ...], smooth: float) -> ScalarLiteral | None:
    nodes, args_of = tape_of(root)
    tape: list[_Entry] = []
    for nd, args in zip(nodes, args_of):
        if nd.size >= MAX_COMPONENTS:
            return None
        if isinstance(nd, Leaf):
            if (cols[nd.slot].ndim == 1) != (nd.size == 1):
                return None
            tape.append((ENTRY_LEAF, nd.slot, (), None, nd.size, (), ()))
        elif isinstance(nd, Const):
            value = _const_value(nd)
            if value is None:
                return None
            tape.append((ENTRY_CONST, value, (), None, nd.size, (), ()))
        elif isinstance(nd, Op) and nd.rules is not None:
            rule = nd.rules[1] if smooth > 0 else nd.rules[0]
            # pow has no float form: np.power's result for a broadcast and a contiguous
            # operand differs by one ulp (SIMD or not), so no float evaluation matches both.
            if not rule.on_float_path or (nd.op == "vec" and any(a.size != 1 for a in nd.args)):
                return None
            tape.append((ENTRY_OP, None, args, rule, nd.size, tuple(a.size for a in nd.args),
                         tuple(a.constant for a in nd.args)))
        else:
            return None
    fixed = tuple(e[1] if e[0] == ENTRY_CONST else None for e in tape)
    leaf_at = tuple((k, e[1]) for k, e in enumerate(tape) if e[0] == ENTRY_LEAF)
    ops = tuple((k, _forward_fn(e, k, smooth, fixed)) for k, e in enumerate(tape) if e[0] == ENTRY_OP)
    reverse, root_slot = _unroll_reverse(tape, smooth)
    return ScalarLiteral(fixed, leaf_at, ops, reverse, root_slot, len(cols), tuple(tape))



def prepare(group: TaskGroup, smoothing: float = 0.0) -> ScalarTask | None:
    """The float form of a one-member task group, or None when the numpy path must be used."""
    if group.size != 1 or not group.literals or len(group.literals) >= MAX_COMPONENTS:
        return None
    if any(c.shape[0] != 1 or c.ndim > 2 for c in group.cols):
        return None
    prepared = tuple(_prepare_literal(p, group.cols, smoothing) for p in group.literals)
    if any(lit is None for lit in prepared):
        return None
    literals = tuple(lit for lit in prepared if lit is not None)  # all of them (checked above)
    cols = tuple(int(c[0]) if c.ndim == 1 else tuple(int(k) for k in c[0]) for c in group.cols)
    if any(type(c) is tuple and len(c) < 2 for c in cols):
        return None  # itemgetter of one index returns a float, not a tuple
    reached = [{slot for _, _, slot, _ in lit.reverse if slot >= 0} | ({lit.root_slot} - {-1}) for lit in literals]
    readers = tuple(tuple(l for l, r in enumerate(reached) if s in r) for s in range(len(cols)))
    getters = tuple(getter(c[0]) for c in group.cols)
    task = ScalarTask(literals, cols, readers, getters)
    written = task_functions(task, smoothing)
    return task if written is None else dataclasses.replace(task, gradient=written[0], value=written[1],
                                                            flat_cols=written[2])


def getter(cols: np.ndarray):
    """``x[cols]`` of one member on a list of floats: a float for one column, else a tuple."""
    return operator.itemgetter(int(cols)) if np.ndim(cols) == 0 else operator.itemgetter(*(int(c) for c in cols))


def prepare_node(node, cols: tuple[np.ndarray, ...]) -> ScalarLiteral | None:
    """Any lowered node (a coupling term's, say) ready for :func:`value`; None if unsupported."""
    return _prepare_literal(node, cols, 0.0)


def value(lit: ScalarLiteral, leaves: list):
    """The node's value (a float, or a tuple for a vector): ``exprs.evaluate`` on floats."""
    return _forward(lit, leaves)[-1]


# --------------------------------------------------------------------------- forward
def _forward(lit: ScalarLiteral, leaves: list) -> list:
    vals = list(lit.template)
    for k, slot in lit.leaf_at:
        vals[k] = leaves[slot]
    for k, fn in lit.ops:
        vals[k] = fn(vals)
    return vals


def scalar_case(entry) -> bool:
    """Every value involved is a float (or the rule takes whole tuples): the template is
    compiled with the tape positions in place, no per-component loop."""
    _, _, args, rule, size, sizes, _ = entry
    return rule.float_whole or (size == 1 and all(z == 1 for z in sizes))


@functools.cache  # keyed by source text: bounded by the table's templates x sizes (< 8)
def _compiled(params: str, body: str, factory: str):
    """``factory`` of ``lambda params: body`` (one of the table's float templates, with the
    tape positions or the components as names)."""
    source = f"def make({factory}):\n    return lambda {params}: {body}\n"
    return compile_own_source(source, "<stlagc float op>", FLOAT_NAMESPACE, "make")


def _forward_fn(entry, k: int, smooth: float, fixed: tuple):
    """A closure computing tape entry ``k`` from the values before it, from the table's
    float template (``fixed`` holds the constants)."""
    _, _, args, rule, size, sizes, _ = entry
    if rule.structural is not None:
        return rule.structural["float_forward"](args, fixed)
    if scalar_case(entry):
        names = {"a": "v[i]", "b": "v[j]", "d": "d"}
        make = _compiled("v", rule.float_value.format(**names), "i, j, d")
        return make(args[0], args[-1], smooth)
    # vectors: the template once per component, unrolled, a scalar operand broadcast
    # (numpy's broadcast_operand); components are computed in order, as numpy does
    comps = ", ".join(rule.float_value.format(a=part_src("v[i]", sizes[0], c), b=part_src("v[j]", sizes[-1], c), d="d")
                      for c in range(size))
    return _compiled("v", f"({comps},)", "i, j, d")(args[0], args[-1], smooth)


def part_src(name: str, size: int, c: int) -> str:
    """Component ``c`` of a value of ``size`` components (a scalar is every component)."""
    return f"{name}[{c}]" if size > 1 else name


# --------------------------------------------------------------------------- reverse
def _reduce_to(adj, size_from: int, size_to: int):
    return _total(adj) if size_to == 1 and size_from > 1 else adj


def _child_fn(entry, k: int, j: int, smooth: float):
    """A closure ``(parent adjoint, values) -> adjoint of operand j`` of tape entry ``k``,
    from the table's float adjoint template."""
    _, _, args, rule, size, sizes, _ = entry
    if rule.structural is not None:
        return rule.structural["float_adjoint"](j, args)
    template = rule.float_adjoints[j]
    i0, i1 = args[0], args[-1]
    if scalar_case(entry):
        names = {"g": "g", "a": "v[i]", "b": "v[j]", "out": "v[k]", "d": "d"}
        return _compiled("g, v", template.format(**names), "i, j, k, d")(i0, i1, k, smooth)
    if template == "{g}" and sizes[j] == size:  # the adjoint passes through
        return lambda g, v: g
    # vectors: unrolled per component as the forward pass; the adjoint reaching a vector
    # node is a tuple (the root is a scalar literal), summed left to right for a scalar
    # operand (numpy's _reduce_to)
    comps = [template.format(g=f"g[{c}]", a=part_src("v[i]", sizes[0], c), b=part_src("v[j]", sizes[-1], c),
                             out=f"v[k][{c}]", d="d") for c in range(size)]
    body = " + ".join(f"({e})" for e in comps) if sizes[j] == 1 else f"({', '.join(comps)},)"
    return _compiled("g, v", body, "i, j, k, d")(i0, i1, k, smooth)


def operands_with_adjoints(entry, tape) -> list[int]:
    """The operands that receive an adjoint (static: constness only), minus constant
    operands, which the reverse pass skips."""
    _, _, args, rule, size, sizes, const = entry
    grad = rule.structural.get("grad_operands") if rule.structural is not None else None
    out = [j for j in (range(len(args)) if grad is None else grad) if not const[j]]
    return [j for j in out if tape[args[j]][0] != ENTRY_CONST]


def _unroll_reverse(tape, smooth: float) -> tuple[tuple, int]:
    """The visits of the reverse pass in the order ``exprs.gradient``'s stack makes them."""
    root = len(tape) - 1
    if tape[root][0] == ENTRY_LEAF:
        return (), tape[root][1]
    visits: list = []

    def visit(k: int, me: int) -> None:
        entry = tape[k]
        for j in operands_with_adjoints(entry, tape):
            child = entry[2][j]
            ce = tape[child]
            slot = ce[1] if ce[0] == ENTRY_LEAF else -1
            visits.append((me, _child_fn(entry, k, j, smooth), slot, ce[4]))
            if ce[0] == ENTRY_OP:
                visit(child, len(visits))

    if tape[root][0] == ENTRY_OP:
        visit(root, 0)
    return tuple(visits), -1


def gradient(lit: ScalarLiteral, leaves: list):
    """Mirror of ``exprs.gradient`` (same traversal, same accumulation order)."""
    vals = _forward(lit, leaves)
    grads: list = [None] * lit.n_slots
    if lit.root_slot >= 0:
        grads[lit.root_slot] = 1.0
        return vals[-1], grads
    adjs = [1.0]  # visit 0 is the root
    for parent, fn, slot, size in lit.reverse:
        a = fn(adjs[parent], vals)
        adjs.append(a)
        if slot >= 0:
            if size > 1 and type(a) is not tuple:
                a = (a,) * size
            g = grads[slot]
            grads[slot] = a if g is None else (g + a if size == 1 else tuple(map(operator.add, g, a)))
    return vals[-1], grads


# --------------------------------------------------------------------------- robustness
def soft_min(values: list[float], eta: float) -> tuple[float, list[float] | None]:
    """:func:`stlagc_cli.analysis.psi_robustness.soft_min` of one column on floats: ``(value,
    weights d softmin / d P_l)``, weights None for one literal. The float path's only
    soft-min, bitwise the numpy one (``tests/test_float_path.py``): the minimum as
    ``np.minimum`` takes it, numpy's ``exp``/``log`` on floats, the sum left to right."""
    if len(values) == 1:
        return values[0], None
    m = values[0]
    for v in values[1:]:
        m = minimum(m, v)
    # exp(-eta * 0) is exactly 1 (np.exp too): the smallest literal needs no call.
    e = [1.0 if v == m and m - m == 0.0 else float(np.exp(-eta * (v - m))) for v in values]
    s = _total(e)
    return m - float(np.log(s)) / eta, [p / s for p in e]


def smooth(task: ScalarTask, x: list[float], eta: float) -> float:
    """``robustness.smooth(group, x, eta, smoothing)[0]`` on floats (smoothing as prepared)."""
    leaves = task.leaves(x)
    return soft_min([_forward(lit, leaves)[-1] for lit in task.literals], eta)[0]


def smooth_with_gradient(task: ScalarTask, x: list[float], eta: float):
    """``robustness.smooth_with_gradient`` on floats: ``(rho, grads)``, one gradient per slot
    (a float, or a tuple for a vector slot; zeros where rho does not read the slot)."""
    leaves = task.leaves(x)
    vals, grads = [], []
    for lit in task.literals:
        v, g = gradient(lit, leaves)
        vals.append(v)
        grads.append(g)
    rho, weights = soft_min(vals, eta)
    out: list[float | tuple[float, ...]] = []
    for slot, (cols, readers) in enumerate(zip(task.cols, task.readers)):
        vector = type(cols) is tuple
        if not readers:
            out.append((0.0,) * len(cols) if type(cols) is tuple else 0.0)
        elif weights is None:
            out.append(grads[readers[0]][slot])
        else:
            acc = None  # sum_l weight_l dP_l/dslot, in literal order (as the numpy path)
            for l in readers:
                g, w = grads[l][slot], weights[l]
                term = tuple(map(w.__mul__, g)) if vector else w * g
                acc = term if acc is None else (tuple(map(operator.add, acc, term)) if vector else acc + term)
            assert acc is not None  # readers is not empty (the first branch)
            out.append(acc)
    return rho, out
