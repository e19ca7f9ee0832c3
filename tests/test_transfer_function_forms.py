"""The report's forms of G(s) (report/analysis_sections): the zero–pole–gain form is
G(s) and reads as one writes it — no unit gain before a factor ("1 s", "1 \\frac{1}{s}"),
−s/(s + 1) for K0 = −1, a pure gain without "/1", s + 0.115 − 0.170884j without
parentheses around the complex root — and the numeric and collected forms write 1/(…)
without a "1" in front."""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp

import setpoint
from setpoint.render import latex as rl
from setpoint.render import mathml as rm
from setpoint.report.analysis_sections import _collected, numeric_tf, zpk_expression

S = sp.Symbol("s")


@pytest.mark.parametrize("plant", ["examples/rov.toml", "tests/plants/critical.toml",
                                   "tests/plants/pure_gain.toml", "tests/plants/oscillator.toml",
                                   # 25 s: lagrange3's symbolic G(s)
                                   pytest.param("tests/plants/lagrange3.toml", marks=pytest.mark.slow)])
def test_the_zpk_form_is_g_and_reads_as_written(plant):
    a = setpoint.analyze(setpoint.load_model(plant))
    for g in a.transfer:
        if not any(g.num):
            continue
        e = zpk_expression(g)
        for w in (0.05, 0.7, 3.3):
            exact = np.polyval(g.num, 1j * w) / np.polyval(g.den, 1j * w)
            got = complex(sp.N(e.subs(S, 1j * w).doit()))
            assert got == pytest.approx(exact, rel=1e-4), (plant, g.output, g.input, w)
        tex = rl.expr_to_latex(e)
        what = (plant, g.output, g.input, tex)
        assert not re.search(r"(?<![\d.])1 (s\b|\\frac)", tex), what
        assert r"\left(-1\right)" not in tex and r"\left(s + \left(" not in tex, what
        assert r"\left(s - \left(" not in tex and "}{1}" not in tex, what
        rm.expr_to_mathml(e)                      # prints in MathML too
        if not g.poles and not g.zeros:
            assert tex == rl.expr_to_latex(sp.Float(g.gain, 6))


@pytest.mark.parametrize("plant", ["tests/plants/integrators.toml", "tests/plants/msd.toml",
                                   "tests/plants/double_integrator.toml"])
def test_numeric_and_collected_forms_write_no_unit_numerator_in_front(plant):
    a = setpoint.analyze(setpoint.load_model(plant))
    for g in a.transfer:
        col = _collected(g)
        for e in (numeric_tf(g.num, g.den),) + ((col.rhs,) if col is not None else ()):
            tex = rl.expr_to_latex(e)
            assert not re.search(r"(?<![\d.])1 \\frac", tex), (plant, tex)
            assert not tex.startswith("1 "), (plant, tex)
