"""``setpoint design MODEL``: requirements → specifications → C(s) → verified on
the linear and the nonlinear model (exam part 2)."""

from __future__ import annotations

import argparse
import os

# The designer works on matrices of order ≲ 10: multi-threaded BLAS only adds
# contention (10× slower on a busy 2-core machine).  Must precede numpy's import.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")


def add_arguments(p) -> None:
    p.add_argument("--controller", metavar="FILE|C(s)",
                   help="check this controller instead of designing one (the JSON of "
                        "`setpoint design --json`, or its 'controller' object), or a "
                        "transfer function in s in unity feedback, e.g. "
                        "\"12*(s + 0.5)/(s*(s + 5))\"")
    p.add_argument("--design", action="store_true",
                   help="design a controller even when the model has a [controller] section")
    from .. import ranges
    from ._simcli import number_type, path_type
    p.add_argument("--sample-time", metavar="Ts|auto", type=_sample_time,
                   help="design and verify a discrete controller every Ts (the model's time "
                        "unit), or 'auto' to have one proposed from the loop's bandwidth; "
                        "overrides [controller] sample_time")
    p.add_argument("--structure", choices=["pid"],
                   help="restrict the designer to one family: pid (a PID with a derivative "
                        "filter, also printed in parallel and standard form)")
    p.add_argument("--max-bandwidth",
                   help="upper bound on the crossover [rad per the model's time unit]",
                   type=number_type(ranges.MAX_BANDWIDTH))
    p.add_argument("--max-control", help="bound on |δu| for the reference step",
                   type=number_type(ranges.MAX_CONTROL))
    p.add_argument("--max-step", help="bound of the nonlinear step search",
                   type=number_type(ranges.MAX_STEP))
    p.add_argument("--disturbance-step", type=number_type(ranges.DISTURBANCE_STEP),
                   help="disturbance step amplitude (default: 10 %% of its nominal value; if that "
                        "is 0, the step moving the output by 10 %% of the reference open loop; a unit "
                        "step when that has no finite static gain; the output says which)")
    p.add_argument("--step-figures", choices=["setpoint", "matlab"], default="setpoint",
                   help="how step figures are read: setpoint's (interpolated, refined between "
                        "samples) or MATLAB stepinfo's (docs/step-figures.md)")
    p.add_argument("--json", action="store_true", help="print the setpoint.design/1 document")
    p.add_argument("--latex", metavar="FILE", type=path_type("--latex", "design.tex"),
                   help="write a LaTeX fragment")
    p.add_argument("--plot", metavar="FILE", type=path_type("--plot", "design.svg"),
                   help="figures, one file each: FILE-bode_loop.svg, FILE-root_locus.svg, ... "
                        "(PDF or PNG by suffix)")
    # before --plot FILE (the spelling of every other command): still read, with a warning
    p.add_argument("--plots", metavar="DIR", help=argparse.SUPPRESS)
    p.add_argument("--format", default="svg", choices=["svg", "pdf"], help=argparse.SUPPRESS)
    p.add_argument("--force", action="store_true", help="overwrite existing output files")


def run(args) -> int:
    from ._simcli import compile_ahead

    from .. import load_model, workflow
    from .._files import check_output, check_outputs, write_atomic
    from ..design.designer import analysis_for_design
    from ..design.render import latex, text, to_json
    from ..jsonencode import dumps
    from ..errors import ModelError
    from ._simcli import load_controller

    # bad output paths are found before the design runs, not after it
    figures = _figure_names(args)
    if args.plots and os.path.exists(args.plots) and not os.path.isdir(args.plots):
        raise ModelError("--plots needs a directory, and this is a file", file=args.plots,
                         hint="give a new or an existing directory, e.g. --plots figures/")
    if args.controller and args.design:
        raise ModelError("--controller checks a controller and --design designs one",
                         hint="drop one of them")
    paths = []
    if figures:                     # the old --plots DIR may be created; --plot FILE's not
        from ..design.plots import plot_paths
        if args.plots:
            check_output(figures[0], args.force, directory=True)
        paths = plot_paths(*figures) if args.plot or os.path.isdir(figures[0]) else []
    check_outputs(([args.latex] if args.latex else []) + paths, args.force)
    compile_ahead()
    from ..progress import Stages
    # the model and analysis, the design's own stages (counted once the controller is
    # known) and the figures
    stages = Stages("setpoint design", 1 + bool(figures))
    try:
        stages("model and analysis")
        model = load_model(args.model)
        K = load_controller(model, args.controller) if args.controller else None
        analysis = analysis_for_design(model)
        checks = K is not None or (model.sections.controller is not None and not args.design)
        stages.total += 3 if checks else 4
        d = workflow.design_controller(
            analysis, controller=K, design=args.design, max_bandwidth=args.max_bandwidth,
            max_control=args.max_control, max_step=args.max_step,
            disturbance_step=args.disturbance_step, stage=stages,
            step_definition=args.step_figures, sample_time=args.sample_time,
            structure=args.structure)
        if args.latex:
            write_atomic(args.latex, latex(d), force=args.force)
        if figures:
            from ..design.plots import write_plots
            stages("figures")
            write_plots(d, figures[0], fmt=figures[1], prefix=figures[2], force=args.force)
    finally:
        stages.close()
    if args.json:
        from .._files import write_stdout
        write_stdout(dumps(to_json(d), indent=2) + "\n")
    else:
        print(text(d), end="")
        if d.checked_only and not args.controller:
            print("(the model's [controller] was checked; pass --design to design a new one)")
    return 0 if d.meets else 1


def _sample_time(text: str):
    """--sample-time: 'auto' or a positive number (argparse reports the error)."""
    import math
    if text == "auto":
        return text
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'auto', got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"the sample time must be a positive number, got {text!r}")
    return v


def _figure_names(args) -> tuple[str, str, str] | None:
    """(directory, format, prefix) of the figures: --plot out/rov.svg gives
    out/rov-root_locus.svg, ...; the old --plots DIR gives DIR/root_locus.svg."""
    import sys
    from pathlib import Path
    if args.plot and args.plots:
        from ..errors import ModelError
        raise ModelError("--plot and --plots both given", hint="use --plot FILE only")
    if args.plots:
        print("setpoint design: warning: --plots DIR is deprecated; use --plot FILE "
              f"(figures FILE-NAME.svg), e.g. --plot {Path(args.plots) / 'design.svg'}",
              file=sys.stderr)
        return args.plots, args.format, ""
    if not args.plot:
        return None
    p = Path(args.plot)
    fmt = {".pdf": "pdf", ".png": "png"}.get(p.suffix.lower(), "svg")
    return str(p.parent), fmt, f"{p.stem if p.suffix else p.name}-"
