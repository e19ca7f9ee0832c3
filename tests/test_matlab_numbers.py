"""Every number in the MATLAB/Octave script is the correctly rounded double that
setpoint's C core and NumPy use (issue 10).  SymPy's own Octave printer wrote a
rational as p/q: past 1.8e308 that is Inf/Inf (NaN in Octave), and integers of
2**53 or more were rounded before the division.

The Octave tests skip when Octave is absent locally and FAIL in CI (CI=true).
"""

from __future__ import annotations

import math
import re
import struct
import subprocess
from fractions import Fraction

import pytest
import sympy as sp
from hypothesis import example, given, settings
from hypothesis import strategies as st

from setpoint.analysis import analyze
from setpoint.errors import ModelError, SetpointError
from setpoint.expr import as_sympy
from setpoint.modelfile import model_from_text
from setpoint.render.matlab_code import matlab_code
from setpoint.render.quote import matlab_double
from setpoint.report import matlab

from .test_c_constants import _rounded, _values
from .test_report_outputs import need

# A MATLAB numeric literal: digits, an optional fraction and exponent (no inf, no nan, no p/q).
LITERAL = re.compile(r"-?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
NUMBER_IN_CODE = re.compile(r"(?<![\w.])\d+(?:\.\d*)?(?:[eE][+-]?\d+)?")
BIG = 10**300 * 10**300        # 1e600: no double holds it


def _bits(x: float) -> str:
    return struct.pack(">d", x).hex()


def _octave(script: str, cwd) -> str:
    (cwd / "check.m").write_text(script, encoding="utf-8")
    r = subprocess.run([need("octave"), "--no-gui", "--quiet", "--no-window-system", "check.m"],
                       cwd=cwd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


# ---------------------------------------------------------------- the printer, in Python
@settings(max_examples=300, deadline=None)
@example(x=-0.0)
@example(x=5e-324)
@example(x=1.7976931348623157e308)
@example(x=2.0**53 + 2)
@given(x=st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True))
@pytest.mark.slow
def test_matlab_double_reads_back_as_the_same_double_over_the_whole_range(x):
    text = matlab_double(x)
    assert LITERAL.fullmatch(text), text
    assert _bits(float(text)) == _bits(x)


fractions = st.builds(Fraction, st.integers(-10**400, 10**400), st.integers(1, 10**400))


@settings(max_examples=300, deadline=None)
@example(q=Fraction(BIG + 1, 3 * BIG))
@example(q=Fraction(12345678901234567891, 9007199254740993))
@example(q=Fraction(2**53 + 1))
@example(q=Fraction(1, 2 * 10**19))
@given(q=st.one_of(fractions, st.integers(-10**400, 10**400).map(Fraction)))
@pytest.mark.slow
def test_matlab_double_of_an_exact_value_is_its_correctly_rounded_double_or_refused(q):
    want = _rounded(q)
    if math.isinf(want):
        with pytest.raises(ModelError, match="not a finite double"):
            matlab_double(q)
        return
    assert _bits(float(matlab_double(q))) == _bits(want)


@settings(max_examples=200, deadline=None)
@example(q=Fraction(BIG + 1, 3 * BIG))
@example(q=Fraction(-(BIG + 1), 7 * BIG))
@example(q=Fraction(12345678901234567891, 9007199254740993))
@given(q=fractions.filter(lambda q: abs(q) not in (0, 1) and math.isfinite(_rounded(q))))
@pytest.mark.slow
def test_a_rational_coefficient_is_printed_as_one_rounded_number(q):
    x, y = sp.symbols("x y")
    for e in (sp.Rational(q.numerator, q.denominator) * x,
              sp.Rational(q.numerator, q.denominator) * x / y,
              sp.Rational(q.numerator, q.denominator) + x):
        code = matlab_code(e)
        numbers = NUMBER_IN_CODE.findall(code)
        assert len(numbers) == 1 and "/" not in code.replace("./", ""), code
        assert float(numbers[0]) == abs(_rounded(q)), code
        assert code.lstrip().startswith("-") == (q < 0 and e.is_Mul), code


@pytest.mark.parametrize("e", [sp.Integer(BIG) * sp.Symbol("x"), sp.Symbol("x") ** BIG,
                               sp.Rational(BIG, 3) + sp.Symbol("x"), sp.Symbol("x") + sp.oo,
                               sp.zoo * sp.Symbol("x"), sp.Float("1e400") * sp.Symbol("x"),
                               sp.Float("inf") + sp.Symbol("x"), sp.nan + sp.Symbol("x")])
def test_a_number_no_double_holds_is_a_model_error(e):
    with pytest.raises(ModelError):
        matlab_code(e)


# ---------------------------------------------------------------- in Octave
def test_octave_reads_each_literal_as_the_correctly_rounded_double(tmp_path):
    """One run: each value as an element of a matrix literal and as the
    coefficient of a product in an expression, read back bit for bit."""
    vals = [v for v in _values() if math.isfinite(_rounded(v))]
    X = sp.Symbol("X")
    exact = [sp.Rational(v) if isinstance(v, float) else sp.Rational(Fraction(v).numerator,
                                                                   Fraction(v).denominator)
             for v in vals]
    out = _octave("X = 1;\n"
                  f"v = [{' '.join(matlab_double(v) for v in vals)}];\n"
                  f"e = [{'; '.join(matlab_code(c * X) for c in exact)}];\n"
                  "disp(num2hex(v(:))); disp('--'); disp(num2hex(e(:)));\n", tmp_path)
    matrix, products = (block.split() for block in out.split("--"))
    want = [_rounded(v) for v in vals]
    assert [(v, g) for v, g, w in zip(vals, matrix, want) if g != _bits(w)][:5] == []
    # by value: -0.0 is the rational 0 in an expression
    assert [(v, g) for v, g, w in zip(vals, products, want)
            if struct.unpack(">d", bytes.fromhex(g))[0] != w][:5] == []


BIG_MODEL = """
name = "big constants"
[parameters]
n = 9007199254740993                 # 2**53 + 1
k = "1e300*1e100/(1e300*1e99)"       # 10^400/10^399 = 10
[model]
inputs = ["u"]
equations = [
  "x' = -k*x + 2e19*u",
  "z' = -2*z + (1e300*1e300 + 1)/(3e300*1e300)*x^2 + 1e300*1e300/(3e300*1e300 + 1)*x*z + 12345678901234567891/9007199254740993*x^3 + n*z^3/2e16",
]
outputs = ["y = x + z + 1e300*1e300/(7e300*1e299)*z^2 - (1e300*1e300 + 1)/(2e300*1e300)*x*z"]
[operating_point]
fixed = { x = 0, z = 0 }
solve = ["u"]
"""


def _exact(model, exprs, point: dict) -> list[float]:
    """The expressions evaluated exactly at the script's parameter values (the
    doubles setpoint uses) and at ``point``, rounded once."""
    sub = {p: sp.Rational(float(v)) for p, v in model.numeric_parameters().items()}
    sub.update({s: sp.Rational(point[s.name]) for s in (*model.states, *model.inputs)})
    return [float(sp.Rational(as_sympy(e).xreplace(sub))) for e in exprs]


def test_the_script_computes_setpoints_numbers_for_constants_past_the_double_range(tmp_path):
    model = model_from_text(BIG_MODEL)
    a = analyze(model)
    point = {"x": 0.5, "z": -0.25, "u": 3e-20}
    script = matlab.generate(a) + (
        "fprintf('f %.17g\\n', f([0.5; -0.25], 3e-20, wbar));\n"
        "fprintf('h %.17g\\n', h([0.5; -0.25], 3e-20, wbar));\n"
        "fprintf('A %.17g\\n', A); fprintf('B %.17g\\n', B);\n")
    out = _octave(script, tmp_path)
    got = {k: [float(m) for m in re.findall(rf"^{k} (\S+)$", out, re.M)] for k in "fhAB"}
    assert got["f"] == pytest.approx(_exact(model, model.f, point), rel=1e-12)
    assert got["h"] == pytest.approx(_exact(model, model.h, point), rel=1e-12)
    assert got["A"] == list(a.linear.A.T.ravel()) and got["B"] == list(a.linear.B.T.ravel())
    assert matlab.parse_results(out)["jacobian_error"][0][0] < 1e-6


@pytest.mark.slow
def test_a_constant_no_double_holds_stops_the_script_with_a_model_error():
    model = model_from_text(BIG_MODEL.replace("n*z^3/2e16", "n*z^3*1e300*1e300"))
    # the analysis may stop first (A = oo at the operating point); either way a typed
    # error, never an Inf in the script
    with pytest.raises(SetpointError, match="finite"):
        matlab.generate(analyze(model))
