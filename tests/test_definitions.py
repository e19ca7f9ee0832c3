"""Definitions are substituted, and a definition's derivative goes through the chain rule."""

import pytest

from setpoint import ModelError, model_from_text
from setpoint.analysis import analyze

HEAD = 'name = "msd"\n[parameters]\nm = 2\nk = 8\nc = 1\n[model]\ninputs = ["F"]\n'


def test_derivative_of_a_definition_is_its_time_derivative():
    with_def = model_from_text(HEAD + 'definitions = ["v = x\'"]\n'
                               'equations = ["F = m*v\' + c*v + k*x"]\noutputs = ["y = x"]\n')
    direct = model_from_text(HEAD + 'equations = ["F = m*x\'\' + c*x\' + k*x"]\noutputs = ["y = x"]\n')
    a, b = analyze(with_def), analyze(direct)
    assert [s.name for s in with_def.states] == ["x", "x'"]
    assert (a.linear.A == b.linear.A).all() and (a.linear.B == b.linear.B).all()
    assert a.transfer[0].den == b.transfer[0].den


def test_derivative_of_a_definition_with_an_input_is_refused():
    with pytest.raises(ModelError, match="needs the derivative of F"):
        model_from_text(HEAD + 'definitions = ["w = x\' + F"]\n'
                        'equations = ["m*w\' = -k*x"]\noutputs = ["y = x"]\n')
