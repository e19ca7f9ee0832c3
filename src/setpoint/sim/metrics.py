"""Step-response figures, exactly as defined in json-output.md ("Step-response figures").

For a step of amplitude a with output deviation δy(t) and final value y_f
(the last sample):
- settling time: smallest t_s with |δy(t) − y_f| ≤ band·|y_f| for all t ≥ t_s;
- overshoot: max(0, max sgn(y_f)(δy − y_f)) / |y_f|;
- undershoot: max(0, max −sgn(y_f) δy) / |y_f|;
- steady-state error: |a − y_f| / |a|;
- rise time: from 10 % to 90 % of y_f.
Crossing times are interpolated linearly between samples, so the figures do
not depend on the grid spacing to first order.
"""

from __future__ import annotations

import math

import numpy as np


def _crossing(t, v, i, level) -> float:
    """Time between samples i and i+1 where v crosses level (linear)."""
    v0, v1 = v[i], v[i + 1]
    if v1 == v0:
        return float(t[i + 1])
    s = (level - v0) / (v1 - v0)
    return float(t[i] + min(max(s, 0.0), 1.0) * (t[i + 1] - t[i]))


def step_metrics(t, dy, amplitude: float, band: float = 0.02) -> dict:
    """Figures of one step response; NaN where a figure is undefined (y_f = 0, a = 0)."""
    t = np.asarray(t, dtype=float)
    dy = np.asarray(dy, dtype=float)
    if t.size < 2 or t.shape != dy.shape:
        raise ValueError("step_metrics needs matching t and δy with at least two samples")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(dy))):
        raise ValueError("step_metrics got NaN or Inf samples (a failed run?)")
    yf = float(dy[-1])
    out = {"final_value": yf, "settling_time": math.nan, "overshoot": math.nan,
           "undershoot": math.nan, "steady_state_error": math.nan, "rise_time": math.nan,
           "settling_band": float(band), "settled": False}
    if amplitude != 0:
        out["steady_state_error"] = abs(amplitude - yf) / abs(amplitude)
    if yf == 0 or not math.isfinite(yf):
        return out
    sg = math.copysign(1.0, yf)
    out["overshoot"] = max(0.0, float(np.max(sg * (dy - yf)))) / abs(yf)
    out["undershoot"] = max(0.0, float(np.max(-sg * dy))) / abs(yf)

    dev = np.abs(dy - yf)
    tol = band * abs(yf)
    outside = np.flatnonzero(dev > tol)
    if outside.size == 0:
        ts = float(t[0])
    else:
        i = int(outside[-1])          # last sample outside the band; i + 1 is inside
        ts = _crossing(t, dev, i, tol) if i + 1 < t.size else float(t[-1])
    out["settling_time"] = ts - float(t[0])
    # The last sample defines y_f, so the band always "holds" at the end: call the
    # response settled only if it stayed in the band over the last fifth of the run.
    out["settled"] = bool(ts <= t[0] + 0.8 * (t[-1] - t[0]))

    v = sg * dy / abs(yf)
    lo, hi = np.flatnonzero(v >= 0.1), np.flatnonzero(v >= 0.9)
    if lo.size and hi.size:
        t10 = float(t[0]) if lo[0] == 0 else _crossing(t, v, int(lo[0]) - 1, 0.1)
        t90 = float(t[0]) if hi[0] == 0 else _crossing(t, v, int(hi[0]) - 1, 0.9)
        out["rise_time"] = t90 - t10
    return out


def meets(figures: dict, requirements) -> bool:
    """Whether step figures satisfy a Requirements record (settling time, overshoot,
    zero error for step tracking)."""
    if requirements is None:
        return True
    ok = bool(figures.get("settled"))
    if requirements.settling_time is not None:
        ok &= figures["settling_time"] <= requirements.settling_time
    if requirements.overshoot is not None:
        ok &= figures["overshoot"] <= requirements.overshoot
    if requirements.tracking == "step":
        ok &= figures["steady_state_error"] <= requirements.settling_band
    return bool(ok)


# --- Many runs at once ------------------------------------------------------
# The Monte Carlo sweep summarises hundreds of runs on one time grid; the
# functions below give, row by row, exactly what step_metrics and meets give
# (bitwise: every element goes through the same IEEE operations in the same
# order; only the selection logic is vectorized).

def _crossing_batch(t, v0, v1, i, level):
    """_crossing for many rows: v0 = v[r, i[r]], v1 = v[r, i[r] + 1]."""
    ti, ti1 = t[i], t[i + 1]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        s = (level - v0) / (v1 - v0)
    # min(max(s, 0.0), 1.0) as Python evaluates it (keeps s when it ties or is NaN).
    s = np.where(0.0 > s, 0.0, s)
    s = np.where(1.0 < s, 1.0, s)
    with np.errstate(over="ignore", invalid="ignore"):
        x = ti + s * (ti1 - ti)
    return np.where(v1 == v0, ti1, x)


def _positive_part(x):
    """max(0.0, x) as Python evaluates it: +0.0 unless x > 0 (also for x = -0.0)."""
    return np.where(x > 0.0, x, 0.0)


def step_metrics_batch(t, DY, amplitude: float, band: float = 0.02) -> dict[str, np.ndarray]:
    """step_metrics for each row of DY (runs × points) on the common grid t.

    Every value is an array over runs equal to step_metrics(t, DY[r], amplitude,
    band)[key]; "settled" is a bool array, the rest float.
    """
    t = np.asarray(t, dtype=float)
    DY = np.asarray(DY, dtype=float)
    if t.ndim != 1 or t.size < 2 or DY.ndim != 2 or DY.shape[1] != t.size:
        raise ValueError("step_metrics_batch needs t (points,) and δy (runs, points) "
                         "with at least two samples")
    runs, n = DY.shape
    # Row extremes serve three purposes: NaN/Inf detection (NaN propagates through
    # max, ±Inf shows up as an extreme), overshoot and undershoot.
    dmax = DY.max(axis=1) if runs else np.empty(0)
    dmin = DY.min(axis=1) if runs else np.empty(0)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(dmax)) and np.all(np.isfinite(dmin))):
        raise ValueError("step_metrics_batch got NaN or Inf samples (a failed run?)")
    band = float(band)
    yf = DY[:, -1].copy()
    nan = np.full(runs, math.nan)
    out = {"final_value": yf, "settling_band": np.full(runs, band)}
    if amplitude != 0:
        with np.errstate(over="ignore", invalid="ignore"):
            out["steady_state_error"] = np.abs(amplitude - yf) / abs(amplitude)
    else:
        out["steady_state_error"] = nan.copy()

    defined = yf != 0
    sg = np.where(yf < 0, -1.0, 1.0)               # copysign(1, y_f) for y_f ≠ 0
    ayf = np.where(defined, np.abs(yf), 1.0)      # a harmless divisor where y_f = 0
    pos = sg > 0
    with np.errstate(over="ignore", invalid="ignore"):
        # max_i sg·(δy_i − y_f) = sg·(extreme − y_f) exactly: rounding is monotonic
        # and negation exact, so the maximum commutes with the subtraction.
        over = np.where(pos, dmax - yf, yf - dmin)
        under = np.where(pos, -dmin, dmax)
        out["overshoot"] = np.where(defined, _positive_part(over) / ayf, math.nan)
        out["undershoot"] = np.where(defined, _positive_part(under) / ayf, math.nan)

    rows = np.arange(runs)
    col = yf[:, None]
    with np.errstate(over="ignore", invalid="ignore"):
        dev = DY - col
        np.abs(dev, out=dev)
        tol = band * np.abs(yf)
    outside = dev > tol[:, None]
    # Last sample outside the band: first True of the reversed row.
    last = n - 1 - np.argmax(outside[:, ::-1], axis=1)
    any_out = outside[rows, last]
    i = np.minimum(last, n - 2)
    ts = _crossing_batch(t, dev[rows, i], dev[rows, i + 1], i, tol)
    ts = np.where(last == n - 1, t[-1], ts)
    ts = np.where(any_out, ts, t[0])
    del outside
    out["settling_time"] = np.where(defined, ts - t[0], math.nan)
    out["settled"] = defined & (ts <= t[0] + 0.8 * (t[-1] - t[0]))

    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        # sg·δy/|y_f| = sg·(δy/|y_f|) exactly (division is sign-symmetric).
        v = np.divide(DY, ayf[:, None], out=dev)   # reuse the buffer: 8 MB for 1000×1000
        v *= sg[:, None]
    t10, has10 = _first_reach(t, v, rows, 0.1)
    t90, has90 = _first_reach(t, v, rows, 0.9)
    out["rise_time"] = np.where(defined & has10 & has90, t90 - t10, math.nan)
    return {k: out[k] for k in ("final_value", "settling_time", "overshoot", "undershoot",
                                "steady_state_error", "rise_time", "settling_band", "settled")}


def _first_reach(t, v, rows, level):
    """Per row: the interpolated time v first reaches level (t[0] if it starts
    there), and whether it ever does."""
    reach = v >= level
    k = np.argmax(reach, axis=1)
    has = reach[rows, k]
    j = np.maximum(k - 1, 0)
    tc = _crossing_batch(t, v[rows, j], v[rows, j + 1], j, level)
    return np.where(k == 0, t[0], tc), has


def meets_batch(figures_batch: dict, requirements) -> np.ndarray:
    """meets for each run of a step_metrics_batch result (bool array over runs)."""
    shape = np.shape(figures_batch["final_value"])
    if requirements is None:
        return np.ones(shape, dtype=bool)
    ok = np.zeros(shape, dtype=bool) | np.asarray(figures_batch.get("settled", False), dtype=bool)
    # NaN compares False, as in the scalar code.
    if requirements.settling_time is not None:
        ok &= np.asarray(figures_batch["settling_time"]) <= requirements.settling_time
    if requirements.overshoot is not None:
        ok &= np.asarray(figures_batch["overshoot"]) <= requirements.overshoot
    if requirements.tracking == "step":
        ok &= np.asarray(figures_batch["steady_state_error"]) <= requirements.settling_band
    return ok
