"""setpoint.lti.margins on a transfer function or a state-space loop, refereed by
python-control's stability_margins (the one rule: tests/test_margins.py)."""

import control
import numpy as np
import pytest

from setpoint import lti


@pytest.mark.parametrize("num, den", [
    ([4.0], [1.0, 3.0, 3.0, 1.0]),              # GM 2 at √3 rad/s
    ([10.0, 10.0], [1.0, 2.0, 5.0, 0.0]),        # type 1
    ([2.0], [1.0, 0.6, 1.0]),                    # a resonance
])
def test_margins_agree_with_python_control(num, den):
    L = lti.TransferFunction(tuple(num), tuple(den))
    m = lti.margins(L)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.tf(num, den))
    if np.isfinite(gm):
        assert m.gain_margin == pytest.approx(gm, rel=1e-6)
        assert m.phase_crossover == pytest.approx(wpc, rel=1e-6)
    assert m.phase_margin == pytest.approx(pm, abs=1e-5)
    assert m.crossover == pytest.approx(wgc, rel=1e-6)
    # the state-space form of the same loop: the same margins
    s = lti.margins(L.to_state_space())
    assert (s.gain_margin, s.phase_margin, s.delay_margin) == pytest.approx(
        (m.gain_margin, m.phase_margin, m.delay_margin), rel=1e-9)


def test_discrete_loop_margins_agree_with_python_control():
    dt = 0.1
    Lc = control.c2d(control.tf([4.0], [1.0, 3.0, 3.0, 1.0]), dt)
    L = lti.TransferFunction(tuple(Lc.num[0][0]), tuple(Lc.den[0][0]), lti.TimeBase(dt))
    m = lti.margins(L)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(Lc)
    assert m.gain_margin == pytest.approx(gm, rel=1e-6)
    assert m.phase_crossover == pytest.approx(wpc, rel=1e-6)
    assert m.phase_margin == pytest.approx(pm, abs=1e-5)


def test_a_mimo_system_has_no_loop_margins():
    from setpoint.errors import LinearSystemError
    with pytest.raises(LinearSystemError):
        lti.margins(lti.StateSpace(np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))))
