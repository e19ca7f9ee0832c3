"""Continuous → discrete time: ``c2d`` (Tustin with prewarping, ZOH, matched) and
the Padé approximant of a delay.

SciPy's ``cont2discrete`` does ZOH and the bilinear transform; prewarping is the
bilinear transform at a stretched sample time and pole–zero matching is written
here (the comments say how).  python-control's ``sample_system`` and ``pade`` are
the referees in tests/test_design_sampled.py.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import LinearSystemError
from .state_space import StateSpace
from .timebase import TimeBase
from .transfer_function import TransferFunction

METHODS = ("tustin", "zoh", "matched")


def c2d(sys: StateSpace | TransferFunction, dt: float, method: str = "tustin", *,
        prewarp: float | None = None):
    """The discrete equivalent every ``dt`` of a continuous system (same type back).

    tustin: s = (ω/tan(ω·dt/2))·(z − 1)/(z + 1), exact in gain and phase at ω =
    ``prewarp`` (without it, ω → 0: s = (2/dt)(z − 1)/(z + 1)).  That substitution is
    the bilinear transform at the sample time 2·tan(ω·dt/2)/ω, so SciPy's bilinear
    does it.  zoh: SciPy's.  matched: a SISO system's poles and zeros mapped by
    z = e^{s·dt} (``matched_zeros_poles``)."""
    from scipy.signal import cont2discrete
    if method not in METHODS:
        raise LinearSystemError(f"unknown discretization {method!r}",
                                hint="one of: " + ", ".join(METHODS))
    tb = TimeBase(dt)
    if sys.timebase.is_discrete:
        raise LinearSystemError(f"c2d of a {sys.timebase} system", hint="it is discrete already")
    if isinstance(sys, TransferFunction):
        return c2d(sys.to_state_space(), dt, method, prewarp=prewarp).transfer_function(
            sys.output, sys.input) if method != "matched" else matched(sys, dt)
    if method == "matched":
        if sys.D.shape != (1, 1):
            raise LinearSystemError("the matched discretization maps a SISO system's poles "
                                    "and zeros", hint="use tustin or zoh for this one")
        tf = matched(sys.transfer_function(sys.outputs[0], sys.inputs[0]), dt)
        return tf.to_state_space().renamed(inputs=sys.inputs, outputs=sys.outputs)
    if sys.n == 0:
        return replace(sys, timebase=tb)
    if method == "tustin":
        w = prewarp_frequency(prewarp, dt)
        t_eff = 2.0 * math.tan(w * dt / 2.0) / w if w else dt
        A, B, C, D, _ = cont2discrete((sys.A, sys.B, sys.C, sys.D), t_eff, method="bilinear")
    else:
        A, B, C, D, _ = cont2discrete((sys.A, sys.B, sys.C, sys.D), dt, method="zoh")
    return StateSpace(A, B, C, D, sys.inputs, sys.outputs, sys.states, tb,
                      sys.input_delay, sys.output_delay)


def prewarp_frequency(w: float | None, dt: float) -> float | None:
    """The frequency Tustin is prewarped at: ``w`` when it is finite and below the
    Nyquist frequency (tan(ω·dt/2) must stay finite), else None (plain Tustin)."""
    if w is None or not math.isfinite(w) or not 0 < w * dt < 0.95 * math.pi:
        return None
    return float(w)


def matched(G: TransferFunction, dt: float) -> TransferFunction:
    """Pole–zero matching: each pole and zero s goes to z = e^{s·dt}, each zero at
    infinity to z = −1 (Franklin, Powell & Workman, Digital Control, §6.3.3), and the
    gain is matched at low frequency with poles at s = 0 (z = 1) counted as
    s ↔ (z − 1)/dt, so an integrator keeps its gain (python-control matches the DC
    gain, which an integrator does not have)."""
    zs, ps = np.asarray(G.zeros, complex), np.asarray(G.poles, complex)
    zz = list(np.exp(zs * dt)) + [-1.0] * (len(ps) - len(zs))
    pz = list(np.exp(ps * dt))
    t = int(np.sum(np.abs(ps) < 1e-12))
    gc = _low_gain(G.num, G.den, t, 0.0)                            # lim G(s)·s^t
    nd, dd = np.real(np.poly(zz)) if zz else np.array([1.0]), np.real(np.poly(pz))
    gd = _low_gain(nd, dd, t, 1.0) / dt ** t                        # lim G(z)·((z−1)/dt)^t
    return TransferFunction(tuple(nd * gc / gd), tuple(dd), TimeBase(dt), G.input, G.output)


def _low_gain(num, den, t: int, root: float) -> float:
    """lim num/den · (x − root)^t at x = root: the gain past the t poles there."""
    d = np.asarray(den, float)
    for _ in range(t):
        d, _rem = np.polydiv(d, [1.0, -root])
    value = np.polyval(d, root)
    if value == 0:
        raise LinearSystemError("the matched discretization: a zero cancels the low-"
                                "frequency gain", hint="use tustin or zoh")
    return float(np.polyval(num, root) / value)


def pade(T: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """num, den (descending powers of s, monic den) of the [n/n] Padé approximant of
    e^{−sT}: c_k = (2n − k)!·n! / ((2n)!·k!·(n − k)!), num Σ c_k (−sT)^k, den Σ c_k (sT)^k
    (the classical formula)."""
    if not (T >= 0 and math.isfinite(T)) or n < 1:
        raise LinearSystemError(f"a Padé approximant needs T ≥ 0 and order ≥ 1, got {T}, {n}")
    c = [math.factorial(2 * n - k) * math.factorial(n)
         / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k))
         for k in range(n + 1)]
    try:
        num = np.array([c[k] * (-T) ** k for k in range(n + 1)])[::-1]
        den = np.array([c[k] * T ** k for k in range(n + 1)])[::-1]
    except OverflowError:
        num = den = None
    if T > 0 and (den is None or not np.all(den / den[0])):
        # T^n past a double, or 1/T^n below one: the monic coefficients would be inf or 0
        raise LinearSystemError(f"a dead time of {T:g} is too long for a Padé approximant "
                                f"of order {n} (its poles would be near {1 / T:.3g})",
                                hint="check the delay's value and unit (the model's time "
                                     "unit): a dead time past the loop's every time scale "
                                     "leaves nothing to control")
    lead = den[np.flatnonzero(den)[0]]
    return np.trim_zeros(num, "f") / lead, np.trim_zeros(den, "f") / lead
