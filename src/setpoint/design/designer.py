"""`design(analysis)`: requirements → specifications → candidate controllers →
refinement → verification, with every decision recorded as a Step."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .. import ranges
from .._stage import of_analysis, stage
from ..controller import Controller, inner_outer, unity
from ..errors import DesignError, ModelError
from ..presentable import Presentable
from ..specs import Requirements
from ..steps import Step
from ..lti import Margins, StateSpace
from . import closed_loop as cloop
from .inner import StateFeedback, inner_loop
from .loopshape import NOTCH_REACH, first_cut, resonances, target_crossover
from .refine import MS_BOUND, TARGET, Evaluator, refine
from .specs import Limits, Specifications, specifications
from ..lti import TransferFunction
from .verify import Check, MaxStep, Nonlinear, linear_check, linear_disturbance_check, max_step
from .hardware_loop import (EMULATION_OMEGA_TS, HardwareReport, LoopHardware, SampledNonlinear, design_plant,
                            design_step, design_transfer, emulated, loop_hardware, realize,
                            verification_plants, what_would_meet, with_sample_time)
from .sampling import PADE_ORDER, SampleTimeChoice, pade_speed, propose_sample_time
from .pid import N_FILTER, PIDFamily, PIDForm, pid_form
from ..lti.discrete import prewarp_frequency
from ..hardware import Hardware


@dataclass(frozen=True)
class Candidate:
    label: str
    structure: str
    controller: Controller
    score: float
    ratios: dict
    C: TransferFunction | None = None
    Ci: TransferFunction | None = None
    Gi: TransferFunction | None = None
    steps: tuple[Step, ...] = ()
    worst: float = math.inf          # worst requirement ratio on the linear loop
    soft: dict = field(default_factory=dict)


@dataclass(frozen=True, repr=False)
class Design(Presentable):
    """A controller designed (or checked) and verified; ``repr`` is one line, Jupyter
    shows the report's design sections (setpoint.presentable)."""

    model_name: str
    input: str
    output: str
    G: TransferFunction
    specs: Specifications
    structure: str
    controller: Controller
    C: TransferFunction | None
    Ci: TransferFunction | None
    Gi: TransferFunction | None
    margins: Margins
    poles: tuple[complex, ...]
    linear: Check | None
    nonlinear: Check
    max_step: MaxStep | None
    disturbance: Check | None
    meets: bool
    verdict: str
    explanation: tuple[str, ...]
    candidates: tuple[tuple[str, float, bool], ...]
    checked_only: bool
    plant: StateSpace = field(repr=False, default=None)
    steps: tuple[Step, ...] = ()
    seconds: float = 0.0
    linear_disturbance: Check | None = None   # regulation: the linear loop on the disturbance step
    time_unit: str = "s"                      # the model's, for labels
    analysis: object = field(default=None, repr=False, compare=False)   # what was designed on
    disturbance_basis: str = ""               # where the disturbance step's size comes from
    hardware: HardwareReport | None = None    # sampled, delayed or limited: what it changed
    pid: PIDForm | None = None                # C(s) in PID form, when it is a PID

    def to_control(self):
        """The controller K(s) as a python-control StateSpace (Controller.to_control)."""
        return self.controller.to_control()

    def to_json(self) -> dict:
        """The ``setpoint.design/1`` document of ``setpoint design --json``."""
        from .render import to_json
        return to_json(self)


def analysis_for_design(model):
    """The stages the designer needs (operating point, linearization, transfer
    functions), without the symbolic free evolution it never reads."""
    from ..analysis import Analysis
    from ..equilibrium import find_operating_point
    from ..linearize import linearize
    from ..transfer import transfer_functions
    op = find_operating_point(model)
    lin = linearize(op)
    return Analysis(model, op, lin, None, transfer_functions(lin))


def _hidden_unstable(A, G: TransferFunction) -> list[complex]:
    """Eigenvalues of A with Re ≥ 0 that are not poles of G (hidden by cancellation)."""
    poles = list(G.poles)
    out = []
    for lam in sorted(np.linalg.eigvals(np.asarray(A, float)), key=lambda z: z.real):
        hit = next((p for p in poles if abs(p - lam) <= 1e-6 * max(1.0, abs(lam))), None)
        if hit is not None:
            poles.remove(hit)
        elif lam.real >= -1e-9:
            out.append(complex(lam))
    return out


def _disturbance_step(analysis, dist: str, output: str, reference: float,
                      given: float | None) -> tuple[float, str]:
    """The disturbance step the verification uses, and where its size comes from."""
    if given is not None:
        return given, "--disturbance-step"
    w0 = analysis.op.values.get(dist, 0.0)
    if w0:
        return 0.1 * abs(w0), f"10 % of the nominal {dist} = {w0:.4g}"
    a = _disturbance_scale(analysis, dist, output, reference)
    if a == 1.0:
        return a, (f"a unit step: {dist} is 0 at the operating point and reaches {output} "
                   "without a finite static gain; set it with --disturbance-step")
    return a, (f"the step that moves {output} by 10 % of the reference open loop ({dist} is 0 "
               "at the operating point); set it with --disturbance-step")


def _disturbance_scale(analysis, dist: str, output: str, reference: float) -> float:
    """A disturbance step of the plant's own size when its nominal value is 0: the
    step whose open-loop static effect on the output is 10 % of the reference step
    (a unit step of a leak of 1 m³/s empties a tank of 0.02 m²).  Without a finite,
    non-zero static gain (an integrator, a zero at the origin), a unit step."""
    for g in analysis.transfer:
        if g.kind == "disturbance" and g.input == dist and g.output == output:
            if g.type == 0 and g.bode_gain != 0 and math.isfinite(g.bode_gain):
                return 0.1 * abs(reference) / abs(g.bode_gain)
    return 1.0


def _disturbance_type(analysis, dist: str, output: str) -> int | None:
    """The type of the disturbance-to-output channel (None when it does not reach it)."""
    for g in analysis.transfer:
        if g.kind == "disturbance" and g.input == dist and g.output == output:
            return int(g.type) if np.any(np.asarray(g.num, float)) else None
    return None


def _needs_inner(G: TransferFunction) -> bool:
    for p in G.poles:
        if p.real > 1e-9 or (abs(p.real) <= 1e-9 and abs(p.imag) > 1e-9):
            return True
    return False


def effort_scale(G: TransferFunction, ubar: float, amplitude: float, tracking: bool) -> float | None:
    """The natural size of δu: the operating input plus, for a reference step, the static
    effort r/|G(0)| (finite for a type-0 plant).  None when both vanish (the refinement
    then measures effort against the first cut)."""
    scale = abs(ubar)
    if tracking and G.type == 0 and G.bode_gain and math.isfinite(G.bode_gain):
        scale += abs(amplitude / G.bode_gain)
    return scale if scale > 0 and math.isfinite(scale) else None


def _loopshape_candidates(G: TransferFunction, plant, sp_, amplitude, wrap, label, dist, escale=None,
                          reject=None, approximant=0.0):
    out = []
    cuts = []
    # A controller zero on a slow plant pole leaves that pole in the response to a
    # disturbance entering before it (a load torque, a leak): when one is to be
    # rejected, the family that keeps its zeros free is tried as well.
    variants = [(True, False, False), (True, True, False)] + (
        [(False, False, False)] if reject is not None else [])
    # lightly damped poles up to past the crossover (a flexible mode): a notch on them
    if resonances(G.poles, NOTCH_REACH * target_crossover(sp_, G)):
        variants.append((True, False, True))
    for cp, cz, nt in variants:
        lab = (label + (", zeros cancelled" if cz else "") + ("" if cp else ", no cancellation")
               + (", notch" if nt else ""))
        shape, st = first_cut(G, sp_, cancel_zeros=cz, cancel_poles=cp, notch=nt, label=lab)
        key = (shape.cancel_poles_of_plant, shape.cancel_zeros_of_plant, shape.leads)
        if any(k == key for k, *_ in cuts):
            continue

        def build(x, shape=shape):
            C = shape.controller(x)
            return wrap(C)
        ev = Evaluator(plant, sp_, build, amplitude=amplitude, disturbance=dist,
                       speed=target_crossover(sp_, G), effort_scale=escale, reject=reject,
                       approximant=approximant)
        cuts.append((key, shape, st, ev, ev.score(shape.x)))
    cuts.sort(key=lambda c: c[4].value)
    for key, shape, st, ev, s0 in cuts[:2]:
        x, s = refine(ev, shape.x, maxiter=130)
        sh = shape.with_x(x)
        C = sh.controller()
        text = (f"First cut: objective {s0.value:.3g} (worst requirement ratio {s0.worst:.3g}); "
                f"after a Nelder–Mead search over the gain, lead corners and high-frequency pole "
                f"({ev.calls} linear simulations): {s.value:.3g} (" + _describe(s) + ").")
        out.append((sh, C, s, list(st) + [Step.of(f"Refinement ({shape.label})", text)]))
    return out


def _describe(s) -> str:
    """Requirement ratios and the soft terms of a Score, for the steps."""
    parts = [f"{k} {v:.2f}" for k, v in s.ratios.items()]
    if s.soft:
        parts.append("soft terms " + ", ".join(f"{k} {v:.3g}" for k, v in s.soft.items()))
    return ", ".join(parts)


@stage("the design", DesignError, subject=of_analysis,
       hint="check the requirements against the plant (e.g. a settling time far from its "
            "time constants), or give a controller in [controller]")
def design(analysis, *, requirements: Requirements | None = None, limits: Limits | None = None,
           controller: Controller | None = None, disturbance_step: float | None = None,
           verify_nonlinear: bool = True, stage=None,
           step_definition: str = "setpoint", hardware: Hardware | None = None,
           structure: str | None = None) -> Design:
    """``stage(name)``, when given, is called as each part begins (a progress line):
    the specifications, the controller search (not when a controller is checked),
    the verification and the largest-step search.  ``step_definition``: how the
    step figures are read (setpoint.response: "setpoint", or "matlab" for stepinfo's).
    ``hardware`` (default: the model's [actuator]/[sensor]/sample_time/delay): the
    loop is designed for it and verified as it runs (design.hardware_loop); a
    sample time of None ("auto") is proposed from a continuous design's crossover.
    ``structure="pid"``: the search is restricted to PIDs with a derivative filter
    (design.pid); whatever the structure, a PID result is also given in PID form."""
    if structure not in (None, "pid"):
        raise ModelError(f"unknown structure {structure!r}", hint="structure = \"pid\" or None")
    model = analysis.model
    req = requirements or model.sections.requirements
    hardware = hardware if hardware is not None else model.sections.hardware
    hw = None
    if req is not None:
        hw = loop_hardware(model, hardware, req.input or model.input_names[0],
                           req.output or model.output_names[0])
    kw = dict(requirements=requirements, limits=limits, controller=controller,
              disturbance_step=disturbance_step, verify_nonlinear=verify_nonlinear,
              stage=stage, step_definition=step_definition, structure=structure)
    if hw is not None and hw.discrete and hw.sample_time is None:
        if controller is not None and controller.discrete:
            hw = with_sample_time(hw, SampleTimeChoice(
                controller.sample_time, float("nan"), float("nan"),
                "the controller's own sample time"))
        else:
            first = _design(analysis, hw=replace(hw, sampling=None), **{
                **kw, "verify_nonlinear": False})
            choice = propose_sample_time(first.margins.crossover,
                                         hw.sampling.computation_delay, model.time_unit or "s")
            hw = with_sample_time(hw, choice)
    return _design(analysis, hw=hw, **kw)


def _design(analysis, *, requirements: Requirements | None = None,
            limits: Limits | None = None, controller: Controller | None = None,
            disturbance_step: float | None = None, verify_nonlinear: bool = True, stage=None,
            step_definition: str = "setpoint", hw: LoopHardware | None = None,
            structure: str | None = None) -> Design:
    t0 = time.perf_counter()
    ranges.check_optional(ranges.DISTURBANCE_STEP, disturbance_step)
    stage = stage or (lambda name: None)
    stage("specifications")
    model = analysis.model
    req = requirements or model.sections.requirements
    if req is None:
        # the file lacks a section the command needs: a model error (exit 2), like a missing key
        raise ModelError("the model has no [requirements] section", file=model.source,
                          hint="add [requirements] settling_time, overshoot, tracking")
    output = req.output or model.output_names[0]
    input_ = req.input or model.input_names[0]
    Gt = analysis.tf(input_, output)
    G = Gt.numeric
    limits = limits or Limits(req.max_bandwidth, req.max_control, req.max_step)
    lin = analysis.linear
    single = cloop.plant_from_linear(lin, input_, output)
    full = cloop.plant_from_linear(lin, input_, output, tuple(model.output_names))
    single0, full0 = single, full              # without the dead time's approximant
    hw_steps: list[Step] = []
    fast = pade_speed(hw.design_lag()) if hw is not None else 0.0   # its Padé poles
    if hw is not None and hw.design_lag() > 0:
        single, full = (design_plant(p, hw.design_lag()) for p in (single, full))
        Gt = design_transfer(Gt, hw.design_lag())
        G = Gt.numeric
        hw_steps.append(design_step(hw, model.time_unit or "s"))
    kept = None
    if len(full.outputs) > 1:
        kept = cloop.zeros_kept(full, [z for z in G.zeros if z.real > 1e-9])
    dist_names = tuple(lin.disturbances)
    dtype = _disturbance_type(analysis, dist_names[0], output) if dist_names else None
    unit = model.time_unit or "s"
    sp_ = specifications(req, Gt, limits, loop_zeros=kept, plant=single,
                         disturbance=None if dtype is None else (dist_names[0], dtype),
                         time_unit=unit, step_definition=step_definition)
    steps: list[Step] = list(sp_.steps) + hw_steps
    explanation: list[str] = list(sp_.conflicts)
    tracking = sp_.tracking
    dist_amp, dist_basis = None, ""
    if dist_names:
        dist_amp, dist_basis = _disturbance_step(analysis, dist_names[0], output,
                                                 req.reference, disturbance_step)
    if not tracking and not dist_names:
        raise DesignError("tracking = \"none\" (regulation) needs a disturbance to reject",
                          hint="declare [model] disturbances, or use tracking = \"step\"")
    amplitude = req.reference
    dist_idx = None if tracking else 0
    # the disturbance the verification steps, when it reaches the output at all
    reject = 0 if tracking and dtype is not None else None
    eval_amp = amplitude if tracking else dist_amp
    hidden_bad = _hidden_unstable(lin.A, G)
    escale = effort_scale(G, analysis.op.values[input_], eval_amp, tracking)
    candidates: list[Candidate] = []
    pre_checked = None
    checked_only = controller is not None
    if controller is not None:
        plant = full if len(controller.inputs) - 1 > 1 else single
        if tuple(controller.inputs[1:]) != plant.outputs:
            plant = cloop.plant_from_linear(lin, input_, output, tuple(controller.inputs[1:]))
        K = controller
        # C(s) and Ci(s) in s (a C(z) is reported with the sampling: design.render)
        C, Ci = ((None, None) if controller.discrete else
                 (controller.transfer_function, controller.inner_transfer_function))
        structure = controller.structure
        Gi = G.feedback(Ci).minreal() if Ci is not None else None
        steps.append(Step.of("Controller under check", "The controller is given (--controller "
                             "or [controller]); it is verified, not designed."))
    elif sp_.conflicts and any("zero(s) at s = 0" in c for c in sp_.conflicts):
        raise DesignError(sp_.conflicts[0], values={"conflicts": sp_.conflicts},
                          hint="change the requirements: no controller can meet them")
    else:
        stage("controller search")
        if structure == "pid":
            if hidden_bad:
                raise DesignError(f"--structure pid: the {output}/{input_} transfer function "
                                  "hides unstable modes a PID on one output cannot move",
                                  hint="drop --structure pid (state feedback reads every "
                                       "output)")
            candidates.append(_pid_candidate(G, single, sp_, eval_amp, dist_idx, escale,
                                             reject, output, input_))
        elif hidden_bad:
            steps.append(Step.of(
                "Hidden modes", f"The {output}/{input_} transfer function hides the mode(s) "
                + ", ".join(f"{c:.4g}" for c in hidden_bad) + " (pole–zero cancellation): a "
                f"controller that reads only {output} cannot move them, so a single-loop design "
                f"cannot be internally stable; only state feedback on every measured output "
                f"({', '.join(model.output_names)}) is tried."))
        else:
            wrap_u = (lambda C: unity(C.num, C.den, output, input_))
            if not _needs_inner(G):
                for sh, C, s, st in _loopshape_candidates(G, single, sp_, eval_amp, wrap_u,
                                                          "C(s) on G", dist_idx, escale, reject,
                                                          fast):
                    candidates.append(Candidate(sh.label, "unity", wrap_u(C), s.value, s.ratios,
                                                C, None, None, tuple(st), s.worst, s.soft or {}))
            else:
                try:
                    Ci, Gi, st_i = inner_loop(G)
                    wrap_i = (lambda C, Ci=Ci: inner_outer(C.num, C.den, Ci.num, Ci.den, output, input_))
                    sp_i = specifications(req, Gi, limits, time_unit=unit,
                                          step_definition=step_definition, output=Gt.output)
                    sp_i = _with(sp_i, sp_)
                    for sh, C, s, st in _loopshape_candidates(Gi, single, sp_i, eval_amp, wrap_i,
                                                              "C(s) on G_i", dist_idx, escale,
                                                              reject, fast):
                        candidates.append(Candidate(sh.label, "inner-outer", wrap_i(C), s.value,
                                                    s.ratios, C, Ci, Gi, tuple(st_i + st),
                                                    s.worst, s.soft or {}))
                except DesignError as exc:
                    steps.append(Step.of("Inner loop", f"No inner loop: {exc.message}"))
        def feedback_family():
            speed = max(target_crossover(sp_, G), 1e-3)
            # the observer reads every measured output: the others may see the unstable
            # mode without the controlled output's right-half-plane zero (a cart-pole
            # moving its cart, the angle measured)
            sf = StateFeedback(full, tracking or sp_.controller_type > 0, speed)
            ev = Evaluator(sf.plant, sp_, sf, amplitude=eval_amp, disturbance=dist_idx,
                           speed=speed, effort_scale=escale, reject=reject, approximant=fast)
            return sf, ev

        def state_feedback() -> Candidate | None:
            try:
                sf, ev = feedback_family()
                # coarse scan of the control weight, then the 2-D search
                scan = [(ev.score((lr, math.log(100.0))), lr) for lr in np.arange(-8, 16, 2.0)]
                s0, lr0 = min(scan, key=lambda z: z[0].value)
                x, s = refine(ev, (lr0, math.log(100.0)), maxiter=120, step=1.0)
                K = sf(x)
                gains = sf.gains(x)
            except DesignError as exc:
                explanation.append(exc.message + (f" ({exc.hint})" if exc.hint else ""))
                return None
            text = (f"LQR on the plant{' augmented with ξ̇ = r − δy' if tracking else ''}: "
                    f"K = {np.array2string(gains[0], precision=4)}; observer gain L = "
                    f"{np.array2string(gains[1].ravel(), precision=4)} from the measured "
                    f"outputs {', '.join(sf.plant.outputs)}. Weights searched: objective "
                    f"{s.value:.3g}, worst requirement ratio {s.worst:.3g} (" + _describe(s)
                    + ").")
            return Candidate("observer-based state feedback", "state-feedback", K,
                             s.value, s.ratios, None, None, None,
                             (Step.of("State feedback with integral action and an "
                                      "observer" if tracking else
                                      "State feedback with an observer", text),),
                             s.worst, s.soft or {})

        def retuned_on_the_nonlinear_plant():
            """The state-feedback weights of the coarse scan, best linear objective first,
            each checked on the nonlinear model (and the linear one): the first that meets.
            The objective's own terms (sensitivity peak, pole region) are rules of thumb; on
            the ball and beam its best weights met on the linear model only, the angle
            swinging so far that the ball left, while gentler ones met on both."""
            try:
                sf, ev = feedback_family()
            except DesignError:
                return None, None
            scan = sorted(((ev.score((lr, lo)), (lr, lo)) for lr in np.arange(-8, 16, 2.0)
                           for lo in (0.0, math.log(100.0), math.log(1e4))),
                          key=lambda z: z[0].value)
            plant_sf = full if tuple(sf(scan[0][1]).inputs[1:]) == full.outputs else single
            tried = 0
            for s, x in scan:
                K = sf(x)
                if tracking and not linear_check(plant_sf, K, sp_, amplitude)[0].meets:
                    continue
                tried += 1
                chk = _nonlinear_check(analysis, K, sp_, output, input_, tracking, amplitude,
                                       dist_names, dist_amp, hw, plant_sf)
                if not chk.meets:
                    continue
                gains = sf.gains(x)
                text = (f"No candidate met on the nonlinear model, so the coarse scan of the "
                        f"state-feedback weights ({len(scan)} pairs) was ranked by the linear "
                        f"objective and checked on the nonlinear model in that order; "
                        f"{'the first' if tried == 1 else f'number {tried}'} of those meeting "
                        f"on the linear model meets: ρ_c = e^{x[0]:g}, ρ_o = e^{x[1]:.3g}. "
                        f"K = {np.array2string(gains[0], precision=4)}; observer gain L = "
                        f"{np.array2string(gains[1].ravel(), precision=4)}. Objective "
                        f"{s.value:.3g}, worst ratio {s.worst:.3g} (" + _describe(s) + ").")
                return Candidate("observer-based state feedback, retuned on the nonlinear model",
                                 "state-feedback", K, s.value, s.ratios, None, None, None,
                                 (Step.of("State feedback retuned on the nonlinear model",
                                          text),), s.worst, s.soft or {}), chk
            return None, None

        best = min((c.worst for c in candidates), default=math.inf)
        sf_tried = structure != "pid" and (best > 0.9 or _needs_inner(G) or hidden_bad)
        if sf_tried:
            c = state_feedback()
            if c is not None:
                candidates.append(c)
        if not candidates:
            raise DesignError("no controller structure applies: " + "; ".join(explanation),
                              hint="see the explanation above")
        # The refinement's objective ranks the candidates; the nonlinear check (one
        # simulation each) then vetoes: the best-ranked candidate that meets the
        # requirements on the nonlinear model wins, the others are not simulated.  When
        # none meets and state feedback was not tried (the loop-shaping candidates looked
        # good on the linear model), it is tried then.
        ranked = sorted(candidates, key=lambda c: c.score)
        chosen, pre_checked, verdicts = ranked[0], None, []
        # a single candidate is checked too: its check is the verification's (pre_checked)
        for c in ranked:
            chk = _nonlinear_check(analysis, c.controller, sp_, output, input_, tracking,
                                   amplitude, dist_names, dist_amp, hw, single)
            verdicts.append((c, chk.meets))
            if chk.meets:
                chosen, pre_checked = c, chk
                break
        if pre_checked is None and not sf_tried and structure != "pid":
            c = state_feedback()
            if c is not None:
                chk = _nonlinear_check(analysis, c.controller, sp_, output, input_,
                                       tracking, amplitude, dist_names, dist_amp, hw, full)
                candidates.append(c)
                ranked.append(c)
                verdicts.append((c, chk.meets))
                if chk.meets:
                    chosen, pre_checked = c, chk
        if pre_checked is None and structure != "pid":
            c, chk = retuned_on_the_nonlinear_plant()
            if c is not None:
                candidates.append(c)
                ranked.append(c)
                verdicts.append((c, True))
                chosen, pre_checked = c, chk
        if pre_checked is None:
            chosen = ranked[0]
        steps.extend(chosen.steps)
        if len(candidates) > 1:
            seen = {id(c): ok for c, ok in verdicts}
            steps.append(Step.of("Choice", "Candidates (objective: worst requirement ratio "
                                 f"clamped at {TARGET:g} plus robustness and effort terms, lower "
                                 "is better; then the nonlinear step): " + "; ".join(
                                     f"{c.label}: {c.score:.3g} (worst ratio {c.worst:.3g}"
                                     + ("" if id(c) not in seen else
                                        ", nonlinear " + ("meets" if seen[id(c)] else "fails"))
                                     + ")" for c in ranked)
                                 + f". Chosen: {chosen.label}."))
        K, C, Ci, Gi, structure = chosen.controller, chosen.C, chosen.Ci, chosen.Gi, chosen.structure
        plant = full if tuple(K.inputs[1:]) == full.outputs else single
    # ---------------------------------------------------------------- verification
    stage("verification on the linear and the nonlinear model")
    mplant = plant
    K_cont, cont_margins = K, None
    if hw is not None:
        cont_margins = cloop.margins(plant, K) if not K.discrete else None
        K = realize(K, hw, cont_margins.crossover if cont_margins else float("nan"))
        vs, vf, ms, mf = verification_plants(hw, single0, full0)
        if tuple(K.inputs[1:]) != vf.outputs and tuple(K.inputs[1:]) != vs.outputs:
            vs, vf, ms, mf = verification_plants(hw, *(2 * [cloop.plant_from_linear(
                lin, input_, output, tuple(K.inputs[1:]))]))
        plant, mplant = (vf, mf) if tuple(K.inputs[1:]) == vf.outputs else (vs, ms)
    lin_check, cl = (linear_check(plant, K, sp_, amplitude) if tracking else (None, cloop.close(plant, K)))
    poles = tuple(sorted((complex(p) for p in cl.poles), key=lambda z: (round(z.real, 9), z.imag)))
    stable = cl.spectral_abscissa() < -1e-9
    if not stable:
        explanation.append("the closed loop is not internally stable: pole(s) "
                           + ", ".join(f"{p:.4g}" for p in poles
                                       if (abs(p) >= 1 - 1e-12 if cl.timebase.is_discrete else p.real >= -1e-9))
                           + (" (discrete: outside the unit circle)" if cl.timebase.is_discrete else ""))
    lin_dist = (linear_disturbance_check(cl, sp_, dist_amp) if not tracking and stable
                and len(cl.inputs) > 1 else None)
    margins = cloop.margins(mplant, K)
    ybar = float(lin.y_bar[list(lin.outputs).index(output)])
    nl = _nonlinear(analysis, K, sp_, output, input_, ybar, hw, plant)
    if not checked_only and pre_checked is not None and hw is None:
        nl_check = pre_checked
    elif tracking:
        nl_check = nl.check(amplitude)
    else:
        nl_check = nl.check(dist_amp, disturbance=dist_names[0], kind="disturbance")
    dist_check = None
    if dist_names and tracking:
        dist_check = nl.check(dist_amp, disturbance=dist_names[0], kind="disturbance")
    mstep = None
    if verify_nonlinear and nl_check.meets:
        stage("largest step on the nonlinear model")
        if tracking:
            mstep = max_step(nl, amplitude, limits.max_step, model)
        else:   # regulation: how large a disturbance step the nonlinear loop rejects
            mstep = max_step(nl, dist_amp, None, model, disturbance=dist_names[0])
    report = None
    if hw is not None:
        def retry(ts: float) -> bool:
            """Does the same continuous design meet when sampled every ts?"""
            h = with_sample_time(hw, SampleTimeChoice(ts, float("nan"), float("nan"), ""))
            Kt = realize(K_cont, h, cont_margins.crossover if cont_margins else float("nan"))
            ps, pf, _, _ = verification_plants(h, single0, full0)
            pt = pf if tuple(Kt.inputs[1:]) == pf.outputs else ps
            ok = linear_check(pt, Kt, sp_, amplitude)[0].meets if tracking else True
            return ok and _nonlinear_check(analysis, Kt, sp_, output, input_, tracking,
                                           amplitude, dist_names, dist_amp, h, pt).meets
        def continuous_meets() -> Check | None:
            """The continuous controller on the continuous linear loop (its dead time
            as the Padé of the stated order): what the design met before the hardware."""
            if K_cont.discrete or not tracking:
                return None
            p0 = full0 if tuple(K_cont.inputs[1:]) == full0.outputs else single0
            return linear_check(design_plant(p0, hw.delay), K_cont, sp_, amplitude)[0]
        report = _hardware_report(hw, nl, K, cont_margins, nl_check, lin_check, retry,
                                  unit, checked_only or K_cont.discrete, continuous_meets)
        if K.discrete and not K_cont.discrete:
            wc = cont_margins.crossover if cont_margins else float("nan")
            report = replace(report, continuous_controller=K_cont,
                             prewarp=prewarp_frequency(wc, hw.sample_time)
                             if hw.sampling.method == "tustin" else None)
        explanation.extend(report.notes)
    bw = limits.max_bandwidth
    bw_fail = (f"crossover {margins.highest_crossover:.4g} rad/{unit} > max_bandwidth {bw:g}"
               if bw is not None and margins.highest_crossover > bw else None)
    meets = bool(stable and nl_check.meets and (lin_check is None or lin_check.meets)
                 and (dist_check is None or dist_check.meets) and bw_fail is None)
    if meets:
        verdict = ("MEETS the requirements on the linear and on the nonlinear model"
                   if tracking else "MEETS the requirements (disturbance rejection) on the "
                   "nonlinear model; the linear model was the design target")
        thin = ([f"sensitivity peak {margins.sensitivity_peak:.3g} > {MS_BOUND:g}"]
                if margins.sensitivity_peak > MS_BOUND else []) + (
            [f"phase margin {margins.phase_margin:.3g}°"]
            if np.isfinite(margins.phase_margin) and margins.phase_margin < 30 else [])
        if thin:
            # meeting the figures on the two models says nothing of the plant one has not
            # written down: say so when the loop is fragile
            explanation.append(
                "thin margins (" + ", ".join(thin) + f", delay margin {margins.delay_margin:.3g} "
                f"{unit}): the loop meets on the models given, but a modest change of the "
                "plant's gain, a delay or an unmodelled lag could upset it; check it over the "
                "parameter spread (setpoint sweep --closed-loop --samples N --perturb NAME=0.1)")
        if sp_.conflicts:
            # the bounds behind the conflicts are estimates (ω_c ≈ ln(1/b)/T_s, ω_c ≲ z/2,
            # ω_c ≳ 2p): simulation shows this loop beats them, at a price worth stating
            f = lin_check.figures if lin_check is not None else nl_check.figures
            verdict += ", beyond the rule-of-thumb limit of the specifications (see the explanation)"
            explanation.append(
                "the conflict above rests on rules of thumb (ω_c ≈ ln(1/b)/T_s, ω_c ≲ z/2, "
                "ω_c ≳ 2p), and this controller meets the requirements nonetheless: crossover "
                f"{margins.crossover:.4g} rad/{unit}, phase margin {margins.phase_margin:.3g}°, "
                f"sensitivity peak {margins.sensitivity_peak:.3g}"
                + (f", undershoot {100 * f['undershoot']:.3g} %" if f.get("undershoot") else "")
                + "; judge its robustness from these figures")
    else:
        why = []
        if lin_check is not None and not lin_check.meets:
            why.append("linear: " + "; ".join(lin_check.failures))
        if not nl_check.meets:
            why.append("nonlinear: " + "; ".join(nl_check.failures))
        if dist_check is not None and not dist_check.meets:
            why.append("disturbance: " + "; ".join(dist_check.failures))
        if bw_fail:
            why.append("bandwidth: " + bw_fail)
        verdict = "DOES NOT MEET the requirements (" + " | ".join(why) + ")"
        if not checked_only and not sp_.feasible:
            verdict += ": the requirements conflict with the plant, see the explanation"
    return Design(model.name, input_, output, G, sp_, structure, K, C, Ci, Gi, margins, poles,
                  lin_check, nl_check, mstep, dist_check, meets, verdict, tuple(explanation),
                  tuple((c.label, c.score, c.worst <= 1.0) for c in candidates), checked_only,
                  plant, tuple(steps), time.perf_counter() - t0, linear_disturbance=lin_dist,
                  time_unit=unit, analysis=analysis, disturbance_basis=dist_basis,
                  hardware=report, pid=pid_form(C.num, C.den) if C is not None else None)


def _pid_candidate(G: TransferFunction, plant, sp_, amplitude, dist_idx, escale, reject, output: str,
                   input_: str) -> Candidate:
    """The best PID with a derivative filter (N = 10) on the linear loop: a first
    guess at the target crossover, then the refinement's Nelder–Mead over
    (ln Kp, ln Ti, ln Td)."""
    sign = 1.0 if G.bode_gain >= 0 else -1.0
    fam = PIDFamily(sign, output, input_)
    wc = max(target_crossover(sp_, G), 1e-3)
    ev = Evaluator(plant, sp_, fam, amplitude=amplitude, disturbance=dist_idx, speed=wc,
                   effort_scale=escale, reject=reject)
    x0 = fam.start(G, wc)
    x, sc = refine(ev, x0, maxiter=200, step=0.5)
    form = fam.form(x)
    num, den = form.transfer()
    text = (f"--structure pid: the designer searches PIDs with a derivative filter (N = "
            f"{N_FILTER:g}). First guess at ω_c = {wc:.4g}: Ti = 4/ω_c, Td = 1/(4ω_c), |C·G| = 1; "
            f"then Nelder–Mead over (ln Kp, ln Ti, ln Td) ({ev.calls} linear simulations): "
            f"objective {sc.value:.3g}, worst requirement ratio {sc.worst:.3g} ("
            + _describe(sc) + "). " + form.text())
    return Candidate("PID with a derivative filter", "unity", fam(x), sc.value, sc.ratios,
                     TransferFunction(num, den), None, None, (Step.of("PID", text),), sc.worst,
                     sc.soft or {})


def _hardware_report(hw, nl, K, cont_margins, nl_check, lin_check, retry, unit: str,
                     given: bool, continuous_meets) -> HardwareReport:
    """What the hardware changed: the sampling, the anti-windup chosen, and — when
    the loop fails — what Ts or actuator range would meet."""
    notes = []
    emu = None
    if isinstance(nl, SampledNonlinear) and not hw.discrete:
        emu = nl.law.dt
        what = " and ".join(w for w, on in (("the actuator's limits", hw.saturates),
                                             ("the exact dead time", hw.delay > 0)) if on)
        notes.append(f"the continuous controller was verified with {what or 'the sensor'} as "
                     f"a fast sampled loop (Ts = {emu:g} {unit}, Tustin, ω_c·Ts = "
                     f"{EMULATION_OMEGA_TS:g}): the sampled-data core is where they live")
    lin_ok = lin_check is None or lin_check.meets
    if not (nl_check.meets and lin_ok):
        c = continuous_meets()
        if c is not None and c.meets:
            how = " and ".join(w for w, on in (
                (f"sampled every {hw.sample_time:g} {unit}" if hw.discrete else "",
                 hw.discrete),                   # a continuous loop has no sample time
                ("delayed", hw.delay > 0), ("saturated", hw.saturates)) if on)
            notes.append(f"the controller meets in continuous time (linear loop: settling "
                         f"{c.figures.get('settling_time', float('nan')):.4g} {unit}) but "
                         f"fails once {how}")
        notes += what_would_meet(hw, nl, nl_check, lin_ok, None if given else retry, unit)
    aw = getattr(nl, "anti_windup", None)
    if aw is not None:
        notes.append(f"the actuator saturates and the controller integrates: anti-windup by "
                     f"{nl.why}")
    a = hw.hardware.actuator(hw.input)
    return HardwareReport(
        hw.sample_time, hw.sampling.method if hw.discrete else None,
        hw.sampling.computation_delay if hw.discrete else 0, hw.delay,
        PADE_ORDER if hw.design_lag() > 0 else None, hw.choice, emu,
        aw.method if aw is not None else None, nl.why if aw is not None else "",
        None if aw is None or aw.gain is None else tuple(map(tuple, np.asarray(aw.gain))),
        nl.without if aw is not None else None, cont_margins, tuple(notes),
        {} if a is None else {"input": a.input, "min": a.min, "max": a.max, "rate": a.rate,
                              "resolution": a.resolution})


def _nonlinear_check(analysis, K, sp_, output, input_, tracking, amplitude, dist_names,
                     dist_amp, hw=None, plant=None) -> Check:
    """The verification's nonlinear step (or disturbance step) for one controller
    (on ``hw``: realized as the hardware runs it, ``plant`` giving the crossover)."""
    lin = analysis.linear
    ybar = float(lin.y_bar[list(lin.outputs).index(output)])
    nl = _nonlinear(analysis, K, sp_, output, input_, ybar, hw, plant)
    if tracking:
        return nl.check(amplitude)
    return nl.check(dist_amp, disturbance=dist_names[0], kind="disturbance")


def _nonlinear(analysis, K, sp_, output, input_, ybar, hw, plant) -> Nonlinear:
    """The nonlinear check's runner: the continuous closed loop, or on hardware the
    sampled-data loop with the controller as the hardware runs it."""
    if hw is None:
        return Nonlinear(analysis.op, K, sp_, output, input_, ybar)
    wc = float("nan")
    if not K.discrete:
        p = plant if len(K.inputs) - 1 == len(plant.outputs) else cloop.plant_from_linear(
            analysis.linear, input_, output, tuple(K.inputs[1:]))
        wc = cloop.margins(p, K).crossover
    hardware, Kr = emulated(hw, realize(K, hw, wc), wc)
    return SampledNonlinear(analysis.op, Kr, sp_, output, input_, ybar, hardware)


def _with(sp_i: Specifications, sp_: Specifications) -> Specifications:
    """G_i's specifications, keeping the original plant's bandwidth bounds and the
    integrators a constant disturbance needs (counted on G: the inner C_i is finite at 0)."""
    from dataclasses import replace
    return replace(sp_i, wc_unstable=sp_.wc_unstable, wc_max=min(sp_i.wc_max, sp_.wc_max),
                   controller_type=max(sp_i.controller_type, sp_.controller_type))
