"""Stability margins by one rule over every crossover.

The loop L is broken somewhere in a negative-feedback loop (the closed loop is
1/(1 + L)).  A dense grid over the loop's pole magnitudes finds every sign change,
each refined by bisection: the gain margin is the phase crossover (Im L = 0,
Re L < 0, ω = 0 included) nearest abs(L) = 1 on a log scale, the phase margin the gain
crossover with the smallest wrapped margin, the delay margin the smallest delay that
brings any gain crossover onto −180°.  python-control agrees to 1e-6
(tests/test_margins.py) but costs ~4 s to import, which the CLI cannot afford.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import LinearSystemError, SolverError
from .roots import cleaned_roots
from .state_space import StateSpace
from .transfer_function import TransferFunction


@dataclass(frozen=True)
class Margins:
    gain_margin: float          # factor (inf when the phase never crosses −180°)
    gain_margin_db: float
    phase_crossover: float      # rad/s (nan when none)
    phase_margin: float         # degrees
    crossover: float            # gain crossover, rad/s (nan when none)
    sensitivity_peak: float     # max |1/(1+L)|
    sensitivity_peak_at: float
    delay_margin: float         # s
    highest_crossover: float = float("nan")   # the last |L| = 1, rad/s: the loop's bandwidth

    def to_json(self) -> dict:
        def f(v):
            return None if not np.isfinite(v) else float(v)
        return {"gain_margin": f(self.gain_margin), "gain_margin_db": f(self.gain_margin_db),
                "phase_crossover_rad_s": f(self.phase_crossover),
                "phase_margin_deg": f(self.phase_margin), "crossover_rad_s": f(self.crossover),
                "sensitivity_peak": f(self.sensitivity_peak),
                "sensitivity_peak_rad_s": f(self.sensitivity_peak_at),
                "delay_margin_s": f(self.delay_margin),
                "highest_crossover_rad_s": f(self.highest_crossover)}


def frequency_grid(poles, points: int = 3000, nyquist: float | None = None) -> np.ndarray:
    """Log-spaced ω from 1/1000 of the smallest nonzero pole magnitude to 1000 times the
    largest (up to the Nyquist frequency π/dt when given)."""
    mags = [abs(r) for r in poles if abs(r) > 1e-9]
    lo = min(mags + [1.0]) / 1000.0
    hi = max(mags + [1.0]) * 1000.0
    if nyquist is not None:
        hi = min(hi, nyquist)
        lo = min(lo, hi / 1e6)
    return np.logspace(np.log10(lo), np.log10(hi), points)


def _refine(fun, a, b, iters=60):
    fa = fun(a)
    for _ in range(iters):
        m = np.sqrt(a * b)
        fm = fun(m)
        if np.sign(fm) == np.sign(fa):
            a, fa = m, fm
        else:
            b = m
    return np.sqrt(a * b)


def gain_crossovers(Lat, w, L) -> tuple[list[float], list[float]]:
    """Every abs(L(jω)) = 1 (refined from the grid's sign changes of log abs(L)), with the
    phase margin there, 180° + ∠L wrapped into [−180°, 180°)."""
    wcs, pms = [], []
    for i in np.flatnonzero(np.diff(np.sign(np.log(np.abs(L)))) != 0):
        wc = _refine(lambda x: np.log(abs(Lat(x))), w[i], w[i + 1])
        pm = 180.0 + np.degrees(np.angle(Lat(wc)))
        wcs.append(float(wc))
        pms.append(float((pm + 180.0) % 360.0 - 180.0))
    return wcs, pms


def phase_crossovers(Lat, w, L, dc_finite: bool = True) -> tuple[list[float], list[float]]:
    """Every crossing of the negative real axis, Im L = 0 with Re L < 0, with the gain
    margin 1/abs(L) there; ω = 0 included when L(0) is finite, real and negative (a loop
    with a negative DC gain starts on the axis: the grid's sign changes miss it)."""
    wps, gms = [], []
    try:
        L0 = Lat(0.0) if dc_finite else complex("nan")
    except np.linalg.LinAlgError:       # a pole at the origin after all: L(0) is infinite
        L0 = complex("nan")
    if np.isfinite(L0) and L0.real < 0 and abs(L0.imag) <= 1e-9 * abs(L0):
        wps.append(0.0)
        gms.append(float(1.0 / abs(L0)))
    im = L.imag
    for i in np.flatnonzero(np.diff(np.sign(im)) != 0):
        if L[i].real >= 0 and L[i + 1].real >= 0:
            continue
        wp = _refine(lambda x: Lat(x).imag, w[i], w[i + 1])
        Lp = Lat(wp)
        if Lp.real < 0:
            wps.append(float(wp))
            gms.append(float(1.0 / abs(Lp)))
    return wps, gms


def delay_margin(wcs, pms) -> float:
    """The smallest delay that brings some gain crossover onto −180°: a delay τ lags
    the phase by ωτ, so crossover i needs τ_i = (PM_i mod 360°)/ω_i; a crossover with
    a negative wrapped phase margin on a stable loop needs 360° + PM_i, not 0."""
    taus = [np.radians(p % 360.0) / x for p, x in zip(pms, wcs) if x > 0]
    return float(min(taus)) if taus else float("inf")


def _loop_response(loop):
    """ω ↦ L(jω) for a SISO StateSpace or TransferFunction."""
    if isinstance(loop, TransferFunction):
        return loop.frequency_response
    if isinstance(loop, StateSpace):
        if loop.D.shape != (1, 1):
            raise LinearSystemError(f"margins of a {loop.D.shape[0]}×{loop.D.shape[1]} loop",
                                    hint="break the loop at one signal: a SISO L(s)")
        return lambda w: loop.frequency_response(w)[:, 0, 0]
    raise LinearSystemError(f"margins of a {type(loop).__name__}: give an lti.StateSpace "
                            "or lti.TransferFunction")


def _no_pole_at_origin(poles, discrete: bool) -> bool:
    """Whether L(0) is finite: no pole at s = 0 (z = 1)."""
    poles = np.asarray(poles, complex) - (1.0 if discrete else 0.0)
    scale = max(1.0, float(np.max(np.abs(poles)))) if poles.size else 1.0
    return not np.any(np.abs(poles) < 1e-9 * scale)


def _dc_finite(loop, poles, discrete: bool) -> bool:
    """Whether L(0) (L(z = 1)) can be evaluated.  The eigenvalues of a loop built by
    ``series`` come from one block-triangular matrix, where an integrator's exact zero
    may come back as ~1e-7 (antenna_azimuth: L(0) then raised "Singular matrix"); the
    smallest singular value of A (I − A) sees the exact zero column."""
    if not _no_pole_at_origin(poles, discrete):
        return False
    if isinstance(loop, StateSpace) and loop.n:
        M = np.eye(loop.n) - loop.A if discrete else loop.A
        sv = np.linalg.svd(M, compute_uv=False)
        return bool(sv[-1] > 1e-12 * max(float(sv[0]), 1.0))
    return True


def margins(loop: StateSpace | TransferFunction) -> Margins:
    """Gain, phase and delay margins and the sensitivity peak of the loop L (the
    closed loop is 1/(1 + L)), over every crossover."""
    response = _loop_response(loop)
    tb = loop.timebase
    # cleaned as every result reports them: a double integrator (a type-1 plant under a
    # PI) comes back from eigvals as ±1e-8, which is neither a pole at 0 nor a pole
    poles = np.asarray(cleaned_roots(loop.poles), complex)
    grid_poles = np.log(poles[poles != 0]) / tb.dt if tb.is_discrete else poles
    w = frequency_grid(grid_poles, nyquist=np.pi / tb.dt if tb.is_discrete else None)
    L = response(w)
    if not np.all(np.isfinite(L)):
        raise SolverError("loop frequency response is not finite (a pole on the imaginary axis "
                          "at a grid frequency)")

    def Lat(x):
        return complex(response(np.array([x]))[0])

    wcs, pms = gain_crossovers(Lat, w, L)
    if pms:
        k = int(np.argmin(np.abs(pms)))
        pm, wc = pms[k], wcs[k]
        dm = delay_margin(wcs, pms)
    else:
        pm, wc, dm = np.inf, np.nan, np.inf
    wps, gms = phase_crossovers(Lat, w, L, _dc_finite(loop, poles, tb.is_discrete))
    if gms:
        k = int(np.argmin(np.abs(np.log(gms))))
        gm, wp = gms[k], wps[k]
    else:
        gm, wp = np.inf, np.nan
    S = 1.0 / np.abs(1.0 + L)
    i = int(np.argmax(S))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    wf = np.logspace(np.log10(lo), np.log10(hi), 200)
    Sf = 1.0 / np.abs(1.0 + response(wf))
    j = int(np.argmax(Sf))
    return Margins(float(gm), float(20 * np.log10(gm)) if np.isfinite(gm) else np.inf,
                   float(wp), float(pm), float(wc), float(Sf[j]), float(wf[j]), float(dm),
                   float(max(wcs)) if wcs else float("nan"))
