"""Small LTI toolkit for the designer: the plant as state space, closing the
loop with any LinearController, step responses, frequency responses, margins.

Everything is done on state-space matrices (never by multiplying transfer
function polynomials of the closed loop), so cancelled poles stay in the
closed-loop A and internal stability is checked on all of them.  The
frequency-domain margins are computed here with a dense grid and a root
refinement: python-control agrees to 1e-6 (tests/test_design_lti.py) but
costs ~4 s to import, which the CLI cannot afford on every run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controller import LinearController
from ..errors import DesignError, SolverError


def _ro(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Plant:
    """δẋ = A δx + B δu, δy_m = C δx + D δu (measured outputs; ``controlled`` indexes C)."""

    A: np.ndarray
    B: np.ndarray            # n × 1 (the manipulated input)
    C: np.ndarray            # p × n (measured outputs)
    D: np.ndarray            # p × 1
    input: str
    outputs: tuple[str, ...]
    controlled: int = 0
    E: np.ndarray | None = None   # n × q disturbances
    F: np.ndarray | None = None
    disturbances: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @staticmethod
    def from_linear(lin, input: str, output: str, measured: tuple[str, ...] | None = None) -> "Plant":
        j = lin.inputs.index(input)
        measured = tuple(measured or (output,))
        if output not in measured:
            measured = (output,) + measured
        rows = [lin.outputs.index(o) for o in measured]
        A = np.asarray(lin.A, float)
        E = np.asarray(lin.E, float) if len(lin.disturbances) else None
        F = np.asarray(lin.F, float)[rows, :] if len(lin.disturbances) else None
        return Plant(_ro(A), _ro(np.asarray(lin.B, float)[:, [j]]),
                     _ro(np.asarray(lin.C, float)[rows, :]),
                     _ro(np.asarray(lin.D, float)[rows][:, [j]]),
                     input, measured, 0, None if E is None else _ro(E),
                     None if F is None else _ro(F), tuple(lin.disturbances))

    def response(self, w: np.ndarray) -> np.ndarray:
        """G_m(jω): shape (len(w), p)."""
        return ss_response(self.A, self.B, self.C, self.D, w)[:, :, 0]


def zeros_kept(plant: Plant, candidates) -> tuple[complex, ...]:
    """Those of ``candidates`` (zeros of one output's channel) at which the Rosenbrock
    matrix [[A − sI, B], [C, D]] over every measured output loses rank: the zeros a
    controller reading all of them still faces (the others are cancelled by no one, but
    an output without them carries the information the zero blocks)."""
    n = plant.n
    out = []
    for z in candidates:
        M = np.block([[plant.A - z * np.eye(n), plant.B], [plant.C, plant.D]])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-8 * max(sv[0], 1e-300):
            out.append(complex(z))
    return tuple(out)


def ss_response(A, B, C, D, w) -> np.ndarray:
    """C (jωI − A)^{-1} B + D for each ω: shape (len(w), p, m)."""
    w = np.asarray(w, float)
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (w.size,) + D.shape).copy()
    M = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (w.size,) + B.shape))
    return np.einsum("pn,wnm->wpm", C, X) + D[None]


@dataclass(frozen=True)
class ClosedLoop:
    """ż = A z + B r (+ E w); δy_c = Cy z + Dy r; δu = Cu z + Du r.  z = [δx; x_k]."""

    A: np.ndarray
    B: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    Cu: np.ndarray
    Du: np.ndarray
    E: np.ndarray | None = None
    Dyw: np.ndarray | None = None
    Duw: np.ndarray | None = None

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.A.size else np.zeros(0, complex)

    def dc_gain(self, channel: str = "r", which: int = 0) -> tuple[float, float]:
        """Final values of δy_c and δu for a unit step (the loop must be stable)."""
        Bi, Dy, Du = _channel(self, channel, which)
        z = -np.linalg.solve(self.A, Bi) if self.A.size else np.zeros((0, 1))
        return float((self.Cy @ z + Dy)[0, 0]), float((self.Cu @ z + Du)[0, 0])

    def spectral_abscissa(self) -> float:
        p = self.poles
        return float(np.max(p.real)) if p.size else -np.inf


def close(plant: Plant, K: LinearController) -> ClosedLoop:
    """Interconnect the plant with δu = K(s)·[r; δy_m]."""
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    p = C.shape[0]
    if len(K.inputs) != 1 + p:
        raise DesignError(f"controller reads {len(K.inputs) - 1} outputs, the plant measures {p}")
    Ak, Bk, Ck, Dk = K.A, K.B, K.C, K.D
    Bkr, Bky = Bk[:, :1], Bk[:, 1:]
    Dkr, Dky = Dk[:, :1], Dk[:, 1:]
    Q = np.linalg.inv(np.eye(1) - Dky @ D)   # algebraic loop through the plant's D
    nk = Ak.shape[0]
    # δu = Q (Dky C δx + Ck xk + Dkr r (+ Dky F w))
    Ux = Q @ Dky @ C
    Uk = Q @ Ck
    Ur = Q @ Dkr
    Acl = np.block([[A + B @ Ux, B @ Uk],
                    [Bky @ (C + D @ Ux), Ak + Bky @ D @ Uk]])
    Bcl = np.vstack([B @ Ur, Bkr + Bky @ D @ Ur])
    c = C[plant.controlled:plant.controlled + 1]
    d = D[plant.controlled:plant.controlled + 1]
    Cu = np.hstack([Ux, Uk])
    Du = Ur
    Cy = np.hstack([c, np.zeros((1, nk))]) + d @ Cu
    Dy = d @ Du
    E = Dyw = Duw = None
    if plant.E is not None:
        Uw = Q @ Dky @ plant.F
        E = np.vstack([plant.E + B @ Uw, Bky @ (plant.F + D @ Uw)])
        Duw = Uw
        Dyw = plant.F[plant.controlled:plant.controlled + 1] + d @ Uw
    if not np.all(np.isfinite(Acl)):
        raise SolverError("closed-loop matrix has non-finite entries")
    return ClosedLoop(Acl, Bcl, Cy, Dy, Cu, Du, E, Dyw, Duw)


def step(cl: ClosedLoop, amplitude: float, t_final: float, points: int = 1501,
         channel: str = "r", which: int = 0):
    """Exact (zero-order-hold) samples of the step response: t, δy_c, δu."""
    from scipy.linalg import expm

    Bi, Dy, Du = _channel(cl, channel, which)
    t = np.linspace(0.0, t_final, points)
    dt = t[1] - t[0]
    n = cl.A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = cl.A * dt
    M[:n, n:] = Bi * amplitude * dt
    Phi = expm(M)
    P, g = Phi[:n, :n], Phi[:n, n]
    # Blocks of m samples at once: z[jm + i] = P^i z[jm] + (Σ_{l<i} P^l) g.
    m = 32
    Pi = np.empty((m, n, n))
    Pi[0] = np.eye(n)
    for i in range(1, m):
        Pi[i] = P @ Pi[i - 1]
    Si = np.concatenate([np.zeros((1, n, n)), np.cumsum(Pi[:-1], axis=0)])
    Pm = P @ Pi[-1]
    Sm = Si[-1] + Pi[-1]
    Sg = Si @ g
    Z = np.empty((points + m, n))
    z = np.zeros(n)
    for j in range(0, points, m):
        Z[j:j + m] = Pi @ z + Sg
        z = Pm @ z + Sm @ g
    Z = Z[:points]
    if not np.all(np.isfinite(Z)):
        Z[~np.isfinite(Z)] = np.nan
    y = Z @ cl.Cy[0] + Dy[0, 0] * amplitude
    u = Z @ cl.Cu[0] + Du[0, 0] * amplitude
    return t, y, u


def step_at(cl: ClosedLoop, amplitude: float, times, channel: str = "r", which: int = 0):
    """The exact step response at any times (for refining figures between samples):
    δy_c and δu, each of len(times)."""
    from scipy.linalg import expm

    Bi, Dy, Du = _channel(cl, channel, which)
    n = cl.A.shape[0]
    times = np.asarray(times, float)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = cl.A
    M[:n, n:] = Bi * amplitude
    Z = np.array([expm(M * tau)[:n, n] for tau in times]).reshape(times.size, n)
    return Z @ cl.Cy[0] + Dy[0, 0] * amplitude, Z @ cl.Cu[0] + Du[0, 0] * amplitude


def _channel(cl: ClosedLoop, channel: str, which: int):
    """(input column, δy feedthrough, δu feedthrough) of the reference or a disturbance."""
    if channel == "r":
        return cl.B, cl.Dy, cl.Du
    return cl.E[:, [which]], cl.Dyw[:, [which]], cl.Duw[:, [which]]


# ----------------------------------------------------------------- loop at the plant input
def loop_response(plant: Plant, K: LinearController, w: np.ndarray) -> np.ndarray:
    """L(jω) with the loop broken at the plant input: L = −K_y(jω) G_m(jω).

    For unity feedback δu = C(r − δy) this is C·G, the exam's loop."""
    G = plant.response(w)                                      # (N, p)
    Ky = ss_response(K.A, K.B[:, 1:], K.C, K.D[:, 1:], w)[:, 0, :]   # (N, p)
    return -np.sum(Ky * G, axis=1)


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


def frequency_grid(plant: Plant, K: LinearController | None = None, points: int = 3000) -> np.ndarray:
    roots = list(np.linalg.eigvals(plant.A)) if plant.n else []
    if K is not None and K.order:
        roots += list(np.linalg.eigvals(K.A))
    mags = [abs(r) for r in roots if abs(r) > 1e-9]
    lo = min(mags + [1.0]) / 1000.0
    hi = max(mags + [1.0]) * 1000.0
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
    """Every |L(jω)| = 1 (refined from the grid's sign changes of log|L|), with the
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
    margin 1/|L| there; ω = 0 included when L(0) is finite, real and negative (a loop
    with a negative DC gain starts on the axis: the grid's sign changes miss it)."""
    wps, gms = [], []
    L0 = Lat(0.0) if dc_finite else complex("nan")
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


def _no_pole_at_origin(plant: Plant, K: LinearController) -> bool:
    """Whether L(0) is finite: neither the plant nor the controller has a pole at s = 0."""
    poles = np.concatenate([np.linalg.eigvals(M) for M in (plant.A, K.A) if M.size] or
                           [np.zeros(0)])
    scale = max(1.0, float(np.max(np.abs(poles)))) if poles.size else 1.0
    return not np.any(np.abs(poles) < 1e-9 * scale)


def delay_margin(wcs, pms) -> float:
    """The smallest delay that brings some gain crossover onto −180°: a delay τ lags
    the phase by ωτ, so crossover i needs τ_i = (PM_i mod 360°)/ω_i; a crossover with
    a negative wrapped phase margin on a stable loop needs 360° + PM_i, not 0."""
    taus = [np.radians(p % 360.0) / x for p, x in zip(pms, wcs) if x > 0]
    return float(min(taus)) if taus else float("inf")


def margins(plant: Plant, K: LinearController) -> Margins:
    w = frequency_grid(plant, K)
    L = loop_response(plant, K, w)
    if not np.all(np.isfinite(L)):
        raise SolverError("loop frequency response is not finite (a pole on the imaginary axis "
                          "at a grid frequency)")

    def Lat(x):
        return loop_response(plant, K, np.array([x]))[0]

    wcs, pms = gain_crossovers(Lat, w, L)
    if pms:
        k = int(np.argmin(np.abs(pms)))
        pm, wc = pms[k], wcs[k]
        dm = delay_margin(wcs, pms)
    else:
        pm, wc, dm = np.inf, np.nan, np.inf
    wps, gms = phase_crossovers(Lat, w, L, _no_pole_at_origin(plant, K))
    if gms:
        k = int(np.argmin(np.abs(np.log(gms))))
        gm, wp = gms[k], wps[k]
    else:
        gm, wp = np.inf, np.nan
    S = 1.0 / np.abs(1.0 + L)
    i = int(np.argmax(S))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    wf = np.logspace(np.log10(lo), np.log10(hi), 200)
    Sf = 1.0 / np.abs(1.0 + loop_response(plant, K, wf))
    j = int(np.argmax(Sf))
    return Margins(float(gm), float(20 * np.log10(gm)) if np.isfinite(gm) else np.inf,
                   float(wp), float(pm), float(wc), float(Sf[j]), float(wf[j]), float(dm),
                   float(max(wcs)) if wcs else float("nan"))
