"""Report sections for the loop: requirements → specifications, the controller
and its loop (margins, root locus, Nyquist), and the linear step response.

The controller is the design's when ``setpoint.design`` gives one, else the
model file's ``[controller]`` (the ROV exam's sisotool controller); its loop and
linear step come computed (``setpoint.reportinputs``).
"""

from __future__ import annotations

import math

import sympy as sp

from ..steps import Relation, Step
from . import figures, loop
from .analysis_sections import _f, _txt, numeric_tf, unit_of
from .document import Code, Note, Para, Section, Table

S = sp.Symbol("s")


def requirements_section(a) -> Section | None:
    req = a.model.sections.requirements
    if req is None:
        return None
    tf = a.tf(req.input, req.output) if (req.input or req.output) else a.transfer[0]
    unit = a.model.time_unit or "s"
    steps = []
    rows = []
    if req.tracking == "step":
        t_needed = max(0, 1 - tf.type)
        rows.append(("zero error to constant references",
                     f"loop type ≥ 1: G has type {tf.type}, so the controller needs "
                     f"{t_needed} pole{'s' if t_needed != 1 else ''} at the origin (t = {t_needed})"))
    Ta = req.settling_time
    band = req.settling_band
    wc_min = None
    if Ta:
        k = math.log(1 / band)
        wc_min = k / Ta
        rows.append((f"settling within {band:.0%} in at most {Ta:g} {unit}",
                     f"dominant pole: ωc ≥ ln(1/{band:g})/Ta = {k:.3g}/{Ta:g} = {wc_min:.4g} rad/{unit}"))
    zeta = pm = None
    if req.overshoot is not None:
        if req.overshoot > 0:
            L = math.log(req.overshoot)
            zeta = -L / math.sqrt(math.pi ** 2 + L ** 2)
            pm = min(100 * zeta, 90)
            rows.append((f"overshoot at most {req.overshoot:.0%}",
                         f"ζ ≥ −ln(Mp)/√(π² + ln² Mp) = {zeta:.3f}, phase margin ≳ 100ζ = {pm:.0f}°"))
    if req.max_control is not None:
        rows.append((f"|δu| ≤ {req.max_control:g}", "bound on the control effort for the reference step"))
    blocks = [Para("Requirements translated into specifications on the loop L(s) = C(s)G(s), "
                   "the way the course does it (a dominant first-order closed loop):"),
              Table(("requirement", "specification"), tuple(rows))]
    if wc_min:
        steps.append(Step.of("Closed-loop approximation", "With the slowest allowed crossover the "
                             "closed loop behaves as one dominant pole:",
                             Relation(sp.Symbol("G_c(s)"), 1 / (1 + S / sp.Symbol("omega_c")), "≈"),
                             Relation(sp.Symbol("omega_c"), _f(wc_min, 4), ">=")))
    blocks.extend(steps)
    return Section("Requirements → specifications", tuple(blocks), "2a")


def loop_section(a, controller, source: str, lp: loop.Loop) -> tuple[Section, loop.Loop]:
    model = a.model
    req = model.sections.requirements
    unit = model.time_unit or "s"
    blocks: list = [Para(f"The controller comes from {source}; in deviation variables "
                         + ("δu = C(s)·(r − δy)." if controller.structure == "unity" else
                            "δu = v − Ci(s)·δy with v = C(s)·(r − δy)."))]
    spec = model.sections.controller
    if spec is not None and spec.transfer_function is not None and source.startswith("the model"):
        blocks.append(Para("As written in the model file:"))
        blocks.append(Code("C(s) = " + spec.text + ("\nCi(s) = " + spec.inner_text
                                                    if spec.inner_text.strip() not in ("", "0") else "")))
        from ..transfer import bode_expression
        ctf = figures.tf_view(lp.C[0], lp.C[1])
        blocks.append(Step.of("Controller in Bode form", f"Kc = {_txt(ctf.bode_gain)}, type "
                              f"t = {ctf.type}:", Relation(sp.Symbol("C(s)"), bode_expression(ctf))))
    C_tf = lp.C
    blocks.append(Step.of("Controller (numeric)", "Numerator and denominator in powers of s:",
                          Relation(sp.Symbol("C(s)"), numeric_tf(*C_tf))))
    if lp.Gi is not None:
        blocks.append(Step.of("Inner loop", "G_i(s) = G(s)/(1 + C_i(s)G(s)):",
                              Relation(sp.Symbol("C_i(s)"), numeric_tf(*lp.Ci)),
                              Relation(sp.Symbol("G_i(s)"), numeric_tf(*lp.Gi))))
    blocks.append(Step.of("Loop and closed loop", "L(s) = C(s)G(s) and G_c(s) = L(s)/(1 + L(s)):",
                          Relation(sp.Symbol("L(s)"), numeric_tf(*lp.L)),
                          Relation(sp.Symbol("G_c(s)"), numeric_tf(*lp.T))))
    m = lp.margins
    rows = [("gain margin", _txt(m.gain_margin) + f" ({m.gain_margin_db:.2f} dB)" if m.gain_margin else "∞",
             f"{_txt(m.gain_crossover)} rad/{unit}" if m.gain_crossover else "—"),
            ("phase margin", f"{m.phase_margin:.2f}°" if m.phase_margin is not None else "—",
             f"{_txt(m.phase_crossover)} rad/{unit}" if m.phase_crossover else "—")]
    blocks.append(Table(("margin", "value", "at ω"), tuple(rows), "Stability margins of L(s)"))
    stable = all(p.real < 0 for p in lp.closed_poles)
    blocks.append(Para("Closed-loop poles: " + ", ".join(
        (_txt(p.real) if abs(p.imag) < 1e-12 else f"{_txt(p.real)} {'+' if p.imag > 0 else '−'} "
         f"{_txt(abs(p.imag))}j") for p in lp.closed_poles)
        + (". All in the left half-plane: the closed loop is asymptotically stable."
           if stable else ". Not all in the left half-plane: the closed loop is UNSTABLE.")))
    if req and req.settling_time:
        wc_min = math.log(1 / req.settling_band) / req.settling_time
        ok = m.phase_crossover is not None and m.phase_crossover >= wc_min
        blocks.append(Para(f"Crossover ωc = {_txt(m.phase_crossover or 0)} rad/{unit} "
                           + ("≥" if ok else "<") + f" {wc_min:.4g} rad/{unit} required."))

    Lv, Gv, Tv = (figures.tf_view(*nd) for nd in (lp.L, lp.Gi or lp.G, lp.T))
    blocks.append(figures.bode([Lv, Gv], "bode_loop",
                               "Bode diagrams of the loop L(jω) = C(jω)G(jω) (asymptotes dashed) "
                               "and of the plant alone, with the crossover and the phase margin.",
                               labels=["L = C·G", "G" if lp.Gi is None else "G_i"],
                               margins=m.as_dict(), time_unit=unit))
    blocks.append(figures.bode([Tv], "bode_closed", "Bode diagrams of the closed loop "
                               "G_c(jω) = L/(1 + L).", labels=["G_c"], asymptotic=False,
                               time_unit=unit))
    blocks.append(figures.root_locus(lp.L[0], lp.L[1], "root_locus",
                                     "Root locus of 1 + k·L(s) for k ≥ 0; k = 1 is the "
                                     "controller above (squares: its closed-loop poles).",
                                     time_unit=unit))
    blocks.append(figures.nyquist(lp.L[0], lp.L[1], "nyquist",
                                  "Nyquist diagram of L(jω) near the critical point −1.",
                                  margins=m.as_dict()))
    return Section("Controller and loop", tuple(blocks), "2b–2d"), lp


def linear_step_section(a, controller, figs: dict) -> Section:
    """The linear closed-loop step (``linear_step``'s figures) against the requirements."""
    model = a.model
    req = model.sections.requirements
    unit = model.time_unit or "s"
    out_name, in_name = controller.inputs[1], controller.outputs[0]
    t, y, u, final = figs["t"], figs["y"], figs["u"], figs["final"]
    amp, band = figs["amplitude"], figs["band"]
    ts, over, under = figs["settling_time"], figs["overshoot"], figs["undershoot"]
    meets = []
    if req:
        if req.settling_time:
            meets.append(("settling time", f"{ts:.3f} {unit}", f"≤ {req.settling_time:g} {unit}",
                          "yes" if ts <= req.settling_time else "NO"))
        if req.overshoot is not None:
            meets.append(("overshoot", f"{over:.2%}", f"≤ {req.overshoot:.0%}",
                          "yes" if over <= req.overshoot else "NO"))
        meets.append(("undershoot", f"{under:.2%}", "—", "—"))
        if req.tracking == "step":
            sse = figs["steady_state_error"]
            meets.append(("steady-state error", f"{sse:.2g}", "0", "yes" if sse < 1e-6 else "NO"))
        if req.max_control is not None:
            meets.append(("max |δu|", f"{figs['max_control']:.4g}", f"≤ {req.max_control:g}",
                          "yes" if figs["max_control"] <= req.max_control else "NO"))
    blocks: list = [Para(f"Step of amplitude {amp:g} on the reference, linear model in closed loop "
                         f"(exact samples every {t[1] - t[0]:.3g} {unit}); settling band "
                         f"{band:.0%}.")]
    if meets:
        blocks.append(Table(("figure of merit", "value", "required", "met"), tuple(meets),
                            "Linear closed loop against the requirements"))
    yu = unit_of(model, out_name)
    uu = unit_of(model, in_name)
    blocks.append(step_figure(t, y, final, band, req, f"δ{out_name}" + (f" [{yu}]" if yu else ""),
                              unit, "step_linear", "Closed-loop step response of the linear model "
                              "with the settling band."))
    blocks.append(effort_figure(t, u, f"δ{in_name}" + (f" [{uu}]" if uu else ""), unit,
                                "effort_linear", "Control effort δu(t) for the same step."))
    return Section("Linear verification", tuple(blocks), "2e")


def step_figure(t, y, final, band, req, ylabel, unit, name, caption, extra=(), show_band=True,
                label: str = "linear"):
    plt = figures._plt()
    fig, ax = plt.subplots(figsize=figures.SIZE)
    ax.plot(t, y, label=label if extra else None)
    for (tt, yy, lab) in extra:
        ax.plot(tt, yy, label=lab)
    if show_band:
        ax.axhspan(final - band * abs(final), final + band * abs(final), color="#2e8b57",
                   alpha=0.12, label=f"±{band:.0%} band")
    if req and req.settling_time:
        ax.axvline(req.settling_time, color="#d1495b", ls="--", lw=1,
                   label=f"required settling {req.settling_time:g} {unit}")
    _view(ax, t, req)
    ax.set_xlabel(f"t [{unit}]")
    ax.set_ylabel(ylabel)
    ax.legend(loc="best")
    return figures.save(fig, name, caption)


def _view(ax, t, req):
    """Show the transient: a few required settling times, not the whole long horizon."""
    if req and req.settling_time and len(t):
        ax.set_xlim(0, min(float(t[-1]), 4 * req.settling_time))


def effort_figure(t, u, ylabel, unit, name, caption, extra=(), req=None):
    plt = figures._plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.0))
    ax.plot(t, u, label="linear" if extra else None)
    for (tt, uu, lab) in extra:
        ax.plot(tt, uu, label=lab)
    _view(ax, t, req)
    ax.set_xlabel(f"t [{unit}]")
    ax.set_ylabel(ylabel)
    if extra:
        ax.legend(loc="best")
    return figures.save(fig, name, caption)


def missing(title: str, what: str, item: str = "") -> Section:
    return Section(title, (Note(what),), item)
