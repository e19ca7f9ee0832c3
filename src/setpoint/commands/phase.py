"""setpoint phase MODEL: phase portraits of the model's [phase] planes, 2D and 3D."""

from __future__ import annotations

import json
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
    import numpy as np

    import setpoint
    from ..plots.phase import _box, portrait_2d, portrait_3d
    from .._files import check_outputs
    from ..plots.style import numbered, save
    from ..sim import api, simulate_batch
    from ..sim.phase import equilibria, field_function

    cli.compile_ahead()
    model = setpoint.load_model(args.model)
    spec = model.sections.phase
    sim = model.sections.simulation
    planes = [tuple(s.strip() for s in p.split(",")) for p in args.plane] or \
        [tuple(p) for p in (spec.planes if spec else ())]
    states = model.state_names
    if not planes and len(states) in (2, 3):
        planes = [tuple(states)]        # the whole state space is the one portrait
    if not planes:
        raise cli.ModelError(f"{model.name} has {len(states)} states and no [phase] planes",
                             hint=f"give --plane \"{','.join(states[:2])}\" (two or three of "
                                  + ", ".join(states) + "), or add [phase] planes to the model")
    for pl in planes:
        if len(pl) not in (2, 3):
            raise cli.ModelError(f"--plane {','.join(pl)}: {len(pl)} name"
                                 f"{'' if len(pl) == 1 else 's'}; a plane needs two states "
                                 "(three for a phase space)",
                                 hint=f"e.g. --plane \"{','.join(states[:2])}\"; states: "
                                      + ", ".join(states))
        bad = next((a for a in pl if a not in states), None)
        if bad is not None:
            guess = setpoint.expr.suggest(bad, states)
            raise cli.ModelError(f"--plane {','.join(pl)}: {bad!r} is not a state of "
                                 f"{model.name}", symbol=bad,
                                 hint=(f"did you mean {guess!r}? " if guess else "")
                                 + "states: " + ", ".join(states))
    # one figure per plane, every one checked before the first run
    base = args.plot or f"{Path(args.model).stem}-phase.svg"
    paths = [numbered(base, "-".join(pl)) for pl in planes]
    check_outputs(paths, args.force)
    rtol, atol = cli.tolerances(args, model)
    parameters = cli.parse_parameters(model, args.parameter)
    values = api.parameter_values(model)(parameters)
    op = cli.operating_point(model, required=False)
    reference = dict(op.values) if op is not None else {}
    # the vector field needs the unknowns too (F_L of the ROV): the operating point's
    # values, as the simulation uses, unless --parameter overrides one
    values = {**{u.name: reference[u.name] for u in model.unknowns}, **values,
              **{k: v for k, v in parameters.items() if k not in values}}
    inputs = dict(spec.input if spec and spec.input else sim.input)
    inputs.update(cli.parse_inputs(model, args.input))
    common = cli.parse_initial(model, args.initial)
    starts = [dict(s) for s in (spec.initial if spec else ())]
    for item in args.start:
        if not item.strip(" ,"):
            raise cli.ModelError("--start '' gives no initial state",
                                 hint=f"e.g. {cli.EXAMPLES['--start']}")
        starts.append(cli.parse_initial(model, [s for s in item.split(",") if s.strip()],
                                        option="--start"))
    if not starts:
        starts = [dict(sim.initial)] if sim.initial else [{model.state_names[0]: 0.1}]
    starts = [{**s, **common} for s in starts]
    numeric = []
    for s in starts:
        numeric.append({k: float(setpoint.sim.prepared.as_float(v, values, k))
                        for k, v in s.items()})
    if not args.no_family:
        fam = []
        for s in numeric:
            for scale in (0.5, 1.5):
                fam.append({k: reference.get(k, 0.0) + scale * (v - reference.get(k, 0.0))
                            for k, v in s.items()})
        numeric += [f for f in fam if f not in numeric]
    t_final = args.t_final or (spec.t_final if spec and spec.t_final else None) or \
        sim.t_final or 10.0
    points = args.points or 4001

    runs = []
    for s in numeric:
        runs += simulate_batch(model, [parameters], t_final=t_final, initial=s, inputs=inputs,
                               op=op, points=points, rtol=rtol, atol=atol, threads=1)
    labels = [", ".join(f"{k}₀ = {v:.4g}" for k, v in s.items()) for s in numeric]
    good = [(r, lab) for r, lab in zip(runs, labels) if len(r.t) > 1]
    for r, lab in zip(runs, labels):
        if not r.ok:
            cli.note(f"setpoint phase: the run from {lab} failed at t = {r.failed_at:.4g}: "
                     f"{r.message}")
    if not good:
        return 1
    truns, tlabels = [g[0] for g in good], [g[1] for g in good]
    # an input not given holds its operating-point value (ū), as the runs and the field do
    in_text = ", ".join([f"{k} = {setpoint.expr.to_text(v)}" for k, v in inputs.items()]
                        + [f"{u.name} = {reference.get(u.name, 0.0):.4g}"
                           + (" (ū)" if u.name in reference else "")
                           for u in model.inputs if u.name not in inputs])
    summary = {"schema": "setpoint.phase/1", "model": model.name,
               "time_unit": model.time_unit or "s", "inputs": in_text,
               "t_final": t_final, "planes": [],
               "runs": [{"initial": s, "ok": r.ok, "failed_at": r.failed_at,
                         "range": {k: [float(np.min(v)), float(np.max(v))]
                                   for k, v in r.states.items()} if len(r.t) else {}}
                        for s, r in zip(numeric, runs)]}
    for pl, path in zip(planes, paths):
        F = field_function(model, pl, reference, inputs, values)
        box = [(lo - 1e-9, hi + 1e-9) for lo, hi in _box(truns, pl)]   # the drawn area
        eq, singular = equilibria(model, pl, F, box)
        title = f"{model.name}: phase {'plane' if len(pl) == 2 else 'space'} " \
                f"({', '.join(pl)}), " + (f"{in_text}, " if in_text else "") + \
                f"{t_final:g} {model.time_unit}"
        if len(pl) == 2:
            others = [s for s in model.state_names if s not in pl]
            if others:
                title += "\nfield with " + ", ".join(
                    f"{s} = {reference.get(s, 0.0):.3g}" for s in others)
            fig, _ = portrait_2d(model, pl, truns, tlabels, F, eq, singular, title=title)
        else:
            fig, _ = portrait_3d(model, pl, truns, tlabels, eq, singular, title=title)
        path = save(fig, path, force=args.force)
        cli.note(f"wrote {path}")
        summary["planes"].append({"axes": list(pl), "file": str(path),
                                  "equilibria": [list(map(float, e)) for e in eq],
                                  "isolated": not singular})
    if args.json:
        from .._files import write_stdout
        write_stdout(json.dumps(summary) + "\n")
    return 0 if all(r.ok for r in runs) else 1
