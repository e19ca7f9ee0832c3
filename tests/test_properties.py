"""Laws the analysis must obey on systems it has never seen.

- the linearization equals finite differences of f at the operating point;
- the symbolic transfer function equals C(sI − A)⁻¹B + D evaluated numerically;
- M(A, x0)·m(t) equals e^{At}x0 (SciPy's expm), Jordan blocks included.
"""

import numpy as np
import pytest
import scipy.linalg
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from setpoint import model_from_text
from setpoint.analysis import analyze

TERMS = ["sin({a})", "cos({a})", "{a}^2", "{a}*{b}", "{a}", "tanh({a})", "{a}^3", "exp({a}/3)"]


@st.composite
def nonlinear_systems(draw):
    """Three first-order states and two inputs with random polynomial/trig terms;
    each right-hand side is offset so that the drawn point is an equilibrium."""
    names = ["x1", "x2", "x3", "u1", "u2"]
    point = {n: draw(st.floats(-1.5, 1.5).map(lambda v: round(v, 3))) for n in names}
    eqs, params = [], {}
    for i in range(3):
        terms = []
        for k in range(draw(st.integers(2, 4))):
            tmpl = draw(st.sampled_from(TERMS))
            a, b = draw(st.sampled_from(names)), draw(st.sampled_from(names))
            c = draw(st.floats(-2, 2).map(lambda v: round(v, 3)))
            terms.append(f"{c}*" + tmpl.format(a=a, b=b))
        terms.append(f"-{1 + i}*x{i + 1}")  # keep something on the diagonal
        body = " + ".join(terms)
        # offset c_i = value of the body at the point, so the point is an equilibrium
        value = float(sp.N(sp.sympify(body.replace("^", "**"), locals={n: sp.Symbol(n) for n in names}
                                      ).subs({sp.Symbol(n): v for n, v in point.items()}), 30))
        params[f"c{i + 1}"] = repr(value)
        eqs.append(f'"x{i + 1}\' = {body} - c{i + 1}"')
    text = 'name = "random"\n[parameters]\n' + "\n".join(f"{k} = {v}" for k, v in params.items())
    text += '\n[model]\ninputs = ["u1", "u2"]\nequations = [' + ", ".join(eqs) + "]\n"
    text += 'outputs = ["y1 = x1 + sin(x2)", "y2 = x3*u1"]\n'
    text += "[operating_point]\nfixed = { " + ", ".join(f"{n} = {v}" for n, v in point.items()) + " }\n"
    return text, point


def _numeric_f(model, point):
    syms = list(model.states) + list(model.inputs)
    params = model.numeric_parameters()
    f = sp.lambdify(syms, model.f.subs(params).tolist(), "math")
    h = sp.lambdify(syms, model.h.subs(params).tolist(), "math")
    return (lambda v: np.array(f(*v), dtype=float).ravel()), (lambda v: np.array(h(*v), dtype=float).ravel())


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(nonlinear_systems())
@pytest.mark.slow
def test_linearization_matches_finite_differences(system):
    text, point = system
    model = model_from_text(text)
    a = analyze(model)
    f, h = _numeric_f(model, point)
    v0 = np.array([point[s.name] for s in model.states] + [point[u.name] for u in model.inputs])
    n = len(model.states)
    eps = 1e-6
    J_f = np.column_stack([(f(v0 + eps * e) - f(v0 - eps * e)) / (2 * eps) for e in np.eye(len(v0))])
    J_h = np.column_stack([(h(v0 + eps * e) - h(v0 - eps * e)) / (2 * eps) for e in np.eye(len(v0))])
    np.testing.assert_allclose(a.linear.A, J_f[:, :n], atol=1e-6, rtol=1e-6)
    np.testing.assert_allclose(a.linear.B, J_f[:, n:], atol=1e-6, rtol=1e-6)
    np.testing.assert_allclose(a.linear.C, J_h[:, :n], atol=1e-6, rtol=1e-6)
    np.testing.assert_allclose(a.linear.D, J_h[:, n:], atol=1e-6, rtol=1e-6)

    # transfer functions against C (sI − A)^-1 B + D
    A, B, C, D = (np.asarray(M) for M in (a.linear.A, a.linear.B, a.linear.C, a.linear.D))
    for g in a.transfer:
        j = a.linear.inputs.index(g.input)
        i = a.linear.outputs.index(g.output)
        for s in (0.37 + 1.1j, -2.3 + 0.2j, 5.0j):
            ref = (C @ np.linalg.solve(s * np.eye(n) - A, B) + D)[i, j]
            assert abs(g(s) - ref) <= 1e-7 * max(1.0, abs(ref)), (g.input, g.output, s)


def _linear_model(A: np.ndarray) -> str:
    n = A.shape[0]
    eqs = []
    for i in range(n):
        rhs = " + ".join(f"({float(A[i, j])!r})*x{j + 1}" for j in range(n)) + (" + u" if i == n - 1 else "")
        eqs.append(f"\"x{i + 1}' = {rhs}\"")
    return ('name = "linear"\n[model]\ninputs = ["u"]\nequations = [' + ", ".join(eqs)
            + ']\noutputs = ["y = x1"]\n[operating_point]\nfixed = { u = 0 }\n')


@pytest.mark.parametrize("blocks", [
    [(-1.0, 1), (-2.0, 1), (0.5, 1)],             # distinct real
    [(-0.3 + 2j, 1), (-1.0, 1)],                   # complex pair
    [(-1.0, 2), (-3.0, 1)],                        # Jordan chain t·e^{-t}
    [(0.0, 2), (-1.0, 1)],                         # double integrator: t grows
    [(-0.5 + 1j, 2)],                              # repeated complex pair
    [(-2.0, 3)],                                   # triple
])
@pytest.mark.slow
def test_free_evolution_equals_expm(blocks):
    rng = np.random.default_rng(7)
    # real Jordan form
    parts = []
    for lam, k in blocks:
        lam = complex(lam)
        if lam.imag == 0:
            J = np.diag([lam.real] * k) + np.diag([1.0] * (k - 1), 1)
        else:
            R = np.array([[lam.real, lam.imag], [-lam.imag, lam.real]])
            J = np.kron(np.eye(k), R) + np.kron(np.diag([1.0] * (k - 1), 1), np.eye(2))
        parts.append(J)
    J = scipy.linalg.block_diag(*parts)
    n = J.shape[0]
    T = rng.integers(-3, 4, size=(n, n)).astype(float) + 5 * np.eye(n)
    A = T @ J @ np.linalg.inv(T)
    a = analyze(model_from_text(_linear_model(A)))
    x0 = rng.normal(size=n)
    for t in (0.0, 0.7, 2.5):
        want = scipy.linalg.expm(A * t) @ x0
        got = a.free.evolve(x0, t)
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)
    # modes carry t^j for Jordan chains
    max_k = max(k for _, k in blocks)
    assert max(m.power for m in a.free.modes) == max_k - 1


def _near_cancellation(p: float, q: float, z: float) -> str:
    """G(s) = (s − z)/((s − p)(s − q)) realized as x'' = −a0 x − a1 x' + u, y = x' − z x."""
    return (f'name = "near cancellation"\n[parameters]\na1 = {-(p + q)!r}\na0 = {p * q!r}\n'
            f'b0 = {-z!r}\n[model]\ninputs = ["u"]\nequations = ["x\'\' = -a0*x - a1*x\' + u"]\n'
            'outputs = ["y = x\' + b0*x"]\n[operating_point]\nfixed = { u = 0 }\nsolve = ["x"]\n')


@settings(max_examples=20, deadline=None)
@given(p=st.floats(0.05, 50).flatmap(lambda m: st.sampled_from([-m, m])),
       ratio=st.floats(1.5, 20).flatmap(lambda k: st.sampled_from([k, -k, 1 / k])),
       r=st.one_of(st.floats(-0.5, 0.5), st.floats(2, 100), st.floats(-100, -2)))
def test_a_zero_cancels_a_pole_exactly_within_cancel_tol(p, ratio, r):
    """A zero r·CANCEL_TOL·max(1, |p|) from the pole p (src/setpoint/transfer.py): within
    the tolerance (|r| ≤ 0.5) the pair is cancelled — p leaves the poles for the hidden
    modes, z leaves the zeros, the closed form is dropped —; outside it (|r| ≥ 2) both
    stay.  Either way G(jω) is the state space's C(jωI − A)⁻¹B + D: to rounding when
    nothing is cancelled, to the relative distance of the pair (≤ CANCEL_TOL) when it is."""
    from setpoint.equilibrium import find_operating_point
    from setpoint.linearize import linearize
    from setpoint.transfer import CANCEL_TOL, transfer_functions

    q = p * ratio
    z = p + r * CANCEL_TOL * max(1.0, abs(p))
    lin = linearize(find_operating_point(model_from_text(_near_cancellation(p, q, z))))
    (g,) = transfer_functions(lin)
    near = lambda a, b: abs(a - b) <= 1e-9 * max(1.0, abs(b))
    if abs(r) <= 0.5:
        assert len(g.poles) == 1 and near(g.poles[0], q), g.poles
        assert g.zeros == () and g.num_sym is None and "cancellation" in g.symbolic_note
        assert len(g.cancelled) == 1 and abs(g.cancelled[0] - p) <= 1e-7 * max(1.0, abs(p))
        err = 2 * CANCEL_TOL
    else:
        assert sorted(g.poles, key=lambda v: v.real) == pytest.approx(sorted([p, q]), rel=1e-9)
        assert len(g.zeros) == 1 and near(g.zeros[0], z) and g.cancelled == ()
        assert g.num_sym is not None
        err = 1e-9
    A, B, C, D = (np.asarray(getattr(lin, k), float) for k in "ABCD")
    for w in np.abs(p) * np.array([0.01, 0.3, 1.0, 3.0, 100.0]):
        ss = complex((C @ np.linalg.solve(1j * w * np.eye(2) - A, B) + D)[0, 0])
        assert abs(g(1j * w) - ss) <= err * abs(ss), (w, g(1j * w), ss)
