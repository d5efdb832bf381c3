"""Typed, frozen AST for expressions and for the paper's STL fragment (eqs. ``syntax1``-``syntax2``).

The parser (``stlagc_cli.language.parser``) is the only module that sees lark trees; everything
after it works on these nodes. Every node carries the :class:`Span` of the text it came
from, so every later diagnostic can point at the YAML line and column.

Expression nodes are shared by STL predicates, dynamics, coupling terms, initial
states and index rules::

    Num(3.5)                     3.5
    Name("alpha")                a parameter, the index variable ``i``, an own state component ``T``
    StateRef("T", <i+2>)         T[i+2]: component T of agent i+2
    ComponentRef(<p[3]>, <0>)    p[3][0]: entry 0 (0-based) of agent 3's vector component p
    Call("deg", (<e>,))          deg(e), sin(e), ...; norm(e) and abs(e) are Call("norm"/"abs")
    Vector((<e1>, <e2>))         [e1, e2]
    Unary("-", <e>)              -e
    Binary("+", <a>, <b>)        + - * / ^ and, in index rules, mod

``||e||`` parses to ``Call("norm", (e,))`` and ``|e|`` to ``Call("abs", (e,))``.

STL nodes (the fragment)::

    psi ::= TrueF | Predicate | Not(Predicate) | And((psi, psi, ...))
    phi ::= Always(Interval, psi) | Eventually(Interval, psi)
          | EventuallyAlways(Interval, Interval, psi)
"""

from __future__ import annotations

import dataclasses

from ..diagnostics import UNKNOWN_SPAN, Span


def _span_field() -> Span:
    return dataclasses.field(default=UNKNOWN_SPAN, compare=False, repr=False)


# ---------------------------------------------------------------- expressions
@dataclasses.dataclass(frozen=True, slots=True)
class Num:
    value: float
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class Name:
    name: str
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class StateRef:
    """``component[index]``: state component ``component`` of the agent whose id is ``index``."""

    component: str
    index: Expr
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class ComponentRef:
    """``component[index][item]``: entry ``item`` (0-based, as numpy) of a vector state component."""

    ref: StateRef
    item: Expr
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class Call:
    func: str
    args: tuple[Expr, ...]
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class Vector:
    items: tuple[Expr, ...]
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class Unary:
    op: str  # "-" or "+"
    operand: Expr
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class Binary:
    op: str  # "+", "-", "*", "/", "^", "mod"
    left: Expr
    right: Expr
    span: Span = _span_field()


Expr = Num | Name | StateRef | ComponentRef | Call | Vector | Unary | Binary

#: Functions an expression may call, with their arity.
FUNCTIONS: dict[str, int] = {
    "norm": 1,
    "abs": 1,
    "deg": 1,
    "rad": 1,
    "sin": 1,
    "cos": 1,
    "tan": 1,
    "exp": 1,
    "log": 1,
    "sqrt": 1,
    "min": 2,
    "max": 2,
    "atan2": 2,  # atan2(y, x)
}


# ---------------------------------------------------------------- STL fragment
@dataclasses.dataclass(frozen=True, slots=True)
class Interval:
    """A temporal operator's time interval ``[lo, hi]`` (the name is the export format's ``"node"``)."""

    lo: Expr
    hi: Expr
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class TrueF:
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class Predicate:
    """``lhs op rhs`` with op in ``<= < >= >``; its predicate function is ``rhs - lhs`` or ``lhs - rhs``."""

    lhs: Expr
    op: str
    rhs: Expr
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class Not:
    predicate: Predicate
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class And:
    operands: tuple[Psi, ...]  # at least two; nested conjunctions are flattened by the parser
    span: Span = _span_field()


Psi = TrueF | Predicate | Not | And


@dataclasses.dataclass(frozen=True, slots=True)
class Always:
    interval: Interval
    body: Psi
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class Eventually:
    interval: Interval
    body: Psi
    span: Span = _span_field()


@dataclasses.dataclass(frozen=True, slots=True)
class EventuallyAlways:
    """``F[outer] G[inner] psi``."""

    outer: Interval
    inner: Interval
    body: Psi
    span: Span = _span_field()


Phi = Always | Eventually | EventuallyAlways


def predicates(psi: Psi) -> list[Predicate | Not]:
    """The literals (predicates and negated predicates) of a non-temporal formula, in order."""
    if isinstance(psi, And):
        out: list[Predicate | Not] = []
        for operand in psi.operands:
            out.extend(predicates(operand))
        return out
    if isinstance(psi, (Predicate, Not)):
        return [psi]
    return []


def walk(expr: Expr):
    """Yield ``expr`` and all its sub-expressions, pre-order."""
    yield expr
    if isinstance(expr, StateRef):
        yield from walk(expr.index)
    elif isinstance(expr, ComponentRef):
        yield from walk(expr.ref)
        yield from walk(expr.item)
    elif isinstance(expr, Call):
        for a in expr.args:
            yield from walk(a)
    elif isinstance(expr, Vector):
        for a in expr.items:
            yield from walk(a)
    elif isinstance(expr, Unary):
        yield from walk(expr.operand)
    elif isinstance(expr, Binary):
        yield from walk(expr.left)
        yield from walk(expr.right)
