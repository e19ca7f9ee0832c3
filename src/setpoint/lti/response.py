"""Time responses of a StateSpace: exact step responses on a grid and at any times."""

from __future__ import annotations

import numpy as np

from ..errors import LinearSystemError
from .state_space import StateSpace


def _column(sys: StateSpace, input: str | None) -> int:
    if input is None:
        if len(sys.inputs) != 1:
            raise LinearSystemError(f"which input steps? the system has {len(sys.inputs)}",
                                    hint=f"name one of {', '.join(sys.inputs)}")
        return 0
    return sys._index(input, sys.inputs, "input")[0]


def _powers(P: np.ndarray, g: np.ndarray, points: int) -> np.ndarray:
    """z[0] = 0, z[k+1] = P z[k] + g for k < points, in blocks of m samples at once:
    z[jm + i] = P^i z[jm] + (Σ_{l<i} P^l) g."""
    n = P.shape[0]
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
    return Z[:points]


def step_response(sys: StateSpace, t_final: float, points: int = 1501, *,
                  input: str | None = None, amplitude: float = 1.0):
    """Exact samples of the response to a step of ``amplitude`` on ``input`` (zero-order
    hold is exact for a step): t and Y, shape (len(t), outputs).  A discrete system is
    sampled at its own steps k·dt ≤ t_final (``points`` is ignored)."""
    from scipy.linalg import expm

    if sys.has_delay:
        raise LinearSystemError("step_response of a system with delays",
                                hint="approximate the delays (Padé) first")
    j = _column(sys, input)
    b, d = sys.B[:, j] * amplitude, sys.D[:, j] * amplitude
    n = sys.n
    if sys.timebase.is_discrete:
        dt = sys.timebase.dt
        t = dt * np.arange(int(np.floor(t_final / dt * (1 + 1e-12))) + 1)
        P, g = sys.A, b
    else:
        t = np.linspace(0.0, t_final, points)
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = sys.A * (t[1] - t[0])
        M[:n, n] = b * (t[1] - t[0])
        Phi = expm(M)
        P, g = Phi[:n, :n], Phi[:n, n]
    Z = _powers(P, g, t.size) if n else np.zeros((t.size, 0))
    if not np.all(np.isfinite(Z)):
        Z[~np.isfinite(Z)] = np.nan
    return t, Z @ sys.C.T + d[None, :]     # x(0) = 0, the step applied from t = 0


def step_at(sys: StateSpace, times, *, input: str | None = None, amplitude: float = 1.0):
    """The exact step response at any times (for refining figures between samples):
    Y, shape (len(times), outputs); a discrete system's held samples (what a sampled
    output shows between its instants)."""
    from scipy.linalg import expm

    times = np.asarray(times, float)
    if sys.timebase.is_discrete:
        t, Y = step_response(sys, float(np.max(times, initial=0.0)), input=input,
                             amplitude=amplitude)
        i = np.clip(np.floor(times / sys.timebase.dt * (1 + 1e-12)).astype(int), 0, t.size - 1)
        return Y[i]
    j = _column(sys, input)
    n = sys.n
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = sys.A
    M[:n, n] = sys.B[:, j] * amplitude
    Z = np.array([expm(M * tau)[:n, n] for tau in times]).reshape(times.size, n)
    return Z @ sys.C.T + sys.D[:, j][None, :] * amplitude
