"""The model's own controller closed around the linear plant: L(s), margins, step.

Used when the model file gives a ``[controller]`` (the ROV's sisotool
controller): the report shows what that controller does, and the MATLAB
script recomputes the same numbers.  Margins come from the crossover
polynomials (|N(jω)|² = |D(jω)|², Im N(jω)·conj D(jω) = 0), so they are
exact to rounding, as Octave's ``margin`` computes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..controller import Controller
from ..errors import SolverError


@dataclass(frozen=True)
class Margins:
    gain_margin: float | None        # absolute (1/|L| at the phase crossover)
    gain_crossover: float | None     # ω where ∠L = −180° (rad/time)
    phase_margin: float | None       # degrees
    phase_crossover: float | None    # ω where |L| = 1

    @property
    def gain_margin_db(self) -> float | None:
        return None if self.gain_margin is None else 20 * math.log10(self.gain_margin)

    def as_dict(self) -> dict:
        return {"gm": self.gain_margin, "w180": self.gain_crossover, "pm": self.phase_margin,
                "wc": self.phase_crossover}


@dataclass(frozen=True)
class Loop:
    controller: Controller
    C: tuple[np.ndarray, np.ndarray]          # outer C(s) num, den
    Ci: tuple[np.ndarray, np.ndarray] | None  # inner Ci(s)
    G: tuple[np.ndarray, np.ndarray]          # plant
    Gi: tuple[np.ndarray, np.ndarray] | None  # plant with the inner loop closed
    L: tuple[np.ndarray, np.ndarray]          # the loop the outer controller sees
    T: tuple[np.ndarray, np.ndarray]          # r → δy
    margins: Margins
    closed_poles: tuple[complex, ...]


def _poly_jw(c: np.ndarray) -> np.ndarray:
    """Coefficients (descending, in ω) of p(jω) for p (descending, in s)."""
    n = len(c) - 1
    return np.array([ck * (1j) ** (n - k) for k, ck in enumerate(c)], dtype=complex)


def _real_positive_roots(p: np.ndarray) -> list[float]:
    p = np.trim_zeros(np.real_if_close(p, tol=1e6), "f")
    if p.size <= 1:
        return []
    r = np.roots(np.real(p))
    out = []
    for z in r:
        if abs(z.imag) <= 1e-7 * max(1.0, abs(z)) and z.real > 0:
            out.append(float(z.real))
    return sorted(out)


def margins(num, den) -> Margins:
    num = np.trim_zeros(np.asarray(num, float), "f")
    den = np.trim_zeros(np.asarray(den, float), "f")
    N, D = _poly_jw(num), _poly_jw(den)
    conj = np.conj
    mag = np.polysub(np.polymul(N, conj(N)), np.polymul(D, conj(D)))
    cross = np.polymul(N, conj(D))        # L(jω)·|D|²: imaginary part zero at ∠L = 0, 180
    im = np.imag(cross)
    wc = _real_positive_roots(mag)
    w180 = [w for w in _real_positive_roots(im)
            if np.real(np.polyval(num, 1j * w) / np.polyval(den, 1j * w)) < 0]

    def L(w):
        return complex(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))

    pm = wpm = None
    for w in wc:
        ph = math.degrees(math.atan2(L(w).imag, L(w).real))
        m = (ph + 180.0) % 360.0
        m = m - 360.0 if m > 180.0 else m
        if pm is None or abs(m) < abs(pm):
            pm, wpm = m, w
    gm = wgm = None
    for w in w180:
        g = -1.0 / L(w).real
        if gm is None or abs(math.log(g)) < abs(math.log(gm)):
            gm, wgm = g, w
    return Margins(gm, wgm, pm, wpm)


def _mul(a, b):
    return np.polymul(a[0], b[0]), np.polymul(a[1], b[1])


def _feedback(fwd, back=(np.array([1.0]), np.array([1.0]))):
    """fwd / (1 + fwd·back)."""
    n = np.polymul(fwd[0], back[1])
    d = np.polyadd(np.polymul(fwd[1], back[1]), np.polymul(fwd[0], back[0]))
    lead = d[np.flatnonzero(d)[0]]
    return np.trim_zeros(n / lead, "f"), np.trim_zeros(d / lead, "f")


def close(tf, controller: Controller) -> Loop:
    """The loop of a unity or inner–outer controller around G = tf (num, den)."""
    G = (np.asarray(tf.num, float), np.asarray(tf.den, float))
    C_tf, Ci_tf = controller.transfer_function, controller.inner_transfer_function
    C = (np.asarray(C_tf.num, float), np.asarray(C_tf.den, float))
    Ci = Gi = None
    plant = G
    if controller.structure == "inner-outer":
        Ci = (np.asarray(Ci_tf.num, float), np.asarray(Ci_tf.den, float))
        Gi = _feedback(G, Ci)
        plant = Gi
    L = _mul(C, plant)
    T = _feedback(L)
    poles = tuple(sorted((complex(p) for p in np.roots(T[1])), key=lambda z: (z.real, z.imag)))
    return Loop(controller, C, Ci, G, Gi, L, T, margins(*L), poles)


def closed_loop_ss(lin, controller: Controller, output: str, input_: str):
    """State space of plant + controller from r to δy (and δu), any structure."""
    A, B, C, D = (np.asarray(M, float) for M in (lin.A, lin.B, lin.C, lin.D))
    iu = list(lin.inputs).index(input_)
    iy = list(lin.outputs).index(output)
    b = B[:, [iu]]
    c = C[[iy], :]
    d = float(D[iy, iu])
    Ak, Bk, Ck, Dk = (np.asarray(M, float) for M in
                      (controller.system.A, controller.system.B, controller.system.C,
                       controller.system.D))
    Bkr, Bky = Bk[:, [0]], Bk[:, [1]]
    Dkr, Dky = float(Dk[0, 0]), float(Dk[0, 1])
    if abs(1 - Dky * d) < 1e-12:
        raise SolverError("algebraic loop: the plant and the controller are both biproper")
    g = 1.0 / (1.0 - Dky * d)
    # u = g·(Ck xk + Dkr r + Dky c x): the plant's feedthrough solved out.
    h = 1 + d * g * Dky
    Acl = np.block([[A + g * Dky * (b @ c), g * (b @ Ck)],
                    [h * (Bky @ c), Ak + d * g * (Bky @ Ck)]])
    Bcl = np.vstack([g * Dkr * b, Bkr + d * g * Dkr * Bky])
    Ccl = np.vstack([np.hstack([h * c, d * g * Ck]),        # δy
                     np.hstack([g * Dky * c, g * Ck])])     # δu
    Dcl = np.array([[d * g * Dkr], [g * Dkr]])
    return Acl, Bcl, Ccl, Dcl


def step(Acl, Bcl, Ccl, Dcl, t_final: float, n: int = 20001):
    """Exact samples of the step response (zero-order hold is exact for a step)."""
    from scipy.linalg import expm
    t = np.linspace(0.0, t_final, n)
    dt = t[1] - t[0]
    nx = Acl.shape[0]
    M = np.zeros((nx + 1, nx + 1))
    M[:nx, :nx] = Acl * dt
    M[:nx, nx:] = Bcl
    M[:nx, nx:] *= dt
    E = expm(M)
    Phi, Gam = E[:nx, :nx], E[:nx, nx:]
    x = np.zeros((nx, 1))
    Y = np.empty((Ccl.shape[0], n))
    for k in range(n):
        Y[:, k] = (Ccl @ x + Dcl).ravel()
        x = Phi @ x + Gam
    if not np.all(np.isfinite(Y)):
        raise SolverError("the closed-loop step response is not finite")
    return t, Y


def settling_time(t, y, final: float, band: float) -> float:
    """Smallest t_s with |y − final| ≤ band·|final| for all t ≥ t_s (interpolated)."""
    out = np.abs(y - final) > band * abs(final)
    if not out.any():
        return 0.0
    i = int(np.flatnonzero(out)[-1])
    if i + 1 >= len(t):
        return math.inf
    # Linear interpolation of the last exit from the band.
    level = final + math.copysign(band * abs(final), y[i] - final)
    y0, y1 = y[i], y[i + 1]
    frac = 0.0 if y1 == y0 else (level - y0) / (y1 - y0)
    return float(t[i] + min(max(frac, 0.0), 1.0) * (t[i + 1] - t[i]))


def controller_loop(a, controller) -> Loop:
    """The loop C(s)G(s) of a single-loop controller around the analysis's G(s)."""
    return close(a.tf(controller.outputs[0], controller.inputs[1]), controller)


def linear_step(a, controller) -> dict:
    """Closed-loop step on the linear model and the exam's figures of merit (computed
    before the report, by ``reportinputs``, for a controller without a design)."""
    model = a.model
    req = model.sections.requirements
    amp = req.reference if req else 1.0
    band = req.settling_band if req else 0.02
    out_name, in_name = controller.inputs[1], controller.outputs[0]
    ss = closed_loop_ss(a.linear, controller, out_name, in_name)
    Ta = req.settling_time if (req and req.settling_time) else 10.0
    t_final = max(5 * Ta, float(model.sections.simulation.t_final or 0))
    t, Y = step(*ss, t_final)
    dc = float((ss[2] @ np.linalg.solve(-ss[0], ss[1]) + ss[3])[0, 0])
    y, u = amp * Y[0], amp * Y[1]
    final = amp * dc
    ts = settling_time(t, y, final, band)
    over = max(0.0, float(np.max(np.sign(final) * (y - final)))) / abs(final)
    under = max(0.0, float(np.max(-np.sign(final) * y))) / abs(final)
    return {"settling_time": ts, "overshoot": over, "undershoot": under,
            "steady_state_error": abs(amp - final) / abs(amp), "max_control": float(np.max(np.abs(u))),
            "t": t, "y": y, "u": u, "final": final, "amplitude": amp, "band": band}
