"""The safe expression parser: what it accepts evaluates like plain math; the rest is refused."""

from __future__ import annotations

import ast
import builtins
import math
import sys
import tokenize

import casadi as ca
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rabc.scenarios.expr import FUNCTIONS, MAX_LENGTH, ExpressionError, parse


def num(text: str, **env) -> float:
    return float(parse(text, list(env))(env))


# -- accepted expressions evaluate like math ------------------------------------------------
@pytest.mark.parametrize("text, expected", [
    ("1 + 2 * 3", 7.0),
    ("2 ^ 3", 8.0),
    ("2 ** 3", 8.0),
    ("2 * 3 ^ 2", 18.0),          # ^ binds tighter than *, unlike Python's XOR
    ("-2 ^ 2", -4.0),              # unary minus applies after the power, as in math
    ("2 ^ 3 ^ 2", 512.0),          # right associative
    ("(1 + 2) ^ 2", 9.0),
    ("2 ^ -1", 0.5),
    ("x ^ 2 + 1", 10.0),           # with Python's precedence of ^ this would be x XOR 3
    ("min(3, x, 5)", 3.0),
    ("max(x, 1)", 3.0),
    ("abs(-x)", 3.0),
    ("sqrt(x ^ 2 + 16)", 5.0),
    ("atan(sin(x)) * (1 - exp(-0.01*x^3))",
     math.atan(math.sin(3.0)) * (1 - math.exp(-0.01 * 27.0))),
    ("tanh(x) + sinh(x) - cosh(x) + tan(x) + log(x) + cos(pi)",
     math.tanh(3) + math.sinh(3) - math.cosh(3) + math.tan(3) + math.log(3) - 1.0),
    ("1e-3 * x", 3e-3),
    ("  x\n + 1  ", 4.0),          # leading blanks and line breaks are fine
])
def test_values(text, expected):
    assert num(text, x=3.0) == pytest.approx(expected, rel=1e-14)


def test_symbolic_and_names():
    e = parse("a * sin(t) + x1 ^ 2", ["a", "t", "x1", "unused"])
    assert e.names == {"a", "t", "x1"}
    t, x = ca.SX.sym("t"), ca.SX.sym("x")
    f = ca.Function("f", [t, x], [e({"a": 2.0, "t": t, "x1": x})])
    assert float(f(0.5, 3.0)) == pytest.approx(2 * math.sin(0.5) + 9.0, rel=1e-15)


# Hypothesis: random expression trees, rendered as text, evaluate like the tree itself.
def _trees():
    leaf = st.one_of(st.floats(0.1, 5.0).map(lambda v: (repr(v), v)),
                     st.just(("x", 1.7)), st.just(("y", 0.6)))

    def extend(children):
        binop = st.tuples(st.sampled_from(["+", "-", "*", "/"]), children, children).map(
            lambda a: (f"({a[1][0]} {a[0]} {a[2][0]})",
                       {"+": a[1][1] + a[2][1], "-": a[1][1] - a[2][1],
                        "*": a[1][1] * a[2][1],
                        "/": a[1][1] / a[2][1] if a[2][1] != 0 else None}[a[0]]))
        fn = st.tuples(st.sampled_from(["sin", "cos", "atan", "tanh", "exp"]), children).map(
            lambda a: (f"{a[0]}({a[1][0]})",
                       None if a[1][1] is None or (a[0] == "exp" and a[1][1] > 50)
                       else getattr(math, a[0])(a[1][1])))
        power = st.tuples(children, st.sampled_from(["^", "**"]), st.integers(0, 3)).map(
            lambda a: (f"({a[0][0]}){a[1]}{a[2]}",
                       None if a[0][1] is None or abs(a[0][1]) > 1e50 else a[0][1] ** a[2]))
        neg = children.map(lambda a: (f"-({a[0]})", None if a[1] is None else -a[1]))
        return st.one_of(binop, fn, power, neg)

    return st.recursive(leaf, extend, max_leaves=12)


@settings(max_examples=150, deadline=None)
@given(_trees())
def test_random_trees_evaluate_like_math(tree):
    text, value = tree
    if value is None or not math.isfinite(value) or abs(value) > 1e100:
        return
    got = num(text, x=1.7, y=0.6)
    assert got == pytest.approx(value, rel=1e-12, abs=1e-12)


# -- refused expressions: position and reason -----------------------------------------------
@pytest.mark.parametrize("text, col, reason", [
    ("__import__('os').system('x')", 1, "'__import__' is not allowed"),
    ("().__class__", 1, "attribute access ('.__class__')"),
    ("x.real", 1, "attribute access ('.real')"),
    ("x[0]", 1, "subscripts"),
    ("lambda: 1", 1, "lambda"),
    ("[i for i in x]", 1, "comprehensions"),
    ("sum(i for i in x)", 1, "unknown function 'sum'"),
    ("foo(x)", 1, "unknown function 'foo'"),
    ("sinn(x)", 1, "did you mean 'sin'"),
    ("x + y", 5, "unknown name 'y'"),
    ("x^2 + y", 7, "unknown name 'y'"),   # columns count the user's '^', not '**'
    ("sin(x=1)", 5, "keyword arguments"),
    ("sin(x, x)", 1, "takes 1 argument"),
    ("max(x)", 1, "at least 2"),
    ("'abc'", 1, "strings are not allowed"),
    ("x < 1", 1, "comparisons"),
    ("x if x else 1", 1, "conditional"),
    ("x | 1", 1, "operator '|'"),
    ("x % 2", 1, "operator '%'"),
    ("True", 1, "not a number"),
    ("1j", 1, "complex"),
    ("(a := 1)", 2, "assignments"),
    ("x) + (x", 2, "unmatched ')'"),
    ("x +", 4, "invalid syntax"),
    ("exp", 1, "is a function"),
    ("x(1)", 1, "is not a function"),
    ("1 / 0", 1, "division by zero"),
    ("1e999 * x", 1, "too large"),
    ("__builtins__", 1, "'__builtins__' is not allowed"),
    ("x +\n  foo(1)", 3, "unknown function"),
])
def test_refused(text, col, reason):
    with pytest.raises(ExpressionError) as info:
        parse(text, ["x"])
    err = info.value
    assert reason in err.reason
    assert err.col == col
    assert "\n" not in str(err)


def test_line_of_a_multiline_error():
    with pytest.raises(ExpressionError) as info:
        parse("x +\n  foo(1)", ["x"])
    assert (info.value.line, info.value.col) == (2, 3)


def test_a_million_characters_fail_fast_in_one_line(monkeypatch):
    """Refused on its length alone: the text is never tokenized nor parsed."""
    def refuse(*args, **kwargs):
        raise AssertionError("a text over the limit was tokenized or parsed")

    monkeypatch.setattr(ast, "parse", refuse)
    monkeypatch.setattr(tokenize, "generate_tokens", refuse)
    monkeypatch.setattr(tokenize, "tokenize", refuse)
    text = "x+" * 500_000
    with pytest.raises(ExpressionError) as info:
        parse(text, ["x"])
    assert f"limit is {MAX_LENGTH:,}" in str(info.value)
    assert "\n" not in str(info.value)


def test_a_flat_sum_is_not_nested():
    # one level for the whole chain, however long: up to what Python's parser takes, at its
    # default recursion limit here (other libraries may raise it)
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(1000)
    try:
        for op, n, want in (("+", 2000, 2000 * 1.5), ("*", 1500, 1.0),
                            ("-", 2500, -2498 * 1.5)):
            text = op.join(["x"] * n)
            assert parse(text, ["x"])({"x": 1.5 if op != "*" else 1.0}) == pytest.approx(want)
        with pytest.raises(ExpressionError, match="more terms in one sum or product than "
                                                  "Python's parser takes"):
            parse("x+" * 4000 + "x", ["x"])
    finally:
        sys.setrecursionlimit(old)


@pytest.mark.parametrize("text", [
    "-" * 9000 + "x",                # a long unary chain
    "(" * 300 + "x" + ")" * 300,     # deep parentheses
    "sin(" * 1000 + "x" + ")" * 1000,
])
def test_deep_nesting_is_a_clean_error(text):
    with pytest.raises(ExpressionError) as info:
        parse(text, ["x"])
    assert "nested too deeply" in str(info.value) or "invalid syntax" in str(info.value)


def test_never_calls_eval_or_exec(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("eval/exec called")

    monkeypatch.setattr(builtins, "eval", refuse)
    monkeypatch.setattr(builtins, "exec", refuse)
    assert num("2 ^ 3 + sin(x)", x=0.0) == 8.0


def test_whitelist_is_the_documented_one():
    assert set(FUNCTIONS) == {"sin", "cos", "tan", "exp", "log", "sqrt", "atan", "tanh",
                              "sinh", "cosh", "abs", "min", "max"}
