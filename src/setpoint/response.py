"""Step-response figures: the one definition every figure in setpoint comes from.

The definition is written down in docs/step-figures.md; in short, for a step of
amplitude a with output deviation δy(t) on t0 … T, input deviation δu(t) and
final value y_f (the caller's steady state when it knows one, the linear loop's
DC gain, else the last sample):

- steady-state error e = |a − y_f| / |a| (relative to the step);
- overshoot max(0, max sgn(y_f)(δy − y_f)) / |y_f|, undershoot
  max(0, max −sgn(y_f) δy) / |y_f|, peak time: where |δy| is largest;
- settling time: the last exit from the band |δy − y_f| ≤ band·|y_f|;
- rise time: from 10 % to 90 % of y_f;
- settled: the output is inside the band before the last fifth of the run
  and the input stays within band·max|δu| of its final value over that fifth.

Two definitions of the crossing times: ``"setpoint"`` interpolates crossings
linearly between samples and, given a way to evaluate the response between
samples (the integrator's dense output, the exact linear solution), refines
peaks and the settling crossing there; ``"matlab"`` is MATLAB's ``stepinfo``
(python-control's ``step_info``) on the samples: the first sample at or past a
level, the first sample after the last one outside the band.

A figure that cannot be defined (a zero step, a zero final value, a response
still outside the band at the end) is None, with the reason in ``undefined``;
never a NaN that compares as a pass.  ``step_figures_batch`` is the vectorized
twin for many runs on one grid (NaN where the scalar has None), tested equal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

SETPOINT = "setpoint"
MATLAB = "matlab"
DEFINITIONS = (SETPOINT, MATLAB)
TAIL = 0.2          # the last fifth of the run: where "settled" is judged
RISE = (0.1, 0.9)   # rise-time levels, fractions of y_f
REFINE_POINTS = 33  # evaluations per refined sample interval

NO_STEP = "the step amplitude is 0"
NO_FINAL = "the final value is 0, and the figure is relative to it"
NOT_IN_BAND = "the output is outside the settling band at the end of the run"
NO_RISE = "the output never reaches 90 % of its final value"
NO_INPUT = "no input samples were given"
NOT_FINITE = "the response has NaN or Inf samples (a failed run?)"

_FLOATS = ("final_value", "settling_time", "overshoot", "undershoot", "steady_state_error",
           "rise_time", "peak_time", "peak_control")


class _Figures:
    """What both figure records share: the reasons, and the JSON view."""

    _KEYS: tuple[str, ...] = ()

    def why(self, figure: str) -> str | None:
        """Why ``figure`` is undefined (None when it is defined)."""
        return dict(self.undefined).get(figure)

    def as_dict(self) -> dict:
        """The JSON view (docs/reference/json-output.md's keys): undefined figures are None."""
        d = {k: getattr(self, k) for k in self._KEYS}
        d.update(settling_band=self.band, settled=self.settled, definition=self.definition)
        return d


@dataclass(frozen=True)
class StepFigures(_Figures):
    """The figures of one step response; None where undefined (``undefined`` says why)."""

    _KEYS = _FLOATS

    definition: str
    amplitude: float
    band: float
    final_value: float | None
    settling_time: float | None
    overshoot: float | None
    undershoot: float | None
    steady_state_error: float | None
    rise_time: float | None
    peak_time: float | None
    peak_control: float | None
    settled: bool
    undefined: tuple[tuple[str, str], ...] = ()


def check_definition(definition: str) -> None:
    if definition not in DEFINITIONS:
        from .errors import ModelError
        raise ModelError(f"unknown step-figure definition {definition!r}",
                         hint="setpoint (interpolated, refined) or matlab (stepinfo)")


def _crossing(t, v, i, level) -> float:
    """Time between samples i and i+1 where v crosses level (linear)."""
    v0, v1 = v[i], v[i + 1]
    if v1 == v0:
        return float(t[i + 1])
    s = (level - v0) / (v1 - v0)
    return float(t[i] + min(max(s, 0.0), 1.0) * (t[i + 1] - t[i]))


def _last_exit(t, dev, tol, definition):
    """(settling time from t[0] or None, index of the last sample outside or -1): the
    last exit of dev from [0, tol], interpolated (setpoint) or the next sample (matlab)."""
    outside = np.flatnonzero(dev >= tol if definition == MATLAB else dev > tol)
    if outside.size == 0:
        return 0.0, -1
    i = int(outside[-1])           # last sample outside the band; i + 1 is inside
    if i + 1 >= t.size:
        return None, i
    if definition == MATLAB:
        return float(t[i + 1] - t[0]), i
    return _crossing(t, dev, i, tol) - float(t[0]), i


def _settling(t, y, yf, band, definition):
    """_last_exit of the output from the band around y_f ≠ 0 (python-control's
    |y/y_f − 1| for the MATLAB definition)."""
    if definition == MATLAB:
        return _last_exit(t, np.abs(y / yf - 1), band, definition)
    return _last_exit(t, np.abs(y - yf), band * abs(yf), definition)


def _rise(t, y, yf, definition) -> float | None:
    sg = math.copysign(1.0, yf)
    times = []
    for level in RISE:
        if definition == MATLAB:
            hit = np.flatnonzero(sg * (y - level * yf) >= 0)
            if not hit.size:
                return None
            times.append(float(t[hit[0]]))
            continue
        v = sg * y / abs(yf)
        hit = np.flatnonzero(v >= level)
        if not hit.size:
            return None
        k = int(hit[0])
        times.append(float(t[0]) if k == 0 else _crossing(t, v, k - 1, level))
    return times[1] - times[0]


def input_settled(t, u, uf: float, band: float) -> bool:
    """The input stays within band·max|δu| of its final value over the last fifth."""
    scale = float(np.max(np.abs(u)))
    tail = t >= t[0] + (1 - TAIL) * (t[-1] - t[0])
    return bool(np.max(np.abs(u[tail] - uf)) <= band * scale)


def _from_samples(t, y, u, amplitude, band, yf, uf, definition) -> StepFigures:
    why: dict[str, str] = {}
    sse = None
    if amplitude != 0:
        sse = abs(amplitude - yf) / abs(amplitude)
    else:
        why["steady_state_error"] = NO_STEP
    peak_u = None
    if u is None:
        why["peak_control"] = NO_INPUT
    else:
        peak_u = float(np.max(np.abs(u)))
    peak_time = float(t[int(np.argmax(np.abs(y)))] - t[0])
    over = under = ts = rise = None
    settled = False
    if yf == 0:
        for k in ("overshoot", "undershoot", "settling_time", "rise_time"):
            why[k] = NO_FINAL
    else:
        sg = math.copysign(1.0, yf)
        over = max(0.0, float(np.max(sg * (y - yf)))) / abs(yf)
        under = max(0.0, float(np.max(-sg * y))) / abs(yf)
        ts, _ = _settling(t, y, yf, band, definition)
        if ts is None:
            why["settling_time"] = NOT_IN_BAND
        rise = _rise(t, y, yf, definition)
        if rise is None:
            why["rise_time"] = NO_RISE
        settled = ts is not None and ts <= (1 - TAIL) * (t[-1] - t[0])
        if settled and u is not None:
            settled = input_settled(t, u, uf, band)
    return StepFigures(definition, float(amplitude), float(band), float(yf), ts, over, under,
                       sse, rise, peak_time, peak_u, bool(settled), tuple(why.items()))


def _undefined(definition, amplitude, band, reason) -> StepFigures:
    return StepFigures(definition, float(amplitude), float(band), None, None, None, None,
                       None, None, None, None, False,
                       tuple((k, reason) for k in _FLOATS))


def _samples(t, y, u, definition):
    """The samples as float arrays (checked for shape), and whether all are finite."""
    check_definition(definition)
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    u = None if u is None else np.asarray(u, dtype=float)
    if t.size < 2 or t.shape != y.shape or (u is not None and u.shape != t.shape):
        raise ValueError("step figures need matching t, δy (and δu) with at least two samples")
    finite = bool(np.all(np.isfinite(t)) and np.all(np.isfinite(y))
                  and (u is None or np.all(np.isfinite(u))))
    return t, y, u, finite


def step_figures(t, y, u=None, *, amplitude: float, band: float = 0.02,
                 final: float | None = None, final_input: float | None = None,
                 definition: str = SETPOINT,
                 evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
                 ) -> StepFigures:
    """The figures of one step response from its samples (t increasing; y = δy,
    u = δu, both deviations from the operating point).

    ``final``/``final_input``: the steady state when the caller knows it (the
    linear loop's DC gains); else the last samples.  ``evaluate(times)`` returns
    (δy, δu) at any times inside the run: with the setpoint definition the
    peaks and the settling crossing are then refined between samples.
    """
    t, y, u, finite = _samples(t, y, u, definition)
    if not finite:
        return _undefined(definition, amplitude, band, NOT_FINITE)
    yf = float(y[-1]) if final is None else float(final)
    uf = (float(u[-1]) if final_input is None else float(final_input)) if u is not None else 0.0
    if not math.isfinite(yf):
        return _undefined(definition, amplitude, band, NOT_FINITE)
    if evaluate is not None and definition == SETPOINT:
        crossing = _settling(t, y, yf, band, SETPOINT)[1] if yf != 0 else -1
        t, y, u = _refined(t, y, u, yf, crossing, evaluate)
    return _from_samples(t, y, u, amplitude, band, yf, uf, definition)


def _windows(t, y, u, yf, crossing: int) -> list[int]:
    """Sample indices whose neighbouring intervals hold a peak or the settling crossing."""
    idx = [int(np.argmax(np.abs(y)))]
    if u is not None:
        idx.append(int(np.argmax(np.abs(u))))
    if yf != 0:
        sg = math.copysign(1.0, yf)
        idx += [int(np.argmax(sg * (y - yf))), int(np.argmax(-sg * y))]
    if crossing >= 0:
        idx.append(crossing)
    return sorted(set(idx))


def _refined(t, y, u, yf, crossing, evaluate):
    """The samples with REFINE_POINTS more in each interval next to a peak or the
    settling crossing (sample index ``crossing``), evaluated by ``evaluate``."""
    extra = []
    for i in _windows(t, y, u, yf, crossing):
        lo, hi = max(i - 1, 0), min(i + 1, t.size - 1)
        for a, b in ((lo, i), (i, hi)):
            if b > a:
                extra.append(np.linspace(t[a], t[b], REFINE_POINTS + 2)[1:-1])
    if not extra:
        return t, y, u
    te = np.setdiff1d(np.unique(np.concatenate(extra)), t)
    if te.size == 0:
        return t, y, u
    ye, ue = evaluate(te)
    ye, ue = np.asarray(ye, float), np.asarray(ue, float)
    if not (np.all(np.isfinite(ye)) and np.all(np.isfinite(ue))):
        return t, y, u      # the refinement failed: the samples still hold
    order = np.argsort(np.concatenate([t, te]), kind="stable")
    tt = np.concatenate([t, te])[order]
    yy = np.concatenate([y, ye])[order]
    uu = None if u is None else np.concatenate([u, ue])[order]
    return tt, yy, uu


# --- Disturbance steps ------------------------------------------------------
@dataclass(frozen=True)
class DisturbanceFigures(_Figures):
    """A disturbance step (regulation): how far the output is pushed, when it is
    back within band·peak of its final value, what remains (residual / peak)."""

    _KEYS = ("settling_time", "peak", "peak_time", "residual", "final_value", "peak_control")

    definition: str
    amplitude: float
    band: float
    peak: float | None                  # max |δy|: the peak deviation
    peak_time: float | None
    settling_time: float | None         # the recovery time
    residual: float | None              # |y_f| / peak
    final_value: float | None
    peak_control: float | None
    settled: bool
    undefined: tuple[tuple[str, str], ...] = ()


def disturbance_figures(t, y, u=None, *, amplitude: float, band: float = 0.02,
                        final: float | None = None, final_input: float | None = None,
                        definition: str = SETPOINT, evaluate=None) -> DisturbanceFigures:
    """The figures of a disturbance step; the band is relative to the peak |δy|."""
    t, y, u, finite = _samples(t, y, u, definition)
    if not finite:
        return DisturbanceFigures(definition, float(amplitude), float(band), None, None, None,
                                  None, None, None, False,
                                  tuple((k, NOT_FINITE) for k in DisturbanceFigures._KEYS))
    yf = float(y[-1]) if final is None else float(final)
    uf = (float(u[-1]) if final_input is None else float(final_input)) if u is not None else 0.0
    if evaluate is not None and definition == SETPOINT:
        tol = band * float(np.max(np.abs(y)))
        t, y, u = _refined(t, y, u, 0.0, _last_exit(t, np.abs(y - yf), tol, SETPOINT)[1],
                           evaluate)
    peak = float(np.max(np.abs(y)))
    peak_time = float(t[int(np.argmax(np.abs(y)))] - t[0])
    peak_u = None if u is None else float(np.max(np.abs(u)))
    why = {} if u is not None else {"peak_control": NO_INPUT}
    if peak == 0:
        return DisturbanceFigures(definition, float(amplitude), float(band), 0.0, 0.0, 0.0, 0.0,
                                  yf, peak_u, True, tuple(why.items()))
    ts, _ = _last_exit(t, np.abs(y - yf), band * peak, definition)
    if ts is None:
        why["settling_time"] = NOT_IN_BAND
    settled = ts is not None and ts <= (1 - TAIL) * (t[-1] - t[0])
    if settled and u is not None:
        settled = input_settled(t, u, uf, band)
    return DisturbanceFigures(definition, float(amplitude), float(band), peak, peak_time, ts,
                              abs(yf) / peak, yf, peak_u, bool(settled), tuple(why.items()))


# --- Many runs at once ------------------------------------------------------
# A sweep summarises hundreds of runs on one grid: step_figures_batch gives, row by
# row, what step_figures gives on the samples (no refinement): every element goes
# through the same IEEE operations, only the selection is vectorized.
@dataclass(frozen=True)
class StepFiguresBatch:
    """Arrays over runs: NaN where step_figures has None; ``settled`` is boolean."""

    definition: str
    amplitude: float
    band: float
    arrays: dict

    def __len__(self) -> int:
        return int(np.shape(self.arrays["final_value"])[0])

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    def row(self, r: int) -> StepFigures:
        """Run r as the typed record, with the reasons step_figures gives."""
        a = {k: float(self.arrays[k][r]) for k in _FLOATS}
        why = {}
        if self.amplitude == 0:
            why["steady_state_error"] = NO_STEP
        if not self.arrays["has_input"]:
            why["peak_control"] = NO_INPUT
        if a["final_value"] == 0:
            for k in ("overshoot", "undershoot", "settling_time", "rise_time"):
                why[k] = NO_FINAL
        else:
            if math.isnan(a["settling_time"]):
                why["settling_time"] = NOT_IN_BAND
            if math.isnan(a["rise_time"]):
                why["rise_time"] = NO_RISE
        vals = {k: (None if math.isnan(v) else v) for k, v in a.items()}
        return StepFigures(self.definition, float(self.amplitude), float(self.band),
                           vals["final_value"], vals["settling_time"], vals["overshoot"],
                           vals["undershoot"], vals["steady_state_error"], vals["rise_time"],
                           vals["peak_time"], vals["peak_control"],
                           bool(self.arrays["settled"][r]), tuple(why.items()))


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


def _last_exit_batch(t, dev, tol, definition):
    """_last_exit per row: settling time (NaN when the last sample is outside), and
    whether any sample is outside."""
    rows = np.arange(dev.shape[0])
    n = t.size
    outside = dev >= tol[:, None] if definition == MATLAB else dev > tol[:, None]
    last = n - 1 - np.argmax(outside[:, ::-1], axis=1)
    any_out = outside[rows, last]
    i = np.minimum(last, n - 2)
    if definition == MATLAB:
        ts = t[i + 1] - t[0]
    else:
        ts = _crossing_batch(t, dev[rows, i], dev[rows, i + 1], i, tol) - t[0]
    ts = np.where(last == n - 1, math.nan, ts)
    return np.where(any_out, ts, 0.0)


def _first_reach(t, v, rows, level, definition):
    """Per row: when v first reaches level (t[0] if it starts there), and whether it does."""
    reach = v >= level
    k = np.argmax(reach, axis=1)
    has = reach[rows, k]
    if definition == MATLAB:
        return t[k], has
    j = np.maximum(k - 1, 0)
    tc = _crossing_batch(t, v[rows, j], v[rows, j + 1], j, level)
    return np.where(k == 0, t[0], tc), has


def _rise_batch(t, DY, yf, sg, ayf, rows, definition):
    with np.errstate(over="ignore", invalid="ignore", under="ignore", divide="ignore"):
        if definition == MATLAB:
            lo = [sg[:, None] * (DY - lv * yf[:, None]) for lv in RISE]
            (t10, h10), (t90, h90) = (_first_reach(t, v, rows, 0.0, MATLAB) for v in lo)
        else:
            v = sg[:, None] * DY / ayf[:, None]
            (t10, h10), (t90, h90) = (_first_reach(t, v, rows, lv, SETPOINT) for lv in RISE)
    return np.where(h10 & h90, t90 - t10, math.nan)


def step_figures_batch(t, DY, DU=None, *, amplitude: float, band: float = 0.02,
                       final=None, final_input=None, definition: str = SETPOINT
                       ) -> StepFiguresBatch:
    """step_figures for each row of DY (runs × points) on the common grid t."""
    check_definition(definition)
    t = np.asarray(t, dtype=float)
    DY = np.asarray(DY, dtype=float)
    if t.ndim != 1 or t.size < 2 or DY.ndim != 2 or DY.shape[1] != t.size or (
            DU is not None and np.shape(DU) != DY.shape):
        raise ValueError("step_figures_batch needs t (points,) and δy, δu (runs, points) "
                         "with at least two samples")
    runs, n = DY.shape
    DU = None if DU is None else np.asarray(DU, dtype=float)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(DY))
            and (DU is None or np.all(np.isfinite(DU)))):
        raise ValueError("step_figures_batch got NaN or Inf samples (a failed run?)")
    band = float(band)
    yf = DY[:, -1].copy() if final is None else np.broadcast_to(
        np.asarray(final, float), (runs,)).copy()
    rows = np.arange(runs)
    out = {"final_value": yf}
    with np.errstate(over="ignore", invalid="ignore"):
        out["steady_state_error"] = (np.abs(amplitude - yf) / abs(amplitude) if amplitude != 0
                                     else np.full(runs, math.nan))
    out["peak_time"] = t[np.argmax(np.abs(DY), axis=1)] - t[0] if runs else np.empty(0)
    out["peak_control"] = (np.full(runs, math.nan) if DU is None or not runs
                           else np.abs(DU).max(axis=1))
    defined = yf != 0
    sg = np.where(yf < 0, -1.0, 1.0)               # copysign(1, y_f) for y_f ≠ 0
    ayf = np.where(defined, np.abs(yf), 1.0)      # a harmless divisor where y_f = 0
    dmax = DY.max(axis=1) if runs else np.empty(0)
    dmin = DY.min(axis=1) if runs else np.empty(0)
    pos = sg > 0
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        # max_i sg·(δy_i − y_f) = sg·(extreme − y_f) exactly: rounding is monotonic
        # and negation exact, so the maximum commutes with the subtraction.
        over = np.where(pos, dmax - yf, yf - dmin)
        under = np.where(pos, -dmin, dmax)
        out["overshoot"] = np.where(defined, _positive_part(over) / ayf, math.nan)
        out["undershoot"] = np.where(defined, _positive_part(under) / ayf, math.nan)
        if definition == MATLAB:
            dev, tol = np.abs(DY / np.where(defined, yf, 1.0)[:, None] - 1), np.full(runs, band)
        else:
            dev, tol = np.abs(DY - yf[:, None]), band * np.abs(yf)
    ts = _last_exit_batch(t, dev, tol, definition) if runs else np.empty(0)
    del dev
    out["settling_time"] = np.where(defined, ts, math.nan)
    out["rise_time"] = (np.where(defined, _rise_batch(t, DY, yf, sg, ayf, rows, definition),
                                 math.nan) if runs else np.empty(0))
    settled = defined & (out["settling_time"] <= (1 - TAIL) * (t[-1] - t[0]))
    if DU is not None and runs:
        uf = DU[:, -1] if final_input is None else np.broadcast_to(
            np.asarray(final_input, float), (runs,))
        tail = t >= t[0] + (1 - TAIL) * (t[-1] - t[0])
        moved = np.max(np.abs(DU[:, tail] - uf[:, None]), axis=1)
        settled &= moved <= band * np.abs(DU).max(axis=1)
    out["settled"] = settled
    out["has_input"] = DU is not None
    return StepFiguresBatch(definition, float(amplitude), band, out)


def meets(figures: StepFigures, requirements) -> bool:
    """Whether a step response satisfies a Requirements record: settled, settling
    time, overshoot, and for step tracking a steady-state error (relative to the
    step) within the band.  An undefined figure fails the bound it is held to."""
    if requirements is None:
        return True
    ok = figures.settled

    def within(v, bound):
        return v is not None and v <= bound
    if requirements.settling_time is not None:
        ok &= within(figures.settling_time, requirements.settling_time)
    if requirements.overshoot is not None:
        ok &= within(figures.overshoot, requirements.overshoot)
    if requirements.tracking == "step":
        ok &= within(figures.steady_state_error, requirements.settling_band)
    return bool(ok)


def meets_batch(batch: StepFiguresBatch, requirements) -> np.ndarray:
    """meets for each run of a step_figures_batch result (NaN compares False)."""
    shape = np.shape(batch["final_value"])
    if requirements is None:
        return np.ones(shape, dtype=bool)
    ok = np.array(batch["settled"], dtype=bool)
    if requirements.settling_time is not None:
        ok &= batch["settling_time"] <= requirements.settling_time
    if requirements.overshoot is not None:
        ok &= batch["overshoot"] <= requirements.overshoot
    if requirements.tracking == "step":
        ok &= batch["steady_state_error"] <= requirements.settling_band
    return ok


def undefined_figures(amplitude: float, band: float, reason: str,
                      definition: str = SETPOINT) -> StepFigures:
    """Every figure undefined for ``reason`` (an unstable loop, a failed run)."""
    check_definition(definition)
    return _undefined(definition, amplitude, band, reason)
