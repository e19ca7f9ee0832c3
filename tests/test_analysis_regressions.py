"""Regressions found by the second batch of cross-check plants (tests/test_analysis_textbook_plants.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from .conftest import run_cli


def test_numeric_equilibrium_with_a_parameter_in_a_denominator(write_model):
    # x + tanh(x) = tau*u has no closed form, so x̄ is a Float; with 1/tau in the
    # coupled (x, x') block, SymPy's factoring over RR(tau, c) raised a TypeError
    # (abs of a FracElement) out of the characteristic polynomial: a traceback,
    # exit 1.  The exothermic CSTR (Arrhenius exp(−E/T)) hit the same path.
    path = write_model('name = "tanh spring"\n[parameters]\ntau = 2\nc = 1\n[model]\n'
                       'inputs = ["u"]\nequations = ["x\'\' = -(x + tanh(x))/tau - c*x\' + u"]\n'
                       'outputs = ["y = x"]\n[operating_point]\nfixed = { u = 1 }\nsolve = ["x"]\n')
    res = run_cli("analyze", path, "--json")
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    doc = json.loads(res.stdout)
    x = doc["equilibrium"]["x"]
    assert abs(x + np.tanh(x) - 2.0) < 1e-12                    # tau*u = 2
    # A = [[0, 1], [−(1 + sech² x̄)/tau, −c]], by hand
    a21 = -(1 + 1 / np.cosh(x) ** 2) / 2
    np.testing.assert_allclose(doc["A"], [[0, 1], [a21, -1]], rtol=1e-12)
    lam = sorted(np.roots([1, 1, -a21]), key=lambda z: (z.real, z.imag))
    np.testing.assert_allclose([complex(*z) for z in doc["eigenvalues"]], lam, rtol=1e-9)


# --- user mistakes in models like the new plants: the message names the file, the
# line, the symbol and the fix (docs/reference/model-format.md: "an error that names the file, the
# line and the symbol, and suggests the likely fix") --------------------------------

def _error(text: str):
    from setpoint.errors import ModelError
    from setpoint.modelfile import model_from_text

    with pytest.raises(ModelError) as info:
        model_from_text(text, "plant.toml")
    return info.value, str(info.value)


_WALL = ('name = "wall"\n[parameters]\n{params}\n[model]\ninputs = ["P"]\n{defs}'
         'equations = ["{eq}"]\noutputs = ["y = T"]\n{extra}')


def test_python_keyword_as_a_name_is_refused_where_it_is_declared():
    # 'lambda' (a conductivity) used to pass as a name and then fail in every
    # expression with "invalid syntax ... check for a missing operator such as '*'"
    exc, msg = _error(_WALL.format(params="lambda = 0.8", defs="", eq="T' = P - lambda*T",
                                   extra=""))
    assert msg.startswith("plant.toml:3:") and exc.symbol == "lambda"
    assert "reserved word" in msg and "lambda_" in msg and "missing operator" not in msg


def test_parameter_used_before_its_definition():
    # docs/reference/model-format.md: parameters are expressions of pi and *earlier* parameters; the
    # hint said "declare it in [parameters]", where it already was
    exc, msg = _error(_WALL.format(params='R = "V_out^2/P0"\nV_out = 24\nP0 = 48', defs="",
                                   eq="T' = P - T/R", extra=""))
    assert msg.startswith("plant.toml:3:") and exc.symbol == "V_out"
    assert "before its definition" in msg and "move R below V_out" in msg
    assert "declare it" not in msg


def test_definition_used_before_its_definition():
    exc, msg = _error(_WALL.format(params="k = 1", defs='definitions = ["F = k*g2", "g2 = T^2"]\n',
                                   eq="T' = P - F", extra=""))
    assert msg.startswith("plant.toml:6:") and exc.symbol == "g2"
    assert "move F below g2" in msg and "declare it" not in msg


def test_fixing_a_velocity_says_to_use_the_rate_form():
    # An equilibrium at a running speed (the thruster, the two-mass drive) needs the
    # speed as a state; "cannot fix unknown name x', did you mean 'x'?" sent the user
    # the wrong way.
    exc, msg = _error('name = "surge"\n[parameters]\nd = 1\n[model]\ninputs = ["F"]\n'
                      'equations = ["x\'\' = F - d*x\'"]\noutputs = ["v = x\'"]\n'
                      '[operating_point]\nfixed = { "x\'" = 2 }\nsolve = ["F"]\n')
    assert msg.startswith("plant.toml:9:") and exc.symbol == "x'"
    assert "0 at every equilibrium" in msg and "rate form" in msg and "did you mean" not in msg


def test_singular_kinetic_energy_names_its_line():
    # A Furuta pendulum with the inertia terms left out: T depends on φ' + α' only.
    # The hint spoke of duplicated equations, which a Lagrangian model has none of.
    exc, msg = _error('name = "furuta"\n[parameters]\nm = 1\n[model]\ninputs = ["tau"]\n'
                      'outputs = ["y = phi"]\n[model.lagrangian]\ncoordinates = ["phi", "alpha"]\n'
                      'kinetic = "1/2*m*(phi\' + alpha\')^2"\npotential = "m*cos(alpha)"\n'
                      'forces = { phi = "tau" }\n')
    assert msg.startswith("plant.toml:9:") and "singular mass matrix" in msg
    assert "kinetic energy" in msg and "duplicated" not in msg


def test_algebraic_relation_among_the_equations_points_to_definitions():
    # The two-mass drive with the shaft torque written as a fourth equation: the
    # message was "unknown name 'T_s', did you mean 'T_m'?" (the motor torque).
    exc, msg = _error('name = "two-mass"\n[parameters]\nJ1 = 0.01\nJ2 = 0.04\nk = 50\nd = 0.02\n'
                      '[model]\ninputs = ["T_m"]\nequations = [\n  "J1*w1\' = T_m - T_s",\n'
                      '  "J2*w2\' = T_s",\n  "phi\' = w1 - w2",\n  "T_s = k*phi + d*(w1 - w2)",\n]\n'
                      'outputs = ["load = w2"]\n')
    assert msg.startswith("plant.toml:10:") and exc.symbol == "T_s"
    assert "equation 4" in msg and 'definitions = ["T_s = k*phi + d*(w1 - w2)"]' in msg
    assert "did you mean" not in msg


@pytest.mark.slow
def test_abs_derivative_reads_as_twice_the_absolute_value():
    """d(n|n|)/dn = |n| + n·sign(n) = 2|n| for real n: the symbolic A says 2|n̄|."""
    import sympy as sp

    from setpoint.analysis import analyze
    from setpoint.modelfile import load_model

    a = analyze(load_model(Path(__file__).parent / "plants" / "thruster.toml"))
    A = a.linear.A_sym
    assert not A.has(sp.sign)
    n_bar = next(s for s in A.free_symbols if s.name == "n_bar")
    k_t, m = (next(s for s in A.free_symbols if s.name == name) for name in ("k_t", "m"))
    assert sp.simplify(A[0, 1] - 2 * k_t * sp.Abs(n_bar) / m) == 0


def test_exponential_next_to_its_own_unknown_gets_a_short_symbolic_budget():
    """Arrhenius-type equations (exp(−E/(R T)) next to T) have no elementary closed
    form: SymPy gets 1 s instead of 4 s before the numeric search.  Trigonometric
    equations of an angle (T sin θ = …) keep the full budget: SymPy solves those."""
    import sympy as sp

    from setpoint.equilibrium import _exponential_and_algebraic

    T, C, th, F = sp.symbols("T C theta F", real=True)
    assert _exponential_and_algebraic([C * sp.exp(-5 / T) - T + 3], {T, C})
    assert _exponential_and_algebraic([T + sp.exp(T) / 10 - 1], {T})
    assert not _exponential_and_algebraic([F * sp.sin(th) - 2, F * sp.cos(th) - 9.81], {F, th})
    assert not _exponential_and_algebraic([sp.exp(T) - 3], {T})          # log solves it
    assert not _exponential_and_algebraic([C * sp.exp(-5) - T], {T, C})  # no unknown inside


def test_terminal_g_of_s_clears_a_common_monomial_denominator():
    """The ROV's G(s) coefficients all sit over J·M: the terminal shows
    (… ) / (J·M·s⁴ + (D·J + …)·s³ + …), not ((D·J + …)/(J·M))·s³ in a monic denominator;
    a denominator that is not a monomial (the tanks' h̄1 − h̄2) is left as it is."""
    import sympy as sp

    from setpoint import pretty as pp

    s, J, M, D, k = sp.symbols("s J M D k", positive=True)
    text = pp.ratio_symbolic(D / (J * M) * s + k / M, s**2 + (D + k) / (J * M) * s + k / J, s)
    assert text == "(D·s + J·k) / (J·M·s² + (D + k)·s + M·k)"
    kept = pp.ratio_symbolic(1 / (J - M), s + 1 / (J - M), s)
    assert "/(J − M)" in kept.replace(" / ", "|")
    assert pp.ratio_symbolic(sp.Integer(1), s**2 + k, s) == "1 / (s² + k)"


@pytest.mark.slow
def test_quadratic_eigenvalues_past_the_simplifier_budget_keep_a_closed_form(monkeypatch):
    """SymPy's roots_quadratic simplifies the discriminant, which ran 4 s on a servo
    with tanh friction and then gave no closed form at all; past 1 s of CPU the plain
    formula is used.  Here the simplifier never returns (a busy loop): the roots must
    still come, and solve the quadratic."""
    import sympy as sp
    from setpoint import modes

    def stuck(pf):
        while True:
            pass
    monkeypatch.setattr(modes, "roots_quadratic", stuck)
    s, k, w = sp.symbols("s k w", positive=True)
    pf = sp.Poly(s**2 + (1 + sp.tanh(w) ** 2) * s + k, s)
    roots = modes._quadratic_roots(pf)
    assert len(roots) == 2
    for r in roots:
        val = pf.as_expr().xreplace({s: r}).xreplace({k: sp.Rational(3, 7), w: sp.Rational(1, 3)})
        assert abs(complex(val.evalf(30))) < 1e-20


def test_equilibrium_through_abs_has_no_nan_branch(write_model):
    """kT·w·|w| = g: SymPy's solve without its own check offered
    "√(g/kT) if √(g/kT) ≥ 0, else nan" and, for the complex candidates, raised a
    TypeError out of |·| (a traceback).  The closed form is dropped, the numeric
    search finds w̄ = √(g/kT) = 198.0908882 (by hand)."""
    path = write_model('name = "hover"\n[parameters]\ng = 9.81\nkT = 2.5e-4\n[model]\n'
                       'inputs = ["w"]\nequations = ["z\'\' = kT*w*abs(w) - g"]\n'
                       'outputs = ["y = z"]\n[operating_point]\nfixed = { z = 0 }\n'
                       'solve = ["w"]\nguess = { w = 150 }\n')
    res = run_cli("analyze", path, "--json")
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    doc = json.loads(res.stdout)
    assert abs(doc["equilibrium"]["w"] - (9.81 / 2.5e-4) ** 0.5) < 1e-9
    text = run_cli("analyze", path).stdout
    assert "nan" not in text and "Piecewise" not in text
