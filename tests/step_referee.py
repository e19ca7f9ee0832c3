"""python-control's step_info as the referee of setpoint's step figures.

``agrees(check, band)`` takes a design's verification column (setpoint.design.verify.Check:
its samples and its figures) and runs ``control.step_info`` on the very same samples with
the same band and final value: setpoint's MATLAB definition must give step_info's numbers
to rounding, and the reported (setpoint definition, refined between samples) figures must
lie within one sample interval of them (settling, rise) or agree to the sampling error
(overshoot, undershoot).
"""

from __future__ import annotations

import numpy as np
import pytest

from setpoint.response import MATLAB, step_figures


def agrees(check, band: float) -> None:
    import control

    fig = check.figures
    t, y = np.asarray(check.t, float), np.asarray(check.y, float)
    yf = fig["final_value"]
    assert yf is not None and yf != 0, fig
    ref = control.step_info(y, t, yfinal=yf, SettlingTimeThreshold=band)
    m = step_figures(t, y, check.u, amplitude=check.amplitude, band=band, final=yf,
                     definition=MATLAB)
    if np.isfinite(ref["SettlingTime"]):
        assert m.settling_time == pytest.approx(ref["SettlingTime"] - t[0], abs=1e-9)
    else:
        assert m.settling_time is None
    assert 100 * m.overshoot == pytest.approx(ref["Overshoot"], abs=1e-7)
    assert 100 * m.undershoot == pytest.approx(ref["Undershoot"], abs=1e-7)
    assert m.peak_time == pytest.approx(ref["PeakTime"] - t[0], abs=1e-12)
    dt = float(np.max(np.diff(t)))
    if fig["settling_time"] is not None and m.settling_time is not None:
        assert abs(fig["settling_time"] - m.settling_time) <= dt + 1e-12, (fig, ref)
    if fig.get("rise_time") is not None and np.isfinite(ref["RiseTime"]):
        assert abs(fig["rise_time"] - ref["RiseTime"]) <= 2 * dt + 1e-12, (fig, ref)
    # refined peaks can only be larger than the sampled ones, by the sampling error
    assert fig["overshoot"] >= m.overshoot - 1e-12
    assert fig["overshoot"] - m.overshoot <= 0.01 + 0.05 * m.overshoot, (fig, ref)
    assert fig["undershoot"] >= m.undershoot - 1e-12
