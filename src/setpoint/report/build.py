"""Model → Document → files: report.html, report.tex, report.md, the figures and
the MATLAB/Octave script, written only once everything has been computed."""

from __future__ import annotations

import datetime
import importlib.util
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._files import write_directory
from . import analysis_sections, control_sections, matlab, writers
from .document import Document, Note, Para, Section


@dataclass
class Built:
    document: Document
    script_name: str
    script: str
    timings: dict[str, float] = field(default_factory=dict)
    numbers: dict = field(default_factory=dict)     # what the script must reproduce


def _available(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def _quiet(stage: str) -> None:
    pass


STAGES = 5          # the calls of ``stage`` in build


def build(model, analysis=None, stage=_quiet, design=None) -> Built:
    """``stage(name)`` is called as each of the STAGES parts begins (a progress line).
    ``design``: the caller's (of this analysis), written up instead of designing."""
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    stage("analysis")
    if analysis is None:
        from ..analysis import analyze
        analysis = analyze(model)
    timings["analysis"] = time.perf_counter() - t0
    a = analysis

    t0 = time.perf_counter()
    stage("analysis figures")
    sections: list[Section] = analysis_sections.analysis_sections(a)
    timings["analysis sections and figures"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    numbers: dict = {"poles": a.tf().poles if a.transfer else (), "zeros": a.tf().zeros if a.transfer else ()}
    d, why = (None, "setpoint.design is not available in this build")
    if design is not None:
        stage("controller design and verification")
        d, why = design, ""
    elif _available("setpoint.design"):
        from . import design_sections as ds
        stage("controller design and verification")
        d, why = ds.run_design(a)
    else:
        stage("controller")
    timings["design"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    controller = None
    step_figs = None
    if d is not None:
        from . import design_sections as ds
        controller = d.controller
        sections.append(ds.specifications_section(d))
        sec, lp = ds.controller_section(a, d)
        sections.append(sec)
        sections.extend(ds.verification_sections(a, d))
        numbers.update(margins=d.margins, closed_poles=d.poles,
                       settling_time=d.linear.figures["settling_time"] if d.linear else None,
                       overshoot=d.linear.figures.get("overshoot") if d.linear else None)
        if d.nonlinear is not None:
            numbers.update(nonlinear=dict(d.nonlinear.figures), nonlinear_kind=d.nonlinear.kind)
        if d.linear is not None and d.linear.t is not None:
            step_figs = {"t": d.linear.t}
    else:
        req_sec = control_sections.requirements_section(a)
        if req_sec is not None:
            sections.append(req_sec)
        controller, source = control_sections.controller_source(a)
        if controller is not None:
            sec, lp = control_sections.loop_section(a, controller, source)
            sections.append(sec)
            lin_sec, step_figs = control_sections.linear_step_section(a, controller, lp)
            sections.append(lin_sec)
            numbers.update(margins=lp.margins, closed_poles=lp.closed_poles,
                           settling_time=step_figs["settling_time"])
        if model.sections.requirements is not None:
            sections.append(control_sections.missing(
                "Controller design and verification", f"Not in this report: {why}.", "2b–2f"))
    timings["loop sections and figures"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    stage("simulations")
    if _available("setpoint.sim"):
        from . import design_sections as ds
        for make in (ds.time_section, ds.parametric_section, ds.phase_section):
            sec = make(a)
            if sec is not None:
                sections.append(sec)
    else:
        for what, present in (("Parametric study", model.sections.study is not None),
                              ("Phase portraits", model.sections.phase is not None)):
            if present:
                sections.append(control_sections.missing(
                    what, "Not available in this build: setpoint.sim (simulation) is missing."))
    timings["simulation sections"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    stage("MATLAB/Octave script")
    req = model.sections.requirements
    t_final = float(step_figs["t"][-1]) if step_figs else 35.0
    disturbance = None
    t_final_nl = None
    if d is not None and d.nonlinear is not None and d.nonlinear.t is not None \
            and len(d.nonlinear.t):
        # the script's ode45 runs over the horizon of setpoint's own nonlinear check
        t_final_nl = float(d.nonlinear.t[-1])
    if d is not None and d.nonlinear is not None and d.nonlinear.kind == "disturbance":
        # Regulation: the design was verified on a disturbance step; so is the script.
        disturbance = (a.linear.disturbances[0], float(d.nonlinear.amplitude))
        if d.nonlinear.t is not None and len(d.nonlinear.t):
            t_final = float(d.nonlinear.t[-1])
    script = matlab.generate(a, controller, reference=req.reference if req else 1.0,
                             band=req.settling_band if req else 0.02, t_final=t_final,
                             disturbance=disturbance, t_final_nonlinear=t_final_nl,
                             step_definition=d.specs.step_definition if d is not None
                             else "setpoint",
                             hardware=d.hardware if d is not None else None)
    name = matlab.script_name(model)
    sections.append(Section("Reproducing the numbers", (
        Para(f"The script {name}.m (beside this report) rebuilds A, B, C, D and G(s), the "
             "controller, the margins, the linear step response and the nonlinear closed loop "
             "with ode45 in MATLAB or GNU Octave, and prints the key numbers."),)))
    timings["script"] = time.perf_counter() - t0
    doc = Document(
        title=f"{model.name}: analysis and control",
        subtitle=(f"Written by setpoint from {Path(model.source).name} on "
                  f"{datetime.date.today().isoformat()}"),
        sections=tuple(sections))
    return Built(doc, name, script, timings, numbers)


def outputs(built: Built) -> dict[str, str | bytes]:
    files: dict[str, str | bytes] = {}
    t0 = time.perf_counter()
    files["report.html"] = writers.to_html(built.document)
    files["report.tex"] = writers.to_latex(built.document)
    files["report.md"] = writers.to_markdown(built.document)
    files[built.script_name + ".m"] = built.script
    for fig in built.document.figures():
        files[f"figures/{fig.name}.svg"] = fig.svg
        files[f"figures/{fig.name}.pdf"] = fig.pdf
    built.timings["writers"] = time.perf_counter() - t0
    return files


def write(built: Built, outdir: str | Path, force: bool = False) -> list[Path]:
    """The report as the directory ``outdir``, replaced as a whole (setpoint._files.
    write_directory): a directory setpoint wrote is replaced, anything else needs force."""
    return write_directory(outdir, outputs(built), force=force)


def note(text: str) -> Note:
    return Note(text)
