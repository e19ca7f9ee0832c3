"""Every constant of a model reaches the C core as the correctly rounded double
(issue 10: integer literals of 2**64 or more wrapped in C, ``x' = -x + 2e19*u``
with u = 1/2e19 ended at x(10) = 0.0777 instead of 1 - e^-10)."""

from __future__ import annotations

import json
import math
import random
import shutil
import subprocess
from fractions import Fraction

import pytest
import sympy as sp
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from setpoint.errors import ModelError
from setpoint.modelfile import model_from_text
from setpoint.render.quote import c_double
from setpoint.sim import simulate
from setpoint.sim.codegen import c_source
from setpoint.sim.system import open_loop

CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")


def _values() -> list:
    """Doubles over the whole range (subnormal to the largest), integers past 2**64,
    fractions whose numerator and denominator are no doubles, and the edges."""
    rnd = random.Random(20240610)
    vals = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 2.225073858507201e-308,
            1.7976931348623157e308, 1e308, 0.1, 1 / 3, 2**53 + 1, 2**64, 2**64 + 1,
            20_000_000_000_000_000_000, 10**25, 10**300, -(10**300) - 7,
            Fraction(1, 3), Fraction(10**400 + 1, 10**399), Fraction(2**1100 + 1, 2**1100 * 3),
            Fraction(1, 2**1074), Fraction(3, 2**1076)]
    for _ in range(200):
        vals.append(math.ldexp(rnd.random() * rnd.choice((1, -1)), rnd.randint(-1074, 1024)))
        vals.append(rnd.randint(2**60, 10**rnd.randint(20, 300)))
        vals.append(Fraction(rnd.randint(1, 10**rnd.randint(1, 400)),
                             rnd.randint(1, 10**rnd.randint(1, 400))))
    return vals


def _rounded(v) -> float:
    """The correctly rounded double of v (Fraction → float rounds correctly), inf
    past the largest."""
    try:
        return v if isinstance(v, float) else float(Fraction(v))
    except OverflowError:
        return math.inf


@needs_cc
def test_the_c_compiler_reads_each_literal_as_the_correctly_rounded_double(tmp_path):
    vals = [v for v in _values() if math.isfinite(_rounded(v))]
    src = "#include <stdio.h>\nint main(void) {\n" + "".join(
        f'    printf("%a\\n", {c_double(v)});\n' for v in vals) + "    return 0;\n}\n"
    (tmp_path / "lit.c").write_text(src)
    subprocess.run([CC, "-std=c99", "-o", str(tmp_path / "lit"), str(tmp_path / "lit.c")],
                   check=True)
    out = subprocess.run([str(tmp_path / "lit")], capture_output=True, text=True,
                         check=True).stdout.split()
    got = [float.fromhex(h) for h in out]
    want = [_rounded(v) for v in vals]
    bad = [(v, g, w) for v, g, w in zip(vals, got, want)
           if g != w or math.copysign(1, g) != math.copysign(1, w)]
    assert not bad[:5]


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, 10**400, Fraction(-(10**400), 3)])
def test_a_constant_no_double_holds_is_a_model_error(value):
    with pytest.raises(ModelError, match="not a finite double"):
        c_double(value)


@pytest.mark.parametrize("term", [sp.oo, -sp.oo, sp.zoo, sp.nan])
def test_a_non_finite_constant_in_the_equations_is_a_model_error(term):
    model = model_from_text(MODEL.format(c="1"))
    system = open_loop(model, {"u": 1, "v": 1})
    bad = system.__class__(**{**system.__dict__, "f": (system.f[0] + term * system.states[0],)})
    with pytest.raises(ModelError):
        c_source(bad)


MODEL = """
name = "constant"
[model]
inputs = ["u", "v"]
equations = ["x' = -x + {c}*u*v"]
outputs = ["y = x"]
"""

# the model format refuses a subnormal literal (expr.check_number: few digits left), so
# the literals drawn here are normal; computed subnormals reach C through c_double, which
# the literal test above reads back bit for bit
_finite = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=False).filter(bool)
constants = st.one_of(
    _finite.map(repr),
    st.integers(2**53, 10**300).map(str),
    st.builds(lambda p, q: f"{p}/{q}", st.integers(1, 10**300), st.integers(1, 10**300)),
)


def _scales(c: float) -> tuple[float, float]:
    """u, v (powers of two) with c*u*v in [0.5, 1) exactly (the mantissa of c),
    neither product overflowing."""
    e = math.frexp(c)[1]
    a = -e // 2
    return math.ldexp(1.0, a), math.ldexp(1.0, -e - a)


def _final(text: str, backend: str, monkeypatch) -> tuple[float, float]:
    """x(2) and the gain c*u*v, which the exact x(2) = gain*(1 - e^-2) has."""
    monkeypatch.setenv("SETPOINT_SIM_BACKEND", backend)
    model = model_from_text(MODEL.format(c=text))
    value = float(Fraction(text)) if "/" in text else float(text)
    u, v = _scales(abs(value))
    traj = simulate(model, t_final=2.0, inputs={"u": math.copysign(u, value), "v": v},
                    points=3, rtol=1e-8, atol=1e-12)
    assert traj.ok, traj.message
    return float(traj.states["x"][-1]), math.frexp(abs(value))[0]


def _compare(text: str, monkeypatch) -> None:
    (c, gain), (scipy, _) = _final(text, "c", monkeypatch), _final(text, "scipy", monkeypatch)
    assert c == pytest.approx(scipy, rel=1e-6)
    assert c == pytest.approx(gain * (1 - math.exp(-2.0)), rel=1e-6)


@needs_cc
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@example(text="20000000000000000000")              # the issue's 2e19: wrapped to 1.5e18
@example(text="10000000000000000000000000")        # 1e25
@example(text="2.2250738585072014e-308")            # the smallest normal double
@example(text="-1.7976931348623157e+308")
@given(text=constants)
@pytest.mark.slow
def test_the_c_core_agrees_with_the_scipy_core_on_any_constant(text, monkeypatch):
    _compare(text, monkeypatch)


@pytest.mark.slow
@needs_cc
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=constants)
def test_the_c_core_agrees_with_the_scipy_core_on_any_constant_slow(text, monkeypatch):
    _compare(text, monkeypatch)


@needs_cc
def test_the_issue_model_reaches_one_through_the_cli(write_model, cli):
    path = write_model('name = "big"\n[model]\ninputs = ["u"]\n'
                       'equations = ["x\' = -x + 2e19*u"]\noutputs = ["y = x"]\n'
                       '[simulation]\nt_final = 10\ninput = { u = "1/2e19" }\n')
    r = cli("simulate", path, "--json", "--points", "3")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["backend"] == "c"
    assert out["states"]["x"][-1] == pytest.approx(1 - math.exp(-10), rel=1e-6)   # was 0.0777
