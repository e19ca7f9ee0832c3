"""setpoint simulate MODEL: one run, open loop or closed loop."""

from __future__ import annotations

import io
import json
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


def _document(model, run, *, closed_loop, figures, reference, backend) -> dict:
    doc = {
        "schema": "setpoint.simulation/1",
        "model": model.name,
        "time_unit": model.time_unit or "s",
        "closed_loop": closed_loop,
        "ok": run.ok,
        "message": run.message,
        "failed_at": run.failed_at,
        "t": cli.json_list(run.t),
        "states": {k: cli.json_list(v) for k, v in run.states.items()},
        "inputs": {k: cli.json_list(v) for k, v in run.inputs.items()},
        "outputs": {k: cli.json_list(v) for k, v in run.outputs.items()},
        "parameters": run.parameters,
        "backend": backend,
    }
    if closed_loop:
        doc["reference"] = reference
        doc["controller_states"] = [cli.json_list(v) for v in run.controller_states]
        doc["step"] = {k: (cli.num(v) if isinstance(v, float) else v) for k, v in figures.items()}
    return doc


def _csv(run) -> str:
    buf = io.StringIO()
    cols = [("t", run.t)] + list(run.states.items()) + \
        [(f"xk{i + 1}", v) for i, v in enumerate(run.controller_states)] + \
        list(run.inputs.items()) + list(run.outputs.items())
    buf.write(",".join(name for name, _ in cols) + "\n")
    for i in range(len(run.t)):
        buf.write(",".join(repr(float(v[i])) for _, v in cols) + "\n")
    return buf.getvalue()


def run(args) -> int:
    import setpoint
    from ..sim import simulate, simulate_closed_loop
    from ..sim.metrics import meets, step_metrics
    from ..sim.api import y_bar
    from ..sim.prepared import backend as sim_backend

    cli.check_loop_options(args)
    # every output is checked before the run, not after it
    from .._files import check_outputs
    check_outputs([p for p in (args.csv, args.plot) if p], args.force)
    cli.compile_ahead()
    model = setpoint.load_model(args.model)
    sim = model.sections.simulation
    rtol, atol = cli.tolerances(args, model)
    parameters = cli.parse_parameters(model, args.parameter)
    points = args.points or sim.points or 1001
    figures, reference, target = {}, None, None
    if args.closed_loop:
        op = cli.operating_point(model, required=True)
        K = cli.load_controller(model, args.controller)
        req = model.sections.requirements
        reference = args.reference if args.reference is not None else (
            req.reference if req else 1.0)
        t_final = args.t_final or cli.closed_loop_horizon(model)
        if args.input or args.initial:
            cli.note("note: --input/--initial are ignored with --closed-loop (the run starts "
                     "at the operating point; use --parameter to change the plant)")
        result = simulate_closed_loop(op, K, reference=reference, t_final=t_final,
                                      parameters=parameters, points=points, rtol=rtol,
                                      atol=atol, linear=args.linear)
        out_name = (req.output if req and req.output else model.output_names[0])
        ybar = y_bar(op)[out_name]
        band = req.settling_band if req else 0.02
        if result.ok:
            figures = step_metrics(result.t, result.outputs[out_name] - ybar, reference, band)
            figures["meets"] = meets(figures, req)
        target = (out_name, ybar, reference, band)
        kind = "linearized" if args.linear else "nonlinear"
        title = f"{model.name}: {kind} closed loop, reference step {reference:g}"
    else:
        op = cli.operating_point(model, required=False)
        inputs = dict(sim.input)
        inputs.update(cli.parse_inputs(model, args.input))
        initial = dict(sim.initial)
        initial.update(cli.parse_initial(model, args.initial))
        t_final = args.t_final or sim.t_final or 10.0
        result = simulate(model, t_final=t_final, initial=initial, inputs=inputs,
                          parameters=parameters, op=op, points=points, rtol=rtol, atol=atol)
        title = f"{model.name}: open loop, " + ", ".join(
            f"{k} = {setpoint.expr.to_text(v)}" for k, v in inputs.items())
    backend = sim_backend()

    if args.json:
        from .._files import write_stdout
        write_stdout(json.dumps(_document(model, result, closed_loop=args.closed_loop,
                                          figures=figures, reference=reference,
                                          backend=backend), allow_nan=False) + "\n")
    elif args.csv:
        from .._files import write_atomic
        write_atomic(args.csv, _csv(result), force=args.force)
    else:
        _summary(model, result, figures, reference)
    if args.plot:
        from ..plots.style import save
        from ..plots.timeseries import plot_run
        values = dict(setpoint.sim.api.parameter_values(model)(parameters))
        fig = plot_run(model, result, title=title, values=values, target=target)
        cli.note(f"wrote {save(fig, args.plot, force=args.force)}")
    if backend == "scipy":
        cli.note("note: no C compiler found; simulated with SciPy (much slower)")
    if not result.ok:
        cli.note(f"setpoint simulate: the run failed at t = {result.failed_at:.6g}: "
                 f"{result.message}")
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
        w(f"step response (reference {reference:g}):\n")
        for k in ("settling_time", "overshoot", "undershoot", "steady_state_error", "rise_time"):
            v = figures[k]
            w(f"  {k:>18} = {v:.4g}\n")
        w(f"  {'meets requirements':>18} = {'yes' if figures['meets'] else 'no'}\n")
