"""Canonical text for AST nodes: ``parse(format(x)) == x`` (spans are not compared).

Parentheses are inserted only where precedence or associativity requires them, using
the precedences of ``grammar/stl.lark`` (loosest first)::

    temporal prefix  <  and  <  not  <  comparison  <  + -  <  * / mod  <  unary + -  <  ^  <  atoms

``+ - * / mod`` are left-associative, ``^`` is right-associative and its exponent may be
a signed operand (``x ^ -2``). A temporal prefix scopes to the end of the text, so its
body never needs parentheses. Numbers print as integers when integral (``3``), else as
Python's shortest round-tripping ``repr`` (``0.001``, ``1e+20``); a negative number
prints like the unary minus it parses back to. ``abs``/``norm`` print as calls.
"""

from __future__ import annotations

import math

from .ast import (Always, And, Binary, Call, ComponentRef, Eventually, EventuallyAlways, Expr, Interval, Name, Not, Num,
                  Phi, Predicate, Psi, StateRef, TrueF, Unary, Vector)

__all__ = ["format_task", "format_psi", "format_expr"]

# Expression precedence levels: a sub-expression printed at a position requiring level L
# is parenthesised when its own level is lower than L.
_SUM, _PRODUCT, _UNARY, _POWER, _ATOM = 1, 2, 3, 4, 5
_BINARY = {"+": _SUM, "-": _SUM, "*": _PRODUCT, "/": _PRODUCT, "mod": _PRODUCT, "^": _POWER}


def _num(value: float) -> str:
    if not math.isfinite(value):
        raise ValueError(f"cannot print non-finite number {value!r}")
    if value.is_integer() and abs(value) < 1e16:
        return str(int(value))
    return repr(float(value))


def _level(e: Expr) -> int:
    if isinstance(e, Binary):
        return _BINARY[e.op]
    if isinstance(e, Unary) or (isinstance(e, Num) and e.value < 0):
        return _UNARY
    return _ATOM


def _at(e: Expr, level: int) -> str:
    text = format_expr(e)
    return f"({text})" if _level(e) < level else text


def format_expr(e: Expr) -> str:
    """Canonical text of an arithmetic expression."""
    if isinstance(e, Num):
        if e.value < 0:
            return "-" + _num(-e.value)
        return _num(e.value)
    if isinstance(e, Name):
        return e.name
    if isinstance(e, StateRef):
        return f"{e.component}[{format_expr(e.index)}]"
    if isinstance(e, ComponentRef):
        return f"{format_expr(e.ref)}[{format_expr(e.item)}]"
    if isinstance(e, Call):
        return f"{e.func}({', '.join(format_expr(a) for a in e.args)})"
    if isinstance(e, Vector):
        return f"[{', '.join(format_expr(a) for a in e.items)}]"
    if isinstance(e, Unary):
        operand = _at(e.operand, _UNARY)
        sep = " " if operand[:1] in "+-" else ""  # '- -x', not '--x'
        return f"{e.op}{sep}{operand}"
    if isinstance(e, Binary):
        if e.op not in _BINARY:
            raise ValueError(f"unknown binary operator {e.op!r}")
        level = _BINARY[e.op]
        if e.op == "^":  # right-associative; the base is an atom, the exponent any signed operand
            return f"{_at(e.left, _ATOM)} ^ {_at(e.right, _UNARY)}"
        return f"{_at(e.left, level)} {e.op} {_at(e.right, level + 1)}"
    raise TypeError(f"not an expression: {e!r}")


def _interval(iv: Interval) -> str:
    return f"[{format_expr(iv.lo)}, {format_expr(iv.hi)}]"


def _predicate(p: Predicate) -> str:
    return f"{format_expr(p.lhs)} {p.op} {format_expr(p.rhs)}"


def format_psi(psi: Psi) -> str:
    """Canonical text of a temporal-free formula."""
    if isinstance(psi, TrueF):
        return "true"
    if isinstance(psi, Predicate):
        return _predicate(psi)
    if isinstance(psi, Not):
        return f"not {_predicate(psi.predicate)}"
    if isinstance(psi, And):
        # The parser flattens conjunctions; a nested And (built by hand) keeps its grouping.
        return " and ".join(f"({format_psi(op)})" if isinstance(op, And) else format_psi(op)
                            for op in psi.operands)
    raise TypeError(f"not a temporal-free formula: {psi!r}")


def format_task(phi: Phi) -> str:
    """Canonical text of a task of the fragment."""
    if isinstance(phi, Always):
        return f"G{_interval(phi.interval)} {format_psi(phi.body)}"
    if isinstance(phi, Eventually):
        return f"F{_interval(phi.interval)} {format_psi(phi.body)}"
    if isinstance(phi, EventuallyAlways):
        return f"F{_interval(phi.outer)} G{_interval(phi.inner)} {format_psi(phi.body)}"
    raise TypeError(f"not a task: {phi!r}")
