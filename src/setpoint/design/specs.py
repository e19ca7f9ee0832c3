"""Requirements → specifications (exam item 2a), each formula recorded as a Step.

Static: the loop needs at least one integrator for zero error to steps, so the
controller type is t = max(0, 1 − plant type); a plant zero at s = 0 makes
that impossible (its integrator would cancel the zero: internal instability).
Dynamic: a closed loop with a dominant pole settles within the band b in
T_s = ln(1/b)/ω_c (first order, the exam's ω_T > 3/T_a for 5 %); a dominant
pair needs ζω_n ≥ ln(1/b)/T_s; overshoot M_p fixes ζ and the phase margin.
Limits: a right-half-plane zero z puts an all-pass lag 2·atan(ω/z) in the
loop, so ω_c ≲ z/2; an unstable pole p needs ω_c ≳ 2p; a bandwidth cap from
the user is one more upper bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from .. import ranges
from ..steps import Relation, Step


@dataclass(frozen=True)
class Limits:
    """Bounds the user can set (requirements or CLI): they constrain the search."""

    max_bandwidth: float | None = None     # rad/s on the loop crossover
    max_control: float | None = None       # |δu| for the reference step
    max_step: float | None = None          # bound of the nonlinear step search

    def __post_init__(self) -> None:
        ranges.check_optional(ranges.MAX_BANDWIDTH, self.max_bandwidth)
        ranges.check_optional(ranges.MAX_CONTROL, self.max_control)
        ranges.check_optional(ranges.MAX_STEP, self.max_step)


@dataclass(frozen=True)
class Specifications:
    tracking: bool
    band: float
    settling_time: float | None
    overshoot: float | None
    plant_type: int
    controller_type: int
    zeta: float
    phase_margin: float             # degrees, target
    wc_min: float                   # rad/s, from the settling time
    sigma_min: float                # dominant poles left of −σ
    wc_max: float                   # rad/s (inf when unbounded)
    wc_max_reason: str
    wc_unstable: float              # rad/s lower bound from unstable poles (0 when none)
    rhp_zeros: tuple[complex, ...]
    unstable_poles: tuple[complex, ...]
    undershoot_bound: float         # unavoidable undershoot for the settling time (RHP zero)
    feasible: bool
    conflicts: tuple[str, ...]
    limits: Limits
    steps: tuple[Step, ...] = field(default_factory=tuple)
    time_unit: str = "s"            # the model's: frequencies are rad per this unit
    step_definition: str = "setpoint"   # setpoint.response: "setpoint" or "matlab" (stepinfo)

    @property
    def wc_low(self) -> float:
        return max(self.wc_min, self.wc_unstable)

    @property
    def ratio(self) -> float:
        """How close the required crossover sits to the plant's limit (1 = at the limit)."""
        return self.wc_low / self.wc_max if np.isfinite(self.wc_max) else 0.0


def zeta_from_overshoot(mp: float) -> float:
    if mp <= 0:
        return 1.0
    L = math.log(mp)
    return -L / math.sqrt(math.pi ** 2 + L ** 2)


def phase_margin_from_zeta(z: float) -> float:
    """Exact for L = ω_n²/(s(s + 2ζω_n)): PM = atan(2ζ / sqrt(sqrt(1 + 4ζ⁴) − 2ζ²))."""
    return math.degrees(math.atan(2 * z / math.sqrt(math.sqrt(1 + 4 * z ** 4) - 2 * z ** 2)))


def reachable(plant, T: float, points: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """t and R(t) = |D| + ∫₀ᵗ |g(τ)| dτ on [0, T], g the impulse response from the input to
    the controlled output of the linear plant: the most any input with |δu| ≤ 1 can move
    the output by time t (the input u(τ) = sgn g(t − τ) attains it)."""
    from scipy.linalg import expm
    A, B = plant.A, plant.B[:, :1]     # the manipulated input, the controlled output
    c = plant.C[0]
    d = abs(float(plant.D[0, 0]))
    t = np.linspace(0.0, T, points)
    P = expm(A * (t[1] - t[0]))
    x, g = B[:, 0].copy(), np.empty(points)
    for k in range(points):
        g[k] = c @ x
        x = P @ x
    a = np.abs(g)
    return t, d + np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * np.diff(t))])


def specifications(req, G, limits: Limits | None = None, *,
                   loop_zeros=None, plant=None, disturbance=None,
                   time_unit: str = "s", step_definition: str = "setpoint",
                   output: str | None = None) -> Specifications:
    """``req``: the model's Requirements; ``G``: the plant's transfer function u → y
    (zeros, poles, type, bode_gain); ``output``: y's name for the texts (default G.output).
    ``loop_zeros``: the right-half-plane zeros that remain when the controller reads every
    measured output (the zeros of G common to all of them); None: G's own.  An unstable
    pole is stabilized through whatever the controller measures, so the bounds that pit
    it against a zero use these; the tracked output's bandwidth is still bounded by G's.
    ``plant``: the linear plant (design.closed_loop.plant_from_linear), to bound what max_control allows.
    ``disturbance``: (name, type) of the disturbance channel to the output that is
    verified with a step: a constant disturbance must die out too.
    ``time_unit``: the model's, for the texts (rad per unit)."""
    from ..response import check_definition
    check_definition(step_definition)
    out = output or G.output
    rad = f"rad/{time_unit}"
    limits = limits or Limits(req.max_bandwidth, req.max_control, req.max_step)
    steps: list[Step] = []
    conflicts: list[str] = []
    s, t_, Ts, b, Mp, wc, z_, p_ = sp.symbols("s t T_s b M_p omega_c z p", positive=True)
    tracking = req.tracking == "step"
    zeros = [complex(z) for z in G.zeros]
    poles = [complex(p) for p in G.poles]
    # Zeros at the origin, including those cancelled against hidden modes (the
    # cart-pole's θ channel): they block any constant output.
    origin_zeros = sum(1 for z in zeros if abs(z) < 1e-9) + sum(
        1 for c in getattr(G, "cancelled", ()) if abs(c) < 1e-9)
    ptype = int(G.type)
    if tracking:
        ctype = max(0, 1 - ptype)
        steps.append(Step.of(
            "Static specification: controller type",
            f"Zero steady-state error to steps needs a type-1 loop L = C·G. The plant is of type "
            f"{ptype}, so the controller has t = max(0, 1 − {ptype}) = {ctype} pole(s) at the origin.",
            Relation(sp.Symbol("t"), sp.Max(0, 1 - sp.Integer(ptype))),
            Relation(sp.Symbol("C(s)"), sp.Symbol("K_c") / s ** ctype * sp.Function("C_0")(s))))
        if origin_zeros:
            conflicts.append(
                f"the plant has {origin_zeros} zero(s) at s = 0 (transfer function or hidden "
                f"modes): a constant {out} ≠ 0 is not an equilibrium with bounded states, and "
                f"an integrator in the loop would cancel that zero (internally unstable). Zero "
                f"steady-state error to steps is impossible; set tracking = \"none\" to regulate "
                f"{out} against disturbances instead")
    else:
        ctype = 0
        steps.append(Step.of("Static specification", "tracking = \"none\": no integrator is "
                             "required; the loop only has to be stable and reject disturbances."))
    if disturbance is not None and not origin_zeros and disturbance[1] >= 0:
        dname, dtype = disturbance
        need = max(0, dtype - ptype + 1)
        if need > ctype:
            steps.append(Step.of(
                "Static specification: constant disturbance",
                f"A constant {dname} reaches {out} through a channel of type {dtype}; its "
                f"effect dies out (the verification wants {out} back within the band of its "
                f"peak deviation) only if C·G has more poles at the origin: t + {ptype} > {dtype}, "
                f"so the controller has t = {need} pole(s) at the origin.",
                Relation(sp.Symbol("t"), sp.Max(0, sp.Integer(dtype) - ptype + 1))))
            ctype = need
    zeta = zeta_from_overshoot(req.overshoot) if req.overshoot is not None else 0.7
    pm = phase_margin_from_zeta(zeta)
    if req.overshoot is not None:
        steps.append(Step.of(
            "Overshoot → damping → phase margin",
            f"M_p ≤ {req.overshoot:g} for a dominant pair gives ζ ≥ {zeta:.3f}; a loop with "
            f"that damping has a phase margin of {pm:.1f}° (≈ 100·ζ).",
            Relation(sp.Symbol("zeta"), -sp.log(Mp) / sp.sqrt(sp.pi ** 2 + sp.log(Mp) ** 2)),
            Relation(sp.Symbol("M_phi"), sp.atan(2 * sp.Symbol("zeta") / sp.sqrt(
                sp.sqrt(1 + 4 * sp.Symbol("zeta") ** 4) - 2 * sp.Symbol("zeta") ** 2)))))
    band = req.settling_band
    if req.settling_time is not None:
        k = math.log(1.0 / band)
        wc_min = k / req.settling_time
        sigma = k / req.settling_time
        steps.append(Step.of(
            "Settling time → crossover frequency and dominant-pole region",
            f"With a dominant pole the error decays as e^(−ω_c t): it stays within "
            f"{100 * band:g} % after T_s = ln(1/b)/ω_c, so T_s ≤ {req.settling_time:g} needs "
            f"ω_c ≥ ln(1/{band:g})/{req.settling_time:g} = {wc_min:.4g} {rad} (the exam's "
            f"ω_T > 3/T_a for 5 %). A dominant pair needs ζω_n ≥ {sigma:.4g}: closed-loop poles "
            f"left of Re s = −{sigma:.4g}.",
            Relation(wc, sp.log(1 / b) / Ts, "≥"),
            Relation(sp.Symbol("zeta") * sp.Symbol("omega_n"), sp.log(1 / b) / Ts, "≥")))
    else:
        wc_min = sigma = 0.0
    rhp_z = tuple(z for z in zeros if z.real > 1e-9)
    unst = tuple(p for p in poles if p.real > 1e-9)
    wc_max, why = math.inf, ""
    if rhp_z:
        zmin = min(abs(z) for z in rhp_z)
        wc_max, why = zmin / 2, f"the right-half-plane zero at {zmin:.4g}"
        steps.append(Step.of(
            "Right-half-plane zero bounds the bandwidth",
            f"The zero at s = {zmin:.4g} adds the lag of the all-pass (z − s)/(z + s), "
            f"2·atan(ω/z): 53° at ω = z/2. A usable phase margin keeps ω_c ≲ z/2 = "
            f"{zmin / 2:.4g} {rad}, and the step response must undershoot.",
            Relation(wc, z_ / 2, "≲")))
    if limits.max_bandwidth is not None and limits.max_bandwidth < wc_max:
        wc_max, why = limits.max_bandwidth, "the user's max_bandwidth"
    zl = rhp_z if loop_zeros is None else tuple(complex(z) for z in loop_zeros if z.real > 1e-9)
    wc_loop, why_loop = (min(abs(z) for z in zl) / 2, f"the right-half-plane zero at "
                         f"{min(abs(z) for z in zl):.4g}") if zl else (math.inf, "")
    if limits.max_bandwidth is not None and limits.max_bandwidth < wc_loop:
        wc_loop, why_loop = limits.max_bandwidth, "the user's max_bandwidth"
    wcu = 0.0
    if unst:
        pmax = max(abs(p) for p in unst)
        wcu = 2 * pmax
        steps.append(Step.of(
            "Unstable pole needs bandwidth",
            f"The unstable pole at {pmax:.4g} must be overtaken by the loop: ω_c ≳ 2p = "
            f"{wcu:.4g} {rad} (and the inner loop or the state feedback must move it).",
            Relation(wc, 2 * p_, "≳")))
        if zl and min(abs(z) for z in zl) < 2 * pmax:
            conflicts.append(
                f"an unstable pole at {pmax:.4g} and a right-half-plane zero at "
                f"{min(abs(z) for z in zl):.4g} closer than a factor 2: robust stabilization "
                f"with a useful margin is impossible (the sensitivity peak grows as "
                f"(z + p)/(z − p))")
        elif rhp_z and min(abs(z) for z in rhp_z) < 2 * pmax:
            steps.append(Step.of(
                "The other measured outputs stabilize",
                f"{out} has a right-half-plane zero at {min(abs(z) for z in rhp_z):.4g}, "
                f"closer than 2p to the unstable pole: a loop reading only {out} could not "
                f"stabilize robustly, but the other measured outputs do not share that zero, so "
                f"the stabilizing feedback reads them (ω_c ≳ 2p applies to that loop) and the "
                f"zero only bounds how fast {out} follows the reference."))
    under = 0.0
    if rhp_z and req.settling_time is not None:
        zr = min(z.real for z in rhp_z if abs(z.imag) < 1e-9) if any(
            abs(z.imag) < 1e-9 for z in rhp_z) else None
        if zr:
            under = (1 - band) / math.expm1(zr * req.settling_time)
            steps.append(Step.of(
                "Unavoidable undershoot",
                f"Any stable loop with a real zero at {zr:.4g} that settles within "
                f"{100 * band:g} % in T_s undershoots by at least (1 − b)/(e^(z·T_s) − 1) = "
                f"{100 * under:.3g} % (Middleton's bound).",
                Relation(sp.Symbol("U"), (1 - b) / (sp.exp(z_ * Ts) - 1), "≥")))
    mc = limits.max_control
    if tracking and mc is not None and req.reference:
        r = abs(req.reference)
        if ptype == 0 and G.bode_gain and math.isfinite(G.bode_gain) and r / abs(G.bode_gain) > mc:
            conflicts.append(
                f"holding {out} at a step of {req.reference:g} takes |δu| = r/|G(0)| = "
                f"{r / abs(G.bode_gain):.4g} at steady state, more than max_control = {mc:g}")
        elif plant is not None and req.settling_time is not None:
            tr, R = reachable(plant, req.settling_time)
            need = (1 - band) * r
            hit = np.flatnonzero(mc * R >= need)
            steps.append(Step.of(
                "Control bound → fastest response",
                f"With |δu| ≤ {mc:g} the output can move at most max_control·(|D| + ∫₀ᵗ|g(τ)|dτ) "
                f"by time t (g the impulse response of the linear plant); reaching "
                f"{100 * (1 - band):g} % of the step {req.reference:g} "
                + (f"is possible from t = {tr[hit[0]]:.4g} on." if hit.size else
                   f"is not possible within T_s = {req.settling_time:g}.")))
            if not hit.size:
                conflicts.append(
                    f"with |δu| ≤ max_control = {mc:g} the linear plant cannot bring {out} "
                    f"within {100 * band:g} % of the step {req.reference:g} in T_s = "
                    f"{req.settling_time:g}: by then the most any bounded input can move it is "
                    f"{mc * R[-1]:.4g} (max_control·∫|g|, g the impulse response), short of "
                    f"{need:.4g}")
    low = max(wc_min, wcu)
    over = [c for c in ((wc_min, "settling time", wc_max, why),
                        (wcu, "unstable pole", wc_loop, why_loop)) if c[0] > c[2]]
    if over:
        need, what, cap, because = max(over, key=lambda c: c[0])
        # the next step, in the user's terms: the settling time that bound allows
        nxt = (f"; relax settling_time to about {math.log(1.0 / band) / cap:.3g} {time_unit} "
               f"or more (ln(1/b)/ω_c at that limit)" if what == "settling time"
               and cap > 0 and math.isfinite(cap) else "")
        conflicts.append(
            f"the requirements need a crossover of at least {need:.4g} {rad} "
            f"({what}), but {because} limits it to about {cap:.4g} {rad}" + nxt)
    if np.isfinite(wc_max) and low > 0:
        steps.append(Step.of(
            "How close to the limit",
            f"Required crossover {low:.4g} {rad} against a limit of {wc_max:.4g} {rad} ({why}): "
            f"the design sits at {100 * low / wc_max:.0f} % of the limit."))
    return Specifications(
        tracking, band, req.settling_time, req.overshoot, ptype, ctype, zeta, pm, wc_min,
        sigma, wc_max, why, wcu, rhp_z, unst, under, not conflicts, tuple(conflicts), limits,
        tuple(steps), time_unit, step_definition)
