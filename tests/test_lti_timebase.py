"""setpoint.lti.TimeBase: continuous or discrete with a validated sample time; systems
on different time bases are not connected."""

import math

import numpy as np
import pytest

from setpoint import lti
from setpoint.errors import LinearSystemError, TimeBaseError


def test_continuous_is_the_default_and_uses_s():
    assert lti.CONTINUOUS == lti.TimeBase()
    assert not lti.CONTINUOUS.is_discrete and lti.CONTINUOUS.variable == "s"
    assert lti.CONTINUOUS.point(2.0) == 2j


def test_a_discrete_time_base_evaluates_on_the_unit_circle():
    tb = lti.TimeBase(0.1)
    assert tb.is_discrete and tb.variable == "z" and tb.dt == 0.1
    assert tb.point(np.pi / 0.1) == pytest.approx(-1.0)


@pytest.mark.parametrize("dt", [0, -1.0, math.inf, math.nan, "fast"])
def test_a_sample_time_must_be_finite_and_positive(dt):
    with pytest.raises(LinearSystemError):
        lti.TimeBase(dt)


def test_python_control_dt_maps_to_a_time_base():
    assert lti.timebase_of(0) == lti.timebase_of(None) == lti.CONTINUOUS
    assert lti.timebase_of(0.5) == lti.TimeBase(0.5)
    with pytest.raises(TimeBaseError):
        lti.timebase_of(True)


def test_systems_on_different_time_bases_are_not_connected():
    G = lti.TransferFunction((1.0,), (1.0, 1.0))
    H = lti.TransferFunction((1.0,), (1.0, -0.5), lti.TimeBase(0.1))
    with pytest.raises(TimeBaseError):
        G * H
    with pytest.raises(TimeBaseError):
        lti.series(G.to_state_space(), H.to_state_space())
    with pytest.raises(TimeBaseError):
        lti.feedback(H.to_state_space(), lti.TransferFunction((1.0,), (1.0,), lti.TimeBase(0.2),
                                                              input="y", output="u")
                     .to_state_space())
