"""What each result shows in a notebook: a one-line summary, and a report Document
of its derivation and figures built by the report's own section builders
(setpoint.report.*) and figure functions (setpoint.plots.*).

Nothing is computed here: the summaries read the results' attributes, the
Documents lay out what the stages recorded.  Imported on first display only.
"""

from __future__ import annotations

import math

from .report.document import Document, Note, Para, Section, Table

STRUCTURES = {"unity": "unity feedback C(s)", "inner-outer": "inner loop Ci(s) and C(s)",
              "state-feedback": "observer-based state feedback",
              "state-space": "state-space K(s)"}


def _kind(obj) -> str:
    return type(obj).__name__


# ------------------------------------------------------------------ one line
def summary(obj) -> str:
    return f"<{_kind(obj)} {obj_name(obj)}: {_SUMMARY[_kind(obj)](obj)}>"


def obj_name(obj) -> str:
    """The model's name: a Model's own, a Design's model_name, the others' model."""
    if _kind(obj) == "Model":
        return obj.name
    model = getattr(obj, "model", None)
    return model.name if model is not None else obj.model_name


def _model_line(m) -> str:
    return (f"{len(m.states)} states ({', '.join(m.state_names)}), inputs "
            f"{', '.join(m.input_names) or 'none'}, outputs {', '.join(m.output_names) or 'none'}")


def _analysis_line(a) -> str:
    tfs = ", ".join(f"{g.output}/{g.input}" for g in a.transfer if g.kind == "input")
    stability = a.free.stability if a.free is not None else "stability not computed"
    return (f"equilibrium ({a.op.method}), {stability}"
            + (f", transfer functions {tfs}" if tfs else ""))


def _design_line(d) -> str:
    return (f"{d.input} → {d.output}, {STRUCTURES.get(d.structure, d.structure)}"
            + (" (checked)" if d.checked_only else "")
            + f", {'MEETS' if d.meets else 'DOES NOT MEET'}")


def _simulation_line(s) -> str:
    tr = s.trajectory
    loop = (f"{'linearized' if s.linear else 'nonlinear'} closed loop, reference {s.reference:g}"
            if s.closed_loop else "open loop")
    end = f"t = {tr.t[-1]:g} {s.model.time_unit}" if len(tr.t) else "no samples"
    text = f"{loop}, {len(tr.t)} points to {end}, " + (
        "ok" if tr.ok else f"FAILED at t = {tr.failed_at:.4g}")
    if s.figures:
        ts = s.figures.get("settling_time")
        if ts is not None and math.isfinite(ts):
            text += f", settling {ts:.4g} {s.model.time_unit}"
        text += ", MEETS" if s.figures.get("meets") else ", DOES NOT MEET"
    return text


def _sweep_line(s) -> str:
    doc = s.tail
    text = (f"{s.mode}, {doc['finished']} runs, {doc['failed']} failed, "
            f"{'closed' if s.closed_loop else 'open'} loop")
    return text + (f", {doc['meets']} meet the requirements" if s.closed_loop else "")


def _phase_line(p) -> str:
    planes = "; ".join(", ".join(pl.axes) for pl in p.planes)
    neq = sum(len(pl.equilibria) for pl in p.planes)
    return (f"{len(p.planes)} plane{'s' if len(p.planes) != 1 else ''} ({planes}), "
            f"{len(p.runs)} runs, {neq} equilibri{'um' if neq == 1 else 'a'}")


_SUMMARY = {"Model": _model_line, "Analysis": _analysis_line, "Design": _design_line,
            "Simulation": _simulation_line, "Sweep": _sweep_line, "PhasePortrait": _phase_line}


# ------------------------------------------------------------------ the derivation
def document(obj) -> Document:
    sections = _SECTIONS[_kind(obj)](obj)
    return Document(title=f"{obj_name(obj)}", subtitle=summary(obj)[1:-1],
                    sections=tuple(sections))


def _model_sections(m) -> list[Section]:
    from .report import analysis_sections as asec
    return [asec.model_section(m), asec.equations_section(m)]


def _analysis_sections(a) -> list[Section]:
    from .report import analysis_sections as asec
    if a.free is None:          # the designer's analysis skips the free evolution
        return [asec.equilibrium_section(a), asec.linearization_section(a),
                asec.transfer_section(a, a.model.time_unit or "s")]
    return asec.analysis_sections(a)


def _design_sections(d) -> list[Section]:
    from .report import design_sections as ds
    a = d.analysis
    if a is None:
        from .design.render import text
        from .report.document import Code
        return [Section("Design", (Para(d.verdict + "."), Code(text(d))))]
    from .reportinputs import design_loop
    return ([ds.specifications_section(d), ds.controller_section(a, d, design_loop(a, d))[0]]
            + ds.verification_sections(a, d))


def _figure(fig, name: str, caption: str):
    from .report import figures
    return figures.save(fig, name, caption, width=1.0, own=False)


_FIGURES = (("settling_time", "settling time"), ("overshoot", "overshoot"),
            ("undershoot", "undershoot"), ("steady_state_error", "steady-state error"),
            ("rise_time", "rise time"), ("final_value", "final value δy"))


def _simulation_sections(s) -> list[Section]:
    from .plots.timeseries import plot_run
    tr = s.trajectory
    blocks: list = [Para(s.title + ".")]
    if not tr.ok:
        blocks.append(Note(f"The run failed at t = {tr.failed_at}: {tr.message}"))
    if s.figures:
        rows = tuple((label, _number(s.figures.get(key))) for key, label in _FIGURES)
        blocks.append(Table(("figure", "value"), rows + (
            ("meets the requirements", "yes" if s.figures.get("meets") else "NO"),),
            f"Step response of {s.output} (band ±{s.band:.0%})"))
    if len(tr.t) > 1:
        target = (s.output, s.ybar, s.reference, s.band) if s.closed_loop else None
        fig = plot_run(s.model, tr, title=s.title, values=s.values, target=target)
        blocks.append(_figure(fig, "simulation", "States, outputs and inputs against time."))
    return [Section("Simulation", tuple(blocks))]


def _number(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.4g}"


def _sweep_sections(s) -> list[Section]:
    from .plots.timeseries import plot_overlay
    cols, data = s.table()
    blocks: list = [Para(f"{s.mode} over " + (", ".join(s.vary) or ", ".join(s.perturb))
                         + f", {len(s.runs)} runs.")]
    shown = [c for c in cols if c not in ("ok", "meets")]
    rows = tuple((r.label, *[_number(v) for v in row[:len(shown)]],
                  *(["yes" if row[cols.index("meets")] else "no"] if s.closed_loop else []),
                  "yes" if row[cols.index("ok")] else "FAILED")
                 for r, row in zip(s.runs[:40], data[:40]))
    blocks.append(Table(("run", *shown, *(["meets"] if s.closed_loop else []), "ok"), rows,
                        "Runs" + (f" (the first 40 of {len(s.runs)})" if len(s.runs) > 40 else "")))
    good = [(r, tr, v) for (_, r), tr, v in zip(s.drawn, s.trajectories, s.values)
            if len(tr.t) > 1]
    if good:
        show = (tuple(s.model.state_names) + (s.output,) + tuple(s.model.input_names)
                if s.closed_loop else None)
        target = (s.ybar, s.reference, s.band) if s.closed_loop else None
        sample = len(good) < len(s.columns)
        fig = plot_overlay(s.model, [g[1] for g in good], [g[0].label for g in good],
                           title=f"{s.model.name}: {s.mode}", values=[g[2] for g in good],
                           show=show, target=target, bands=s.bands,
                           runs_in_study=(s.tail["finished"], s.tail["failed"]))
        blocks.append(_figure(fig, "sweep", f"{len(good)} of {len(s.columns)} runs drawn, "
                              "over the bands of all of them." if sample else
                              "Every run, overlaid."))
    return [Section("Parametric study" if s.mode != "monte-carlo" else "Monte Carlo",
                    tuple(blocks))]


def _phase_sections(p) -> list[Section]:
    blocks: list = [Para(f"Trajectories of the nonlinear model from {'; '.join(p.labels)}"
                         + (f" with {p.inputs}" if p.inputs else "")
                         + f", {p.t_final:g} {p.model.time_unit}.")]
    for pl, fig in zip(p.planes, p.figures()):
        blocks.append(_figure(fig, "phase_" + "_".join(x.replace("'", "d") for x in pl.axes),
                              pl.title.replace("\n", "; ") + "."))
    return [Section("Phase portraits", tuple(blocks))]


_SECTIONS = {"Model": _model_sections, "Analysis": _analysis_sections,
             "Design": _design_sections, "Simulation": _simulation_sections,
             "Sweep": _sweep_sections, "PhasePortrait": _phase_sections}
