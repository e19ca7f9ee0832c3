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
