"""step_metrics_batch / meets_batch: row by row the same as step_metrics / meets.

The batch version is meant to be bitwise equal to the scalar one (same IEEE
operations per element), so the property test compares exactly, including
NaN where a figure is undefined and the sign of zeros.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.optimize import brentq

from setpoint.sim.metrics import meets, meets_batch, step_metrics, step_metrics_batch
from setpoint.specs import Requirements

KEYS = ("final_value", "settling_time", "overshoot", "undershoot", "steady_state_error",
        "rise_time", "settling_band", "settled")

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
    # A negative band is nonsense, but step_metrics accepts it (every sample is then
    # outside): the batch must follow that branch too.
    band = draw(st.sampled_from([0.02, 0.05, 0.0, -0.02]) | st.floats(0, 0.5, **finite))
    return t, DY, amplitude, band


requirements = st.none() | st.builds(
    Requirements,
    settling_time=st.none() | st.floats(0, 60, **finite),
    settling_band=st.sampled_from([0.02, 0.05]) | st.floats(0, 0.5, **finite),
    overshoot=st.none() | st.floats(0, 1, **finite),
    tracking=st.sampled_from(["step", "none"]))


def same(a, b) -> bool:
    """Bitwise for floats (NaN = NaN, +0 ≠ −0), exact for bools."""
    if isinstance(a, (bool, np.bool_)) or isinstance(b, (bool, np.bool_)):
        return type(a) in (bool, np.bool_) and type(b) in (bool, np.bool_) and bool(a) == bool(b)
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b and math.copysign(1, a) == math.copysign(1, b)


@settings(max_examples=300, deadline=None)
@given(batches(), requirements)
def test_batch_equals_scalar_row_by_row(case, req):
    t, DY, amplitude, band = case
    B = step_metrics_batch(t, DY, amplitude, band)
    assert set(B) == set(KEYS)
    assert B["settled"].dtype == bool
    ok = meets_batch(B, req)
    assert ok.dtype == bool and ok.shape == (DY.shape[0],)
    for r in range(DY.shape[0]):
        with np.errstate(over="ignore"):     # the scalar code's own 1/|y_f| for tiny y_f
            S = step_metrics(t, DY[r], amplitude, band)
        assert set(S) == set(KEYS)
        for k in KEYS:
            assert B[k].shape == (DY.shape[0],)
            assert same(S[k], B[k][r]), (k, r, S[k], B[k][r])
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
    B = step_metrics_batch(t, DY, amplitude, 0.02)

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
    B = step_metrics_batch(t, np.array([[1.0, 2, 3, 1, 0], [0, 0.5, 1, 1, 1]]), 0.0)
    for k in ("settling_time", "overshoot", "undershoot", "rise_time"):
        assert math.isnan(B[k][0]) and not math.isnan(B[k][1])
    assert np.isnan(B["steady_state_error"]).all()          # amplitude 0
    assert B["settled"].tolist() == [False, True]
    assert step_metrics_batch(t, np.empty((0, 5)), 1.0)["settled"].shape == (0,)
    with pytest.raises(ValueError):
        step_metrics_batch(t, np.ones((2, 4)), 1.0)           # grid and rows differ
    with pytest.raises(ValueError):
        step_metrics_batch(t, np.ones(5), 1.0)                # one run needs a (1, n) array
    with pytest.raises(ValueError):
        step_metrics_batch(t[:1], np.ones((2, 1)), 1.0)       # fewer than two samples
    for bad in (math.nan, math.inf, -math.inf):
        DY = np.ones((3, 5))
        DY[1, 2] = bad
        with pytest.raises(ValueError):
            step_metrics_batch(t, DY, 1.0)
        tb = t.copy()
        tb[3] = bad
        with pytest.raises(ValueError):
            step_metrics_batch(tb, np.ones((3, 5)), 1.0)
