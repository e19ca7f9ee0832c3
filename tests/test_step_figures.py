"""setpoint.response: the one step-figure definition (docs/step-figures.md).

step_figures_batch / meets_batch are row by row the same as step_figures / meets
(bitwise: the same IEEE operations per element), for both definitions, with and
without input samples and a known final value; the figures agree with the closed
form of a second-order step (Ogata) and with python-control's step_info.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.optimize import brentq

from setpoint.response import (DEFINITIONS, MATLAB, NO_FINAL, NOT_IN_BAND, SETPOINT, meets,
                               meets_batch, step_figures, step_figures_batch)
from setpoint.specs import Requirements

KEYS = ("final_value", "settling_time", "overshoot", "undershoot", "steady_state_error",
        "rise_time", "peak_time", "peak_control", "settled")

finite = {"allow_nan": False, "allow_infinity": False}
nonzero = st.floats(-50, 50, **finite).filter(lambda x: abs(x) > 1e-6)


@st.composite
def grids(draw):
    npts = draw(st.integers(2, 40))
    t0 = draw(st.floats(-10, 10, **finite))
    if draw(st.booleans()):
        return np.linspace(t0, t0 + draw(st.floats(0.1, 50, **finite)), npts)
    steps = draw(hnp.arrays(float, npts - 1, elements=st.floats(1e-3, 2.0, **finite)))
    return t0 + np.concatenate([[0.0], np.cumsum(steps)])


@st.composite
def row(draw, t):
    """One response on grid t, of a kind the scalar code has a branch for."""
    n, tau = t.size, t - t[0]
    kind = draw(st.sampled_from(["step", "constant", "zero_final", "in_band", "starts_high",
                                 "levels", "arbitrary"]))
    if kind == "step":          # damped step-like response, either sign, maybe rough
        g = draw(st.floats(-5, 5, **finite))
        a, w = draw(st.floats(0.05, 3, **finite)), draw(st.floats(0, 4, **finite))
        c = draw(st.floats(-1, 2, **finite))
        y = g * (1 - np.exp(-a * tau) * (np.cos(w * tau) + c * np.sin(w * tau)))
        if draw(st.booleans()):
            y = y + draw(hnp.arrays(float, n, elements=st.floats(-0.05, 0.05, **finite)))
        return y
    if kind == "constant":
        return np.full(n, draw(st.sampled_from([0.0, -0.0, 1.0, -3.0]) | st.floats(-10, 10, **finite)))
    if kind == "zero_final":    # y_f = 0: every figure but the error is NaN
        y = draw(hnp.arrays(float, n, elements=st.floats(-5, 5, **finite)))
        y[-1] = draw(st.sampled_from([0.0, -0.0]))
        return y
    if kind == "in_band":       # never leaves the band (up to rounding at its edge)
        yf = draw(nonzero)
        u = draw(hnp.arrays(float, n, elements=st.floats(-1, 1, **finite)))
        u[-1] = 0.0
        return yf * (1 + u * draw(st.sampled_from([0.0, 0.01, 0.02, 0.05])))
    if kind == "starts_high":   # first sample already at or above 90 % (and 10 %)
        yf = draw(nonzero)
        k, a = draw(st.floats(-0.1, 2, **finite)), draw(st.floats(0.05, 3, **finite))
        return yf * (1 + k * np.exp(-a * tau))
    if kind == "levels":        # exact hits of 10 %, 90 %, band edges; flat stretches (v1 == v0)
        yf = draw(nonzero)
        fr = draw(hnp.arrays(float, n, elements=st.sampled_from(
            [0.0, 0.05, 0.1, 0.5, 0.9, 0.95, 0.98, 1.0, 1.02, 1.05, 1.5, -0.3])))
        fr[-1] = 1.0
        return yf * fr
    return draw(hnp.arrays(float, n, elements=st.floats(-1e3, 1e3, **finite)))


@st.composite
def batches(draw):
    t = draw(grids())
    runs = draw(st.integers(1, 6))
    DY = np.stack([draw(row(t)) for _ in range(runs)])
    amplitude = draw(st.sampled_from([0.0, 1.0, -1.0, -2.5, 3]) | st.floats(-10, 10, **finite))
    # A negative band is nonsense, but step_figures accepts it (every sample is then
    # outside): the batch must follow that branch too.
    band = draw(st.sampled_from([0.02, 0.05, 0.0, -0.02]) | st.floats(0, 0.5, **finite))
    DU = None
    if draw(st.booleans()):     # input samples: "settled" also asks the input to rest
        DU = np.stack([draw(row(t)) for _ in range(runs)])
    final = None
    if draw(st.booleans()):     # a known steady state (the linear loop's DC gain)
        final = draw(st.sampled_from([0.0, 1.0, -2.0]) | nonzero)
    return t, DY, DU, amplitude, band, final, draw(st.sampled_from(DEFINITIONS))


requirements = st.none() | st.builds(
    Requirements,
    settling_time=st.none() | st.floats(0, 60, **finite),
    settling_band=st.sampled_from([0.02, 0.05]) | st.floats(0, 0.5, **finite),
    overshoot=st.none() | st.floats(0, 1, **finite),
    tracking=st.sampled_from(["step", "none"]))


def same(a, b) -> bool:
    """Bitwise for floats (None = NaN, +0 ≠ −0), exact for bools."""
    if isinstance(a, (bool, np.bool_)) or isinstance(b, (bool, np.bool_)):
        return type(a) in (bool, np.bool_) and type(b) in (bool, np.bool_) and bool(a) == bool(b)
    a, b = (math.nan if a is None else float(a)), (math.nan if b is None else float(b))
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b and math.copysign(1, a) == math.copysign(1, b)


@settings(max_examples=300, deadline=None)
@given(batches(), requirements)
@pytest.mark.slow
def test_batch_equals_scalar_row_by_row(case, req):
    t, DY, DU, amplitude, band, final, definition = case
    with np.errstate(all="ignore"):
        B = step_figures_batch(t, DY, DU, amplitude=amplitude, band=band, final=final,
                               definition=definition)
    assert B["settled"].dtype == bool
    ok = meets_batch(B, req)
    assert ok.dtype == bool and ok.shape == (DY.shape[0],)
    for r in range(DY.shape[0]):
        with np.errstate(all="ignore"):     # the scalar code's own 1/|y_f| for tiny y_f
            S = step_figures(t, DY[r], None if DU is None else DU[r], amplitude=amplitude,
                             band=band, final=final, definition=definition)
        for k in KEYS:
            assert B[k].shape == (DY.shape[0],)
            assert same(getattr(S, k), B[k][r]), (k, r, getattr(S, k), B[k][r])
        assert B.row(r) == S
        assert bool(ok[r]) == meets(S, req)


def _second_order(zeta, wn, t):
    """Unit step response of wn²/(s² + 2ζwn s + wn²), 0 < ζ < 1
    (Ogata, Modern Control Engineering, 5th ed., eq. 5-10)."""
    wd = wn * math.sqrt(1 - zeta ** 2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * t))


def test_second_order_step_matches_the_analytic_figures():
    # Three damping ratios with the same damped frequency wd = 1 rad/s, so the
    # peak t_p = π/wd (Ogata eq. 5-20) is one common grid point t[400].
    zetas = np.array([0.3, 0.5, 0.7])
    wn = 1 / np.sqrt(1 - zetas ** 2)
    dt = math.pi / 400
    t = dt * np.arange(int(130 / dt))    # e^{-ζ wn t_end} < 1e-17: y_f = 1 to rounding
    amplitude = -2.0                    # negative step: every figure is sign-symmetric
    DY = amplitude * np.stack([_second_order(z, w, t) for z, w in zip(zetas, wn)])
    B = step_figures_batch(t, DY, amplitude=amplitude, band=0.02)

    for r, (z, w) in enumerate(zip(zetas, wn)):
        def y(s, z=z, w=w):
            return float(_second_order(z, w, np.array([s]))[0])
        mp = math.exp(-math.pi * z / math.sqrt(1 - z ** 2))   # Ogata eq. 5-21
        assert B["overshoot"][r] == pytest.approx(mp, rel=1e-12)
        assert B["undershoot"][r] == 0.0          # starts at 0 and never goes below it
        assert B["final_value"][r] == pytest.approx(amplitude, rel=1e-15)
        assert B["steady_state_error"][r] == pytest.approx(0.0, abs=1e-15)
        # Rise time: y rises monotonically on [0, t_p]; the exact 10 % and 90 %
        # crossings of the formula, against the linear interpolation on the grid
        # (error ~ dt²·|y''|/(8|y'|) < 1e-5 here).
        t10 = brentq(lambda s, y=y: y(s) - 0.1, 0, math.pi, xtol=1e-14)
        t90 = brentq(lambda s, y=y: y(s) - 0.9, 0, math.pi, xtol=1e-14)
        assert B["rise_time"][r] == pytest.approx(t90 - t10, abs=1e-4)
        # Settling time: the extrema of y − 1 sit at t_k = kπ/wd with |y − 1| = mp^k
        # (Ogata §5-3); the last one outside the 2 % band is k = ⌊ln 0.02 / ln mp⌋,
        # and |y − 1| falls through 0.02 once between t_k and t_{k+1}.
        k = math.floor(math.log(0.02) / math.log(mp))
        ts = brentq(lambda s, y=y: abs(y(s) - 1) - 0.02, k * math.pi, (k + 1) * math.pi, xtol=1e-14)
        assert B["settling_time"][r] == pytest.approx(ts, abs=1e-4)
        assert B["settled"][r]
    # ζ = 0.5 settles on the second extremum (mp² = 0.027 > 0.02), ζ = 0.7 on the first.
    assert B["settling_time"][1] > 2 * math.pi > B["settling_time"][2]

    req = Requirements(settling_time=float(B["settling_time"][1]) + 0.1, overshoot=0.2)
    # ζ = 0.3 overshoots 37 %; ζ = 0.5 (16 %) and 0.7 (4.6 %) meet both bounds.
    assert meets_batch(B, req).tolist() == [False, True, True]
    assert meets_batch(B, None).tolist() == [True, True, True]


def test_undefined_figures_and_bad_input():
    t = np.linspace(0, 1, 5)
    B = step_figures_batch(t, np.array([[1.0, 2, 3, 1, 0], [0, 0.5, 1, 1, 1]]), amplitude=0.0)
    for k in ("settling_time", "overshoot", "undershoot", "rise_time"):
        assert math.isnan(B[k][0]) and not math.isnan(B[k][1])
        assert B.row(0).why(k) == NO_FINAL and getattr(B.row(0), k) is None
    assert np.isnan(B["steady_state_error"]).all()          # amplitude 0
    assert B["settled"].tolist() == [False, True]
    assert step_figures_batch(t, np.empty((0, 5)), amplitude=1.0)["settled"].shape == (0,)
    with pytest.raises(ValueError):
        step_figures_batch(t, np.ones((2, 4)), amplitude=1.0)           # grid and rows differ
    with pytest.raises(ValueError):
        step_figures_batch(t, np.ones(5), amplitude=1.0)                # one run needs a (1, n) array
    with pytest.raises(ValueError):
        step_figures_batch(t[:1], np.ones((2, 1)), amplitude=1.0)       # fewer than two samples
    for bad in (math.nan, math.inf, -math.inf):
        DY = np.ones((3, 5))
        DY[1, 2] = bad
        with pytest.raises(ValueError):
            step_figures_batch(t, DY, amplitude=1.0)
        tb = t.copy()
        tb[3] = bad
        with pytest.raises(ValueError):
            step_figures_batch(tb, np.ones((3, 5)), amplitude=1.0)


def _stepinfo(t, y, band, final=None):
    import control as ct
    return ct.step_info(y, t, yfinal=final, SettlingTimeThreshold=band)


@pytest.mark.parametrize("zeta", [0.2, 0.6, 1.3])
@pytest.mark.parametrize("points", [101, 2001])
def test_matlab_definition_is_python_controls_step_info(zeta, points):
    """The MATLAB option reproduces step_info (python-control's stepinfo) on the
    same samples to rounding; the setpoint definition lies within one sample of it."""
    import control as ct
    t = np.linspace(0, 30, points)
    _, y = ct.step_response(ct.tf([-0.5, 1.0], [1.0, 2 * zeta, 1.0]), t)   # an RHP zero
    ref = _stepinfo(t, y, 0.05)
    m = step_figures(t, y, amplitude=1.0, band=0.05, definition=MATLAB)
    s = step_figures(t, y, amplitude=1.0, band=0.05, definition=SETPOINT)
    assert m.settling_time == pytest.approx(ref["SettlingTime"], abs=1e-12)
    assert m.rise_time == pytest.approx(ref["RiseTime"], abs=1e-12)
    assert 100 * m.overshoot == pytest.approx(ref["Overshoot"], abs=1e-9)
    assert 100 * m.undershoot == pytest.approx(ref["Undershoot"], abs=1e-9)
    assert m.peak_time == pytest.approx(ref["PeakTime"], abs=1e-12)
    assert m.final_value == pytest.approx(ref["SteadyStateValue"], abs=0)
    dt = t[1] - t[0]
    assert abs(s.settling_time - ref["SettlingTime"]) <= dt
    assert abs(s.rise_time - ref["RiseTime"]) <= 2 * dt
    assert s.definition == SETPOINT and m.definition == MATLAB
    assert m.as_dict()["definition"] == "matlab"


def test_settled_needs_the_input_at_rest():
    """An output inside its band while the input still drifts (a chemostat washing
    out: the dilution rate creeps on) has not settled."""
    t = np.linspace(0, 50, 1001)
    y = 1 - np.exp(-t)
    still = np.exp(-t)
    drifting = np.exp(-t) + 0.01 * t                 # 0.5 at the end, 0.1 over the tail
    assert step_figures(t, y, still, amplitude=1.0).settled
    f = step_figures(t, y, drifting, amplitude=1.0)
    assert not f.settled and f.settling_time is not None
    assert f.peak_control == pytest.approx(float(np.max(drifting)))
    B = step_figures_batch(t, np.stack([y, y]), np.stack([still, drifting]), amplitude=1.0)
    assert B["settled"].tolist() == [True, False]


def test_a_known_final_value_outside_the_band_leaves_the_settling_time_undefined():
    t = np.linspace(0, 10, 101)
    y = 1 - np.exp(-0.1 * t)                         # 63 % at the end: far from 1
    f = step_figures(t, y, amplitude=1.0, final=1.0)
    assert f.settling_time is None and f.why("settling_time") == NOT_IN_BAND
    assert not f.settled and not meets(f, Requirements(settling_time=100.0))
    assert f.steady_state_error == 0.0
    nan = step_figures(t, np.where(t > 5, math.nan, y), amplitude=1.0)
    assert nan.final_value is None and not nan.settled and nan.why("overshoot")


def test_refinement_finds_the_peak_between_samples():
    """A peak that falls between samples (a fast loop read on a coarse grid) is
    found by evaluating the response around the sampled extremum."""
    wn, z = 268.0, 0.4
    exact = ((lambda s: 1 - np.exp(-z * wn * s) * (np.cos(wn * np.sqrt(1 - z * z) * s)
             + z / np.sqrt(1 - z * z) * np.sin(wn * np.sqrt(1 - z * z) * s))))
    du = (lambda s: 58066.0 * np.exp(-wn * s) * np.sin(wn * s + 0.3) / np.sin(0.3))
    t = np.linspace(0, 25, 2001)                     # 12.5 ms per sample, peak after 2 ms
    coarse = step_figures(t, exact(t), du(t), amplitude=1.0)
    fine = step_figures(t, exact(t), du(t), amplitude=1.0,
                        evaluate=lambda s: (exact(s), du(s)))
    tt = np.linspace(0, 0.05, 200001)
    assert fine.peak_control == pytest.approx(float(np.max(np.abs(du(tt)))), rel=1e-3)
    assert coarse.peak_control < 0.99 * fine.peak_control
    mp = math.exp(-math.pi * z / math.sqrt(1 - z * z))
    assert fine.overshoot == pytest.approx(mp, rel=1e-3)
    assert abs(fine.overshoot - mp) < abs(coarse.overshoot - mp)
    req = Requirements(settling_time=1.0)
    assert meets(fine, req)
