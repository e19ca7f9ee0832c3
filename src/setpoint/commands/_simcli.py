"""What simulate, sweep and phase share: NAME=VALUE options, the controller, outputs."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from ..errors import ModelError

# setpoint.expr (SymPy) is imported inside the functions that parse: a sweep
# whose plan is cached never needs it.


def add_common(p, *, closed_loop: bool = True) -> None:
    p.add_argument("model", metavar="MODEL", help="the model file (TOML)")
    p.add_argument("--t-final", type=float, metavar="T", help="end time (default: the model's)")
    p.add_argument("--input", action="append", default=[], metavar="F=EXPR",
                   help="an input as a constant or an expression of t, e.g. F=1 or "
                        "'F=2*step(t - 1)' (repeatable)")
    p.add_argument("--initial", action="append", default=[], metavar="NAME=VALUE",
                   help="an initial state, e.g. theta=pi/5 (repeatable)")
    p.add_argument("--parameter", action="append", default=[], metavar="NAME=VALUE",
                   help="override a parameter (repeatable)")
    p.add_argument("--rtol", type=float, help="relative tolerance (default 1e-6)")
    p.add_argument("--atol", type=float, help="absolute tolerance (default 1e-9)")
    p.add_argument("--points", type=int, help="output points (default: the model's, or 1001)")
    if closed_loop:
        p.add_argument("--closed-loop", action="store_true",
                       help="close the loop with the controller ([controller] or --controller)")
        p.add_argument("--controller", metavar="FILE",
                       help="a `setpoint design --json` document (or its 'controller' object)")
        p.add_argument("--reference", type=float, metavar="R",
                       help="reference step for --closed-loop (default: requirements.reference)")
        p.add_argument("--linear", action="store_true",
                       help="with --closed-loop: the linearized plant instead of the nonlinear one")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")


def split_assignment(text: str, what: str) -> tuple[str, str]:
    if "=" not in text:
        raise ModelError(f"{what} {text!r} is not NAME=VALUE", hint=f"e.g. {what} theta=0.1")
    name, value = text.split("=", 1)
    name, value = name.strip(), value.strip()
    if not name or not value:
        raise ModelError(f"{what} {text!r} is not NAME=VALUE")
    return name, value


def resolver(model, *, allow_time: bool):
    from .. import expr as ex
    params = {p.name: p for p, _ in model.parameters}

    def resolve(name: str, order: int, col: int):
        if order:
            raise ExpressionErrorAt(f"derivative {name}{chr(39) * order} is not allowed here", col)
        if name == "t" and allow_time:
            return ex.TIME
        if name in params:
            return params[name]
        known = list(params) + (["t"] if allow_time else [])
        guess = ex.suggest(name, known)
        raise ExpressionErrorAt(f"unknown name {name!r}"
                                + (f"; did you mean {guess!r}?" if guess else ""), col)
    return resolve


def ExpressionErrorAt(message: str, col: int):
    from .. import expr as ex
    return ex.ExpressionError(f"{message} (column {col})", column=col)


def parse_value(model, name: str, text: str, *, allow_time: bool = False):
    """A command-line expression, through the model-file whitelist parser."""
    from .. import expr as ex
    try:
        return ex.parse(text, resolver(model, allow_time=allow_time), allow_step=allow_time)
    except ex.ExpressionError as exc:
        raise ModelError(f"{name}={text}: {exc.message}", hint=exc.hint) from None


def parse_inputs(model, items) -> dict:
    from .. import expr as ex
    out = {}
    known = set(model.input_names) | set(model.disturbance_names)
    for item in items:
        name, text = split_assignment(item, "--input")
        if name not in known:
            guess = ex.suggest(name, known)
            raise ModelError(f"--input {name}: not an input of {model.name}",
                             hint=f"did you mean {guess!r}?" if guess else
                             "inputs: " + ", ".join(sorted(known)))
        out[name] = parse_value(model, name, text, allow_time=True)
    return out


def parse_initial(model, items) -> dict:
    from .. import expr as ex
    out = {}
    for item in items:
        name, text = split_assignment(item, "--initial")
        if name not in model.state_names:
            guess = ex.suggest(name, model.state_names)
            raise ModelError(f"--initial {name}: not a state of {model.name}",
                             hint=f"did you mean {guess!r}?" if guess else
                             "states: " + ", ".join(model.state_names))
        out[name] = parse_value(model, name, text)
    return out


def parse_parameters(model, items) -> dict[str, float]:
    from .. import expr as ex
    out = {}
    known = {p.name for p, _ in model.parameters} | {u.name for u in model.unknowns}
    for item in items:
        name, text = split_assignment(item, "--parameter")
        if name not in known:
            guess = ex.suggest(name, known)
            raise ModelError(f"--parameter {name}: not a parameter of {model.name}",
                             hint=f"did you mean {guess!r}?" if guess else None)
        v = float(parse_value(model, name, text).subs(model.numeric_parameters()))
        if not math.isfinite(v):
            raise ModelError(f"--parameter {name}={text} is not finite")
        out[name] = v
    return out


def load_controller(model, path: str | None):
    from .. import controller as ctl
    if path is None:
        return ctl.from_model(model)
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ModelError(f"cannot read the controller document {path}: {exc}",
                         hint="give the output of `setpoint design MODEL --json`") from None
    if isinstance(doc, dict) and "controller" in doc:
        doc = doc["controller"]
    return ctl.LinearController.from_json(doc)


def operating_point(model, *, required: bool):
    """The model's operating point; for open loop only if the model asks for one."""
    from ..equilibrium import find_operating_point
    spec = model.sections.operating
    if not required and not (spec.fixed or spec.solve or model.unknowns):
        return None
    return find_operating_point(model)


def tolerances(args, model=None, *, defaults: tuple | None = None) -> tuple[float, float]:
    """--rtol/--atol, else the model's [simulation] values (or ``defaults``, the
    pair stored with a cached plan), else 1e-6 and 1e-9."""
    if defaults is None:
        sim = model.sections.simulation
        defaults = (sim.rtol, sim.atol)
    rtol = args.rtol if args.rtol is not None else (defaults[0] or 1e-6)
    atol = args.atol if args.atol is not None else (defaults[1] or 1e-9)
    if not (0 < rtol < 1 and atol > 0):
        raise ModelError(f"tolerances must be 0 < rtol < 1 and atol > 0 (got {rtol}, {atol})")
    return rtol, atol


def closed_loop_horizon(model) -> float:
    req = model.sections.requirements
    if model.sections.simulation.t_final:
        return model.sections.simulation.t_final
    if req and req.settling_time:
        return 5 * req.settling_time       # json-output.md: at least five settling times
    return 10.0


def note(text: str) -> None:
    print(text, file=sys.stderr)


def json_list(a) -> list:
    return [None if not math.isfinite(v) else float(v) for v in a]


def num(v):
    v = float(v)
    return v if math.isfinite(v) else None
