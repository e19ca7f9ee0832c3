"""``setpoint report MODEL -o DIR``: the whole workflow written up."""

from __future__ import annotations

import sys
import time


def add_arguments(parser) -> None:
    from ._simcli import path_type
    parser.add_argument("-o", "--output", required=True, metavar="DIR",
                        type=path_type("--output", "rov-report"),
                        help="directory for report.html, report.tex, report.md, figures/ "
                             "and the MATLAB/Octave script")
    parser.add_argument("--force", action="store_true",
                        help="overwrite an existing report in DIR")
    parser.add_argument("--timings", action="store_true",
                        help="print how long each part took (stderr)")


def run(args) -> int:
    from ._simcli import compile_ahead
    from ..analysis import analyze
    from ..modelfile import load_model
    from ..report import build
    from .. import reportinputs

    from .._files import check_directory

    # Refuse before the (long) computation, not after it.
    check_directory(args.output, args.force)
    t0 = time.perf_counter()
    compile_ahead()
    model = load_model(args.model)
    t_load = time.perf_counter() - t0
    from ..progress import Stages
    stages = Stages("setpoint report", 1 + reportinputs.STAGES + build.STAGES + 1)
    try:
        stages("analysis")
        t1 = time.perf_counter()
        analysis = analyze(model)
        t_analysis = time.perf_counter() - t1
        inputs = reportinputs.prepare(analysis, stage=stages)
        t_inputs = time.perf_counter() - t1 - t_analysis
        built = build.build(inputs, stage=stages)
        stages("writing the files")
        paths = build.write(built, args.output, force=args.force)
    finally:
        stages.close()
    total = time.perf_counter() - t0
    print(f"setpoint report: wrote {len(paths)} files to {args.output} "
          f"(report.html, report.tex, report.md, {built.script_name}.m, "
          f"{len(built.document.figures())} figures) in {total:.1f} s")
    if args.timings:
        print(f"  load model: {t_load:.2f} s", file=sys.stderr)
        print(f"  analysis: {t_analysis:.2f} s", file=sys.stderr)
        print(f"  design and simulations: {t_inputs:.2f} s", file=sys.stderr)
        for k, v in built.timings.items():
            print(f"  {k}: {v:.2f} s", file=sys.stderr)
    return 0
