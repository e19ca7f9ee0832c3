"""The whitelist parser: what it accepts, what it refuses, and how fast it refuses."""

import time

import pytest
import sympy as sp
from hypothesis import example, given, settings
from hypothesis import strategies as st

from setpoint import expr as ex
from setpoint.errors import ExpressionError
from setpoint.model import sym

NAMES = ["x", "theta", "k_theta", "F_L", "M", "b2"]


def resolve(name, order, col):
    if name not in NAMES:
        raise ExpressionError(f"unknown name {name!r}", column=col, symbol=name)
    return sym(ex.derivative_name(name, order))


def parse(text, **kw):
    return ex.parse(text, resolve, **kw)


def test_basic_arithmetic_and_functions():
    x, th = sym("x"), sym("theta")
    assert parse("x^2 + 2*x - 1") == x**2 + 2 * x - 1
    assert parse("x**2") == x**2
    assert parse("-x^2") == -(x**2)
    assert parse("sin(theta)^2") == sp.sin(th) ** 2
    assert parse("atan2(x, theta)") == sp.atan2(x, th)
    assert parse("min(x, theta, 1)") == sp.Min(x, th, 1)
    assert parse("abs(x) + sign(x)") == sp.Abs(x) + sp.sign(x)
    assert parse("pi/6") == sp.pi / 6


def test_numbers_are_exact():
    assert parse("0.1912") == sp.Rational(1912, 10000)
    assert parse("7.2e10") == sp.Integer(72000000000)
    assert parse("1/2") == sp.Rational(1, 2)


def test_primes_are_derivatives():
    assert parse("theta'' + x'") == sym("theta''") + sym("x'")


def test_step_only_where_allowed():
    with pytest.raises(ExpressionError, match="only allowed in simulation inputs"):
        parse("step(x - 1)")
    assert parse("step(x - 1)", allow_step=True) == sp.Heaviside(sym("x") - 1, 1)


@pytest.mark.parametrize("text,message", [
    ("__import__('os')", "not allowed"),
    ("x.real", "attribute access"),
    ("x[0]", "indexing"),
    ("lambda: 1", "not allowed"),
    ("x if x else 1", "if/else"),
    ("x < 1", "comparison"),
    ("'a'", "strings are not allowed"),
    ("x and theta", "and/or"),
    ("[x]", "a list"),
    ("sin(x=1)", "unexpected '='"),
    ("foo(x)", "unknown function"),
    ("sin", "used as a value"),
    ("x @ x", "not allowed"),
    ("x // 2", "not allowed"),
    ("1j", "complex"),
    ("(x", "unbalanced"),
    ("x)", "unbalanced"),
    ("x = 1", "unexpected '='"),
    ("2 x", "cannot parse"),
    ("", "empty"),
    ("xy", "unknown name"),
    ("1/0", "division by zero"),
    ("x^1000", "exponent"),
    ("10^10^10", "exponent"),
    ("9^64^2", "exponent"),
    ("(9^60)^60", "number too large"),
    ("théta", "not a valid name"),
    ("max(x, sqrt(cos(2)))", r"max\(\) cannot take these arguments"),
])
def test_refused(text, message):
    with pytest.raises(ExpressionError, match=message):
        parse(text)


def test_columns_reported():
    with pytest.raises(ExpressionError) as info:
        parse("x + foo(1)")
    assert info.value.column == 5


@pytest.mark.parametrize("hostile", [
    "(" * 5000 + "x" + ")" * 5000,
    "x" + "+x" * 3000,
    "-" * 3900 + "x",
    "((((((((((" * 50 + "x" + "))))))))))" * 50,
    "9" * 3999,
    "x^" * 1500 + "2",
])
def test_hostile_input_fails_fast(hostile):
    start = time.perf_counter()
    try:
        parse(hostile)
    except ExpressionError:
        pass
    assert time.perf_counter() - start < 1.0


# ---- round trip: a parsed expression prints and re-parses to the same object
atoms = st.sampled_from(["x", "theta", "k_theta", "F_L", "x'", "theta''", "2", "0.5", "3", "pi"])


def _combine(children):
    return st.one_of(
        st.tuples(children, st.sampled_from(["+", "-", "*", "/"]), children).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"),
        st.tuples(st.sampled_from(["sin", "cos", "exp", "sqrt", "atan", "abs", "tanh"]),
                  children).map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(children, st.integers(-4, 4)).map(lambda t: f"({t[0]})^{t[1]}"),
        st.tuples(children, children).map(lambda t: f"max({t[0]}, {t[1]})"),
    )


expressions = st.recursive(atoms, _combine, max_leaves=12)


@settings(max_examples=600, deadline=None)
@given(expressions)
@example("max(x, sqrt(cos(2)))")  # found by hypothesis: SymPy's Max refuses non-real numbers
@pytest.mark.slow
def test_print_parse_round_trip(text):
    """Printing then parsing gives the same object.  SymPy's automatic evaluation is
    path dependent (abs(max(x, 2)/x) is kept as abs(1/x)*max(2, x), which re-parses
    to max(2, x)/abs(x)); there the law is: the same value everywhere, and the
    printed form is a fixed point after one round trip."""
    try:
        e = parse(text)
    except ExpressionError:
        return  # e.g. a division by a literal zero
    if e.has(sp.I, sp.zoo, sp.nan):
        return  # sqrt(cos(pi)) = i: the model language has no imaginary unit to print
    again = parse(ex.to_text(e))
    if again == e:
        return
    assert parse(ex.to_text(again)) == again, (text, ex.to_text(e), ex.to_text(again))
    syms = sorted(e.free_symbols | again.free_symbols, key=lambda s: s.name)
    for k in range(3):
        point = {s: sp.Float(0.37 + 0.61 * (i + 1) * (k + 1) % 2.3 + 0.1, 30)
                 for i, s in enumerate(syms)}
        try:
            a, b = complex(e.xreplace(point).evalf(25)), complex(again.xreplace(point).evalf(25))
        except (TypeError, ValueError):
            continue  # a pole or a NaN at this point: try the next
        assert abs(a - b) <= 1e-12 * max(1.0, abs(a)), (text, ex.to_text(e), a, b)


@pytest.mark.parametrize("text,message", [
    ("(1 # \\end{lstlisting} <script>\n)", "U\\+0023"),       # a comment riding inside ( )
    ("(x +\n 1)", "U\\+000A"),                                  # a line joined inside ( )
    ("x + \\\n1", "U\\+005C"),                                  # backslash continuation
    ("x\r", "U\\+000D"),
    ("x + \x1b[31m1", "U\\+001B"),
    ("\uff4b * x", "U\\+FF4B .* not a valid name character"),   # fullwidth k, NFKC -> k
    ("\U0001d431 + 1", "U\\+1D431 .* not a valid name character"),  # mathematical bold x
    ("x\u2028+ 1", "U\\+2028"),
])
def test_text_the_tokenizer_would_hide_is_refused(text, message):
    """Python's tokenizer skips comments, joins lines and folds look-alike letters into
    ASCII names; none of that may pass for an expression (the format reference,
    Expressions: names are letters, digits and '_')."""
    with pytest.raises(ExpressionError, match=message):
        parse(text)
