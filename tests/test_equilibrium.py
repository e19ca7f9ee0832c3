"""Operating points: defaults, several solutions, numeric fallback, free variables."""

import math

import pytest

from setpoint import load_model, model_from_text
from setpoint.equilibrium import find_operating_point

from .conftest import EXAMPLES


def test_input_not_fixed_is_taken_at_rest():
    m = model_from_text('name = "t"\n[parameters]\na = 2\n[model]\ninputs = ["u"]\n'
                        'equations = ["x\' = -a*x + u"]\noutputs = ["y = x"]\n')
    op = find_operating_point(m)
    assert op.values["u"] == 0 and op.values["x"] == 0
    assert op.solved == ("x",)


def test_input_solved_when_rest_is_no_equilibrium():
    m = model_from_text('name = "t"\n[parameters]\nk = 2\n[model]\ninputs = ["u"]\n'
                        'equations = ["x\'\' = -k*sin(x) + u - x\'"]\noutputs = ["y = x"]\n'
                        '[operating_point]\nfixed = { x = 0.5 }\n')
    op = find_operating_point(m)
    assert op.values["u"] == pytest.approx(2 * math.sin(0.5), rel=1e-12)
    assert op.steps[0].title == "Inputs solved for"


def test_guess_picks_among_solutions():
    # two equilibrium currents ±i; the example's guess i = 1 picks the positive one
    op = find_operating_point(load_model(EXAMPLES / "maglev.toml"))
    assert len(op.solutions) == 2
    assert op.values["i"] > 0
    op2 = find_operating_point(load_model(EXAMPLES / "maglev.toml"), guess={"i": -1})
    assert op2.values["i"] == pytest.approx(-op.values["i"])


@pytest.mark.slow
def test_closed_form_beyond_polynomials():
    # x + e^x/10 = 1 has a closed form through Lambert's W
    m = model_from_text('name = "t"\n[model]\ninputs = ["u"]\n'
                        'equations = ["x\' = -x - exp(x)/10 + u"]\noutputs = ["y = x"]\n'
                        '[operating_point]\nfixed = { u = 1 }\nguess = { x = 0.5 }\n')
    op = find_operating_point(m)
    x = op.values["x"]
    assert abs(-x - math.exp(x) / 10 + 1) < 1e-10


@pytest.mark.slow
def test_numeric_search_when_no_closed_form():
    # cos x = x (the Dottie number) has none: Newton from the guess
    m = model_from_text('name = "t"\n[model]\ninputs = ["u"]\n'
                        'equations = ["x\' = cos(x) - x + u"]\noutputs = ["y = x"]\n'
                        '[operating_point]\nfixed = { u = 0 }\nguess = { x = 0.5 }\n')
    op = find_operating_point(m)
    assert op.values["x"] == pytest.approx(0.7390851332151607, rel=1e-12)
    assert op.method == "numeric"
    assert "numerically" in op.steps[-2].text or any("numeric" in s.text for s in op.steps)


def test_free_coordinate_and_parameter_override():
    op = find_operating_point(load_model(EXAMPLES / "rov.toml"), fixed={"B": 1600})
    assert op.free == ("z",)
    # F̄_L = −2B − 2W sin²α − (√2 W d cos α + k_θ)/b (exam 1a) with B = 1600
    fl = -2 * 1600 - 2 * 200 * math.sin(math.pi / 6) ** 2 - (
        math.sqrt(2) * 200 * math.cos(math.pi / 6) + 30) / 2
    assert op.values["F_L"] == pytest.approx(fl, rel=1e-12)
