"""Cart–pole study section 2 against tests/seed-reference.md."""

import numpy as np
import pytest
import sympy as sp

from setpoint import load_model
from setpoint.analysis import analyze
from setpoint.model import sym

from .conftest import EXAMPLES


@pytest.fixture(scope="module")
def model():
    return load_model(EXAMPLES / "cartpole.toml")


@pytest.mark.slow
def test_equations_of_motion_from_lagrangian(model):
    # tests/seed-reference.md, cart–pole: ẍ and θ̈ solved from Euler–Lagrange
    F, m, M, l, g = (sym(n) for n in ("F", "m", "M", "l", "g"))
    th, thd = sym("theta"), sym("theta'")
    xdd = (F + m * g * sp.sin(th) * sp.cos(th) - m * l * thd**2 * sp.sin(th)) / (
        M + m - m * sp.cos(th) ** 2)
    thdd = (F * sp.cos(th) + (M + m) * g * sp.sin(th) - m * l * thd**2 * sp.sin(th) * sp.cos(th)) / (
        l * (M + m - m * sp.cos(th) ** 2))
    # the example adds a push w on the cart (nominally 0) for the design's disturbance test
    explicit = {k: v.subs(sym("w"), 0) for k, v in model.explicit}
    assert sp.simplify(explicit[sym("x''")] - xdd) == 0
    assert sp.simplify(explicit[sym("theta''")] - thdd) == 0
    assert model.form == "lagrangian"
    assert [s.name for s in model.states] == ["x", "theta", "x'", "theta'"]
    titles = [s.title for s in model.steps]
    assert "Lagrangian" in titles and "Euler–Lagrange equation for theta" in titles


@pytest.mark.slow
def test_upright_point(model):
    # tests/seed-reference.md: upright θ = 0 unstable, eigenvalues ±√(g(M+m)/(lM)) and a double 0
    a = analyze(model)
    M, m, l, g = 1.0, 0.1, 0.5, 9.81
    w = np.sqrt(g * (M + m) / (l * M))
    ev = a.free.eigenvalue_list
    assert ev[0] == pytest.approx(-w, rel=1e-10)
    assert ev[-1] == pytest.approx(w, rel=1e-10)
    assert ev[1] == 0 and ev[2] == 0
    assert a.free.stability == "unstable"
    Msym, msym, lsym, gsym = (sym(n) for n in ("M", "m", "l", "g"))
    expected = sp.sqrt(gsym * (Msym + msym) / (lsym * Msym))
    sym_eigs = a.free.symbolic_eigenvalues
    assert any(sp.simplify(e - expected) == 0 for e in sym_eigs)
    assert any(sp.simplify(e + expected) == 0 for e in sym_eigs)
    g_th = a.tf("F", "y")
    # θ/F = 1/(M l) / (s² − g(M+m)/(M l)); the cart's double 0 is a hidden mode
    np.testing.assert_allclose(g_th.den, [1, 0, -w**2], rtol=1e-12)
    np.testing.assert_allclose(g_th.num, [1 / (M * l)], rtol=1e-12)
    assert g_th.cancelled == (0j, 0j)


@pytest.mark.slow
def test_hanging_point_has_cart_drift(model):
    # θ = π: the pendulum oscillates (±jω) but the free cart drifts like t: the double
    # eigenvalue 0 has a Jordan block, so the full state is not marginally stable.
    a = analyze(model, fixed={"theta": np.pi})
    axis = [e for e in a.free.eigenvalues if e.value == 0]
    assert axis and axis[0].algebraic == 2 and axis[0].index == 2
    assert a.free.stability == "unstable"
    assert "not simple in the minimal polynomial" in a.free.reason
    osc = [e for e in a.free.eigenvalues if e.value.imag > 0]
    assert osc and abs(osc[0].value.real) < 1e-12
