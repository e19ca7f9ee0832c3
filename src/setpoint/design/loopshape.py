"""C(s) = K_c/s^t · C_0(s) for a stable (or inner-stabilized) plant (exam item 2d).

The family: the sign of K_c from the plant's Bode gain; t integrators;
controller zeros on the plant's slow, well-damped stable poles (and poles on
its slow stable zeros) — never on a right-half-plane, imaginary-axis or
lightly damped root, whose cancellation would leave an unstable or nearly
undamped hidden mode; lead networks for the phase margin; poles at high
frequency so the controller is proper.  ``first_cut`` sets the free numbers
analytically (crossover at the target, lead phase from the margin deficit);
``refine`` then searches them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..steps import Step
from .specs import Specifications
from ..lti import TransferFunction

ZETA_CANCEL = 0.3        # below this damping a root is "lightly damped": never cancelled
NOTCH_ZETA = 0.7         # a notch's poles: the resonance's frequency, this damping
NOTCH_REACH = 10.0       # resonances below NOTCH_REACH·ω_c get a notch in that variant
HF_FACTOR = 10.0         # high-frequency poles at 10·ω_c


@dataclass(frozen=True)
class Shape:
    """The parametric controller: fixed structure, free numbers in ``x`` (log scale)."""

    sign: float
    t: int
    cancel_poles_of_plant: tuple[complex, ...]   # become controller zeros
    cancel_zeros_of_plant: tuple[complex, ...]   # become controller poles
    leads: int
    n_hf: int
    x: tuple[float, ...]   # [log K, (log a_j, log b_j)*leads, log p_hf]
    label: str = ""

    def controller(self, x=None) -> TransferFunction:
        x = np.asarray(self.x if x is None else x, float)
        K = math.exp(x[0])
        zeros = list(self.cancel_poles_of_plant)
        poles = [0j] * self.t + list(self.cancel_zeros_of_plant)
        for j in range(self.leads):
            zeros.append(complex(-math.exp(x[1 + 2 * j])))
            poles.append(complex(-math.exp(x[2 + 2 * j])))
        if self.n_hf:
            poles += [complex(-math.exp(x[-1]))] * self.n_hf
        # Bode-normalized: every factor (1 − s/r) is 1 at s = 0, so K is |Bode gain|.
        k = self.sign * K
        for z in zeros:
            k *= -1.0 / z if z != 0 else 1.0
        for p in poles:
            if p != 0:
                k *= -p
        return TransferFunction.zpk(zeros, poles, float(np.real(k)))

    def with_x(self, x) -> "Shape":
        return replace(self, x=tuple(float(v) for v in x))


def _slow_stable(roots, wmax: float) -> list[complex]:
    out = []
    for r in roots:
        if r.real >= -1e-9 or abs(r) == 0:
            continue
        zeta = -r.real / abs(r)
        if zeta >= ZETA_CANCEL and abs(r) < wmax:
            out.append(r)
    return out


def resonances(poles, wmax: float) -> list[complex]:
    """Lightly damped stable plant poles below ``wmax``, upper half-plane only."""
    return [r for r in poles if r.real < -1e-9 and r.imag > 0
            and -r.real / abs(r) < ZETA_CANCEL and abs(r) < wmax]


def target_crossover(sp_: Specifications, G: TransferFunction) -> float:
    low = sp_.wc_low
    if low <= 0:   # no settling requirement: the plant's own speed
        mags = [abs(p) for p in G.poles if abs(p) > 0] or [1.0]
        low = min(mags)
    w = 1.6 * low
    if math.isfinite(sp_.wc_max):
        w = min(w, max(0.8 * sp_.wc_max, low))
    return w


def _phase_at(L: TransferFunction, w: float) -> float:
    return math.degrees(np.angle(L(1j * w)))


def first_cut(G: TransferFunction, sp_: Specifications, *, cancel_zeros: bool, cancel_poles: bool = True,
              notch: bool = False, leads: int | None = None,
              label: str = "") -> tuple[Shape, list[Step]]:
    steps: list[Step] = []
    wt = target_crossover(sp_, G)
    sign = 1.0 if G.bode_gain > 0 else -1.0
    t = sp_.controller_type
    cp = _slow_stable(G.poles, 2.0 * wt) if cancel_poles else []
    cz = _slow_stable(G.zeros, 4.0 * wt) if cancel_zeros else []
    notched = resonances(G.poles, NOTCH_REACH * wt) if notch else []
    n_cp, n_cz = len(cp), len(cz)
    for r in notched:
        # the notch (s² + 2ζ_r ω_n s + ω_n²)/(s² + 2·0.7·ω_n s + ω_n²): its zeros on the
        # resonance, its poles well damped at the same frequency
        wn = abs(r)
        p = complex(-NOTCH_ZETA * wn, wn * math.sqrt(1 - NOTCH_ZETA ** 2))
        cp += [r, r.conjugate()]
        cz += [p, p.conjugate()]
    # Cancelling a zero puts a controller pole on it; skip those that would make C improper
    # beyond what the high-frequency poles can fix (they are always fixable) — keep all.
    text = (f"K_c {'> 0' if sign > 0 else '< 0'}: the plant's Bode gain is {G.bode_gain:.4g}, "
            f"so sgn K_c = {'+' if sign > 0 else '−'} keeps the loop's low-frequency gain positive "
            f"(negative feedback). Controller type t = {t}. Target crossover ω_c = {wt:.4g} "
            f"rad/{sp_.time_unit}.")
    if n_cp:
        text += (" Controller zeros cancel the slow stable plant poles "
                 + ", ".join(f"{p:.4g}" for p in cp[:n_cp]) + " (damping ≥ 0.3, below 2ω_c).")
    if n_cz:
        text += (" Controller poles cancel the slow stable plant zeros "
                 + ", ".join(f"{z:.4g}" for z in cz[:n_cz]) + ".")
    for r in notched:
        wn = abs(r)
        text += (f" A notch on the resonance at ω_n = {wn:.4g} rad/{sp_.time_unit} "
                 f"(ζ = {-r.real / wn:.3g}): controller zeros {r:.4g} and its conjugate, poles "
                 f"at the same ω_n with ζ = {NOTCH_ZETA:g}; the resonance stays in the loop, "
                 "unexcited by the reference, so the nonlinear check and a sweep judge it.")
    skipped = [r for r in list(G.poles) + list(G.zeros)
               if r.real < 0 and -r.real / abs(r) < ZETA_CANCEL
               and not any(abs(r - q) <= 1e-12 * abs(q) or abs(r - q.conjugate()) <= 1e-12 * abs(q)
                           for q in notched)]
    if skipped:
        text += (" Lightly damped roots " + ", ".join(f"{r:.4g}" for r in skipped)
                 + " are not cancelled (a nearly undamped hidden mode is not robust).")
    # Base loop without lead and without gain, to measure the phase at ω_c.
    nz = len(cp)
    npl = t + len(cz)
    n_hf0 = max(0, nz - npl)
    phf = HF_FACTOR * wt
    base = Shape(sign, t, tuple(cp), tuple(cz), 0, n_hf0, (0.0, math.log(phf)), label)
    L0 = base.controller() * G
    pm0 = 180.0 + _phase_at(L0, wt)
    pm0 = (pm0 + 180.0) % 360.0 - 180.0
    need = sp_.phase_margin + 5.0 - pm0
    if leads is None:
        leads = 0 if need <= 0 else (1 if need <= 60 else 2)
    n_hf = max(0, nz + leads - npl - leads)   # each lead adds one zero and one pole
    x = [0.0]
    if leads:
        phi = math.radians(min(max(need, 5.0), 120.0) / leads)
        phi = min(phi, math.radians(65))
        alpha = (1 - math.sin(phi)) / (1 + math.sin(phi))
        for _ in range(leads):
            x += [math.log(wt * math.sqrt(alpha)), math.log(wt / math.sqrt(alpha))]
        text += (f" Phase at ω_c without compensation gives a margin of {pm0:.1f}°; "
                 f"{leads} lead network(s) add {math.degrees(phi) * leads:.1f}° "
                 f"(α = {alpha:.3g}, corners ω_c√α and ω_c/√α).")
    x.append(math.log(phf))
    shape = Shape(sign, t, tuple(cp), tuple(cz), leads, n_hf, tuple(x), label)
    # Gain for |L(jω_c)| = 1.
    mag = abs((shape.controller() * G)(1j * wt))
    x[0] = -math.log(mag) if mag > 0 else 0.0
    shape = shape.with_x(x)
    if n_hf:
        text += (f" {n_hf} pole(s) at {phf:.4g} rad/{sp_.time_unit} (10·ω_c) make C(s) "
                 "proper.")
    text += f" |C(jω_c)G(jω_c)| = 1 gives |K_c| = {math.exp(x[0]):.4g} (Bode gain of C)."
    steps.append(Step.of(f"First cut of C(s) ({label})", text))
    return shape, steps
