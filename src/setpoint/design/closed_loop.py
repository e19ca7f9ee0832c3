"""The designer's loop on setpoint.lti: the plant as a StateSpace, closed with any
Controller into the closed loop from [r; w] to [δy; δu], the loop broken at the plant
input, its margins, and step responses.

The plant (``plant_from_linear``) has the manipulated input first, then the
disturbances, and the measured outputs with the controlled one first; sampled
through a zero-order hold (design.sampling.zoh_plant) it is discrete, and a dead
time on its input (``input_delay``) enters the loop's frequency response exactly
(closing the loop needs the rational plant: design.sampling.with_pade).  Everything is
done on state-space matrices (never by multiplying transfer-function polynomials of
the closed loop), so cancelled poles stay in the closed-loop A and internal stability
is checked on all of them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..controller import Controller
from ..errors import DesignError, SolverError
from ..lti import Margins, StateSpace, series
from ..lti import margins as loop_margins
from ..lti import step_at as _step_at
from ..lti import step_response
from ..lti.margins import frequency_grid as _grid


def with_input_delay(plant: StateSpace, delay: float) -> StateSpace:
    """The plant with a dead time on its manipulated input (none on the disturbances)."""
    return replace(plant, input_delay=(float(delay),) + plant.input_delay[1:])


def _same_timebase(plant: StateSpace, K: Controller) -> None:
    a, b = plant.timebase.dt, K.sample_time
    if (a is None) != (b is None) or (a is not None and not np.isclose(a, b, rtol=1e-12)):
        raise DesignError(f"the controller's sample time ({b}) is not the plant's ({a})",
                          hint="discretize the plant and the controller at the same Ts")


def plant_from_linear(lin, input: str, output: str,
                      measured: tuple[str, ...] | None = None) -> StateSpace:
    """δẋ = A δx + B δu + E δw, δy_m = C δx + D δu + F δw: inputs ``input`` then the
    disturbances, outputs the measured ones with ``output`` (the controlled one) first."""
    measured = tuple(measured or (output,))
    if output not in measured:
        measured = (output,) + measured
    return lin.system.subsystem(outputs=measured, inputs=(input,) + tuple(lin.disturbances))


def manipulated(plant: StateSpace) -> StateSpace:
    """The plant from its manipulated input alone (no disturbances)."""
    return plant.subsystem(inputs=plant.inputs[:1])


def zeros_kept(plant: StateSpace, candidates) -> tuple[complex, ...]:
    """Those of ``candidates`` (zeros of one output's channel) at which the Rosenbrock
    matrix [[A − sI, B], [C, D]] over every measured output loses rank: the zeros a
    controller reading all of them still faces (the others are cancelled by no one, but
    an output without them carries the information the zero blocks)."""
    g = manipulated(plant)
    n = g.n
    out = []
    for z in candidates:
        M = np.block([[g.A - z * np.eye(n), g.B], [g.C, g.D]])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-8 * max(sv[0], 1e-300):
            out.append(complex(z))
    return tuple(out)


def close(plant: StateSpace, K: Controller) -> StateSpace:
    """Interconnect the plant with δu = K(s)·[r; δy_m]: the closed loop from
    [r; w] to [δy_c; δu] (states: the plant's, then the controller's).  A controller
    on another time base is refused, and so is a plant with a dead time (no state
    space holds it: close its Padé approximant)."""
    g, k = manipulated(plant), K.system
    _same_timebase(plant, K)
    if plant.has_delay:
        raise DesignError("closing the loop of a plant with a dead time",
                          hint="close the loop of its Padé approximant (design.sampling.with_pade)")
    A, B, C, D = g.A, g.B, g.C, g.D
    p = C.shape[0]
    if len(k.inputs) != 1 + p:
        raise DesignError(f"controller reads {len(k.inputs) - 1} outputs, the plant measures {p}")
    Ak, Bk, Ck, Dk = k.A, k.B, k.C, k.D
    Bkr, Bky = Bk[:, :1], Bk[:, 1:]
    Dkr, Dky = Dk[:, :1], Dk[:, 1:]
    Q = np.linalg.inv(np.eye(1) - Dky @ D)   # algebraic loop through the plant's D
    nk = Ak.shape[0]
    # δu = Q (Dky C δx + Ck xk + Dkr r (+ Dky F w))
    Ux, Uk, Ur = Q @ Dky @ C, Q @ Ck, Q @ Dkr
    Acl = np.block([[A + B @ Ux, B @ Uk],
                    [Bky @ (C + D @ Ux), Ak + Bky @ D @ Uk]])
    Bcl = np.vstack([B @ Ur, Bkr + Bky @ D @ Ur])
    c, d = C[:1], D[:1]
    Cu = np.hstack([Ux, Uk])
    Cy = np.hstack([c, np.zeros((1, nk))]) + d @ Cu
    Dr = np.vstack([d @ Ur, Ur])
    E, F = plant.B[:, 1:], plant.D[:, 1:]
    Uw = Q @ Dky @ F
    Ecl = np.vstack([E + B @ Uw, Bky @ (F + D @ Uw)])
    Dw = np.vstack([F[:1] + d @ Uw, Uw])
    if not (np.all(np.isfinite(Acl)) and np.all(np.isfinite(Ecl))):
        raise SolverError("closed-loop matrix has non-finite entries")
    return StateSpace(Acl, np.hstack([Bcl, Ecl]), np.vstack([Cy, Cu]), np.hstack([Dr, Dw]),
                      ("r",) + plant.inputs[1:], (plant.outputs[0], plant.inputs[0]),
                      plant.states + k.states, plant.timebase)


def final_values(cl: StateSpace, input: str = "r") -> tuple[float, float]:
    """Final values of δy_c and δu for a unit step on ``input`` (the loop must be stable)."""
    y, u = cl.subsystem(inputs=(input,)).dc_gain()[:, 0]
    return float(y), float(u)


def step(cl: StateSpace, amplitude: float, t_final: float, points: int = 1501,
         input: str = "r"):
    """Exact (zero-order-hold) samples of the step response: t, δy_c, δu."""
    t, Y = step_response(cl, t_final, points, input=input, amplitude=amplitude)
    return t, Y[:, 0], Y[:, 1]


def step_at(cl: StateSpace, amplitude: float, times, input: str = "r"):
    """The exact step response at any times: δy_c and δu, each of len(times)."""
    Y = _step_at(cl, times, input=input, amplitude=amplitude)
    return Y[:, 0], Y[:, 1]


# ----------------------------------------------------------------- loop at the plant input
def loop(plant: StateSpace, K: Controller) -> StateSpace:
    """L(s) with the loop broken at the plant input: L = −K_y(s) G_m(s), a SISO
    StateSpace from δu to δu (for unity feedback δu = C(r − δy) this is C·G)."""
    _same_timebase(plant, K)
    G, k = manipulated(plant), K.system
    Ky = StateSpace(k.A, k.B[:, 1:], k.C, k.D[:, 1:], plant.outputs, k.outputs, k.states,
                    plant.timebase)
    return series(G, -Ky).renamed(outputs=G.inputs)


def loop_response(plant: StateSpace, K: Controller, w: np.ndarray) -> np.ndarray:
    """L(jω) for each ω."""
    return loop(plant, K).frequency_response(w)[:, 0, 0]


def frequency_grid(plant: StateSpace, K: Controller | None = None,
                   points: int = 3000) -> np.ndarray:
    roots = list(plant.poles)
    if K is not None and K.order:
        roots += list(K.system.poles)
    dt = plant.timebase.dt
    if dt:        # z-plane roots as the rates they sample; up to Nyquist
        roots = [np.log(complex(r)) / dt for r in roots if abs(r) > 1e-12]
        return _grid(roots, points, nyquist=(1 - 1e-6) * np.pi / dt)
    return _grid(roots, points)


def margins(plant: StateSpace, K: Controller) -> Margins:
    """The one margin rule (setpoint.lti.margins) on the loop broken at the plant input."""
    return loop_margins(loop(plant, K))
