"""Regressions found by the second batch of cross-check plants (tests/plants/analysis)."""

from __future__ import annotations

import json

import numpy as np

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
