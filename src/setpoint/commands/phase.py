"""setpoint phase MODEL: phase portraits of the model's [phase] planes, 2D and 3D."""

from __future__ import annotations

from pathlib import Path

from . import _simcli as cli


def add_arguments(p) -> None:
    cli.add_common(p, closed_loop=False)
    p.add_argument("--plane", action="append", default=[], metavar="A,B[,C]",
                   help="a plane of two or three states, e.g. \"theta,theta'\" (repeatable; "
                        "default: the model's [phase] planes)")
    p.add_argument("--start", action="append", default=[], metavar="NAME=V,...",
                   help="one more initial state, e.g. \"theta=pi/5,x'=0\" (repeatable)")
    p.add_argument("--no-family", action="store_true",
                   help="only the given initial states (default: also 0.5x and 1.5x their "
                        "deviation from the reference point)")
    p.add_argument("--plot", metavar="FILE", type=cli.path_type("--plot", "phase.svg"),
                   help="figure name; one file per plane, FILE-A-B.svg (default "
                        "MODEL-phase.svg in the current directory; PNG by suffix)")
    p.add_argument("--json", action="store_true", help="print a summary as JSON")


def run(args) -> int:
    import setpoint
    from .. import workflow
    from .._files import check_outputs, write_stdout
    from ..plots.style import numbered, save

    cli.compile_ahead()
    model = setpoint.load_model(args.model)
    planes = workflow.phase_planes(model, [tuple(s.strip() for s in p.split(","))
                                           for p in args.plane], "--plane")
    # one figure per plane, every one checked before the first run
    base = args.plot or f"{Path(args.model).stem}-phase.svg"
    paths = [numbered(base, "-".join(pl)) for pl in planes]
    check_outputs(paths, args.force)
    starts = []
    for item in args.start:
        if not item.strip(" ,"):
            raise cli.ModelError("--start '' gives no initial state",
                                 hint=f"e.g. {cli.EXAMPLES['--start']}")
        starts.append(cli.parse_initial(model, [s for s in item.split(",") if s.strip()],
                                        option="--start"))
    rtol, atol = cli.tolerances(args, model)
    portrait = workflow.phase_portrait(
        model, planes, starts=starts or None,
        initial=cli.parse_initial(model, args.initial), family=not args.no_family,
        inputs=cli.parse_inputs(model, args.input),
        parameters=cli.parse_parameters(model, args.parameter), t_final=args.t_final,
        points=args.points, rtol=rtol, atol=atol)
    for r, lab in zip(portrait.runs, portrait.labels):
        if not r.ok:
            cli.note(f"setpoint phase: the run from {lab} failed at t = {r.failed_at:.4g}: "
                     f"{r.message}")
    if not any(len(r.t) > 1 for r in portrait.runs):
        return 1
    files = []
    for path, fig in zip(paths, portrait.figures()):
        files.append(save(fig, path, force=args.force))
        cli.note(f"wrote {files[-1]}")
    if args.json:
        from ..jsonencode import dumps
        write_stdout(dumps(portrait.to_json(files)) + "\n")
    return 0 if portrait.ok else 1
