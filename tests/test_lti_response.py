"""setpoint.lti.step_response / step_at: exact step samples, refereed by python-control's
step_response (continuous and discrete)."""

import control
import numpy as np
import pytest

from setpoint import lti
from setpoint.errors import LinearSystemError

A = np.array([[0.0, 1.0], [-4.0, -1.2]])
B = np.array([[0.0, 0.0], [1.0, 0.3]])
C = np.array([[1.0, 0.0], [0.5, 0.2]])
D = np.array([[0.0, 0.0], [0.1, 0.0]])


def test_step_response_matches_python_control():
    sys = lti.StateSpace(A, B, C, D, ("u", "w"), ("y", "v"))
    t, Y = lti.step_response(sys, 8.0, 401, input="w", amplitude=2.5)
    ref = control.step_response(control.ss(A, B, C, D), T=t, input=1)
    assert Y.shape == (401, 2)
    assert Y.T == pytest.approx(2.5 * np.squeeze(ref.outputs), abs=1e-10)
    # between the samples, exactly the same response
    Yt = lti.step_at(sys, t[[7, 250]], input="w", amplitude=2.5)
    assert Yt == pytest.approx(Y[[7, 250]], abs=1e-12)


def test_discrete_step_response_is_sampled_at_its_own_steps():
    dt = 0.1
    sys = lti.StateSpace([[0.8]], [[1.0]], [[0.5]], [[0.2]], timebase=lti.TimeBase(dt))
    t, Y = lti.step_response(sys, 2.0)
    assert t == pytest.approx(np.arange(21) * dt)
    ref = control.step_response(control.ss(0.8, 1.0, 0.5, 0.2, dt), T=t)
    assert Y[:, 0] == pytest.approx(np.squeeze(ref.outputs), abs=1e-12)
    # between the samples, the held sample
    assert lti.step_at(sys, [0.05, 0.1, 0.199]) == pytest.approx(Y[[0, 1, 1]])


def test_which_input_must_be_named_when_there_are_several():
    with pytest.raises(LinearSystemError, match="which input"):
        lti.step_response(lti.StateSpace(A, B, C, D), 1.0)
