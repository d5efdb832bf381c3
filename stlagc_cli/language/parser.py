"""Parsing STL tasks and arithmetic expressions into the frozen AST of :mod:`stlagc_cli.language.ast`.

Design, in three steps:

1. **Superset grammar** (``grammar/stl.lark``, LALR(1) with lark's contextual lexer, one
   module-level parser for both start rules ``task`` and ``expr``). Besides the paper's
   fragment it accepts disjunction, until, implication, (in)equality, chained comparisons
   and arbitrary temporal nesting, so that a task outside the fragment gets a diagnostic
   explaining *why* instead of a bare syntax error.
2. **Transformer** (:class:`_Builder`): turns the lark tree into AST nodes, every node with
   the :class:`Span` of its characters (``origin.span(meta.start_pos, meta.end_pos)``).
   Expressions become :mod:`ast` nodes directly; formula constructs become small private
   nodes (:class:`_Temporal`, :class:`_Binary`, :class:`_Negation`) that never leave this
   module. Unknown functions, wrong arity and ``==``/``!=`` are reported here.
3. **Validator** (:class:`_Validator`): maps the formula onto the fragment
   ``phi ::= G[a,b] psi | F[a,b] psi | F[a,b] G[c,d] psi`` with
   ``psi ::= true | mu | not mu | psi and psi`` (nested conjunctions flattened), collecting
   one ``fragment-*`` diagnostic per violation.

All diagnostics of one call are raised together as one :class:`StlagcError`. Whether a
negated predicate is concave (``not norm(..) <= r`` is not) is checked by a later stage.
Lark trees and lark exceptions never leave this module.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, cast

from lark import Lark, Token, Transformer, Tree, v_args
from lark.tree import Meta
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from .ast import (FUNCTIONS, Always, And, Binary, Call, ComponentRef, Eventually, EventuallyAlways, Expr, Interval,
                  Name, Not, Num, Phi, Predicate, Psi, StateRef, TrueF, Unary, Vector)
from ..diagnostics import UNKNOWN_SPAN, Diagnostic, Span, StlagcError, error
from .grammar import cached_parser
from .source import TextOrigin

__all__ = ["parse_task", "parse_expr"]

FRAGMENT = ("psi ::= true | mu | not mu | psi and psi; "
            "phi ::= G[a,b] psi | F[a,b] psi | F[a,b] G[c,d] psi")
_OUTSIDE = "is outside the STL fragment of eqs. syntax1-syntax2: " + FRAGMENT


@functools.lru_cache(maxsize=1)
def _lark() -> Lark:
    """The LALR parser of ``grammar/stl.lark``: built once per machine, then loaded (``grammar.py``)."""
    return cached_parser("stl.lark", parser="lalr", lexer="contextual", propagate_positions=True,
                         start=["task", "expr"], maybe_placeholders=False)


#: Deepest nesting of an expression (operators, calls, brackets; a chain of 'and' counts once,
#: a long flat sum or product as its balanced tree, see :data:`BALANCED_CHAIN`).
#: The AST is walked recursively after parsing (lowering, curvature, printing, code
#: generation), so deeper input is refused here, at its location, instead of exhausting
#: Python's recursion limit somewhere later.
MAX_DEPTH = 100
#: A flat chain of more terms than this of one associative operator family (``+ -`` or
#: ``* /``), such as an average written out, ``x[1] + x[2] + ... + x[500]``, is parsed as a
#: balanced tree (pairwise, as numpy sums): its depth is ``ceil(log2(terms))`` instead of one
#: level per term, so a flat chain is not nesting. A chain of at most this many terms keeps
#: the left-to-right order as written, so every shorter expression computes bit for bit as
#: before; a longer one is summed pairwise (the same value up to rounding, and every backend
#: follows the same tree, so they agree bit for bit with each other).
BALANCED_CHAIN = 32
#: The operator families whose chains are balanced (``mod`` is not associative: never).
_CHAIN_FAMILY = {"PLUS": "+", "MINUS": "+", "STAR": "*", "SLASH": "*"}
#: Per family: the operator that keeps a term's sign relative to the first term, and the one that flips it.
_SAME_OP = {"+": ("PLUS", "+"), "*": ("STAR", "*")}
_FLIP_OP = {"+": ("MINUS", "-"), "*": ("SLASH", "/")}
#: Largest magnitude of a number in a scenario (a literal here, a YAML number in the models):
#: far beyond any physical quantity, and small enough that squares and products of a few
#: such numbers (norms, g g^T) stay finite instead of overflowing with a RuntimeWarning.
MAX_MAGNITUDE = 1e100
#: Lark nodes that do not nest: a conjunction chain is flattened, an argument list is a list.
_FLAT = {"conjunction", "args"}


def parse_task(text: str, origin: TextOrigin) -> Phi:
    """Parse an STL task of the fragment; raise :class:`StlagcError` with every diagnostic found."""
    diags: list[Diagnostic] = []
    node = _build(_Builder(origin, diags), _parse(text, origin, "task"))
    phi = _Validator(diags).phi(node)
    if diags or phi is None:
        raise StlagcError(diags)
    return phi


def parse_expr(text: str, origin: TextOrigin) -> Expr:
    """Parse an arithmetic expression (dynamics, coupling terms, index rules, ...)."""
    diags: list[Diagnostic] = []
    expr = _build(_Builder(origin, diags), _parse(text, origin, "expr"))
    if diags:
        raise StlagcError(diags)
    return expr


# ---------------------------------------------------------------- syntax errors
_SPECIAL = {"$END": "end of input", "NUMBER": "a number", "NAME": "a name", "LE": "'<='", "GE": "'>='"}
#: Synonyms are listed once, under their canonical spelling.
_CANONICAL = {"&&": "and", "&": "and", "∧": "and", "/\\": "and", "always": "G", "□": "G",
              "eventually": "F", "◇": "F", "!": "not", "¬": "not", "~": "not", "⊤": "true",
              "**": "^", "%": "mod"}
#: Operators that always lead to a fragment error are never suggested.
_NEVER_SUGGEST = {"or", "∨", "\\/", "U", "until", "->", "=>", "→", "⇒", "implies", "==", "!="}
_COMPARISONS = {"LE", "LT", "GE", "GT", "EQ", "NE"}
_CONNECTIVES = {"and", "&&", "&", "∧", "/\\", "or", "∨", "\\/", "->", "=>", "→", "⇒", "implies"}


def _terminal_text(name: str) -> str | None:
    try:
        pattern = _lark().get_terminal(name).pattern
    except KeyError:
        return None
    return pattern.value if pattern.type == "str" else None


def _expected(names: set[str]) -> list[str]:
    texts = {n: _terminal_text(n) for n in names}
    # After a complete predicate ('and' fits) '|' and '||' are disjunctions and a further
    # comparison would be a chained comparison: suggest neither.
    after_predicate = "and" in texts.values()
    shown: set[str] = set()
    for name, value in texts.items():
        if after_predicate and name in _COMPARISONS:
            continue
        if name in _SPECIAL:
            shown.add(_SPECIAL[name])
        elif value is None:
            shown.add(name.lower())
        elif value not in _NEVER_SUGGEST and not (after_predicate and value in ("|", "||")):
            shown.add(f"'{_CANONICAL.get(value, value)}'")
    order = {"a name": 0, "a number": 1, "end of input": 3}
    return sorted(shown, key=lambda s: (order.get(s, 2), s))


def _accepts_at(text: str, start: str, pos: int) -> set[str]:
    """Terminals acceptable at offset ``pos``, computed before LALR's default reductions.

    An LALR parser detects an error only after reducing on the bad lookahead, so the
    expected set of the exception is often too small; replaying the input up to ``pos``
    with lark's interactive parser and asking it for ``accepts()`` gives the exact set.
    """
    ip = _lark().parse_interactive(text, start=start)
    try:
        for tok in ip.iter_parse():  # yields each token just before feeding it
            assert tok.start_pos is not None  # lark's lexer positions every token it yields
            if tok.start_pos >= pos:
                break
    except UnexpectedInput:
        pass  # the lexer failed at ``pos``; every earlier token has been fed
    return set(ip.accepts())


def _syntax_diagnostic(exc: UnexpectedInput, text: str, origin: TextOrigin, start: str) -> Diagnostic:
    hint = None
    pos: int
    if isinstance(exc, UnexpectedToken) and exc.token.type != "$END":
        tok = exc.token
        assert tok.start_pos is not None  # a token from the lexer (not the synthetic $END) is positioned
        kind = {"NAME": "name ", "NUMBER": "number "}.get(tok.type, "")
        pos, what, span = tok.start_pos, f"{kind}'{tok}'", origin.span(tok.start_pos, tok.end_pos)
        if start == "expr" and (tok.type in _COMPARISONS or str(tok) in _CONNECTIVES):
            hint = "this field takes an arithmetic expression, not a formula"
    elif isinstance(exc, UnexpectedCharacters):
        # lark declares ``UnexpectedInput.pos_in_stream = None`` unannotated, so mypy reads it as
        # None; UnexpectedCharacters.__init__ always sets it to the lexer's int offset.
        pos = cast(int, exc.pos_in_stream)
        what, span = f"character {text[pos]!r}", origin.span(pos, pos + 1)
        if text[pos] == "=":
            hint = "compare with '<=' or '>='; equality is not a robust predicate"
    else:  # UnexpectedEOF, or UnexpectedToken at $END
        pos = len(text)
        end = len(text.rstrip())
        what, span = ("end of input" if text.strip() else "end of input (the text is empty)"), origin.span(end)
    try:
        expected = _accepts_at(text, start, pos)
    except Exception:  # pragma: no cover - defensive: fall back to lark's own (coarser) set
        expected = set(getattr(exc, "expected", None) or getattr(exc, "allowed", None) or ())
    names = _expected(expected)
    if expected == {"LSQB"}:
        hint = "a temporal operator needs a time interval, e.g. 'G[0, 10] ...'"
    if isinstance(exc, UnexpectedToken) and exc.token.type == "DPIPE" and "PIPE" in expected:
        hint = "'||' is read as a norm bar; write abs(...) or separate the bars: '|a - |b| |'"
    listed = names[0] if len(names) == 1 else "one of: " + ", ".join(names)
    return error("stl-syntax", f"unexpected {what}; expected {listed}", span, hint)


def _parse(text: str, origin: TextOrigin, start: str) -> Any:
    try:
        tree = _lark().parse(text, start=start)
    except (UnexpectedCharacters, UnexpectedToken, UnexpectedEOF) as exc:
        raise StlagcError(_syntax_diagnostic(exc, text, origin, start)) from None
    _balance_chains(tree)
    _check_depth(tree, origin)
    return tree


def _chain_family(node: Any) -> str | None:
    """``"+"`` or ``"*"`` when ``node`` is a binary ``+ -`` or ``* /`` node, else None."""
    if isinstance(node, Tree) and node.data == "binary" and len(node.children) == 3:
        op = node.children[1]
        return _CHAIN_FAMILY.get(op.type) if isinstance(op, Token) else None
    return None


def _balance_chains(tree: Any) -> None:
    """Rebuild, in place, every chain of more than :data:`BALANCED_CHAIN` terms of one operator
    family as a balanced tree (walked iteratively: a chain of 5000 terms is 5000 levels deep).

    A left-deep chain ``t0 o1 t1 o2 t2 ...`` is read as signed terms (``-`` and ``/`` flip a
    term's sign, or exponent, relative to the first term) and rebuilt by halves: the value of
    ``terms[lo:hi]`` is written relative to its first term's sign, and the two halves are
    joined by the family's plain operator when the second half's first term has the first
    half's sign, by the flipping one otherwise (``a - b - c - d`` is ``(a - b) - (c + d)``).
    """
    stack = [tree]
    while stack:
        node = stack.pop()
        if not isinstance(node, Tree):
            continue
        family = _chain_family(node)
        if family is None:
            stack.extend(node.children)
            continue
        ops: list[Token] = []
        terms: list[Any] = []
        link = node
        while _chain_family(link) == family:
            left, op, right = link.children
            assert isinstance(op, Token)  # _chain_family(link) matched children[1] as an operator token
            terms.append(right)
            ops.append(op)
            link = left
        terms.append(link)
        terms.reverse()
        ops.reverse()
        stack.extend(terms)
        if len(terms) <= BALANCED_CHAIN:
            continue
        flips = [False] + [op.type in ("MINUS", "SLASH") for op in ops]  # term k's sign is flipped
        node.children = _balanced(terms, flips, 0, len(terms), family).children


def _balanced(terms: list, flips: list[bool], lo: int, hi: int, family: str) -> Any:
    """The balanced tree of ``terms[lo:hi]``, relative to the sign of ``terms[lo]`` (depth ``log2(hi - lo)``)."""
    if hi - lo == 1:
        return terms[lo]
    mid = lo + (hi - lo + 1) // 2
    left, right = _balanced(terms, flips, lo, mid, family), _balanced(terms, flips, mid, hi, family)
    kind, text = (_FLIP_OP if flips[mid] != flips[lo] else _SAME_OP)[family]
    meta = Meta()
    meta.empty = False
    meta.start_pos, meta.end_pos = left.meta.start_pos, right.meta.end_pos
    return Tree("binary", [left, Token(kind, text), right], meta)


def _check_depth(tree: Any, origin: TextOrigin) -> None:
    """Refuse a tree that nests deeper than :data:`MAX_DEPTH` (walked iteratively)."""
    stack = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if not isinstance(node, Tree):
            continue
        depth += node.data not in _FLAT
        if depth > MAX_DEPTH:
            span = UNKNOWN_SPAN if node.meta.empty else origin.span(node.meta.start_pos, node.meta.end_pos)
            raise StlagcError(error("too-deep", f"this expression nests deeper than {MAX_DEPTH} levels "
                                    "(operators, calls and brackets inside one another)", span,
                                    hint="split it into parameters or several terms; a flat sum or product "
                                         "'a + b + ...' and a conjunction 'a and b and ...' may be as long as needed"))
        stack.extend((child, depth) for child in node.children)


def _build(builder: _Builder, tree: Any) -> Any:
    """``builder.transform(tree)`` without recursion: a post-order walk with an explicit stack
    (lark's Transformer recurses once per level, and a chain of 500 'and' is 500 levels)."""
    results: list[Any] = []
    stack: list[tuple[Any, bool]] = [(tree, False)]
    while stack:
        node, done = stack.pop()
        if not isinstance(node, Tree):
            results.append(node)
            continue
        if not done:
            stack.append((node, True))
            stack.extend((child, False) for child in reversed(node.children))
            continue
        n = len(node.children)
        children = results[len(results) - n:] if n else []
        del results[len(results) - n:]
        method = getattr(builder, node.data, None)
        results.append(method(node.meta, children) if method is not None else Tree(node.data, children, node.meta))
    return results[0]


# ---------------------------------------------------------------- tree -> AST
@dataclasses.dataclass(frozen=True, slots=True)
class _Temporal:
    kind: str  # "G" or "F"
    text: str  # as written: "G", "always", "□", ...
    interval: Interval
    body: Any
    op_span: Span
    span: Span


@dataclasses.dataclass(frozen=True, slots=True)
class _Binary:
    kind: str  # "and", "or", "until", "implies"
    left: Any
    right: Any
    op_span: Span
    span: Span


@dataclasses.dataclass(frozen=True, slots=True)
class _Negation:
    operand: Any
    op_span: Span
    span: Span


_OPS = {"≤": "<=", "≥": ">=", "**": "^", "%": "mod"}


def _values(children: list) -> list:
    return [c for c in children if not isinstance(c, Token)]


@v_args(meta=True)
class _Builder(Transformer):
    def __init__(self, origin: TextOrigin, diags: list[Diagnostic]):
        super().__init__()
        self.origin, self.diags = origin, diags

    def _span(self, meta) -> Span:
        return UNKNOWN_SPAN if meta.empty else self.origin.span(meta.start_pos, meta.end_pos)

    def _tspan(self, tok: Token) -> Span:
        # every token reaching here came from the lexer (the operator tokens _balanced
        # synthesises without positions are never spanned: binary() spans its node's meta)
        assert tok.start_pos is not None
        return self.origin.span(tok.start_pos, tok.end_pos)

    # expressions
    def number(self, meta, c):
        value = float(c[0])
        if math.isfinite(value) and value > MAX_MAGNITUDE:
            self.diags.append(error("out-of-range", f"the number {str(c[0])[:24]}{'...' * (len(c[0]) > 24)} is "
                                    f"beyond {MAX_MAGNITUDE:g}, the largest magnitude a scenario may use",
                                    self._span(meta)))
            value = 0.0
        if not math.isfinite(value):
            self.diags.append(error("non-finite", f"the number {str(c[0])[:24]}{'...' * (len(c[0]) > 24)} is too "
                                    "large for a floating-point number (at most about 1.8e308)", self._span(meta)))
            value = 0.0  # placeholder; an error is raised for the whole text
        return Num(value, self._span(meta))

    def name(self, meta, c):
        return Name(str(c[0]), self._span(meta))

    def stateref(self, meta, c):
        return StateRef(str(c[0]), c[1], self._span(meta))

    def componentref(self, meta, c):
        return ComponentRef(c[0], c[1], self._span(meta))

    def args(self, meta, c):
        return tuple(c)

    def vector(self, meta, c):
        return Vector(c[0], self._span(meta))

    def abs(self, meta, c):
        return Call("abs", tuple(_values(c)), self._span(meta))

    def norm(self, meta, c):
        return Call("norm", tuple(_values(c)), self._span(meta))

    def unary(self, meta, c):
        return Unary(str(c[0]), c[1], self._span(meta))

    def binary(self, meta, c):
        return Binary(_OPS.get(str(c[1]), str(c[1])), c[0], c[2], self._span(meta))

    def call(self, meta, c):
        func, args, span = str(c[0]), (c[1] if len(c) > 1 else ()), self._span(meta)
        if func not in FUNCTIONS:
            self.diags.append(error("unknown-function", f"unknown function '{func}'", self._tspan(c[0]),
                                    hint="known functions: " + ", ".join(sorted(FUNCTIONS))))
        elif len(args) != FUNCTIONS[func]:
            n = FUNCTIONS[func]
            self.diags.append(error("function-arity", f"function '{func}' takes {n} argument{'s' * (n != 1)}, "
                                    f"but {len(args)} {'was' if len(args) == 1 else 'were'} given", span))
        return Call(func, args, span)

    # formulas
    def _predicate(self, lhs, tok, rhs, span) -> Predicate:
        if tok.type in ("EQ", "NE"):
            self.diags.append(error(
                "fragment-equality", f"'{tok}' is not a robust predicate and " + _OUTSIDE, self._tspan(tok),
                hint="write two inequalities, e.g. 'x >= a and x <= a', or a tolerance band"))
        return Predicate(lhs, _OPS.get(str(tok), str(tok)), rhs, span)

    def predicate(self, meta, c):
        return self._predicate(c[0], c[1], c[2], self._span(meta))

    def chained_comparison(self, meta, c):
        self.diags.append(error("stl-syntax", "chained comparisons are not supported", self._tspan(c[3]),
                                hint=f"write two predicates joined by 'and': 'a {c[1]} x and x {c[3]} b'"))
        return self._predicate(c[0], c[1], c[2], self._span(meta))

    def true(self, meta, c):
        return TrueF(self._span(meta))

    def interval(self, meta, c):
        return Interval(c[0], c[1], self._span(meta))

    def always(self, meta, c):
        return _Temporal("G", str(c[0]), c[1], c[2], self._tspan(c[0]), self._span(meta))

    def eventually(self, meta, c):
        return _Temporal("F", str(c[0]), c[1], c[2], self._tspan(c[0]), self._span(meta))

    def conjunction(self, meta, c):
        return _Binary("and", c[0], c[1], UNKNOWN_SPAN, self._span(meta))

    def disjunction(self, meta, c):
        return _Binary("or", c[0], c[2], self._tspan(c[1]), self._span(meta))

    def implication(self, meta, c):
        return _Binary("implies", c[0], c[2], self._tspan(c[1]), self._span(meta))

    def until(self, meta, c):
        tok, iv = self._tspan(c[1]), c[2].span  # the operator with its interval: 'U[a,b]'
        op = dataclasses.replace(tok, end_line=iv.end_line, end_column=iv.end_column) if iv.line else tok
        return _Binary("until", c[0], c[3], op, self._span(meta))

    def negation(self, meta, c):
        return _Negation(c[1], self._tspan(c[0]), self._span(meta))


# ---------------------------------------------------------------- fragment validation
_NAMES = {"and": "a conjunction", "or": "a disjunction", "until": "an until", "implies": "an implication"}


class _Validator:
    """Maps the superset formula onto the fragment, appending one diagnostic per violation."""

    def __init__(self, diags: list[Diagnostic]):
        self.diags = diags

    def _err(self, code: str, message: str, span: Span, hint: str | None = None) -> TrueF:
        self.diags.append(error(code, message, span, hint))
        return TrueF()  # placeholder; never returned to a caller because an error is raised

    def phi(self, node: Any) -> Phi | None:
        if isinstance(node, _Temporal):
            body = node.body
            if node.kind == "F" and isinstance(body, _Temporal) and body.kind == "G":
                psi = self.psi(body.body, f"'{node.text}[a,b] {body.text}[c,d]'")
                return EventuallyAlways(node.interval, body.interval, psi, node.span)
            psi = self.psi(body, f"'{node.text}[a,b]'")
            return (Always if node.kind == "G" else Eventually)(node.interval, psi, node.span)
        if not _has_temporal(node):
            self._err("fragment-no-temporal", "the task has no temporal operator, so it " + _OUTSIDE, node.span,
                      hint="wrap it in G[a,b] or F[a,b], e.g. 'G[0, 10] (...)'")
        self.psi(node, None, "a non-temporal formula")
        return None

    def psi(self, node: Any, under: str | None, inside: str | None = None) -> Psi:
        """Validate a temporal-free formula; ``under`` names the enclosing temporal prefix and
        ``inside`` the connective directly around ``node`` (None: it is the prefix's body)."""
        if isinstance(node, (TrueF, Predicate)):
            return node
        if isinstance(node, _Temporal):
            if inside is None:
                where = f"nested directly under {under}"
                hint = "only F[a,b] G[c,d] may be nested; split the task into several tasks"
            else:
                where = f"inside {inside}" + (f" under {under}" if under else "")
                hint = ("write a conjunction of temporal formulas as separate tasks; the formula under "
                        "G[a,b] / F[a,b] must be temporal-free")
                if under:
                    hint = ("a temporal operator's scope extends to the end of the formula, so "
                            "'G[0,1] a and G[0,2] b' means 'G[0,1] (a and G[0,2] b)'; " + hint)
            return self._err("fragment-nesting", f"temporal operator '{node.text}' {where} " + _OUTSIDE,
                             node.op_span, hint)
        if isinstance(node, _Negation):
            return self._negation(node, under)
        if node.kind == "and":
            operands = tuple(self.psi(op, under, "a conjunction") for op in _flatten(node))
            return And(operands, node.span)
        self.psi(node.left, under, _NAMES[node.kind])
        self.psi(node.right, under, _NAMES[node.kind])
        if node.kind == "or":
            return self._err("fragment-disjunction", "disjunction " + _OUTSIDE, node.op_span,
                             hint="split the task, or use a conjunction; disjunction breaks the concavity "
                                  "the controller needs")
        if node.kind == "until":
            return self._err("fragment-until", "the until operator " + _OUTSIDE, node.op_span,
                             hint="express the task with F[a,b] and G[a,b] over a conjunction")
        return self._err("fragment-implication", "implication " + _OUTSIDE, node.op_span,
                         hint="'a -> b' is 'not a or b', a disjunction; state the required predicate directly")

    def _negation(self, node: _Negation, under: str | None) -> Psi:
        inner = node.operand
        if isinstance(inner, Predicate):
            return Not(inner, node.span)
        hint = "only a single predicate may be negated (psi ::= ... | not mu | ...)"
        if isinstance(inner, _Negation):
            return self._err("fragment-negation", "double negation " + _OUTSIDE, node.op_span,
                             hint="drop both negations")
        if isinstance(inner, TrueF):
            return self._err("fragment-negation", "negating 'true' " + _OUTSIDE, node.op_span,
                             hint="'not true' is unsatisfiable; " + hint)
        if isinstance(inner, _Temporal):
            dual = "F" if inner.kind == "G" else "G"
            return self._err("fragment-negation", "negating a temporal formula " + _OUTSIDE, node.op_span,
                             hint=f"push the negation down to the predicates: 'not {inner.kind}[a,b] mu' is "
                                  f"'{dual}[a,b] not mu'")
        self.psi(inner, under, "a negation")
        return self._err("fragment-negation", f"negating {_NAMES[inner.kind]} " + _OUTSIDE, node.op_span,
                         hint=hint + "; by De Morgan this would need a disjunction")


def _flatten(node: Any) -> list:
    """The operands of a chain of 'and', left to right (iterative: a chain may be long)."""
    out, stack = [], [node]
    while stack:
        n = stack.pop()
        if isinstance(n, _Binary) and n.kind == "and":
            stack.extend((n.right, n.left))
        else:
            out.append(n)
    return out


def _has_temporal(node: Any) -> bool:
    stack = [node]
    while stack:
        n = stack.pop()
        if isinstance(n, _Temporal) or (isinstance(n, _Binary) and n.kind == "until"):
            return True
        if isinstance(n, _Binary):
            stack.extend((n.left, n.right))
        elif isinstance(n, _Negation):
            stack.append(n.operand)
    return False
