"""Numeric refinement: search a controller family's free numbers against the
time-domain requirements on the linear closed loop (all poles, hidden ones
included), within the user's limits on bandwidth and control effort.

The score starts from the worst ratio of a figure to its bound (settling time
/ T_s, overshoot / M_p, peak |δu| / max_control, ω_c / max_bandwidth, the
sensitivity peak / 2 for robustness): below 1 every requirement holds.  Each
ratio is clamped from below at TARGET: a settling time met with a margin of
2 is as good as one met 40 times over, so the search stops buying speed once
the requirements hold with margin, and the soft terms decide among such
designs: the sensitivity peak (robustness) and the control effort, peak |δu|
for the step against a natural scale of the plant (|ū| plus the static effort
r/|G(0)|), even when the user set no max_control.  A worst ratio above 1 is
charged FAIL times its excess, so a design that misses a requirement always
loses to one that meets them all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..controller import Controller
from ..lti import StateSpace
from ..response import StepFigures, disturbance_figures, step_figures
from . import closed_loop as cloop
from .specs import Specifications

POLE_SPEED = 50.0
MS_BOUND = 2.0           # sensitivity peak bound (6 dB): the robustness requirement we add
UNSTABLE = 1000.0        # above any stable design's score (≤ ~550)
TARGET = 0.6             # requirement ratios below this earn nothing more
FAIL = 10.0              # slope of the score beyond a ratio of 1 (a missed requirement)
W_ROBUST = 0.1           # weight of the sensitivity peak / MS_BOUND below the target
W_EFFORT = 0.05          # weight of ln(peak |δu| / effort scale) when above the scale
EFFORT_CAP = math.log(1e6)
MISS = 1.0               # jump at a worst ratio of 1: above W_ROBUST + W_EFFORT·EFFORT_CAP
# The settling time is scored on a band this much narrower than the required one.  The
# settling time jumps where an overshoot (or a slow tail) touches the band's edge, and the
# search, rewarded by the jump, parks the design right on it: 1.99 % of overshoot for a 2 %
# band settles in 14 s where 2.01 % takes 22 s, so the first deviation from the linear
# model (a 1 % step on the nonlinear plant) breaks the settling time.  Scored on 80 % of
# the band, the design keeps that margin.
ROBUST_BAND = 0.8


def objective(ratios: dict, ms: float, effort: float) -> tuple[float, dict]:
    """The refinement's and the designer's choice's one objective (see the module text).
    ``ratios``: figure / bound per requirement; ``ms``: sensitivity peak; ``effort``:
    peak |δu| / the effort scale (nan when unknown).  Returns (value, soft terms)."""
    vals = [max(v, TARGET) if math.isfinite(v) else 50.0 for v in ratios.values()]
    worst = max(vals) if vals else TARGET
    # Soft terms are capped (robustness beyond MS_BOUND is the requirement's job, effort
    # beyond 10⁶ times the scale is hopeless anyway) so that together they stay below
    # the jump that a missed requirement costs: meeting the requirements always wins.
    soft = {"robustness": W_ROBUST * min(ms / MS_BOUND if math.isfinite(ms) else 1.0, 1.0)}
    if math.isfinite(effort) and effort > 0:
        soft["effort"] = W_EFFORT * min(max(0.0, math.log(effort)), EFFORT_CAP)
    value = worst + 0.01 * float(np.mean(vals or [TARGET]))
    if worst > 1.0:
        value += MISS + FAIL * (worst - 1.0)
    return value + sum(soft.values()), soft


@dataclass(frozen=True)
class Score:
    value: float
    ratios: dict
    figures: StepFigures | None
    stable: bool
    abscissa: float
    worst: float = math.inf      # the worst requirement ratio (unclamped)
    soft: dict | None = None     # robustness and effort terms of the objective


class Evaluator:
    def __init__(self, plant: StateSpace, sp_: Specifications, build: Callable, *,
                 amplitude: float = 1.0, disturbance: int | None = None,
                 speed: float | None = None, effort_scale: float | None = None,
                 reject: int | None = None, approximant: float = 0.0):
        """``approximant``: closed-loop poles at least this fast are a dead time's Padé
        approximant's in ``plant`` (design.sampling.pade_speed; 0: none)."""
        self.plant, self.sp, self.build = plant, sp_, build
        self.approximant = approximant
        self.amplitude = amplitude
        self.disturbance = disturbance
        # A declared disturbance the verification steps while tracking: its recovery
        # time is held to the settling time too, so the search must see it.
        self.reject = reject if disturbance is None and len(plant.inputs) > 1 else None
        ts = sp_.settling_time
        self.horizon = 5.0 * ts if ts else None
        self.w = None
        self.calls = 0
        # Closed-loop poles beyond POLE_SPEED·ω_c are not a design (noise, sampling,
        # unmodelled dynamics): bounded like a requirement.
        self.max_pole = POLE_SPEED * speed if speed else None
        # Peak |δu| is measured against this; without one (ū = 0 and an integrating
        # plant) the first design scored, i.e. the first cut, sets the scale.
        self.effort_scale = (effort_scale if effort_scale and math.isfinite(effort_scale)
                             and effort_scale > 0 else None)

    def score(self, x) -> Score:
        self.calls += 1
        try:
            K = self.build(x)
            cl = cloop.close(self.plant, K)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            return Score(UNSTABLE * 10, {}, None, False, math.inf)
        a = cl.spectral_abscissa()
        if not math.isfinite(a):
            return Score(UNSTABLE * 10, {}, None, False, math.inf)
        if a >= -1e-7:
            return Score(UNSTABLE + 10 * math.tanh(a + 1e-7), {}, None, False, a)
        return self.figures_score(cl, K, a)

    def figures_score(self, cl, K, a) -> Score:
        sp_ = self.sp
        horizon = self.horizon or 10.0 / max(-a, 1e-3)
        horizon = min(horizon, 400.0 / max(-a, 1e-6))
        dfn = sp_.step_definition
        if self.disturbance is None:
            yf, uf = cloop.final_values(cl)
            t, y, u = cloop.step(cl, self.amplitude, horizon, 700)
            f = step_figures(t, y, u, amplitude=self.amplitude, band=sp_.band,
                             final=yf * self.amplitude, final_input=uf * self.amplitude,
                             definition=dfn)
            settling = (lambda band: step_figures(t, y, u, amplitude=self.amplitude, band=band,
                                                  final=f.final_value, definition=dfn))
        else:
            w = cl.inputs[1 + self.disturbance]
            yf, uf = cloop.final_values(cl, w)
            t, y, u = cloop.step(cl, self.amplitude, horizon, 700, w)
            f = disturbance_figures(t, y, u, amplitude=self.amplitude, band=sp_.band,
                                    final=yf * self.amplitude, final_input=uf * self.amplitude,
                                    definition=dfn)
            settling = (lambda band: disturbance_figures(t, y, u, amplitude=self.amplitude,
                                                         band=band, final=f.final_value,
                                                         definition=dfn))
        r = {}
        if sp_.settling_time:
            fr = settling(ROBUST_BAND * sp_.band)
            r["settling_time"] = max(_time(f.settling_time), _time(fr.settling_time)) / sp_.settling_time
        peak = f.peak_control
        if self.reject is not None and sp_.settling_time:
            # relative figures: the linear loop's recovery does not depend on the size
            w = cl.inputs[1 + self.reject]
            t, y, u = cloop.step(cl, 1.0, horizon, 700, w)
            fd = disturbance_figures(t, y, u, amplitude=1.0, band=sp_.band,
                                     final=cloop.final_values(cl, w)[0], definition=dfn)
            r["disturbance_settling"] = _time(fd.settling_time) / sp_.settling_time
        if sp_.overshoot is not None and self.disturbance is None:
            r["overshoot"] = _time(f.overshoot) / max(sp_.overshoot, 0.005)
        if sp_.tracking and self.disturbance is None:
            r["steady_state_error"] = _time(f.steady_state_error) / 0.01
        if sp_.limits.max_control:
            r["control"] = f.peak_control / sp_.limits.max_control
        m = self._ms_wc(K)
        r["sensitivity_peak"] = m[0] / MS_BOUND
        if sp_.limits.max_bandwidth and math.isfinite(m[1]):
            r["bandwidth"] = m[1] / sp_.limits.max_bandwidth
        if self.max_pole:
            mags = np.abs(cl.poles)
            if self.approximant:      # a dead time's Padé poles are no design
                mags = mags[mags < self.approximant]
            r["pole_speed"] = float(np.max(mags, initial=0.0)) / self.max_pole
        if self.effort_scale is None and math.isfinite(peak) and peak > 0:
            self.effort_scale = peak
        effort = peak / self.effort_scale if self.effort_scale else math.nan
        value, soft = objective(r, m[0], effort)
        worst = max((v if math.isfinite(v) else 50.0 for v in r.values()), default=0.0)
        return Score(value, r, f, True, a, worst, soft)

    def _ms_wc(self, K: Controller):
        if self.w is None:
            self.w = cloop.frequency_grid(self.plant, None, 250)
        L = cloop.loop_response(self.plant, K, self.w)
        ms = float(np.max(1.0 / np.abs(1.0 + L)))
        m = np.log(np.abs(L) + 1e-300)
        idx = np.flatnonzero(np.diff(np.sign(m)) != 0)
        wc = math.nan
        if idx.size:   # the last crossing, interpolated in log-log (the grid is coarse)
            i = int(idx[-1])
            f = m[i] / (m[i] - m[i + 1]) if m[i] != m[i + 1] else 0.0
            wc = float(self.w[i] * (self.w[i + 1] / self.w[i]) ** f)
        return ms, wc


def _time(v: float | None) -> float:
    """A figure for the score: an undefined one (it never settles, y_f = 0) counts as infinite."""
    return math.inf if v is None else v


def refine(ev: Evaluator, x0, *, maxiter: int = 250, step: float = 0.4):
    """Nelder–Mead on the log-scale parameters; returns (x, score)."""
    from scipy.optimize import minimize

    x0 = np.asarray(x0, float)
    s0 = ev.score(x0)
    best = [x0, s0]

    def f(x):
        s = ev.score(x)
        if s.value < best[1].value:
            best[0], best[1] = np.array(x), s
        return s.value

    simplex = [x0] + [x0 + step * e for e in np.eye(x0.size)]
    minimize(f, x0, method="Nelder-Mead",
             options={"maxfev": maxiter, "initial_simplex": np.array(simplex),
                      "xatol": 1e-3, "fatol": 1e-4})
    return best[0], best[1]
