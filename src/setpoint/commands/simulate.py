"""setpoint simulate MODEL: one run, open loop or closed loop."""

from __future__ import annotations

import io
import sys

from . import _simcli as cli


def add_arguments(p) -> None:
    cli.add_common(p)
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true",
                     help="print the trajectory as JSON (schema setpoint.simulation/1)")
    out.add_argument("--csv", metavar="FILE", type=cli.path_type("--csv", "run.csv"),
                     help="write the trajectory as CSV")
    p.add_argument("--plot", metavar="FILE", type=cli.path_type("--plot", "run.svg"), help="write a figure (SVG, or PNG by suffix)")
    p.add_argument("--step-figures", choices=["setpoint", "matlab"], default="setpoint",
                   help="closed loop: how step figures are read, setpoint's (interpolated, "
                        "refined between samples) or MATLAB stepinfo's (docs/step-figures.md)")


def _csv(sim) -> str:
    buf = io.StringIO()
    cols = sim.columns()
    buf.write(",".join(name for name, _ in cols) + "\n")
    for i in range(len(sim.t)):
        buf.write(",".join(repr(float(v[i])) for _, v in cols) + "\n")
    return buf.getvalue()


def run(args) -> int:
    import setpoint
    from .. import workflow

    cli.check_loop_options(args)
    # every output is checked before the run, not after it
    from .._files import check_outputs
    check_outputs([p for p in (args.csv, args.plot) if p], args.force)
    cli.compile_ahead()
    model = setpoint.load_model(args.model)
    rtol, atol = cli.tolerances(args, model)
    parameters = cli.parse_parameters(model, args.parameter)
    common = dict(parameters=parameters, t_final=args.t_final, points=args.points, rtol=rtol,
                  atol=atol)
    if args.closed_loop:
        if args.input or args.initial:
            cli.note("note: --input/--initial are ignored with --closed-loop (the run starts "
                     "at the operating point; use --parameter to change the plant)")
        K = cli.load_controller(model, args.controller)
        result = workflow.simulate(model, controller=K, reference=args.reference,
                                   linear=args.linear,
                                   step_definition=args.step_figures, **common)
    else:
        result = workflow.simulate(model, inputs=cli.parse_inputs(model, args.input),
                                   initial=cli.parse_initial(model, args.initial), **common)
    run = result.trajectory
    if args.json:
        from .._files import write_stdout
        from ..jsonencode import dumps
        write_stdout(dumps(result.to_json()) + "\n")
    elif args.csv:
        from .._files import write_atomic
        write_atomic(args.csv, _csv(result), force=args.force)
    else:
        _summary(model, run, result.figures, result.reference)
    if args.plot:
        from ..plots.style import save
        from ..plots.timeseries import plot_run
        target = ((result.output, result.ybar, result.reference, result.band)
                  if result.closed_loop else None)
        fig = plot_run(model, run, title=result.title, values=result.values, target=target)
        cli.note(f"wrote {save(fig, args.plot, force=args.force)}")
    if result.backend == "scipy":
        cli.note("note: no C compiler found; simulated with SciPy (much slower)")
    if not run.ok:
        cli.note(f"setpoint simulate: the run failed at t = {run.failed_at:.6g}: "
                 f"{run.message}")
        return 1
    return 0


def _summary(model, run, figures, reference) -> None:
    w = sys.stdout.write
    w(f"{model.name}: {'ok' if run.ok else 'FAILED'}, {len(run.t)} points to "
      f"t = {run.t[-1]:g} {model.time_unit}\n")
    w("final values:\n")
    for group in (run.states, run.inputs, run.outputs):
        for k, v in group.items():
            w(f"  {k:>10} = {v[-1]: .6g}\n")
    if figures:
        w(f"step response (reference {reference:g}; figures by the {figures['definition']} "
          "definition, docs/step-figures.md):\n")
        for k in ("settling_time", "overshoot", "undershoot", "steady_state_error", "rise_time"):
            v = figures[k]
            w(f"  {k:>18} = " + ("undefined" if v is None else f"{v:.4g}") + "\n")
        w(f"  {'meets requirements':>18} = {'yes' if figures['meets'] else 'no'}\n")
