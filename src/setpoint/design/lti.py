"""Small LTI toolkit for the designer: the plant as state space, closing the
loop with any LinearController, step responses, frequency responses, margins.

Everything is done on state-space matrices (never by multiplying transfer
function polynomials of the closed loop), so cancelled poles stay in the
closed-loop A and internal stability is checked on all of them.  The
frequency-domain margins are setpoint.lti.margins on the loop broken at the
plant input (``loop``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controller import LinearController
from ..errors import DesignError, SolverError
from ..lti import Margins, StateSpace, TimeBase, read_only, series
from ..lti import margins as loop_margins
from ..lti.margins import frequency_grid as _grid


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
    # discrete (sampled through a ZOH every dt, design.sampling.zoh_plant): the
    # matrices are x[k+1] = A x[k] + B u[k]; delay: an exact dead time (seconds) in
    # the loop, in the frequency response only (poles and steps use a Padé
    # approximant built into A, B, C, D: design.sampling.with_pade)
    dt: float | None = None
    delay: float = 0.0
    # closed-loop poles at least this fast are a Padé approximant's (0: none)
    approximant: float = 0.0

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def timebase(self) -> TimeBase:
        return TimeBase(self.dt)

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
        return Plant(read_only(A), read_only(np.asarray(lin.B, float)[:, [j]]),
                     read_only(np.asarray(lin.C, float)[rows, :]),
                     read_only(np.asarray(lin.D, float)[rows][:, [j]]),
                     input, measured, 0, None if E is None else read_only(E),
                     None if F is None else read_only(F), tuple(lin.disturbances))

    def response(self, w: np.ndarray) -> np.ndarray:
        """G_m(jω) (at z = e^{jω·dt} when discrete, times e^{−jωT} with a delay):
        shape (len(w), p)."""
        G = ss_response(self.A, self.B, self.C, self.D, w, self.dt)[:, :, 0]
        if self.delay:
            G = G * np.exp(-1j * np.asarray(w, float) * self.delay)[:, None]
        return G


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


def ss_response(A, B, C, D, w, dt: float | None = None) -> np.ndarray:
    """C (λI − A)^{-1} B + D for each ω, λ = jω (e^{jω·dt} when discrete): shape
    (len(w), p, m)."""
    w = np.asarray(w, float)
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (w.size,) + D.shape).copy()
    lam = np.exp(1j * w * dt) if dt else 1j * w
    M = lam[:, None, None] * np.eye(n)[None] - A[None]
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
    dt: float | None = None          # discrete: z[k+1] = A z[k] + B r[k]

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.A.size else np.zeros(0, complex)

    def dc_gain(self, channel: str = "r", which: int = 0) -> tuple[float, float]:
        """Final values of δy_c and δu for a unit step (the loop must be stable)."""
        Bi, Dy, Du = _channel(self, channel, which)
        n = self.A.shape[0]
        A = self.A - np.eye(n) if self.dt else self.A      # z = A z + B: (I − A) z = B
        z = -np.linalg.solve(A, Bi) if self.A.size else np.zeros((0, 1))
        return float((self.Cy @ z + Dy)[0, 0]), float((self.Cu @ z + Du)[0, 0])

    def spectral_abscissa(self) -> float:
        """The slowest decay rate, max Re p; discrete: ln(max |p|)/dt, the same rate of
        the sampled loop (negative: stable), so one test serves both."""
        p = self.poles
        if not p.size:
            return -np.inf
        if self.dt:
            r = float(np.max(np.abs(p)))
            return float(np.log(r) / self.dt) if r > 0 else -np.inf
        return float(np.max(p.real))


def close(plant: Plant, K: LinearController) -> ClosedLoop:
    """Interconnect the plant with δu = K(s)·[r; δy_m]."""
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    p = C.shape[0]
    if len(K.inputs) != 1 + p:
        raise DesignError(f"controller reads {len(K.inputs) - 1} outputs, the plant measures {p}")
    _same_timebase(plant, K)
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
    return ClosedLoop(Acl, Bcl, Cy, Dy, Cu, Du, E, Dyw, Duw, plant.dt)


def _same_timebase(plant: Plant, K: LinearController) -> None:
    a, b = plant.dt, K.sample_time
    if (a is None) != (b is None) or (a is not None and not np.isclose(a, b, rtol=1e-12)):
        raise DesignError(f"the controller's sample time ({b}) is not the plant's ({a})",
                          hint="discretize the plant and the controller at the same Ts")


def step(cl: ClosedLoop, amplitude: float, t_final: float, points: int = 1501,
         channel: str = "r", which: int = 0):
    """Exact (zero-order-hold) samples of the step response: t, δy_c, δu (a discrete
    loop: its samples k·dt up to t_final, whatever ``points``)."""
    from scipy.linalg import expm

    Bi, Dy, Du = _channel(cl, channel, which)
    if cl.dt:
        return _discrete_step(cl, Bi, Dy, Du, amplitude, t_final)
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


def _discrete_step(cl: ClosedLoop, Bi, Dy, Du, amplitude: float, t_final: float):
    """z[k+1] = A z[k] + B·a from z[0] = 0: the samples t = k·dt ≤ t_final."""
    k = int(np.floor(t_final / cl.dt * (1 + 1e-12))) + 1
    n = cl.A.shape[0]
    Z = np.zeros((k, n))
    g = (Bi * amplitude)[:, 0]
    for i in range(1, k):
        Z[i] = cl.A @ Z[i - 1] + g
        if not np.all(np.isfinite(Z[i])):
            Z[i:] = np.nan
            break
    t = cl.dt * np.arange(k)
    return t, Z @ cl.Cy[0] + Dy[0, 0] * amplitude, Z @ cl.Cu[0] + Du[0, 0] * amplitude


def step_at(cl: ClosedLoop, amplitude: float, times, channel: str = "r", which: int = 0):
    """The exact step response at any times (for refining figures between samples):
    δy_c and δu, each of len(times); a discrete loop's held samples (what a sampled
    output shows between its instants)."""
    from scipy.linalg import expm

    Bi, Dy, Du = _channel(cl, channel, which)
    if cl.dt:
        times = np.asarray(times, float)
        t, y, u = _discrete_step(cl, Bi, Dy, Du, amplitude, float(np.max(times, initial=0)))
        i = np.clip(np.floor(times / cl.dt * (1 + 1e-12)).astype(int), 0, t.size - 1)
        return y[i], u[i]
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
    Ky = ss_response(K.A, K.B[:, 1:], K.C, K.D[:, 1:], w, K.sample_time)[:, 0, :]   # (N, p)
    return -np.sum(Ky * G, axis=1)


def loop(plant: Plant, K: LinearController) -> StateSpace:
    """L(s) with the loop broken at the plant input: L = −K_y(s) G_m(s), a SISO
    StateSpace from δu to δu (for unity feedback δu = C(r − δy) this is C·G)."""
    _same_timebase(plant, K)
    tb = plant.timebase
    G = StateSpace(plant.A, plant.B, plant.C, plant.D, (plant.input,), plant.outputs,
                   timebase=tb, input_delay=(plant.delay,))
    Ky = StateSpace(K.A, K.B[:, 1:], K.C, K.D[:, 1:], plant.outputs, K.outputs, timebase=tb)
    return series(G, -Ky).renamed(outputs=(plant.input,))


def frequency_grid(plant: Plant, K: LinearController | None = None, points: int = 3000) -> np.ndarray:
    roots = list(np.linalg.eigvals(plant.A)) if plant.n else []
    if K is not None and K.order:
        roots += list(np.linalg.eigvals(K.A))
    if plant.dt:        # z-plane roots as the rates they sample; up to Nyquist
        roots = [np.log(complex(r)) / plant.dt for r in roots if abs(r) > 1e-12]
        return _grid(roots, points, nyquist=(1 - 1e-6) * np.pi / plant.dt)
    return _grid(roots, points)


def margins(plant: Plant, K: LinearController) -> Margins:
    return loop_margins(loop(plant, K))
