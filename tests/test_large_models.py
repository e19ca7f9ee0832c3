"""Large models: a chain of masses with cubic springs (benchmarks/chain.py) goes to
the numeric equilibrium at once, gets its exact x̄ = 0 back, and prints a summary."""

import json
import sys
from pathlib import Path

import pytest
import sympy as sp

from setpoint import equilibrium as eq

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from chain import chain_model  # noqa: E402


def _model(tmp_path, masses):
    p = tmp_path / f"chain{masses}.toml"
    p.write_text(chain_model(masses))
    return p


@pytest.mark.parametrize("masses", [2, 5])
def test_chain_equilibrium_is_exactly_zero(tmp_path, cli, masses):
    """At rest with F = 0 every spring is unstretched (by hand: the last mass's
    equation gives x_N = x_{N−1}, then down the chain to x1 = 0): x̄ = 0 exactly,
    found by the numeric search (5 masses: 3⁵ = 243 solutions by Bézout, no closed
    form attempted; 2 masses: SymPy's Gröbner basis divides by zero) and recognized —
    never a denormal like 1.98e−323."""
    res = cli("analyze", _model(tmp_path, masses), "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["equilibrium_method"] == "numeric"
    assert all(doc["equilibrium"][f"x{i}"] == 0.0 for i in range(1, masses + 1))
    text = cli("analyze", _model(tmp_path, masses)).stdout
    assert "x2̄ = 0  (solved)" in text and "exact" in text
    assert "e−3" not in text.split("3. Linearization")[0]


def test_bezout_bound_sends_large_polynomial_systems_to_the_numeric_search():
    """Bézout's bound (product of total degrees) above 64: no symbolic attempt."""
    x, y, z, v = sp.symbols("x y z v")
    assert not eq._beyond_closed_form([x**3 - y, y**3 - z, z**2 - 1], [x, y, z])        # 18
    assert eq._beyond_closed_form([x**3 - y, y**3 - z, z**3 - v, v**3 - x], [x, y, z, v])  # 81
    assert not eq._beyond_closed_form([sp.sin(x) - y, y - 1], [x, y])


def test_exact_recognition_checks_by_substitution():
    x, y, k = sp.symbols("x y k")
    eqs = [k * (x - sp.Rational(1, 2)) + (x - sp.Rational(1, 2))**3, y - 2 * x]
    near = {x: sp.Float(0.5 + 1e-13), y: sp.Float(1.0 - 1e-13)}
    assert eq._recognize_exact(eqs, near, {k: 4.0}) == {x: sp.Rational(1, 2), y: 1}
    # 1/3 + 1e−4 is no rational of small denominator within the search's resolution
    assert eq._recognize_exact([x - sp.Rational(1, 3) - sp.Rational(1, 10000)],
                               {x: sp.Float(1 / 3 + 1e-4)}, {}) is None
    # close to 0, but 0 is not a root (x·(x − 1e−12)... of x − 1e−12): rejected
    assert eq._recognize_exact([x - sp.Float(1e-12)], {x: sp.Float(1e-12)}, {}) is None


def test_large_model_prints_a_summary_per_section(tmp_path, cli):
    """14 masses (28 states): no section longer than 30 lines, the structure of A and
    the eigenvalues that matter; --full prints every matrix and mode."""
    m = _model(tmp_path, 14)
    res = cli("analyze", m)
    assert res.returncode == 0, res.stderr
    sections = res.stdout.split("\n\n")
    assert max(len(s.splitlines()) for s in sections) <= 30
    assert "A: 28×28" in res.stdout and "x1̄ … x14̄ (14) = 0  (solved)" in res.stdout
    assert "second-order form" in res.stdout and "not computed (A couples 28 states" in res.stdout
    full = cli("analyze", m, "--full").stdout
    assert len(full.splitlines()) > 3 * len(res.stdout.splitlines()) and "m28(t)" in full


@pytest.mark.slow
def test_large_transfer_function_against_python_control(tmp_path):
    """10 masses (20 states): poles, zeros and gains from the state space (the roots
    of a degree-20 polynomial's coefficients drift), against python-control's
    zeros and eigenvalues; by hand, the static deflection of the last mass is
    N·F/k (N springs in series carry F): Bode gain 10/4, and K0 = c·A·b = 1/m."""
    import numpy as np
    import pytest
    control = pytest.importorskip("control")
    import setpoint
    from setpoint.analysis import analyze
    a = analyze(setpoint.load_model(_model(tmp_path, 10)))
    (g,) = a.transfer
    lin = a.linear
    ref = control.ss(lin.A, lin.B, lin.C, lin.D)

    def key(z):
        return (round(z.real, 6), round(z.imag, 6))
    zeros = sorted(control.zeros(ref) if hasattr(control, "zeros") else control.zero(ref),
                   key=key)
    assert len(g.zeros) == len(zeros) == 18
    np.testing.assert_allclose(sorted(g.zeros, key=key), zeros, atol=1e-7)
    np.testing.assert_allclose(sorted(g.poles, key=key),
                               sorted(np.linalg.eigvals(lin.A), key=key), atol=1e-9)
    assert g.gain == pytest.approx(1.0) and g.bode_gain == pytest.approx(2.5, rel=1e-9)
    assert g.minimum_phase and not g.cancelled
