"""Report sections from ``setpoint.design`` (specifications, controller, linear and
nonlinear verification) and ``setpoint.sim`` (time plots, parametric study,
phase portraits).  Each is built only when the model asks for it."""

from __future__ import annotations

import math

import numpy as np

from . import control_sections as cs
from . import figures
from .analysis_sections import unit_of
from .document import Note, Para, Section, Table


def specifications_section(d) -> Section:
    return Section("Requirements → specifications", tuple(d.specs.steps), "2a")


def controller_section(a, d, lp) -> tuple[Section, object | None]:
    """The design's steps, its margins, and the loop figures of a single loop."""
    n_spec = len(d.specs.steps)
    blocks: list = [Para(("The model's [controller] is checked, not designed: "
                          if d.checked_only else "Designed by setpoint: ") + d.verdict + ".")]
    blocks += list(d.steps[n_spec:])
    m = d.margins
    unit = a.model.time_unit or "s"

    def fin(v):
        return v is not None and math.isfinite(v)
    rows = (("gain margin", f"{m.gain_margin:.6g} ({m.gain_margin_db:.2f} dB)" if fin(m.gain_margin) else "∞",
             f"{m.phase_crossover:.6g} rad/{unit}" if fin(m.phase_crossover) else "—"),
            ("phase margin", f"{m.phase_margin:.2f}°" if fin(m.phase_margin) else "—",
             f"{m.crossover:.6g} rad/{unit}" if fin(m.crossover) else "—"),
            ("sensitivity peak", f"{m.sensitivity_peak:.4g}",
             f"{m.sensitivity_peak_at:.4g} rad/{unit}" if fin(m.sensitivity_peak_at) else "—"),
            ("delay margin", f"{m.delay_margin:.4g} {unit}" if fin(m.delay_margin) else "∞", ""))
    blocks.append(Table(("margin", "value", "at ω"), rows, "Stability margins (loop broken at the "
                        "plant input)"))
    blocks.append(Para("Closed-loop poles: " + ", ".join(_ctxt(p) for p in d.poles) + "."))
    K = d.controller
    if K.discrete:
        # the s-plane figures (root locus, Nyquist, Bode of C(s)G(s)) are the continuous
        # design's, before c2d; the margins above are the discrete loop's
        Kc = d.hardware.continuous_controller if d.hardware is not None else None
        blocks.append(Note("The controller is discrete (Ts = "
                           f"{K.sample_time:g} {unit}); the margins above are the discrete "
                           "loop's (z = e^{jωTs}). " + (
                               "The figures below are the continuous design's, before it was "
                               "discretized." if Kc is not None else
                               "It was given in z: the s-plane figures do not apply.")))
        K = Kc
    elif d.hardware is not None and d.hardware.delay:
        blocks.append(Note(f"The margins above include the exact dead time e^(−{d.hardware.delay:g}s); "
                           "the figures below are of the rational loop C(s)G(s) without it."))
    if K is None:
        pass
    elif lp is not None:        # a single loop (reportinputs.design_loop computed it, of K)
        sec, lp = cs.loop_section(a, K, "the design", lp)
        keep = [b for b in sec.blocks if isinstance(b, figures.Figure)]
        blocks += keep
    else:
        blocks.append(Note(f"The controller has the {K.structure} structure (it reads "
                           + ", ".join(K.inputs[1:]) + "): the single-loop root locus and Nyquist "
                           "diagram of C(s)G(s) do not apply to it."))
    return Section("Inner loop and controller design", tuple(blocks), "2b–2d"), lp


def _ctxt(z: complex) -> str:
    if abs(z.imag) < 1e-12:
        return f"{z.real:.4g}"
    return f"{z.real:.4g} {'+' if z.imag > 0 else '−'} {abs(z.imag):.4g}j"


def _figrows(checks, req) -> list[tuple]:
    names = [("settling_time", "settling time", lambda v: f"{v:.4g}"),
             ("overshoot", "overshoot", lambda v: f"{v:.2%}"),
             ("undershoot", "undershoot", lambda v: f"{v:.2%}"),
             ("steady_state_error", "steady-state error", lambda v: f"{v:.2g}"),
             # a disturbance step (regulation): how far the output is pushed, what remains
             ("peak", "peak |δy|", lambda v: f"{v:.4g}"),
             ("residual", "residual / peak", lambda v: f"{v:.2%}"),
             ("peak_control", "peak |δu|", lambda v: f"{v:.4g}")]
    rows = []
    for key, label, fmt in names:
        vals = []
        for c in checks:
            v = c.figures.get(key) if c is not None else None
            vals.append("—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt(v))
        if all(v == "—" for v in vals):
            continue
        rows.append((label, *vals))
    rows.append(("meets the requirements", *["yes" if c is not None and c.meets else "NO"
                                             for c in checks]))
    return rows


def verification_sections(a, d) -> list[Section]:
    model = a.model
    req = model.sections.requirements
    unit = model.time_unit or "s"
    out, inp = d.output, d.input
    yl = f"δ{out}" + (f" [{unit_of(model, out)}]" if unit_of(model, out) else "")
    ul = f"δ{inp}" + (f" [{unit_of(model, inp)}]" if unit_of(model, inp) else "")
    secs = []
    band = d.specs.band
    if d.linear is not None and d.linear.t is not None:
        lin = d.linear
        blocks = [Para(f"Step of amplitude {lin.amplitude:g} on the reference, linear closed loop "
                       f"(step figures by the {d.specs.step_definition} definition of "
                       "docs/step-figures.md)."),
                  Table(("figure of merit", "linear"), tuple(_figrows([lin], req)))]
        final = lin.figures.get("final_value")
        final = lin.amplitude if final is None else final   # undefined: an unstable loop
        blocks.append(cs.step_figure(lin.t, lin.y, final, band, req, yl, unit, "step_linear",
                                     "Closed-loop step response of the linear model, with the "
                                     "settling band."))
        secs.append(Section("Linear verification", tuple(blocks), "2e"))
    nl = d.nonlinear
    blocks = []
    if d.disturbance is not None:
        dist = d.disturbance
        blocks.append(Para(f"Disturbance step of {dist.amplitude:g} on the nonlinear closed loop."))
    checks = [c for c in (d.linear or d.linear_disturbance, nl) if c is not None]
    heads = [("linear" if c.kind == "linear" else "nonlinear") + f" ({c.amplitude:g})" for c in checks]
    blocks.append(Para(f"The nonlinear model in closed loop with the same controller: {inp} = "
                       f"{inp}̄ + δ{inp}, δ{out} = {out} − {out}̄, starting at the operating point."
                       if nl.kind != "disturbance"
                       else "The nonlinear model in closed loop, rejecting the disturbance step "
                            "(the linear loop on the same step for comparison)."))
    blocks.append(Table(("figure of merit", *heads), tuple(_figrows(checks, req)),
                        "Linear and nonlinear closed loop against the requirements"))
    if not nl.ok:
        blocks.append(Note("The nonlinear simulation failed: " + nl.message))
    if nl.t is not None and len(nl.t):
        extra = [(nl.t, nl.y, "nonlinear")]
        base = d.linear if d.linear is not None and d.linear.t is not None else None
        final = (base.figures.get("final_value") if base else None) or nl.amplitude
        if base is not None:
            blocks.append(cs.step_figure(base.t, base.y, final, band, req, yl, unit,
                                         "step_linear_nonlinear", "Step responses: linear and "
                                         "nonlinear closed loop.", extra=extra))
            blocks.append(cs.effort_figure(base.t, base.u, ul, unit, "effort",
                                           "Control effort δu(t), linear and nonlinear.",
                                           extra=[(nl.t, nl.u, "nonlinear")], req=req))
        elif d.linear_disturbance is not None and d.linear_disturbance.t is not None:
            # Regulation: the linear and the nonlinear loop on the same disturbance step.
            ld = d.linear_disturbance
            blocks.append(cs.step_figure(ld.t, ld.y, 0.0, band, req, yl, unit,
                                         "step_linear_nonlinear", "Disturbance step of "
                                         f"{nl.amplitude:.4g}: linear and nonlinear closed loop.",
                                         extra=extra, show_band=False))
            blocks.append(cs.effort_figure(ld.t, ld.u, ul, unit, "effort",
                                           "Control effort δu(t), linear and nonlinear.",
                                           extra=[(nl.t, nl.u, "nonlinear")], req=req))
        else:
            fin = nl.figures.get("final_value", 0.0) or 0.0
            blocks.append(cs.step_figure(nl.t, nl.y, fin, band, req, yl, unit, "step_nonlinear",
                                         "Nonlinear closed loop" + (" rejecting the disturbance step"
                                                                    if nl.kind == "disturbance" else "")
                                         + ".", show_band=nl.kind != "disturbance"))
            blocks.append(cs.effort_figure(nl.t, nl.u, ul, unit, "effort",
                                           "Control effort δu(t).", req=req))
    blocks.extend(_hardware_blocks(d, band, req, yl, ul, unit))
    if d.max_step is not None:
        ms = d.max_step
        what = "disturbance" if nl.kind == "disturbance" else "reference"
        blocks.append(Para(f"Largest {what} step that still meets the requirements on the "
                           f"nonlinear model: {ms.amplitude:.4g} (searched up to {ms.bound:g}, "
                           f"{ms.runs} runs). " + ms.reason[:1].upper() + ms.reason[1:]))
    if d.explanation:
        blocks.append(Para(" ".join(d.explanation)))
    secs.append(Section("Nonlinear verification", tuple(blocks), "2f"))
    return secs


def _hardware_blocks(d, band, req, yl, ul, unit) -> list:
    """Sampled, delayed, limited: what the verification ran, and the step with and
    without anti-windup when the actuator saturated an integrating controller."""
    h = d.hardware
    if h is None:
        return []
    parts = []
    if h.sample_time is not None:
        parts.append(f"The controller runs every Ts = {h.sample_time:g} {unit} ({h.method}"
                     + (f", prewarped at {h.prewarp:.4g} rad/{unit}" if h.prewarp else "")
                     + (f", {h.computation_delay} sample of computation delay"
                        if h.computation_delay else "") + "): the nonlinear verification is a "
                     "sampled-data simulation (the plant integrated between samples, the "
                     "command held), and margins, poles and the linear step are those of the "
                     "discrete loop on the plant sampled through a zero-order hold.")
        if h.choice is not None and h.choice.reason:
            parts.append("Proposed: " + h.choice.reason + ".")
    if h.actuator:
        a = h.actuator
        parts.append(f"The actuator limits {a['input']} to [{a['min']:g}, {a['max']:g}] in every "
                     "nonlinear run, the largest-step search included.")
    if h.delay:
        parts.append(f"The loop's dead time of {h.delay:g} {unit} is exact in the margins and "
                     "the nonlinear runs (a history buffer); the continuous search and the "
                     f"continuous linear step use a Padé approximant of order {h.pade_order}.")
    blocks = [Para(" ".join(parts))] if parts else []
    w = h.without_anti_windup
    nl = d.nonlinear
    if h.anti_windup is not None and w is not None and w.t is not None and nl.t is not None:
        blocks.append(Para(f"The actuator saturates and the controller integrates, so the "
                           f"delivered controller has anti-windup: {h.anti_windup_why}."))
        fin = nl.figures.get("final_value") or nl.amplitude
        blocks.append(cs.step_figure(w.t, w.y, fin, band, req, yl, unit, "step_anti_windup",
                                     "Nonlinear sampled-data step without anti-windup and with "
                                     f"it ({h.anti_windup}).",
                                     extra=[(nl.t, nl.y, "with anti-windup")],
                                     label="without anti-windup"))
        blocks.append(Table(("figure of merit", "without anti-windup", "with anti-windup"),
                            tuple(_figrows([w, nl], req)), "The step with and without anti-windup"))
    return blocks


# ---------------------------------------------------------------- simulation
def _save(fig, name, caption):
    return figures.save(fig, name, caption, width=1.0, own=False)


def time_section(a, run) -> Section | None:
    """The [simulation] run (``reportinputs``), or None when the model asks for none."""
    if run is None:
        return None
    from ..plots.timeseries import plot_run
    model = a.model
    sim = model.sections.simulation
    text_in = ", ".join(f"{k} = {v}" for k, v in sim.input) or "inputs at the operating point"
    text_x0 = ", ".join(f"{k}(0) = {v}" for k, v in sim.initial) or "the operating point"
    blocks = [Para(f"The nonlinear model integrated for {sim.t_final:g} {model.time_unit} with "
                   f"{text_in}, from {text_x0} (other states at the operating point).")]
    if not run.ok:
        blocks.append(Note(f"The simulation stopped at t = {run.failed_at}: {run.message}"))
    times = [t for t in (1, 5, 10, 20, sim.t_final) if t <= sim.t_final]
    times = sorted(set(times))
    rows = []
    for t in times:
        i = int(np.argmin(np.abs(run.t - t)))
        rows.append((f"{run.t[i]:g}", *[f"{run.states[s][i]:.6g}" for s in model.state_names]))
    import sympy as sp
    blocks.append(Table(("t", *[sp.Symbol(s, real=True) for s in model.state_names]), tuple(rows),
                        "State at a few instants"))
    fig = plot_run(model, run, title=f"{model.name}: {text_in}")
    blocks.append(_save(fig, "time_plots", "States, outputs and inputs against time (nonlinear model)."))
    return Section("Nonlinear simulation", tuple(blocks), "2")


def parametric_section(a, st) -> Section | None:
    """The [study] runs (``reportinputs.StudyRuns``), or None when the model has none."""
    if st is None:
        return None
    from ..plots.timeseries import plot_overlay
    model = a.model
    vary, nominal = st.vary, st.nominal
    blocks = [Para("Each parameter varied on its own, the others at their nominal values ("
                   + ", ".join(f"{k} = {nominal.get(k, float('nan')):g}" for k in vary) + ").")]
    failed = [r.label for r, t in zip(st.runs, st.trajectories) if not t.ok]
    if failed:
        blocks.append(Note("Runs that stopped early: " + ", ".join(failed) + "."))
    groups: dict[str, list] = {}
    for r, t in zip(st.runs, st.trajectories):
        groups.setdefault(r.group, []).append((r, t))
    for g, items in groups.items():
        rs = [t for _, t in items]
        labels = [r.label for r, _ in items]
        values = [{**nominal, **r.parameters} for r, _ in items]
        fig = plot_overlay(model, rs, labels, title=f"{model.name}: varying {g}", values=values,
                           legend_title=g)
        blocks.append(_save(fig, f"study_{g}", f"Parametric study: {g} ∈ {{"
                            + ", ".join(f"{v:g}" for v in vary.get(g, [])) + "}."))
    return Section("Parametric study", tuple(blocks), "2.1")


def phase_section(a, portrait) -> Section | None:
    """The [phase] portrait (``results.PhasePortrait``, the figures ``setpoint phase``
    draws), or None when the model has no [phase] planes."""
    if portrait is None:
        return None
    model = a.model
    blocks = [Para(f"Trajectories of the nonlinear model from {'; '.join(portrait.labels)} with "
                   f"{portrait.inputs}, {portrait.t_final:g} {model.time_unit}; in the planes, "
                   "arrows show the vector field with the other states at the operating point.")]
    if not any(len(r.t) > 1 for r in portrait.runs):
        blocks.append(Note("Every phase run failed."))
        return Section("Phase portraits", tuple(blocks), "2.2")
    for pl, fig in zip(portrait.planes, portrait.figures()):
        name = "phase_" + "_".join(x.replace("'", "d") for x in pl.axes)
        blocks.append(_save(fig, name, f"Phase {'plane' if len(pl.axes) == 2 else 'space'} "
                            f"({', '.join(pl.axes)})."))
    return Section("Phase portraits", tuple(blocks), "2.2")
