"""Design → terminal text, the setpoint.design/1 JSON document, and LaTeX."""

from __future__ import annotations

import math

from ..jsonencode import finite
from .designer import Design


def _zpk_expr(tf, digits: int = 4):
    """k·(s − z)…/(s − p)… as a SymPy expression (complex pairs as quadratics)."""
    import sympy as sp
    S = sp.Symbol("s")

    def fac(r):
        if abs(r.imag) > 0:
            return S ** 2 - sp.Float(2 * r.real, digits) * S + sp.Float(abs(r) ** 2, digits)
        return S - sp.Float(r.real, digits) if r != 0 else S
    num = sp.Float(tf.gain, digits)
    for z in tf.zeros:
        if z.imag >= 0:
            num *= fac(z)
    den = sp.Integer(1)
    for p in tf.poles:
        if p.imag >= 0:
            den *= fac(p)
    return sp.Mul(num, sp.Pow(den, -1), evaluate=False)


def _zpk_latex(tf, digits: int = 4) -> str:
    import sympy as sp
    return sp.latex(_zpk_expr(tf, digits))


def _zpk_text(tf, digits: int = 4) -> str:
    """k·(s − z)…/(s − p)…, as a student writes it (the Bode form is
    ``pretty.bode(transfer.bode_expression(tf))``, the one for every transfer function)."""
    def g(v):
        return f"{v:.{digits}g}"

    def fac(r):
        if r == 0:
            return "s"
        if abs(r.imag) > 0:
            return f"(s^2 {'+' if r.real < 0 else '-'} {g(abs(2 * r.real))}s + {g(abs(r) ** 2)})"
        return f"(s {'+' if r.real < 0 else '-'} {g(abs(r.real))})"
    zs = [fac(z) for z in tf.zeros if z.imag >= 0]
    ps = [fac(p) for p in tf.poles if p.imag >= 0]
    num = g(tf.gain) + ("·" + "".join(zs) if zs else "")
    if not ps:
        return num
    den = "".join(ps)
    return f"{num} / " + (den if len(ps) == 1 and not den.startswith("s")
                          else f"({den})" if len(ps) > 1 else den)


def _c(z: complex) -> list[float]:
    return [float(z.real), float(z.imag)]


def _hardware_json(d: Design) -> dict:
    """The hardware blocks: "sampling" (Ts, method, the proposal, anti-windup, the
    continuous design's margins), "actuator" and "delay" where given, and C(z)."""
    h = d.hardware
    out = {"sampling": h.to_json()}
    if h.actuator:
        out["actuator"] = dict(h.actuator)
    if h.delay:
        out["delay"] = {"seconds": h.delay, "pade_order": h.pade_order}
    K = d.controller
    Cz = K.transfer_function
    if K.discrete and Cz is not None:
        out["discrete_transfer_function"] = {"variable": "z", "sample_time": K.sample_time,
                                             "num": list(Cz.num), "den": list(Cz.den)}
    return out


def to_json(d: Design) -> dict:
    sp_ = d.specs
    doc = {
        "schema": "setpoint.design/1",
        "model": d.model_name,
        "time_unit": d.time_unit,       # the "_s" and "_rad_s" keys are in this unit
        "input": d.input,
        "output": d.output,
        "structure": d.structure,
        "designed": not d.checked_only,
        "controller": d.controller.to_json(),
        "margins": d.margins.to_json(),
        "closed_loop_poles": [_c(p) for p in d.poles],
        "internally_stable": all((abs(p) < 1 - 1e-12) if d.controller.discrete
                                 else (p.real < -1e-9) for p in d.poles),
        "specifications": {
            "controller_type": sp_.controller_type, "plant_type": sp_.plant_type,
            "zeta": sp_.zeta, "phase_margin_deg": sp_.phase_margin,
            "crossover_min_rad_s": sp_.wc_low, "crossover_max_rad_s": sp_.wc_max,
            "crossover_max_reason": sp_.wc_max_reason, "limit_ratio": sp_.ratio,
            "undershoot_bound": sp_.undershoot_bound, "feasible": sp_.feasible,
            "conflicts": list(sp_.conflicts)},
        "meets": d.meets,
        "verdict": d.verdict,
        "explanation": list(d.explanation),
        "seconds": d.seconds,
    }
    if d.C is not None:
        doc["transfer_function"] = {"num": list(d.C.num), "den": list(d.C.den),
                                    "zeros": [_c(z) for z in d.C.zeros],
                                    "poles": [_c(p) for p in d.C.poles],
                                    "gain": d.C.gain, "bode_gain": d.C.bode_gain}
    if d.hardware is not None:
        doc.update(_hardware_json(d))
    if d.pid is not None:
        doc["pid"] = d.pid.to_json()
    if d.Ci is not None:
        doc["inner_transfer_function"] = {"num": list(d.Ci.num), "den": list(d.Ci.den)}
        doc["inner_plant"] = {"num": list(d.Gi.num), "den": list(d.Gi.den),
                              "zeros": [_c(z) for z in d.Gi.zeros],
                              "poles": [_c(p) for p in d.Gi.poles]}
    m = d.margins
    doc["margins"].update({"gain_margin_db": m.gain_margin_db,
                           "phase_margin_deg": m.phase_margin,
                           "crossover_rad_s": m.crossover})
    # Regulation (tracking = "none") has no reference step: "linear" is then the
    # linear loop's response to the same disturbance step as "nonlinear".
    linear = d.linear if d.linear is not None else d.linear_disturbance
    if linear is not None:
        doc["linear"] = linear.to_json()
    nl = dict(d.nonlinear.to_json())
    if d.max_step is not None:
        nl["max_amplitude_meeting"] = d.max_step.amplitude
        nl["min_amplitude_failing"] = d.max_step.failing if d.max_step.failing else None
        nl["max_amplitude_bound"] = d.max_step.bound
        nl["beyond"] = d.max_step.reason
    doc["nonlinear"] = nl
    if d.disturbance is not None:
        doc["disturbance"] = d.disturbance.to_json()
    return finite(doc)     # an undefined figure, an infinite gain margin: null


# A fraction (overshoot, undershoot, steady-state error) under 1e-9 is rounding noise of
# the step's samples (the exact linear step gives ~1e-13, the integrator's rtol is 1e-6):
# "4.51e-11 %" would read as a result.  The JSON keeps the number as computed.
NOISE_FRACTION = 1e-9


def _fmt(v, pct=False):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if pct and abs(v) < NOISE_FRACTION:
        return "0 %"
    return f"{100 * v:.3g} %" if pct else f"{v:.4g}"


def _rows(unit: str):
    """(label, figure key, as percent): a reference step's figures, then a disturbance
    step's (its peak deviation and residual are not an overshoot and an error)."""
    return ((f"settling time [{unit}]", "settling_time", False), ("overshoot", "overshoot", True),
            ("undershoot", "undershoot", True), ("steady-state error", "steady_state_error", True),
            ("peak |δy|", "peak", False), ("residual / peak", "residual", True),
            ("peak |δu|", "peak_control", False))


def _verification_rows(cols, unit: str, fmt=None):
    """The verification table's rows (label, one text per column); rows no column
    has are left out; the last row is the verdict."""
    fmt = fmt or _fmt
    out = []
    for name, key, pct in _rows(unit):
        vals = [fmt(c.figures.get(key), pct) for c in cols]
        if any(c.figures.get(key) is not None for c in cols):
            out.append((name, vals))
    out.append(("meets", ["yes" if c.meets else "NO" for c in cols]))
    return out


def _hardware_lines(d: Design) -> list[str]:
    """The sampling, the discrete controller and the anti-windup, for ``text``."""
    h, K, u = d.hardware, d.controller, d.time_unit
    L = [""]
    if h.sample_time is not None:
        L.append(f"Sampled every Ts = {h.sample_time:g} {u} ({h.method}"
                 + (", prewarped at the crossover" if h.method == "tustin" else "")
                 + (f", computation delay {h.computation_delay} sample" if h.computation_delay
                    else "") + ")")
        if h.choice is not None and h.choice.reason:
            L.append(f"  · proposed: {h.choice.reason}")
        Cz = K.transfer_function
        if K.discrete and Cz is not None:
            num = " ".join(f"{c:+.6g}" for c in Cz.num)
            den = " ".join(f"{c:+.6g}" for c in Cz.den)
            L.append(f"  C(z) = [{num}] / [{den}]  (descending powers of z)")
        if h.continuous_margins is not None:
            cm = h.continuous_margins
            L.append(f"  continuous design: phase margin {_fmt(cm.phase_margin)}° at "
                     f"{_fmt(cm.crossover)} rad/{u}, delay margin {_fmt(cm.delay_margin)} {u}")
    if h.delay:
        L.append(f"Dead time {h.delay:g} {u} in the loop: margins with the exact e^(−sT); "
                 f"the rational models (poles, linear step) with a Padé approximant of order "
                 f"{h.pade_order}" + (" (the discrete loop: exact, in samples)"
                                      if h.sample_time is not None else ""))
    if h.anti_windup is not None:
        L.append(f"Anti-windup: {h.anti_windup}")
        w = h.without_anti_windup
        if w is not None:
            L.append(f"  without it: settling time {_fmt(w.figures.get('settling_time'))} {u}, "
                     f"overshoot {_fmt(100 * (w.figures.get('overshoot') or 0))} %, "
                     + ("meets" if w.meets else "fails: " + "; ".join(w.failures)))
    return L


def text(d: Design) -> str:
    from .. import pretty as pp
    from ..transfer import bode_expression
    L = []
    u = d.time_unit
    sp_ = d.specs
    L.append(f"setpoint design — {d.model_name}: {d.input} → {d.output}")
    L.append("")
    L.append("Specifications")
    for s in sp_.steps:
        L.append(f"  · {s.title}: {s.text}")
    for c in sp_.conflicts:
        L.append(f"  ! conflict: {c}")
    L.append("")
    L.append(("Controller checked" if d.checked_only else "Controller designed")
             + f" ({d.structure})")
    if d.C is not None:
        L.append(f"  C(s)  = {_zpk_text(d.C)}")
        L.append(f"        = {pp.bode(bode_expression(d.C))}   (time constants)")
    if d.Ci is not None:
        L.append(f"  Ci(s) = {_zpk_text(d.Ci)}")
        L.append(f"        = {pp.bode(bode_expression(d.Ci))}")
        L.append(f"  Gi(s) = {_zpk_text(d.Gi)}")
    if d.pid is not None:
        L.append(f"  {d.pid.kind} form: {d.pid.text()}")
    if d.C is None and d.Ci is None:
        L.append(f"  K(s): order {d.controller.order}, inputs {list(d.controller.inputs)} → "
                 f"{list(d.controller.outputs)} (JSON for the matrices)")
    if not d.checked_only:
        for s in d.steps:
            if s.title.startswith(("First cut", "Refinement", "Inner", "State", "Choice", "Hidden",
                                   "PID")):
                L.append(f"  · {s.title}: {s.text}")
    if d.hardware is not None:
        L.extend(_hardware_lines(d))
    m = d.margins
    L.append("")
    L.append("Margins (loop broken at the plant input"
             + (", discrete: z = e^{jωTs}" if d.controller.discrete else "")
             + (f", the exact delay e^(−s·{d.hardware.delay:g})" if d.hardware is not None
                and d.hardware.delay and not d.controller.discrete else "") + ")")
    if math.isfinite(m.gain_margin):
        L.append(f"  gain margin   {_fmt(m.gain_margin)} ({_fmt(m.gain_margin_db)} dB) at "
                 f"{_fmt(m.phase_crossover)} rad/{u}"
                 + ("  (below 1: how far the gain may fall before the loop goes unstable)"
                    if m.gain_margin < 1 else ""))
    else:
        L.append("  gain margin   ∞ (the loop's phase never crosses −180°)")
    L.append(f"  phase margin  {_fmt(m.phase_margin)}° at {_fmt(m.crossover)} rad/{u}")
    L.append(f"  sensitivity peak {_fmt(m.sensitivity_peak)} at {_fmt(m.sensitivity_peak_at)} "
             f"rad/{u}; delay margin {_fmt(m.delay_margin)} {u}")
    L.append("  closed-loop poles (all, cancelled ones included): "
             + ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" if p.imag else f"{p.real:.4g}"
                         for p in d.poles))
    L.append("")
    cols = [c for c in (d.linear, d.nonlinear, d.disturbance) if c is not None]
    heads = [f"{c.kind} ({c.amplitude:.4g})" for c in cols]
    width = max([20] + [len(h) + 2 for h in heads])
    L.append("Verification".ljust(22) + "".join(h.rjust(width) for h in heads))
    L.append(f"  (step figures by the {sp_.step_definition} definition, docs/step-figures.md)")
    dist = [c for c in cols if c.kind == "disturbance"]
    if dist and d.disturbance_basis:
        L.append(f"  (disturbance step {dist[0].amplitude:.4g}: {d.disturbance_basis})")
    for name, vals in _verification_rows(cols, u):
        L.append(f"  {name}".ljust(22) + "".join(v.rjust(width) for v in vals))
    for c in cols:
        for f in c.failures:
            L.append(f"  ✗ {c.kind}: {f}")
    if d.max_step is not None:
        L.append("")
        what = "disturbance step" if d.nonlinear.kind == "disturbance" else "step"
        L.append(f"Largest {what} meeting the requirements on the nonlinear model: "
                 f"{d.max_step.amplitude:.4g} (searched up to {d.max_step.bound:g})")
        L.append(f"  beyond: {d.max_step.reason}")
    L.append("")
    for e in d.explanation:
        L.append(f"Explanation: {e}")
    L.append(f"Verdict: {d.verdict}")
    return "\n".join(L) + "\n"


def latex(d: Design) -> str:
    import sympy as sp

    from ..render.latex import expr_to_latex
    from ..render.quote import latex_text
    from ..transfer import bode_expression
    unit = latex_text(d.time_unit)
    out = [r"\section*{Controller design: " + latex_text(d.model_name) + "}"]
    out.append(r"\subsection*{Specifications}")
    out.append(r"\begin{itemize}")
    for s in d.specs.steps:
        out.append(r"\item \textbf{" + latex_text(s.title) + "}. " + latex_text(s.text))
        for mth in s.math:
            if hasattr(mth, "lhs"):
                rel = {"=": "=", "≥": r"\ge", "≲": r"\lesssim", "≳": r"\gtrsim"}.get(mth.op, mth.op)
                out.append(r"\[" + sp.latex(mth.lhs) + f" {rel} " + sp.latex(mth.rhs) + r"\]")
    out.append(r"\end{itemize}")
    out.append(r"\subsection*{Controller}")
    if d.C is not None:
        out.append(r"\[C(s) = " + _zpk_latex(d.C) + " = " + expr_to_latex(bode_expression(d.C)) + r"\]")
    if d.Ci is not None:
        out.append(r"\[C_i(s) = " + _zpk_latex(d.Ci) + r",\quad G_i(s) = " + _zpk_latex(d.Gi) + r"\]")
    m = d.margins
    out.append(r"\subsection*{Margins}")
    gm = (f"Gain margin {m.gain_margin:.4g} ({m.gain_margin_db:.3g} dB) at "
          f"{m.phase_crossover:.4g} rad/{unit}" if math.isfinite(m.gain_margin)
          else r"Gain margin $\infty$ (the phase never crosses $-180^\circ$)")
    out.append(f"{gm}; phase margin "
               f"{m.phase_margin:.4g}$^\\circ$ at {m.crossover:.4g} rad/{unit}; "
               f"sensitivity peak {m.sensitivity_peak:.3g}.")
    out.append(r"\subsection*{Verification}")
    out.append(r"\begin{tabular}{lrrr}\hline")
    cols = [c for c in (d.linear, d.nonlinear, d.disturbance) if c is not None]
    out.append(" & ".join(["figure"] + [f"{c.kind} ({c.amplitude:g})" for c in cols]) + r"\\\hline")
    for name, vals in _verification_rows(cols, d.time_unit,
                                         lambda v, pct: _fmt(v, pct).replace("%", r"\%")):
        name = name.replace("|δy|", r"$|\delta y|$").replace("|δu|", r"$|\delta u|$")
        out.append(" & ".join([name] + [v if v != "NO" else "no" for v in vals])
                   + (r"\\\hline" if name == "meets" else r"\\"))
    out.append(r"\end{tabular}")
    if d.max_step is not None:
        out.append(f"\n\nLargest nonlinear step meeting the requirements: {d.max_step.amplitude:.4g}.")
    out.append("\n\n\\textbf{Verdict:} " + latex_text(d.verdict))
    return "\n".join(out) + "\n"
