"""ROV exam items 1a–1f against tests/seed-reference.md (independently checked)."""

import math

import numpy as np
import pytest
import sympy as sp

from setpoint import load_model
from setpoint.analysis import analyze
from setpoint.model import sym

from .conftest import EXAMPLES


@pytest.fixture(scope="module")
def rov():
    return analyze(load_model(EXAMPLES / "rov.toml"))


@pytest.mark.slow
def test_equilibrium_closed_form(rov):
    # tests/seed-reference.md, ROV: F̄ = −50√3 − 15√2/2, F̄_L = −3115 − 50√6, z̄ arbitrary
    params = rov.model.parameter_values
    F = rov.op.exact["F"].subs(params)
    FL = rov.op.exact["F_L"].subs(params)
    assert sp.simplify(F - (-50 * sp.sqrt(3) - 15 * sp.sqrt(2) / 2)) == 0
    assert sp.simplify(FL - (-3115 - 50 * sp.sqrt(6))) == 0
    assert rov.op.value("F") == pytest.approx(-97.2091420962, rel=1e-10)
    assert rov.op.value("F_L") == pytest.approx(-3237.4744871392, rel=1e-10)
    assert rov.op.free == ("z",)
    assert rov.op.method == "symbolic"
    assert len(rov.op.solutions) == 1
    # The symbolic F̄ is a formula in the parameters, as the exam writes it.
    assert {s.name for s in rov.op.exact["F"].free_symbols} == {"W", "d", "alpha", "b", "k_theta"}


def test_matrices(rov):
    # tests/seed-reference.md, ROV: A, B (with +cos θ̄/M, not the exam's −), C, D
    lin = rov.linear
    assert lin.states == ("z", "theta", "z'", "theta'")
    A = [[0, 0, 1, 0], [0, 0, 0, 1], [0, 3.3062117307, -0.1247487373, 0],
         [0, -0.0424264069, 0, -0.23]]
    np.testing.assert_allclose(lin.A, A, atol=1e-9)
    np.testing.assert_allclose(lin.B.ravel(), [0, 0, 0.0007071068, -0.004], atol=1e-10)
    assert lin.B[2, 0] > 0
    np.testing.assert_allclose(lin.C.ravel(), [1, -1.4142135624, 0, 0], atol=1e-9)
    np.testing.assert_allclose(lin.D, [[0]])
    theta_bar = sp.Symbol("theta_bar", real=True)
    assert sp.simplify(lin.B_sym[2, 0] - sp.cos(theta_bar) / sym("M")) == 0
    assert lin.y_bar[0] == pytest.approx(-math.sqrt(2), rel=1e-12)


def test_eigenvalues_and_stability(rov):
    # tests/seed-reference.md, ROV: 0, −0.1247487373, −0.115 ± 0.1708841914j, marginally stable
    ev = rov.free.eigenvalue_list
    expected = [complex(-0.1247487373), complex(-0.115, -0.1708841914),
                complex(-0.115, 0.1708841914), 0j]
    for got, want in zip(ev, expected):
        assert abs(got - want) < 1e-9
    assert ev[-1] == 0  # exactly
    assert rov.free.stability == "marginally stable"
    assert not rov.free.attractive
    kinds = sorted(m.describe() for m in rov.free.modes)
    assert "1" in kinds and any("cos" in k for k in kinds) and any("sin" in k for k in kinds)


def test_transfer_function(rov):
    # tests/seed-reference.md, ROV: G(s) degree 2 over 4 in lowest terms, pole at 0 exact
    g = rov.tf("F", "y")
    np.testing.assert_allclose(g.num, [0.0063639610, 0.0008683200, -0.0131948469], atol=1e-10)
    np.testing.assert_allclose(g.den, [1, 0.3547487373, 0.0711186165, 0.0052926407, 0],
                               rtol=1e-8)
    assert g.den[-1] == 0.0
    assert sp.degree(g.num_sym, sp.Symbol("s")) == 2
    assert sp.degree(g.den_sym, sp.Symbol("s")) == 4
    zeros = sorted(z.real for z in g.zeros)
    assert zeros == pytest.approx([-1.5097570781, 1.3733137560], rel=1e-9)
    assert 0j in g.poles
    assert g.gain == pytest.approx(0.0063639610, rel=1e-8)
    assert g.type == 1
    assert g.bode_gain == pytest.approx(-2.4930554902, rel=1e-9)
    assert not g.minimum_phase
    pair = [f for f in g.factors if f.kind == "complex"][0]
    assert pair.wn == pytest.approx(0.2059767144, rel=1e-9)
    assert pair.zeta == pytest.approx(0.5583155375, rel=1e-9)
    taus = sorted(f.tau for f in g.factors if f.kind == "real")
    assert taus == pytest.approx([-0.7281, 0.6624, 8.0161], abs=1e-4)
    assert g.cancelled == ()


def test_symbolic_eigenvalues_match_exam_formulas(rov):
    # exam 1c: λ2 = −(D + k_z cos θ̄)/M, λ3,4 = −(D + k_r ± √(...))/(2J)
    D, kz, M = sym("D"), sym("k_z"), sym("M")
    theta_bar = sp.Symbol("theta_bar", real=True)
    eigs = rov.free.symbolic_eigenvalues
    assert eigs is not None and len(eigs) == 4
    assert any(sp.simplify(e + (D + kz * sp.cos(theta_bar)) / M) == 0 for e in eigs)
    assert any(e == 0 for e in eigs)


def test_json_document(cli):
    import json

    res = cli("analyze", EXAMPLES / "rov.toml", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["schema"] == "setpoint.analysis/1"
    assert doc["states"] == ["z", "theta", "z'", "theta'"]
    assert doc["free"] == ["z"]
    assert doc["equilibria_found"] == 1
    assert doc["stability"] == "marginally stable"
    assert doc["equilibrium"]["F_L"] == pytest.approx(-3237.4744871392)
    ev = doc["eigenvalues"]
    assert ev == sorted(ev)
    assert ev[-1] == [0.0, 0.0]
    tf = doc["transfer_functions"][0]
    assert tf["den"][0] == 1.0 and tf["den"][-1] == 0.0
    assert tf["type"] == 1
    assert tf["bode_gain"] == pytest.approx(-2.4930554902)
    assert tf["zeros"] == sorted(tf["zeros"])


def test_terminal_output(cli):
    res = cli("analyze", EXAMPLES / "rov.toml")
    assert res.returncode == 0, res.stderr
    out = res.stdout
    for text in ("marginally stable", "non-minimum phase", "z̄ = 0  (free", "−97.2091421",
                 "1.37331 (RHP)", "type 1", "ωn = 0.205977", "ζ = 0.558316"):
        assert text in out, text


def test_latex_output_compiles(cli, tmp_path):
    import os
    import shutil
    import subprocess

    res = cli("analyze", EXAMPLES / "rov.toml", "--latex")
    assert res.returncode == 0, res.stderr
    tex = res.stdout
    assert "\\section*{ROV submarine}" in tex and "\\begin{align*}" in tex
    assert "\\ddot{\\theta}" in tex and "\\bar{F}" in tex
    if shutil.which("pdflatex") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("pdflatex missing in CI")
        pytest.skip("pdflatex not installed")
    doc = tmp_path / "a.tex"
    doc.write_text("\\documentclass{article}\\usepackage{amsmath}\\usepackage[T1]{fontenc}"
                   "\\begin{document}\n" + tex + "\\end{document}\n")
    run = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", doc.name],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout[-2000:]
