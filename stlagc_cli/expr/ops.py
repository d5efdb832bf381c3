"""The operator table: what every lowered-expression operator means, written once.

Each operator of :class:`stlagc_cli.expr.lowered.Op` is one :class:`Rule` in :data:`OPS`:
its value, the adjoint it passes to each operand (reverse mode), its disciplined-convex
curvature, and the same value and adjoints on Python floats. Four backends read the table
and hold no operator of their own: the numpy evaluator and reverse pass
(:mod:`stlagc_cli.expr.lowered`), the float path (:mod:`stlagc_cli.expr.floats`), the
curvature analysis (``lowered.curvature``) and the code generator of the standalone
program (:mod:`stlagc_cli.emit.exprgen`), in the way sqlglot's generator maps each node
class to one handler.

Why templates. The emitted program must reproduce the library bit for bit, so it must
perform the *same floating-point operations in the same order*. An elementwise rule's
value and adjoints are therefore written as numpy source templates, and the numpy path
runs exactly that text: it is compiled here once, at import, into the functions the numpy
path calls, and the code generator pastes it into the emitted program. Placeholders:
``{a}``, ``{b}`` the operands (broadcast as numpy's ``broadcast_operand`` does), ``{out}`` the node's
value, ``{g}`` the adjoint reaching the node, ``{d}`` the ``abs``/``norm`` smoothing delta,
and ``{name}`` a temporary of ``lets`` (computed once per node, before the adjoints). The
templates are this module's constants: no scenario text ever reaches them.

The float path has its own templates, on Python floats (elementwise; a vector is a tuple
mapped component by component, unless ``float_whole``): ``+ - * /`` and ``sqrt`` are
IEEE-exact in both paths, and ``exp``/``sin``/... call numpy's own ufuncs on floats
(``math``'s differ in the last bit). ``float_value = None`` keeps an operator on the numpy
path (``pow``: numpy's result depends on the operands' memory layout by one ulp).

The structural operators (``vec``, ``item``) move components rather than compute; their
rules carry hand-written callables for each backend instead of templates.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

# --------------------------------------------------------------------------- curvature lattice
CONST, AFFINE, CONVEX, CONCAVE, UNKNOWN = "constant", "affine", "convex", "concave", "unknown"


def sign_of(value) -> int:
    """+1 / -1 when a constant is >= 0 / <= 0 for every member, else 2 (mixed)."""
    v = np.asarray(value, dtype=float)
    if np.all(v >= 0):
        return 1
    if np.all(v <= 0):
        return -1
    return 2


def scale(c: str, sign: int) -> str:
    """Curvature of ``k * f`` for ``f`` of curvature ``c`` and ``k`` of sign ``sign``."""
    if c in (CONST, AFFINE):
        return c
    if sign == 1:
        return c
    if sign == -1:
        return {CONVEX: CONCAVE, CONCAVE: CONVEX}.get(c, UNKNOWN)
    return UNKNOWN


def add(a: str, b: str) -> str:
    """Curvature of a sum."""
    if a == CONST:
        return b
    if b == CONST:
        return a
    if a == AFFINE:
        return b
    if b == AFFINE:
        return a
    return a if a == b and a in (CONVEX, CONCAVE) else UNKNOWN


#: A curvature rule: ``(operand curvatures, operand nodes, value_of) -> curvature``, where
#: ``value_of(node)`` evaluates a constant operand. Called only when some operand is not
#: constant (an all-constant node is constant).
Curvature = Callable[[tuple, tuple, Callable], str]


def _unknown(kinds, args, value_of) -> str:
    return UNKNOWN


def _same(kinds, args, value_of) -> str:
    return kinds[0]


def _convex_of_affine(kinds, args, value_of) -> str:
    return CONVEX if kinds[0] == AFFINE else UNKNOWN


def _concave_of_concave(kinds, args, value_of) -> str:
    return CONCAVE if kinds[0] in (AFFINE, CONCAVE) else UNKNOWN


def _pointwise(target: str) -> Curvature:
    """``min`` of concave functions is concave, ``max`` of convex ones convex (and vec's rule)."""
    def rule(kinds, args, value_of) -> str:
        return target if all(k in (CONST, AFFINE, target) for k in kinds) else UNKNOWN
    return rule


def same_tree(a, b) -> bool:
    """Whether two lowered trees compute the same thing (same operators, leaf slots, constants)."""
    if hasattr(a, "slot") and hasattr(b, "slot"):  # leaves
        return a.slot == b.slot and a.size == b.size
    if hasattr(a, "op") and hasattr(b, "op"):
        return a.op == b.op and len(a.args) == len(b.args) and all(same_tree(x, y) for x, y in zip(a.args, b.args))
    if hasattr(a, "value") and hasattr(b, "value"):  # constants
        return np.array_equal(np.asarray(a.value), np.asarray(b.value))
    return False


def _mul(kinds, args, value_of) -> str:
    if kinds[0] == CONST:
        return scale(kinds[1], sign_of(value_of(args[0])))
    if kinds[1] == CONST:
        return scale(kinds[0], sign_of(value_of(args[1])))
    if kinds[0] == AFFINE and args[0].size == 1 and same_tree(args[0], args[1]):
        return CONVEX  # a square a*a: 'x[1]*x[1] <= 4' is a concave predicate
    return UNKNOWN


def _div(kinds, args, value_of) -> str:
    return scale(kinds[0], sign_of(value_of(args[1]))) if kinds[1] == CONST else UNKNOWN


def _pow(kinds, args, value_of) -> str:
    if kinds[1] == CONST and kinds[0] == AFFINE:
        p = np.asarray(value_of(args[1]), dtype=float)
        if np.all(p == 1):
            return AFFINE
        if np.all((p >= 1) & (np.mod(p, 2) == 0)):
            return CONVEX
    return UNKNOWN


def _vec_curvature(kinds, args, value_of) -> str:
    for target in (AFFINE, CONVEX, CONCAVE):
        if all(k in (CONST, AFFINE, target) for k in kinds):
            return target
    return UNKNOWN


# --------------------------------------------------------------------------- rules
#: names the compiled templates see (numpy path and float path alike)
NAMESPACE: dict[str, object] = {"np": np, "math": math}


@dataclasses.dataclass(frozen=True, eq=False)
class Rule:
    """One operator.

    Attributes
    ----------
    name : str
        The ``Op.op`` it implements.
    arity : int
        Operands (0: any number, ``vec``).
    curvature : Curvature
        The DCP rule.
    value, adjoints, lets : str, tuple of str, tuple of (name, str)
        numpy source templates (module docstring): the numpy path runs them, the emitted
        program contains them. ``adjoints[j]`` is operand j's adjoint.
    float_value, float_adjoints : str or None, tuple of str
        The same on Python floats; ``float_value = None`` keeps the operator off the float
        path.
    float_whole : bool
        The float templates take whole tuples (``norm`` of a vector), not components.
    smoothed : Rule or None
        The form evaluated when the smoothing delta is positive (``abs``, ``norm``).
    scalar_form : str or None
        The rule a scalar operand uses instead (the norm of a scalar is ``abs``).
    convex_atom : bool
        The value is a norm of its argument (``abs``, ``norm``): the predicate analysis
        bounds it by the affine map inside.
    structural : dict or None
        For ``vec``/``item``: hand-written callables per backend instead of templates.
    float_unrolled : tuple of two callables or None
        For a ``float_whole`` rule, its float value and adjoint written component by
        component for a vector of known size (``float_codegen``): ``value(parts, d)`` and
        ``adjoint(g, parts, out)`` take the components' source names and return source with
        the very operations of ``float_value``/``float_adjoints``, in their order.
    """

    name: str
    arity: int
    curvature: Curvature
    value: str = ""
    adjoints: tuple[str, ...] = ()
    lets: tuple[tuple[str, str], ...] = ()
    float_value: str | None = None
    float_adjoints: tuple[str, ...] = ()
    float_whole: bool = False
    smoothed: Rule | None = None
    scalar_form: str | None = None
    convex_atom: bool = False
    structural: dict | None = None
    float_unrolled: tuple[Callable, Callable] | None = None
    # compiled from the templates in __post_init__ (numpy path)
    np_value: Callable = dataclasses.field(init=False, repr=False)
    np_adjoint: Callable = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.structural is not None:
            object.__setattr__(self, "np_value", self.structural["np_value"])
            object.__setattr__(self, "np_adjoint", self.structural["np_adjoint"])
            return
        operands = ("a", "b")[: self.arity]
        names = {n: n for n in operands} | {"g": "g", "out": "out", "d": "d"} | {k: k for k, _ in self.lets}
        value_src = f"def value({', '.join(operands)}, d):\n    return {self.value.format(**names)}\n"
        lets = "".join(f"    {k} = {t.format(**names)}\n" for k, t in self.lets)
        if self.arity == 1:
            adj_src = f"def adjoint(g, a, out, d):\n{lets}    return {self.adjoints[0].format(**names)}\n"
        else:
            parts = ", ".join(f"({t.format(**names)}) if need[{j}] else None" for j, t in enumerate(self.adjoints))
            adj_src = f"def adjoint(g, a, b, out, d, need):\n{lets}    return ({parts})\n"
        object.__setattr__(self, "np_value", _compile(value_src, "value", self.name))
        object.__setattr__(self, "np_adjoint", _compile(adj_src, "adjoint", self.name))

    @property
    def on_float_path(self) -> bool:
        return self.structural is not None or self.float_value is not None


def compile_own_source(source: str, filename: str, namespace: dict, name: str) -> Callable:
    """``name`` defined by ``source``: the package's one ``exec``.

    ``source`` is assembled by the package from the float and numpy templates of this table,
    its own identifiers and integer tape positions (``ops``, ``floats``, ``float_codegen``);
    a scenario's expressions are lowered to trees first and its numbers are passed to the
    compiled functions as arguments. A string literal in ``source`` would be the only way
    text could travel into it, and the templates hold none, so one is refused."""
    code = compile(source, filename, "exec")
    if any(isinstance(c, (str, bytes)) for c in _constants(code)):
        raise ValueError(f"refusing to compile {filename}: generated source holds a string literal")
    scope: dict = {}
    exec(code, namespace, scope)  # noqa: S102 - package text only (above)
    return scope[name]


def _constants(code):
    """Every constant of a code object and the code objects nested in it."""
    for c in code.co_consts:
        if hasattr(c, "co_consts"):
            yield from _constants(c)
        else:
            yield c


def _compile(source: str, name: str, op: str) -> Callable:
    """A function from one of this module's templates (never from scenario text)."""
    return compile_own_source(source, f"<stlagc op {op}: {name}>", NAMESPACE, name)


def _unary(name: str, curvature: Curvature, value: str, adjoint: str, float_value: str | None,
           float_adjoint: str = "", **kw) -> Rule:
    return Rule(name, 1, curvature, value, (adjoint,), float_value=float_value,
                float_adjoints=(float_adjoint,) if float_adjoint else (), **kw)


def _binary(name: str, curvature: Curvature, value: str, adjoints: tuple[str, str], float_value: str | None,
            float_adjoints: tuple[str, ...] = (), **kw) -> Rule:
    return Rule(name, 2, curvature, value, adjoints, float_value=float_value, float_adjoints=float_adjoints, **kw)


# --------------------------------------------------------------------------- structural: vec, item
def vector_of(*parts):
    """A vector from scalar parts (op ``vec``); the emitted program's ``_vec`` is this."""
    arrays = [np.asarray(p, dtype=float) for p in parts]
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    return np.stack([np.broadcast_to(a, shape) for a in arrays], axis=-1)


def _vec_adjoint(node, adj, vals, out):
    return [(k, adj[..., k]) for k, a in enumerate(node.args) if not a.constant]


def _vec_emit_value(srcs, vals):
    return f"_vec({', '.join(srcs)})"


def _vec_emit_adjoints(gen, node, asrc, av, vals, osrc, out):
    return [(k, gen.let(f"{asrc}[..., {k}]", av[..., k], "a")) for k, a in enumerate(node.args) if not a.constant]


def _vec_float_forward(args, fixed):
    return lambda v: tuple(v[i] for i in args)


def _vec_float_adjoint(j, args):
    return lambda g, v: g[j]


def _item_value(vals):
    return vals[0][..., int(vals[1])]


def _item_adjoint(node, adj, vals, out):
    full = np.zeros(np.shape(vals[0]))
    full[..., int(vals[1])] = adj
    return [(0, full)]


def _item_emit_value(srcs, vals):
    return f"{srcs[0]}[..., {int(float(vals[1]))}]"


def _item_emit_adjoints(gen, node, asrc, av, vals, osrc, out):
    src0, v0 = vals[0]
    r = int(float(vals[1][1]))
    full = np.zeros(np.shape(v0))
    full[..., r] = av
    name = gen.let(f"np.zeros(np.shape({src0}))", full, "a")[0]
    gen.b.add(f"{name}[..., {r}] = {asrc}")
    return [(0, (name, full))]


def _item_float_forward(args, fixed):
    i = args[0]
    if fixed[args[1]] is not None:
        r = int(fixed[args[1]])
        return lambda v: v[i][r]
    j = args[1]
    return lambda v: v[i][int(v[j])]


def _item_float_adjoint(j, args):
    i0, i1 = args

    def adjoint(g, v):
        n = len(v[i0])
        r = int(v[i1]) % n
        return tuple(g if k == r else 0.0 for k in range(n))
    return adjoint


VEC = Rule("vec", 0, _vec_curvature, structural={
    "np_value": lambda vals: vector_of(*vals), "np_adjoint": _vec_adjoint,
    "emit_value": _vec_emit_value, "emit_adjoints": _vec_emit_adjoints,
    "float_forward": _vec_float_forward, "float_adjoint": _vec_float_adjoint, "grad_operands": None})
ITEM = Rule("item", 2, _same, structural={
    "np_value": _item_value, "np_adjoint": _item_adjoint,
    "emit_value": _item_emit_value, "emit_adjoints": _item_emit_adjoints,
    "float_forward": _item_float_forward, "float_adjoint": _item_float_adjoint, "grad_operands": (0,)})

# --------------------------------------------------------------------------- elementwise
_ABS_SMOOTH = _unary("abs", _convex_of_affine, "np.sqrt({a} * {a} + {d} * {d})",
                     "{g} * ({a} / np.sqrt({a} * {a} + {d} * {d}))",
                     "float(np.sqrt({a} * {a} + {d} * {d}))",
                     "{g} * ({a} / float(np.sqrt({a} * {a} + {d} * {d})))", convex_atom=True)
_NORM_LETS = (("n", "np.asarray({out})[..., None]"), ("safe", "np.where({n} > 0, {n}, 1.0)"))
_NORM_ADJOINT = "{g}[..., None] * np.where({n} > 0, {a} / {safe}, 0.0)"
# g * (p / n) per component, 0 where the norm vanishes (numpy's np.where)
_NORM_FLOAT_ADJOINT = "tuple(map({g}.__mul__, map({out}.__rtruediv__, {a}))) if {out} > 0 else ({g} * 0.0,) * len({a})"


def _norm_unrolled(smoothed: bool) -> tuple[Callable, Callable]:
    """The float norm of a k-vector component by component: the squares summed left to
    right (``_total``), then ``+ d * d`` when smoothed; the adjoint ``g * (p / out)`` per
    component, or ``g * 0.0`` where the norm vanishes. The same IEEE operations as the
    templates, without their tuple and map calls (a written-out robots task spent ~1 us a
    norm in them)."""
    def value(parts: list[str], d: str) -> str:
        squares = " + ".join(f"{p} * {p}" for p in parts)
        return f"_sqrt({squares} + {d} * {d})" if smoothed else f"_sqrt({squares})"

    def adjoint(g: str, parts: list[str], out: str) -> str:
        return ("(" + "".join(f"{g} * ({p} / {out}), " for p in parts) + f") if {out} > 0 else ("
                + f"{g} * 0.0, " * len(parts) + ")")
    return value, adjoint


_NORM_SMOOTH = _unary("norm", _convex_of_affine, "np.sqrt(np.sum({a} * {a}, axis=-1) + {d} * {d})", _NORM_ADJOINT,
                      "_sqrt(_total(tuple(map(_mul, {a}, {a}))) + {d} * {d})", _NORM_FLOAT_ADJOINT,
                      lets=_NORM_LETS, float_whole=True, convex_atom=True, float_unrolled=_norm_unrolled(True))

_RULES = (
    VEC,
    ITEM,
    _unary("neg", lambda k, a, v: scale(k[0], -1), "-{a}", "-{g}", "-{a}", "-{g}"),
    _binary("add", lambda k, a, v: add(k[0], k[1]), "{a} + {b}", ("{g}", "{g}"), "{a} + {b}", ("{g}", "{g}")),
    _binary("sub", lambda k, a, v: add(k[0], scale(k[1], -1)), "{a} - {b}", ("{g}", "-{g}"),
            "{a} - {b}", ("{g}", "-{g}")),
    _binary("mul", _mul, "{a} * {b}", ("{g} * {b}", "{g} * {a}"), "{a} * {b}", ("{g} * {b}", "{g} * {a}")),
    _binary("div", _div, "{a} / {b}", ("{g} / {b}", "-{g} * {a} / ({b} * {b})"),
            "{a} / {b}", ("{g} / {b}", "-{g} * {a} / ({b} * {b})")),
    _binary("pow", _pow, "np.power({a}, {b})",
            ("{g} * {b} * np.power({a}, {b} - 1)", "{g} * np.asarray({out}) * np.log(np.where({a} > 0, {a}, 1.0))"),
            None),
    # ties go to the first operand's adjoint; _minimum/_maximum mirror np.minimum/maximum exactly
    _binary("min", _pointwise(CONCAVE), "np.minimum({a}, {b})", ("{g} * {pick}", "{g} * (~{pick})"),
            "_minimum({a}, {b})", ("{g} * (1.0 if {a} <= {b} else 0.0)", "{g} * (0.0 if {a} <= {b} else 1.0)"),
            lets=(("pick", "{a} <= {b}"),)),
    _binary("max", _pointwise(CONVEX), "np.maximum({a}, {b})", ("{g} * {pick}", "{g} * (~{pick})"),
            "_maximum({a}, {b})", ("{g} * (1.0 if {a} >= {b} else 0.0)", "{g} * (0.0 if {a} >= {b} else 1.0)"),
            lets=(("pick", "{a} >= {b}"),)),
    # atan2(y, x): the angle of (x, y); d/dy = x / (x^2 + y^2), d/dx = -y / (x^2 + y^2)
    _binary("atan2", _unknown, "np.arctan2({a}, {b})",
            ("{g} * {b} / ({a} * {a} + {b} * {b})", "-{g} * {a} / ({a} * {a} + {b} * {b})"),
            "float(np.arctan2({a}, {b}))",
            ("{g} * {b} / ({a} * {a} + {b} * {b})", "-{g} * {a} / ({a} * {a} + {b} * {b})")),
    _unary("abs", _convex_of_affine, "np.abs({a})", "{g} * np.sign({a})", "abs({a})", "{g} * _sign({a})",
           smoothed=_ABS_SMOOTH, convex_atom=True),
    _unary("norm", _convex_of_affine, "np.sqrt(np.sum({a} * {a}, axis=-1))", _NORM_ADJOINT,
           "_sqrt(_total(tuple(map(_mul, {a}, {a}))))", _NORM_FLOAT_ADJOINT,
           lets=_NORM_LETS, float_whole=True, smoothed=_NORM_SMOOTH, scalar_form="abs", convex_atom=True,
           float_unrolled=_norm_unrolled(False)),
    _unary("deg", _same, "{a} * (180.0 / np.pi)", "{g} * (180.0 / np.pi)", "{a} * _DEG", "{g} * _DEG"),
    _unary("rad", _same, "{a} * (np.pi / 180.0)", "{g} * (np.pi / 180.0)", "{a} * _RAD", "{g} * _RAD"),
    _unary("sin", _unknown, "np.sin({a})", "{g} * np.cos({a})", "float(np.sin({a}))", "{g} * float(np.cos({a}))"),
    _unary("cos", _unknown, "np.cos({a})", "-{g} * np.sin({a})", "float(np.cos({a}))", "-{g} * float(np.sin({a}))"),
    _unary("tan", _unknown, "np.tan({a})", "{g} / np.cos({a}) ** 2",
           "float(np.tan({a}))", "{g} / _square(float(np.cos({a})))"),
    _unary("exp", lambda k, a, v: CONVEX if k[0] in (AFFINE, CONVEX) else UNKNOWN,
           "np.exp({a})", "{g} * {out}", "float(np.exp({a}))", "{g} * {out}"),
    _unary("log", _concave_of_concave, "np.log({a})", "{g} / {a}", "float(np.log({a}))", "{g} / {a}"),
    _unary("sqrt", _concave_of_concave, "np.sqrt({a})", "{g} * 0.5 / np.where({out} > 0, {out}, np.inf)",
           "float(np.sqrt({a}))", "{g} * 0.5 / ({out} if {out} > 0 else _INF)"),
)

#: every operator, by ``Op.op``
OPS: dict[str, Rule] = {r.name: r for r in _RULES}


def resolve(op: str, arg_sizes: tuple[int, ...]) -> tuple[Rule, Rule] | None:
    """The rules a node evaluates with: ``(exact, smoothed)`` (the same rule twice unless
    smoothing changes it); None for an operator the table does not know."""
    rule = OPS.get(op)
    if rule is None:
        return None
    if rule.scalar_form is not None and arg_sizes and arg_sizes[0] == 1:
        rule = OPS[rule.scalar_form]
    return rule, rule.smoothed or rule
