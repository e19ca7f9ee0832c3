"""The designer's loop on real hardware: what changes when the controller is
sampled, the loop has dead times, or the actuator saturates.

* design: the continuous search runs on the plant with its dead time — and, for a
  sampled controller, the hold's and the computation delay's lag Ts·(½ + d) — as a
  Padé approximant of stated order (its right-half-plane zeros bound the bandwidth
  as the delay does);
* realization: the continuous result is discretized by the chosen method
  (Tustin prewarped at the crossover), so the controller delivered is discrete;
* verification: margins and steps of the discrete loop on the plant sampled
  through a zero-order hold with its exact dead time (design.sampling.zoh_plant),
  and the nonlinear check as a sampled-data simulation (setpoint.sim.sampled) with
  the actuator's limits — with anti-windup when a controller with integral action
  saturates, the step without it kept for the report;
* a design that fails sampled, delayed or saturated says what would meet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..controller import Controller
from ..errors import SetpointError
from ..hardware import Hardware, Sampling
from ..steps import Step
from ..lti import Margins, StateSpace
from ..lti.discrete import pade
from .closed_loop import margins, plant_from_linear, with_input_delay
from .sampling import (PADE_ORDER, SampleTimeChoice, c2d, propose_sample_time,
                       sampling_lag, with_pade, zoh_plant)
from .verify import Check, Nonlinear

# A continuous controller verified against limits or dead times (no sample time
# given) runs in the sampled-data loop at this ω_c·Ts: a fast emulation whose hold
# costs 0.3° of phase, stated in the output.
EMULATION_OMEGA_TS = 0.01


@dataclass(frozen=True)
class LoopHardware:
    """The hardware one loop (``input`` → ``output``) runs on.  ``sampling`` has a
    sample time once one is known (given, or proposed: ``choice``)."""

    hardware: Hardware
    input: str
    output: str
    delay: float                         # the loop's dead time: input's + output's
    sampling: Sampling | None
    choice: SampleTimeChoice | None = None

    @property
    def discrete(self) -> bool:
        return self.sampling is not None

    @property
    def sample_time(self) -> float | None:
        return self.sampling.sample_time if self.sampling is not None else None

    @property
    def saturates(self) -> bool:
        a = self.hardware.actuator(self.input)
        return a is not None and a.limited

    def design_lag(self) -> float:
        """The dead time the continuous search sees: the loop's, plus the sampling's."""
        lag = self.delay
        if self.discrete and self.sample_time:
            lag += sampling_lag(self.sample_time, self.sampling.computation_delay)
        return lag


def loop_hardware(model, hardware: Hardware, input_: str, output: str) -> LoopHardware | None:
    """The loop's hardware, or None when it is ideal (the continuous design as before)."""
    if hardware is None or hardware.ideal:
        return None
    delay = hardware.delay(input_) + hardware.delay(output)
    return LoopHardware(hardware, input_, output, delay, hardware.sampling)


def with_sample_time(loop: LoopHardware, choice: SampleTimeChoice) -> LoopHardware:
    s = loop.sampling
    sampling = Sampling(choice.sample_time, s.method, s.computation_delay)
    return replace(loop, sampling=sampling, choice=choice,
                   hardware=replace(loop.hardware, sampling=sampling))


# ---------------------------------------------------------------- design plants
def design_plant(plant: StateSpace, lag: float) -> StateSpace:
    """The rational plant the continuous search shapes the loop on."""
    return with_pade(plant, lag, PADE_ORDER) if lag > 0 else plant


def design_transfer(Gt, lag: float):
    """G(s)·Padé(lag): the transfer function the specifications read (its zeros,
    poles; the static gain and type do not change)."""
    if lag <= 0:
        return Gt
    pn, pd = pade(lag, PADE_ORDER)
    num, den = np.polymul(Gt.num, pn), np.polymul(Gt.den, pd)
    zeros = tuple(Gt.zeros) + tuple(complex(z) for z in np.roots(pn))
    poles = tuple(Gt.poles) + tuple(complex(p) for p in np.roots(pd))
    return replace(Gt, num=tuple(num / den[0]), den=tuple(den / den[0]), zeros=zeros,
                   poles=poles, gain=float(num[np.flatnonzero(num)[0]] / den[0]),
                   minimum_phase=False, num_sym=None, den_sym=None, delay=0.0,
                   symbolic_note=f"with a Padé approximant of order {PADE_ORDER} of e^(−{lag:g}s)")


def design_step(loop: LoopHardware, unit: str) -> Step:
    parts = []
    if loop.delay:
        parts.append(f"the loop's dead time of {loop.delay:g} {unit}")
    if loop.discrete and loop.sample_time:
        d = loop.sampling.computation_delay
        parts.append(f"the zero-order hold's lag Ts/2{' and the computation delay Ts' if d else ''}"
                     f" = {sampling_lag(loop.sample_time, d):g} {unit} (Ts = {loop.sample_time:g})")
    return Step.of("Dead time in the design",
                   "The continuous search shapes the loop on the plant with " + " and ".join(parts)
                   + f", e^(−s·{loop.design_lag():g}) as a Padé approximant of order {PADE_ORDER} "
                   "(its right-half-plane zeros bound the crossover as the delay does). The "
                   "verification uses the exact delay: margins with the phase −ωT, steps "
                   + ("of the plant sampled through a zero-order hold with the delay in whole "
                      "and fractional samples (no Padé)." if loop.discrete else
                      f"of the linear loop with the Padé approximant of order {PADE_ORDER} "
                      "(stated: the linear step is rational), and of the nonlinear loop with the "
                      "exact delay (a history buffer in the sampled-data core)."))


# ---------------------------------------------------------------- realization
def realize(K: Controller, loop: LoopHardware, crossover: float) -> Controller:
    """The controller the hardware runs: discretized at the loop's sample time by its
    method (Tustin prewarped at ``crossover``); a discrete one as it is."""
    if K.discrete or not loop.discrete:
        return K
    return c2d(K, loop.sample_time, loop.sampling.method,
               prewarp=crossover if math.isfinite(crossover) else None)


def delivered_controller(analysis, K: Controller, hardware: Hardware,
                         input_: str | None = None, output: str | None = None
                         ) -> Controller:
    """The discrete controller the design verifies for a continuous K on ``hardware``
    (c2d by its method, Tustin prewarped at the loop's crossover on the plant with its
    dead time and the hold's lag): what an export must run to be the verified one."""
    if K.discrete or hardware.sampling is None or hardware.sampling.sample_time is None:
        return K
    lin = analysis.linear
    output = output or K.inputs[1]
    input_ = input_ or K.outputs[0]
    loop = loop_hardware(analysis.model, hardware, input_, output)
    p = plant_from_linear(lin, input_, output, tuple(K.inputs[1:]))
    wc = margins(design_plant(p, loop.design_lag()), K).crossover
    return realize(K, loop, wc)


def verification_plants(loop: LoopHardware, single: StateSpace, full: StateSpace
                        ) -> tuple[StateSpace, StateSpace, StateSpace, StateSpace]:
    """(single, full) for the linear checks and (single, full) for the margins:
    discrete, both the ZOH-sampled plant with the exact dead time; continuous,
    the Padé plant for steps and the exact-delay plant for margins."""
    if loop.discrete:
        d = loop.sampling.computation_delay
        s, f = (zoh_plant(p, loop.sample_time, loop.delay, d) for p in (single, full))
        return s, f, s, f
    s, f = (design_plant(p, loop.delay) for p in (single, full))
    return s, f, with_input_delay(single, loop.delay), with_input_delay(full, loop.delay)


def emulated(loop: LoopHardware, K: Controller, crossover: float
             ) -> tuple[Hardware, Controller]:
    """The hardware and controller of the sampled-data check: the loop's own when it
    is discrete; a continuous controller under limits or a delay in a fast sampled
    loop (ω_c·Ts = EMULATION_OMEGA_TS, Tustin)."""
    if K.discrete:
        return loop.hardware, K
    wc = crossover if math.isfinite(crossover) and crossover > 0 else 1.0
    ts = float(f"{EMULATION_OMEGA_TS / wc:.2g}")
    if loop.delay:      # a dead time shorter than the step would be rounded by the loop
        ts = min(ts, loop.delay / 4)
    hw = replace(loop.hardware, sampling=Sampling(ts, "tustin", 0))
    return hw, c2d(K, ts, "tustin", prewarp=wc)


# ---------------------------------------------------------------- anti-windup
def integral_action(K: Controller) -> bool:
    """A pole at s = 0 (z = 1): the controller integrates."""
    if not K.order:
        return False
    p = K.system.poles
    return bool(np.any(np.abs(p - (1.0 if K.discrete else 0.0)) < 1e-7))


def choose_anti_windup(K: Controller):
    """Back-calculation when it can be had (the Hanus conditioning: the gain
    L = B_e/D_e makes the states those the limited command would have produced;
    it needs D_e ≠ 0 and the controller's zeros inside the unit circle), else
    conditional integration.  Returns (AntiWindup, why)."""
    from ..sim.sampled import AntiWindup
    k = K.system
    b, d = k.B[:, 1:2], float(k.D[0, 1]) if k.D.shape[1] > 1 else 0.0
    if abs(d) > 1e-12:
        L = b / d
        zeros = np.linalg.eigvals(k.A - L @ k.C)
        if np.all(np.abs(zeros) < 1 - 1e-9):
            return AntiWindup("back-calculation", L), (
                "back-calculation (Hanus conditioning): the controller's states are fed "
                "the difference between the limited and the unlimited command through "
                "L = B_e/D_e, so they follow the command the actuator really gives; the "
                "controller's zeros (" + ", ".join(f"{z:.3g}" for z in zeros)
                + ") are inside the unit circle")
    return AntiWindup("conditional"), (
        "conditional integration: the controller's states are held while the command is "
        "past a limit and the update would push it further (back-calculation through "
        "L = B_e/D_e needs D_e ≠ 0 and zeros inside the unit circle, which this "
        "controller does not have)")


# ---------------------------------------------------------------- the nonlinear check
class SampledNonlinear(Nonlinear):
    """The nonlinear check as the hardware runs it: the sampled-data loop of
    setpoint.sim.sampled, the actuator's limits, dead times and quantization.
    A controller with integral action that saturates gets anti-windup from then on
    (``anti_windup``, ``why``); ``without`` keeps the check it replaced."""

    def __init__(self, op, K: Controller, sp_, output: str, input_: str,
                 ybar: float, hardware: Hardware):
        super().__init__(op, K, sp_, output, input_, ybar)
        from ..sim.sampled import DiscreteLaw
        self.hardware = hardware
        k = K.system
        self.law = DiscreteLaw(k.A, k.B, k.C, k.D, K.inputs, K.outputs, K.sample_time)
        self.anti_windup = None
        self.why = ""
        self.without: Check | None = None
        self.last = None
        self.integral = integral_action(K)

    def run(self, amplitude: float, T: float, disturbance: dict | None = None, points=None,
            t_eval=None):
        from ..sim.sampled import simulate_sampled
        self.runs += 1
        ref = 0.0 if disturbance else amplitude
        n = points or min(8001, max(int(T / self.law.dt) + 1, 1001))
        self.last = simulate_sampled(self.op, self.law, self.hardware, reference=ref,
                                     t_final=T, disturbance=disturbance, points=n,
                                     anti_windup=self.anti_windup)
        return self.last.trajectory

    def _evaluator(self, amplitude: float, disturbance: dict | None):
        return None                  # the figures are read on the output grid

    def check(self, amplitude: float, *, disturbance: str | None = None, kind="nonlinear") -> Check:
        c = super().check(amplitude, disturbance=disturbance, kind=kind)
        if self.anti_windup is None and self.integral and self.last is not None \
                and self.last.saturated:
            self.anti_windup, self.why = choose_anti_windup(self.K)
            self.without = c
            c = super().check(amplitude, disturbance=disturbance, kind=kind)
        return c

    def peak_command(self) -> tuple[float, float]:
        """The unlimited command's range in the last run (absolute units)."""
        u = np.asarray(self.last.unlimited)[:, 0] if self.last is not None else np.zeros(1)
        return float(np.min(u)), float(np.max(u))


# ---------------------------------------------------------------- the report
@dataclass(frozen=True)
class HardwareReport:
    """What the hardware changed in the design, for the text, the JSON and the report."""

    sample_time: float | None
    method: str | None
    computation_delay: int
    delay: float
    pade_order: int | None
    choice: SampleTimeChoice | None
    emulation_sample_time: float | None     # a continuous K checked as a fast sampled loop
    anti_windup: str | None                 # "back-calculation", "conditional" or None
    anti_windup_why: str = ""
    anti_windup_gain: tuple[tuple[float, ...], ...] | None = None
    without_anti_windup: Check | None = None
    continuous_margins: Margins | None = None   # the continuous design before sampling
    notes: tuple[str, ...] = ()
    actuator: dict = field(default_factory=dict)
    # the continuous controller before c2d, and the frequency Tustin was prewarped at
    # (the MATLAB/Octave script repeats the c2d)
    continuous_controller: Controller | None = field(default=None, repr=False)
    prewarp: float | None = None

    def to_json(self) -> dict:
        return {
            "sample_time": self.sample_time, "discretization": self.method,
            "computation_delay": self.computation_delay, "delay_s": self.delay,
            "pade_order": self.pade_order,
            "proposed_sample_time": None if self.choice is None else {
                "sample_time": self.choice.sample_time, "crossover_rad_s": self.choice.crossover,
                "omega_c_ts": self.choice.crossover * self.choice.sample_time,
                "phase_cost_deg": self.choice.phase_cost_deg, "reason": self.choice.reason},
            "emulation_sample_time": self.emulation_sample_time,
            "anti_windup": None if self.anti_windup is None else {
                "method": self.anti_windup, "why": self.anti_windup_why,
                "gain": None if self.anti_windup_gain is None else
                [list(r) for r in self.anti_windup_gain],
                "without": None if self.without_anti_windup is None
                else self.without_anti_windup.to_json()},
            "continuous_margins": None if self.continuous_margins is None
            else self.continuous_margins.to_json(),
            "notes": list(self.notes)}


def what_would_meet(loop: LoopHardware, nl: SampledNonlinear, chk: Check, lin_ok: bool,
                    retry, unit: str) -> list[str]:
    """Notes for a failing loop: a shorter Ts that meets (``retry(ts)`` designs and
    checks there, True when it meets), or the actuator range the unlimited loop
    used (the limit that would meet).  ``retry`` None: a given controller, whose
    sample time is not ours to change."""
    notes = []
    if nl.last is not None and nl.last.saturated:
        lo, hi = nl.peak_command()
        a = loop.hardware.actuator(loop.input)
        free = replace(loop.hardware, actuators=tuple(
            x for x in loop.hardware.actuators if x.input != loop.input))
        try:
            nl_free = SampledNonlinear(nl.op, nl.K, nl.sp, nl.output, nl.input, nl.ybar, free)
            ok = nl_free.check(chk.amplitude).meets
            lo, hi = nl_free.peak_command()
        except SetpointError:
            ok = False
        if ok:
            notes.append(f"the actuator saturates (limits [{a.min:g}, {a.max:g}]); the same "
                         f"loop without the limits meets, commanding {loop.input} over "
                         f"[{lo:.4g}, {hi:.4g}]: an actuator with that range would meet")
            return notes                # the sampling is not what fails
        else:
            notes.append(f"the actuator saturates (limits [{a.min:g}, {a.max:g}]); the loop "
                         "fails without the limits too")
    if retry is not None and loop.discrete and loop.sample_time and not (chk.meets and lin_ok):
        for k in (2, 4, 8):
            ts = loop.sample_time / k
            try:
                if retry(ts):
                    notes.append(f"sampled every {ts:g} {unit} (Ts/{k}) the design meets")
                    break
            except SetpointError:
                continue
        else:
            notes.append(f"down to Ts/8 = {loop.sample_time / 8:g} {unit} no sample time meets")
    return notes
