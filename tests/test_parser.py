"""Tests of the STL/expression grammar, the parser's diagnostics and the canonical printer."""

from __future__ import annotations

import logging

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lark import Lark, logger as lark_logger

from stlagc_cli.language import parser as parser_module
from stlagc_cli.language.ast import (FUNCTIONS, Always, And, Binary, Call, ComponentRef, Eventually, EventuallyAlways,
                                     Interval, Name, Not, Num, Predicate, StateRef, TrueF, Unary, Vector, predicates)
from stlagc_cli.diagnostics import StlagcError
from stlagc_cli.language.parser import MAX_MAGNITUDE, parse_expr, parse_task
from stlagc_cli.language.printer import format_expr, format_psi, format_task
from stlagc_cli.language.grammar import grammar_text
from stlagc_cli.language.source import TextOrigin


def task(text: str):
    return parse_task(text, TextOrigin.synthetic(text))


def expr(text: str):
    return parse_expr(text, TextOrigin.synthetic(text))


def errors(text: str, start: str = "task"):
    with pytest.raises(StlagcError) as info:
        (parse_task if start == "task" else parse_expr)(text, TextOrigin.synthetic(text))
    return info.value.diagnostics


def N(v):
    return Num(float(v))


x, y, i = Name("x"), Name("y"), Name("i")
I01 = Interval(N(0), N(1))


def pred(lhs, op, rhs):
    return Predicate(lhs, op, rhs)


# ---------------------------------------------------------------- grammar
def test_grammar_has_no_lalr_conflicts(caplog):
    caplog.set_level(logging.DEBUG, logger=lark_logger.name)
    old = lark_logger.level
    lark_logger.setLevel(logging.DEBUG)
    try:
        Lark(grammar_text("stl.lark"), parser="lalr", start=["task", "expr"], debug=True)
    finally:
        lark_logger.setLevel(old)
    assert not [r for r in caplog.records if "conflict" in r.getMessage().lower()]


def test_parser_is_built_once():
    assert parser_module._lark() is parser_module._lark()


# ---------------------------------------------------------------- expressions
@pytest.mark.parametrize("text, expected", [
    ("3", N(3)),
    ("2.5", N(2.5)),
    ("1e-3", N(0.001)),
    ("1.5E+2", N(150)),
    (".5", N(0.5)),
    ("alpha", Name("alpha")),
    ("p[3]", StateRef("p", N(3))),
    ("T[i+2]", StateRef("T", Binary("+", i, N(2)))),
    ("T[i-1]", StateRef("T", Binary("-", i, N(1)))),
    ("θ[2]", StateRef("θ", N(2))),
    ("p[1][0]", ComponentRef(StateRef("p", N(1)), N(0))),
    ("q[i-1][k + 1]", ComponentRef(StateRef("q", Binary("-", i, N(1))), Binary("+", Name("k"), N(1)))),
    ("-p[2][1]^2", Unary("-", Binary("^", ComponentRef(StateRef("p", N(2)), N(1)), N(2)))),
    ("[14, 7]", Vector((N(14), N(7)))),
    ("[x]", Vector((x,))),
    ("norm(x)", Call("norm", (x,))),
    ("||p[i] - p[2]||", Call("norm", (Binary("-", StateRef("p", i), StateRef("p", N(2))),))),
    ("|x|", Call("abs", (x,))),
    ("abs(x)", Call("abs", (x,))),
    ("| |x| - 1 |", Call("abs", (Binary("-", Call("abs", (x,)), N(1)),))),
    ("min(x, y)", Call("min", (x, y))),
    ("deg(45)", Call("deg", (N(45),))),
    ("-x", Unary("-", x)),
    ("+x", Unary("+", x)),
    ("-3", Unary("-", N(3))),
    ("-x^2", Unary("-", Binary("^", x, N(2)))),
    ("x**2", Binary("^", x, N(2))),
    ("2^3^4", Binary("^", N(2), Binary("^", N(3), N(4)))),
    ("x^-2", Binary("^", x, Unary("-", N(2)))),
    ("(-x)^2", Binary("^", Unary("-", x), N(2))),
    ("a - b - c", Binary("-", Binary("-", Name("a"), Name("b")), Name("c"))),
    ("a - (b - c)", Binary("-", Name("a"), Binary("-", Name("b"), Name("c")))),
    ("a / b * c", Binary("*", Binary("/", Name("a"), Name("b")), Name("c"))),
    ("a + b * c", Binary("+", Name("a"), Binary("*", Name("b"), Name("c")))),
    ("-a * b", Binary("*", Unary("-", Name("a")), Name("b"))),
    ("i mod 3", Binary("mod", i, N(3))),
    ("i % 3 + 1", Binary("+", Binary("mod", i, N(3)), N(1))),
    ("(i + 1) mod n", Binary("mod", Binary("+", i, N(1)), Name("n"))),
    # keywords are names where a keyword does not fit
    ("F * G + mod", Binary("+", Binary("*", Name("F"), Name("G")), Name("mod"))),
])
def test_expressions(text, expected):
    assert expr(text) == expected


def test_expression_spans():
    text = "1 + T[i+2]"
    e = expr(text)
    assert (e.span.line, e.span.column, e.span.end_column) == (1, 1, 11)
    ref = e.right
    assert (ref.span.column, ref.span.end_column) == (5, 11)
    assert (ref.index.span.column, ref.index.span.end_column) == (7, 10)


def test_spans_map_into_the_file():
    text = "G[0, 5] x >= oops(1)"
    origin = TextOrigin("scen.yaml", ((12, 9),), text)
    with pytest.raises(StlagcError) as info:
        parse_task(text, origin)
    d, = info.value.diagnostics
    assert d.code == "unknown-function"
    assert (d.span.file, d.span.line, d.span.column, d.span.end_column) == ("scen.yaml", 12, 9 + 13, 9 + 17)


def test_multiline_span():
    text = "G[0, 5] x >= 1\n  and y <= oops"
    phi = parse_task(text, TextOrigin("f", ((3, 5), (4, 5)), text))
    lit = phi.body.operands[1]
    assert (lit.span.line, lit.span.column, lit.span.end_line, lit.span.end_column) == (4, 11, 4, 20)


# ---------------------------------------------------------------- tasks
def test_always_eventually_and_synonyms():
    body = pred(x, ">=", N(1))
    for op in ("G", "always", "□"):
        assert task(f"{op}[0,1] x >= 1") == Always(I01, body)
    for op in ("F", "eventually", "◇"):
        assert task(f"{op}[0,1] x >= 1") == Eventually(I01, body)


def test_eventually_always():
    phi = task("F[0,5] G[10,20] (a >= 1) and (b <= 2) and (c > 3)")
    assert phi == EventuallyAlways(Interval(N(0), N(5)), Interval(N(10), N(20)), And((
        pred(Name("a"), ">=", N(1)), pred(Name("b"), "<=", N(2)), pred(Name("c"), ">", N(3)))))
    assert task("F[0,5] (G[10,20] x >= 1)") == EventuallyAlways(
        Interval(N(0), N(5)), Interval(N(10), N(20)), pred(x, ">=", N(1)))


def test_parameter_bounds():
    assert task("F[t0, T_end - 1] x < 1") == Eventually(
        Interval(Name("t0"), Binary("-", Name("T_end"), N(1))), pred(x, "<", N(1)))


@pytest.mark.parametrize("op", ["and", "&", "&&", "∧", "/\\"])
def test_conjunction_synonyms_and_flattening(op):
    phi = task(f"G[0,1] x >= 1 {op} (y <= 2 {op} true) {op} not x > 3")
    assert phi.body == And((pred(x, ">=", N(1)), pred(y, "<=", N(2)), TrueF(), Not(pred(x, ">", N(3)))))


@pytest.mark.parametrize("op", ["not", "!", "¬", "~"])
def test_negation_synonyms(op):
    assert task(f"G[0,1] {op}(x >= 1)").body == Not(pred(x, ">=", N(1)))
    assert task(f"G[0,1] {op} x >= 1 and y < 0").body == And((Not(pred(x, ">=", N(1))), pred(y, "<", N(0))))


@pytest.mark.parametrize("text, op", [("<=", "<="), ("≤", "<="), (">=", ">="), ("≥", ">="), ("<", "<"), (">", ">")])
def test_comparisons(text, op):
    assert task(f"G[0,1] x {text} 2").body == pred(x, op, N(2))


def test_true_synonyms():
    assert task("G[0,1] true").body == TrueF()
    assert task("G[0,1] ⊤").body == TrueF()


def test_predicate_with_parenthesised_expression_and_vectors():
    assert task("G[0,1] (x + 1) * 2 >= y").body == pred(Binary("*", Binary("+", x, N(1)), N(2)), ">=", y)
    assert task("G[0,1] ((x >= 1))").body == pred(x, ">=", N(1))
    phi = task("G[0, 10] ||p[1] - [14, 7]|| <= 1")
    assert phi.body == pred(Call("norm", (Binary("-", StateRef("p", N(1)), Vector((N(14), N(7)))),)), "<=", N(1))


def test_task_spans():
    text = "F[0,5] G[10,20] a >= 1 and not b < 2"
    phi = task(text)
    assert (phi.span.column, phi.span.end_column) == (1, len(text) + 1)
    assert (phi.outer.span.column, phi.outer.span.end_column) == (2, 7)
    assert (phi.inner.span.column, phi.inner.span.end_column) == (9, 16)
    first, second = phi.body.operands
    assert text[first.span.column - 1:first.span.end_column - 1] == "a >= 1"
    assert text[second.span.column - 1:second.span.end_column - 1] == "not b < 2"


# ---------------------------------------------------------------- diagnostics
@pytest.mark.parametrize("text, code, column", [
    ("G[0,1] x >= ", "stl-syntax", 12),
    ("G[0,1] x >= 1 )", "stl-syntax", 15),
    ("G[0,1] x >= $", "stl-syntax", 13),
    ("G[0,1] x = 1", "stl-syntax", 10),
    ("G x >= 1", "stl-syntax", 3),
    ("G[0,1] 0 <= x <= 1", "stl-syntax", 15),
    ("G[0,1] |a - |b|| <= 1", "stl-syntax", 15),
    ("G[0,1] x >= 1 or y >= 2", "fragment-disjunction", 15),
    ("G[0,1] x >= 1 ∨ y >= 2", "fragment-disjunction", 15),
    ("G[0,1] x >= 1 \\/ y >= 2", "fragment-disjunction", 15),
    ("G[0,1] x >= 1 | y >= 2", "fragment-disjunction", 15),
    ("G[0,1] x >= 1 || y >= 2", "fragment-disjunction", 15),
    ("G[0,1] x >= 1 U[0,2] y >= 1", "fragment-until", 15),
    ("G[0,1] x >= 1 until[0,2] y >= 1", "fragment-until", 15),
    ("G[0,1] x >= 1 -> y >= 2", "fragment-implication", 15),
    ("G[0,1] x >= 1 => y >= 2", "fragment-implication", 15),
    ("G[0,1] x >= 1 implies y >= 2", "fragment-implication", 15),
    ("G[0,1] F[0,2] x >= 1", "fragment-nesting", 8),
    ("G[0,1] G[0,2] x >= 1", "fragment-nesting", 8),
    ("F[0,1] F[0,2] x >= 1", "fragment-nesting", 8),
    ("F[0,1] G[0,2] G[0,3] x >= 1", "fragment-nesting", 15),
    ("G[0,1] (x >= 0 and F[0,2] y >= 1)", "fragment-nesting", 20),
    ("G[0,1] a >= 1 and G[0,2] b >= 1", "fragment-nesting", 19),
    ("(G[0,1] a >= 1) and b >= 1", "fragment-nesting", 2),
    ("x >= 1", "fragment-no-temporal", 1),
    ("G[0,1] not (a >= 1 and b >= 1)", "fragment-negation", 8),
    ("G[0,1] not not a >= 1", "fragment-negation", 8),
    ("G[0,1] not true", "fragment-negation", 8),
    ("not G[0,1] a >= 1", "fragment-negation", 1),
    ("G[0,1] x == 1", "fragment-equality", 10),
    ("G[0,1] x != 1", "fragment-equality", 10),
    ("G[0,1] foo(x) >= 1", "unknown-function", 8),
    ("G[0,1] min(x) >= 1", "function-arity", 8),
    ("G[0,1] sqrt() >= 1", "function-arity", 8),
])
def test_diagnostic_codes_and_columns(text, code, column):
    diags = errors(text)
    assert [d.code for d in diags] == [code]
    d = diags[0]
    assert (d.span.line, d.span.column) == (1, column)
    assert d.message and "\n" not in d.message


@pytest.mark.parametrize("code, needle", [
    ("fragment-disjunction", "disjunction is outside the STL fragment of eqs. syntax1-syntax2: psi ::= true"),
    ("fragment-until", "until"), ("fragment-implication", "implication"), ("fragment-negation", "negating"),
])
def test_fragment_messages_quote_the_fragment(code, needle):
    text = {"fragment-disjunction": "G[0,1] a > 1 or b > 1", "fragment-until": "G[0,1] a > 1 U[0,1] b > 1",
            "fragment-implication": "G[0,1] a > 1 -> b > 1", "fragment-negation": "G[0,1] !(a > 1 & b > 1)"}[code]
    d, = errors(text)
    assert d.code == code and needle in d.message
    assert "F[a,b] G[c,d] psi" in d.message and d.hint


def test_disjunction_hint_and_span_width():
    d, = errors("G[0,1] x >= 1 or y >= 2")
    assert "concavity" in d.hint
    assert d.span.end_column - d.span.column == 2
    d, = errors("G[0,1] x >= 1 U[0,2] y >= 1")
    assert d.span.end_column - d.span.column == len("U[0,2]")


def test_several_fragment_violations_are_collected():
    codes = [d.code for d in errors("G[0,1] a > 1 or b > 1 -> x == 1 and F[0,1] c > 1")]
    assert sorted(codes) == sorted(["fragment-equality", "fragment-disjunction", "fragment-implication",
                                    "fragment-nesting"])
    codes = [d.code for d in errors("x > 1 or y > 1")]
    assert codes == ["fragment-no-temporal", "fragment-disjunction"]


def test_nesting_hint_explains_scope():
    d, = errors("G[0,1] a >= 1 and G[0,2] b >= 1")
    assert "means 'G[0,1] (a and G[0,2] b)'" in d.hint
    d, = errors("x >= 1")
    assert "G[a,b] or F[a,b]" in d.hint


def test_unknown_function_lists_known_ones():
    d, = errors("G[0,1] foo(x) >= 1")
    assert "'foo'" in d.message
    assert all(f in d.hint for f in FUNCTIONS)
    assert (d.span.column, d.span.end_column) == (8, 11)


def test_syntax_error_names_terminals_humanly():
    d, = errors("G[0,1] x >= ")
    assert d.message.startswith("unexpected end of input; expected one of: ")
    for name in ("a name", "a number", "'('", "'-'", "'['"):
        assert name in d.message
    d, = errors("G[0,1] (x >= 1")
    assert "')'" in d.message and "'and'" in d.message
    assert "__ANON" not in d.message and "RPAR" not in d.message and "LPAR" not in d.message
    # operators outside the fragment and synonyms are never suggested
    assert "'or'" not in d.message and "'&&'" not in d.message and "'->'" not in d.message
    d, = errors("G[0,1] x >= 1 x")
    assert "unexpected name 'x'" in d.message and "'>='" not in d.message and "'|'" not in d.message


def test_syntax_error_at_end_ignores_trailing_whitespace():
    d, = errors("G[0,1] x >= \n")
    assert (d.span.line, d.span.column) == (1, 12)


def test_empty_task():
    d, = errors("   ")
    assert d.code == "stl-syntax" and "empty" in d.message


def test_unexpected_character():
    d, = errors("G[0,1] x >= 1 and y @ 2")
    assert d.code == "stl-syntax" and "unexpected character '@'" in d.message and d.span.column == 21


def test_expression_errors():
    d, = errors("x >= 1", start="expr")
    assert d.code == "stl-syntax" and d.span.column == 3 and "not a formula" in d.hint
    d, = errors("a and b", start="expr")
    assert d.code == "stl-syntax" and d.span.column == 3
    d, = errors("a && b", start="expr")
    assert (d.span.column, d.span.end_column) == (3, 5) and "not a formula" in d.hint
    d, = errors("sin(x, y)", start="expr")
    assert d.code == "function-arity" and "takes 1 argument" in d.message
    codes = [d.code for d in errors("foo(x) + min(1)", start="expr")]
    assert codes == ["unknown-function", "function-arity"]
    d, = errors("G[0,1] x", start="expr")
    assert d.code == "stl-syntax"


# ---------------------------------------------------------------- printer
@pytest.mark.parametrize("e, text", [
    (Binary("-", Name("a"), Binary("-", Name("b"), Name("c"))), "a - (b - c)"),
    (Binary("-", Binary("-", Name("a"), Name("b")), Name("c")), "a - b - c"),
    (Binary("*", Binary("+", Name("a"), Name("b")), Name("c")), "(a + b) * c"),
    (Binary("^", Binary("^", Name("a"), Name("b")), Name("c")), "(a ^ b) ^ c"),
    (Binary("^", Name("a"), Binary("^", Name("b"), Name("c"))), "a ^ b ^ c"),
    (Unary("-", Binary("^", x, N(2))), "-x ^ 2"),
    (Binary("^", Unary("-", x), N(2)), "(-x) ^ 2"),
    (Binary("^", x, Unary("-", N(2))), "x ^ -2"),
    (Unary("-", Unary("-", x)), "- -x"),
    (Unary("-", Binary("*", x, y)), "-(x * y)"),
    (Binary("mod", Binary("+", i, N(1)), Name("n")), "(i + 1) mod n"),
    (StateRef("T", Binary("+", i, N(2))), "T[i + 2]"),
    (ComponentRef(StateRef("p", Binary("+", i, N(1))), N(0)), "p[i + 1][0]"),
    (Call("norm", (Vector((N(1), N(2.5))),)), "norm([1, 2.5])"),
    (N(1e-3), "0.001"),
    (N(-2), "-2"),
])
def test_format_expr(e, text):
    assert format_expr(e) == text
    if not (isinstance(e, Num) and e.value < 0):
        assert expr(text) == e


def test_format_task_and_psi():
    phi = EventuallyAlways(Interval(N(0), Name("T")), I01, And((pred(x, ">=", N(1)), Not(pred(y, "<", N(0))))))
    assert format_task(phi) == "F[0, T] G[0, 1] x >= 1 and not y < 0"
    assert format_psi(TrueF()) == "true"
    assert format_task(Always(I01, TrueF())) == "G[0, 1] true"
    assert task(format_task(phi)) == phi


# ---------------------------------------------------------------- round trip property
KEYWORDS = {"G", "F", "U", "always", "eventually", "until", "and", "or", "not", "true", "implies", "mod"}
names = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,4}", fullmatch=True).filter(lambda s: s not in KEYWORDS)
numbers = st.one_of(st.integers(0, 10**6).map(float),  # a scenario's numbers stay within MAX_MAGNITUDE
                    st.floats(min_value=0, max_value=MAX_MAGNITUDE, allow_nan=False, allow_infinity=False))
index_exprs = st.recursive(
    st.one_of(st.integers(0, 20).map(lambda n: N(n)), st.just(i)),
    lambda inner: st.builds(Binary, st.sampled_from(["+", "-", "*", "mod"]), inner, inner), max_leaves=4)


def _call(draw_args):
    return st.sampled_from(sorted(FUNCTIONS)).flatmap(
        lambda f: st.lists(draw_args, min_size=FUNCTIONS[f], max_size=FUNCTIONS[f]).map(
            lambda args: Call(f, tuple(args))))


exprs = st.recursive(
    st.one_of(numbers.map(Num), names.map(Name), st.builds(StateRef, names, index_exprs),
              st.builds(ComponentRef, st.builds(StateRef, names, index_exprs), index_exprs)),
    lambda inner: st.one_of(
        st.builds(StateRef, names, inner),
        st.builds(ComponentRef, st.builds(StateRef, names, inner), inner),
        _call(inner),
        st.lists(inner, min_size=1, max_size=3).map(lambda items: Vector(tuple(items))),
        st.builds(Unary, st.sampled_from(["-", "+"]), inner),
        st.builds(Binary, st.sampled_from(["+", "-", "*", "/", "^", "mod"]), inner, inner),
    ),
    max_leaves=10,
)
predicates_st = st.builds(Predicate, exprs, st.sampled_from(["<=", "<", ">=", ">"]), exprs)
literals = st.one_of(predicates_st, predicates_st.map(Not), st.just(TrueF()))
psis = st.one_of(literals, st.lists(literals, min_size=2, max_size=4).map(lambda ops: And(tuple(ops))))
intervals = st.builds(Interval, exprs, exprs)
phis = st.one_of(st.builds(Always, intervals, psis), st.builds(Eventually, intervals, psis),
                 st.builds(EventuallyAlways, intervals, intervals, psis))


@settings(max_examples=200, deadline=None)
@given(exprs)
def test_expr_round_trip(e):
    text = format_expr(e)
    assert expr(text) == e
    assert format_expr(expr(text)) == text


@settings(max_examples=200, deadline=None)
@given(phis)
def test_task_round_trip(phi):
    text = format_task(phi)
    parsed = task(text)
    assert parsed == phi
    assert format_task(parsed) == text
    # every literal's span covers exactly its canonical text
    for lit in predicates(parsed.body):
        assert lit.span.line == lit.span.end_line == 1
        assert text[lit.span.column - 1:lit.span.end_column - 1] == format_psi(lit)
