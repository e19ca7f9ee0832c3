"""Discrete time and dead times for the designer: a controller's discrete
equivalent (setpoint.lti.discrete: Tustin prewarped at the crossover, ZOH,
matched), the plant sampled through a zero-order hold with its dead times and the
computation delay, a Padé approximant where a rational model is needed, and a
sample time proposed from the loop's bandwidth."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..controller import Controller, controller_states, unity
from ..errors import DesignError, LinearSystemError
from ..lti import StateSpace, TimeBase, discrete

# The order of every Padé approximant e^{−sT} ≈ P(s)/P(−s) setpoint builds; the
# outputs state it wherever a rational function stands for a delay.
PADE_ORDER = 4


# ---------------------------------------------------------------- the controller
def c2d(K: Controller, dt: float, method: str = "tustin",
        prewarp: float | None = None) -> Controller:
    """K's discrete equivalent every ``dt`` (setpoint.lti.discrete.c2d):
    x[k+1] = A x[k] + B v[k], δu[k] = C x[k] + D v[k].  matched maps the poles and
    zeros of C(s), so it needs a unity-feedback controller."""
    if K.discrete:
        raise DesignError("the controller is already discrete", hint="give a continuous one")
    if method == "matched":
        if K.structure != "unity" or K.transfer_function is None:
            raise DesignError("the matched discretization maps the poles and zeros of C(s), "
                              f"and this controller ({K.structure}) is not one C(s)",
                              hint='use discretization = "tustin" or "zoh"')
        Cz = discrete.matched(K.transfer_function, dt)
        return unity(Cz.num, Cz.den, K.inputs[1], K.outputs[0], TimeBase(float(dt)))
    try:
        sd = discrete.c2d(K.system, dt, method, prewarp=prewarp)
    except LinearSystemError as exc:
        raise DesignError(exc.message, hint=exc.hint) from None
    Cz = None
    if K.structure == "unity" and K.transfer_function is not None:
        Cz = sd.transfer_function(sd.outputs[0], sd.inputs[0])
        Cz = replace(Cz, input=K.transfer_function.input, output=K.transfer_function.output)
    return Controller(StateSpace(sd.A, sd.B, sd.C, sd.D, K.inputs, K.outputs,
                                 controller_states(sd.n), TimeBase(float(dt))), K.structure, Cz)


# ---------------------------------------------------------------- the plant
def pade_speed(delay: float, order: int = PADE_ORDER) -> float:
    """Closed-loop poles at least this fast are the approximant's of e^{−s·delay} (0:
    no delay): half its slowest pole's magnitude."""
    if delay <= 0:
        return 0.0
    return 0.5 * float(np.min(np.abs(np.roots(discrete.pade(delay, order)[1]))))


def with_pade(plant: StateSpace, delay: float, order: int = PADE_ORDER) -> StateSpace:
    """The plant with e^{−s·delay} at its manipulated input as a Padé approximant of
    ``order`` in series (its states first): the rational model poles, zeros and steps
    need (its poles: ``pade_speed``)."""
    if delay <= 0:
        return plant
    from scipy.signal import tf2ss
    # Realized for a delay of 1 and time-scaled (H(sτ): A/τ, B/τ): the companion form of
    # the Padé for τ itself holds τ^-k up to 2.7e16 (τ = 1 ms, order 4), and the state
    # feedback's controllability test then found the maglev's unstable mode uncontrollable.
    discrete.pade(delay, order)      # its checks: a dead time past the doubles is refused
    num, den = discrete.pade(1.0, order)
    Ap, Bp, Cp, Dp = (np.atleast_2d(m) for m in tf2ss(num, den))
    Ap, Bp = Ap / delay, Bp / delay
    n, q = plant.n, Ap.shape[0]
    Bu, E, Du, F = plant.B[:, :1], plant.B[:, 1:], plant.D[:, :1], plant.D[:, 1:]
    A = np.block([[Ap, np.zeros((q, n))], [Bu @ Cp, plant.A]])
    B = np.vstack([Bp, Bu @ Dp])
    C = np.hstack([Du @ Cp, plant.C])
    E = np.vstack([np.zeros((q, E.shape[1])), E])
    return replace(plant, A=A, B=np.hstack([B, E]), C=C, D=np.hstack([Du @ Dp, F]),
                   states=tuple(f"pade{i + 1}" for i in range(q)) + plant.states)


def zoh_plant(plant: StateSpace, dt: float, input_delay: float = 0.0,
              computation_delay: int = 0) -> StateSpace:
    """The plant seen by a discrete controller every ``dt``: x[k+1] = Φ x[k] + Γ u[k]
    through a zero-order hold, with an input dead time τ and ``computation_delay``
    whole samples more, exactly (no Padé).  τ = w·dt + f with 0 ≤ f < dt: over a
    hold interval the plant sees u[k − w − 1] for f, then u[k − w], so
    x[k+1] = Φ x[k] + Γ₀ u[k − w] + Γ₁ u[k − w − 1] with Γ₀ = ∫₀^{dt−f} e^{As}ds B and
    Γ₁ = e^{A(dt−f)} ∫₀^f e^{As}ds B (the modified z-transform, Franklin, Powell &
    Workman, Digital Control, §4.3.4); the stored commands are extra states."""
    from scipy.linalg import expm
    if plant.timebase.is_discrete:
        raise DesignError("the plant is already discrete")
    n = plant.n
    Bu, E, Du, F = plant.B[:, :1], plant.B[:, 1:], plant.D[:, :1], plant.D[:, 1:]
    total = input_delay / dt + computation_delay
    whole = int(math.floor(total + 1e-9))
    frac = max(0.0, (total - whole) * dt)
    if frac < 1e-9 * dt:
        frac = 0.0

    def held(tau: float, B: np.ndarray):
        """(e^{A·tau}, ∫₀^tau e^{A·s} ds · B)."""
        q = B.shape[1]
        M = np.zeros((n + q, n + q))
        M[:n, :n], M[:n, n:] = plant.A * tau, B * tau
        E = expm(M)
        return E[:n, :n], E[:n, n:]

    Phi, _ = held(dt, Bu)
    Pa, G0 = held(dt - frac, Bu)
    G1 = Pa @ held(frac, Bu)[1] if frac else None
    m = whole + (1 if frac else 0)           # stored commands w_i[k] = u[k − i]
    N = n + m
    A, B = np.zeros((N, N)), np.zeros((N, 1))
    C = np.hstack([plant.C, np.zeros((plant.C.shape[0], m))])
    D = np.zeros_like(Du)
    A[:n, :n] = Phi

    def enter(j: int, G: np.ndarray, into: np.ndarray, rows: slice) -> None:
        """u[k − j] enters ``into`` (the A columns of w_j, or B when j = 0)."""
        if j == 0:
            (B if into is A else D)[rows] += G
        else:
            into[rows, n + j - 1:n + j] += G
    enter(whole, G0, A, slice(0, n))
    if frac:
        enter(whole + 1, G1, A, slice(0, n))
    # y[k] sees the command held at t = k·dt − τ: u[k − w − 1] with a fraction
    enter(m, Du, C, slice(None))
    if m:
        B[n, 0] = 1.0                        # w_1[k+1] = u[k]
        for i in range(1, m):
            A[n + i, n + i - 1] = 1.0        # w_{i+1}[k+1] = w_i[k]
    # a step disturbance is held exactly too
    E = np.vstack([held(dt, E)[1], np.zeros((m, E.shape[1]))])
    return replace(plant, A=A, B=np.hstack([B, E]), C=C, D=np.hstack([D, F]),
                   states=plant.states + tuple(f"u_{i + 1}" for i in range(m)),
                   timebase=TimeBase(float(dt)), input_delay=None)


# ---------------------------------------------------------------- the sample time
@dataclass(frozen=True)
class SampleTimeChoice:
    """A proposed Ts: ω_c·Ts and the phase the sampling costs at the crossover
    (the hold's ω_c·Ts/2 plus a computation delay's ω_c·Ts), and why."""

    sample_time: float
    crossover: float
    phase_cost_deg: float
    reason: str


# The hold plus a one-sample computation delay cost ω_c·Ts·(½ + d) rad of phase:
# ω_c·Ts = 0.15 keeps that near 4° without one (13° with one): the sampled loop
# keeps the continuous design's margins to within a few degrees.
OMEGA_TS = 0.15


def propose_sample_time(crossover: float, computation_delay: int = 0,
                        time_unit: str = "s") -> SampleTimeChoice:
    if not (math.isfinite(crossover) and crossover > 0):
        raise DesignError("no crossover to propose a sample time from",
                          hint="give [controller] sample_time = Ts")
    ts = float(f"{OMEGA_TS / crossover:.2g}")        # a round number a PLC can run
    cost = math.degrees(crossover * ts * (0.5 + computation_delay))
    reason = (f"Ts = {ts:g} {time_unit} from the continuous design's crossover "
              f"ω_c = {crossover:.4g} rad/{time_unit}: ω_c·Ts = {crossover * ts:.3g} rad, so "
              f"the zero-order hold{' and the computation delay' if computation_delay else ''} "
              f"cost{'' if computation_delay else 's'} ω_c·Ts·({0.5 + computation_delay:g}) = "
              f"{cost:.3g}° of phase margin at the crossover (the rule ω_c·Ts ≈ {OMEGA_TS:g}: "
              f"about {2 * math.pi / (crossover * ts):.0f} samples per crossover period)")
    return SampleTimeChoice(ts, float(crossover), cost, reason)


def sampling_lag(dt: float, computation_delay: int = 0) -> float:
    """The dead time that stands for a ZOH and the computation delay in a continuous
    design: Ts/2 + d·Ts (the hold's average lag)."""
    return dt * (0.5 + computation_delay)
