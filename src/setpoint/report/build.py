"""ReportInputs → Document → files: report.html, report.tex, report.md, the figures and
the MATLAB/Octave script, written only once everything has been computed (by
``setpoint.reportinputs.prepare``, before: nothing here designs or simulates)."""

from __future__ import annotations

import datetime
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._files import write_directory
from . import analysis_sections, control_sections, matlab, writers
from . import design_sections as ds
from .document import Document, Note, Para, Section


@dataclass
class Built:
    document: Document
    script_name: str
    script: str
    timings: dict[str, float] = field(default_factory=dict)
    numbers: dict = field(default_factory=dict)     # what the script must reproduce
    c_files: dict[str, str] = field(default_factory=dict)   # a discrete design's C controller


def _quiet(stage: str) -> None:
    pass


STAGES = 2          # the calls of ``stage`` in build


def build(inputs, stage=_quiet) -> Built:
    """The report of ``inputs`` (a ``reportinputs.ReportInputs``: the analysis, the design
    or why there is none, the runs its sections show), computing nothing of its own.
    ``stage(name)`` is called as each of the STAGES parts begins (a progress line)."""
    timings: dict[str, float] = {}
    a, d, why = inputs.analysis, inputs.design, inputs.no_design
    model = a.model

    t0 = time.perf_counter()
    stage("analysis figures")
    sections: list[Section] = analysis_sections.analysis_sections(a)
    timings["analysis sections and figures"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    numbers: dict = {"poles": a.tf().poles if a.transfer else (), "zeros": a.tf().zeros if a.transfer else ()}
    controller = None
    step_figs = None
    if d is not None:
        controller = d.controller
        sections.append(ds.specifications_section(d))
        sec, lp = ds.controller_section(a, d, inputs.loop)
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
        controller, lp, step_figs = inputs.controller, inputs.loop, inputs.linear_step
        if controller is not None and not model.sections.hardware.ideal:
            # the polynomial loop of control_sections is continuous and delay-free: a
            # discrete or delayed loop is the design's (setpoint design, with requirements)
            sections.append(control_sections.missing(
                "Controller loop", "Not in this report: the model's controller runs sampled, "
                "delayed or limited ([controller] sample_time, [model] delay, [actuator]), "
                "which only the design's verification covers; add [requirements] to have it."))
            controller = None
        if controller is not None:
            sec, lp = control_sections.loop_section(a, controller, inputs.source, lp)
            sections.append(sec)
            sections.append(control_sections.linear_step_section(a, controller, step_figs))
            numbers.update(margins=lp.margins, closed_poles=lp.closed_poles,
                           settling_time=step_figs["settling_time"])
        if model.sections.requirements is not None:
            sections.append(control_sections.missing(
                "Controller design and verification", f"Not in this report: {why}.", "2b–2f"))
    for sec in (ds.time_section(a, inputs.time_run), ds.parametric_section(a, inputs.study),
                ds.phase_section(a, inputs.phase)):
        if sec is not None:
            sections.append(sec)
    timings["loop and simulation sections"] = time.perf_counter() - t0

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
    blocks = [Para(f"The script {name}.m (beside this report) rebuilds A, B, C, D and G(s), the "
                   "controller, the margins, the linear step response and the nonlinear closed "
                   "loop with ode45 in MATLAB or GNU Octave, and prints the key numbers.")]
    c_files = _c_files(d)
    if c_files:
        blocks.append(Para(
            "The controller as it runs on the target is in c/setpoint_controller.h and "
            "c/setpoint_controller.c (beside this report): the discrete controller verified "
            "above, with the operating-point offsets, the actuator limits and the anti-windup "
            "built in, as `setpoint export --c` writes it (docs/howto/c-controller.md)."))
    sections.append(Section("Reproducing the numbers", tuple(blocks)))
    timings["script"] = time.perf_counter() - t0
    doc = Document(
        title=f"{model.name}: analysis and control",
        subtitle=(f"Written by setpoint from {Path(model.source).name} on "
                  f"{datetime.date.today().isoformat()}"),
        sections=tuple(sections))
    return Built(doc, name, script, timings, numbers, c_files)


def _c_files(design) -> dict[str, str]:
    """A discrete design's C controller, rendered as the export command renders it
    (nothing computed: the design's own discrete matrices and anti-windup)."""
    if design is None or not getattr(design.controller, "sample_time", None):
        return {}
    from ..export import design_files
    return {f"c/{name}": text for name, text in design_files(design).items()}


def outputs(built: Built) -> dict[str, str | bytes]:
    files: dict[str, str | bytes] = {}
    t0 = time.perf_counter()
    files["report.html"] = writers.to_html(built.document)
    files["report.tex"] = writers.to_latex(built.document)
    files["report.md"] = writers.to_markdown(built.document)
    files[built.script_name + ".m"] = built.script
    files.update(built.c_files)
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
