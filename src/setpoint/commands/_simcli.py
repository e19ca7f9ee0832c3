"""What simulate, sweep and phase share: NAME=VALUE options, the controller, outputs."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from .. import ranges
from ..errors import ModelError

# setpoint.expr (SymPy) is imported inside the functions that parse: a sweep
# whose plan is cached never needs it.


# Option types: argparse rejects a bad number before any model is read, names the
# option and exits 2.  ``--points 0`` or ``--t-final 0`` would otherwise be read
# as "not given" (falsy) and silently replaced by the default.  The valid range is
# the library's own (setpoint.ranges), so the API refuses what the CLI refuses.
def number_type(rng: ranges.Range, option: str | None = None):
    option = option or rng.option
    example = f"{option} {rng.example}"

    def convert(text: str):
        try:
            v = int(text) if rng.integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'a whole number' if rng.integer else 'a number'}, got {text!r}"
                f"\n  hint: e.g. {example}") from None
        problem = rng.problem(v)
        if problem is not None:
            raise argparse.ArgumentTypeError(f"{problem}, got {text}\n  hint: e.g. {example}")
        return v
    convert.__name__ = rng.name
    return convert


def path_type(option: str, example: str):
    """A file or directory name: an empty one (a shell variable that was not set)
    would otherwise be read as "not given" and the output silently dropped."""
    def convert(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"an empty name\n  hint: e.g. {option} {example}")
        return text
    convert.__name__ = option.lstrip("-")
    return convert


POINTS = number_type(ranges.POINTS)
TIME = number_type(ranges.T_FINAL)
RTOL = number_type(ranges.RTOL)
ATOL = number_type(ranges.ATOL)
# 0 is allowed: the loop then holds the operating point (a disturbance test, a check
# that x̄ is an equilibrium of the closed loop); the step figures are then undefined.
REFERENCE = number_type(ranges.REFERENCE)


def add_common(p, *, closed_loop: bool = True) -> None:
    p.add_argument("--t-final", type=TIME, metavar="T", help="end time (default: the model's)")
    p.add_argument("--input", action="append", default=[], metavar="F=EXPR",
                   help="an input as a constant or an expression of t, e.g. F=1 or "
                        "'F=2*step(t - 1)' (repeatable)")
    p.add_argument("--initial", action="append", default=[], metavar="NAME=VALUE",
                   help="an initial state, e.g. theta=pi/5 (repeatable)")
    p.add_argument("--parameter", action="append", default=[], metavar="NAME=VALUE",
                   help="override a parameter (repeatable)")
    p.add_argument("--rtol", type=RTOL, help="relative tolerance (default 1e-6)")
    p.add_argument("--atol", type=ATOL, help="absolute tolerance (default 1e-9)")
    p.add_argument("--points", type=POINTS, help="output points (default: the model's, or 1001)")
    if closed_loop:
        p.add_argument("--closed-loop", action="store_true",
                       help="close the loop with the controller ([controller] or --controller), "
                            "its commands within the model's [actuator] ranges; simulate runs a "
                            "sampled controller ([controller] sample_time) in the sampled-data "
                            "loop")
        p.add_argument("--controller", metavar="FILE|C(s)",
                       help="a `setpoint design --json` document (or its 'controller' "
                            "object), or a transfer function in s in unity feedback, e.g. "
                            "\"12*(s + 0.5)/(s*(s + 5))\"")
        p.add_argument("--reference", type=REFERENCE, metavar="R",
                       help="reference step for --closed-loop (default: requirements.reference)")
        p.add_argument("--linear", action="store_true",
                       help="with --closed-loop: the linearized plant instead of the nonlinear one")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")


EXAMPLES = {"--initial": "--initial theta=0.1", "--input": "--input F=2*step(t - 1)",
            "--parameter": "--parameter M=1200", "--vary": "--vary M=800,1000,1200",
            "--perturb": "--perturb M=0.1", "--start": "--start \"theta=pi/5,x'=0\""}


def check_loop_options(args) -> None:
    """Closed-loop options without --closed-loop would be ignored without a word."""
    if args.closed_loop:
        return
    given = [o for o, v in (("--controller", args.controller), ("--reference", args.reference),
                            ("--linear", args.linear or None)) if v is not None]
    if given:
        raise ModelError(f"{', '.join(given)} appl{'ies' if len(given) == 1 else 'y'} to the "
                         "closed loop only", hint="add --closed-loop (open loop: drop "
                                                  f"{', '.join(given)})")


def split_assignment(text: str, what: str) -> tuple[str, str]:
    example = EXAMPLES.get(what, f"{what} theta=0.1")
    if "=" not in text:
        raise ModelError(f"{what} {text!r} is not NAME=VALUE", hint=f"e.g. {example}")
    name, value = text.split("=", 1)
    name, value = name.strip(), value.strip()
    if not name or not value:
        raise ModelError(f"{what} {text!r} has no {'value' if name else 'name'}"
                         f" {'after' if name else 'before'} '='", hint=f"e.g. {example}")
    return name, value


def assignment_type(option: str):
    """An argparse type that checks NAME=VALUE (the value is parsed later, with
    the model): a typo fails before a sweep compiles anything."""
    def convert(text: str) -> str:
        try:
            split_assignment(text, option)
        except ModelError as exc:
            raise argparse.ArgumentTypeError(str(exc).replace(f"{option} ", "", 1)) from None
        return text
    convert.__name__ = option.lstrip("-")
    return convert


def fraction_type(option: str):
    """NAME=FRACTION with a finite FRACTION >= 0 (a relative spread)."""
    example = EXAMPLES.get(option, f"{option} M=0.1")

    def convert(text: str) -> str:
        _, value = split_assignment(assignment_type(option)(text), option)
        try:
            v = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r}: {value!r} is not a number\n  hint: a fraction of the nominal "
                f"value, e.g. {example} (±10 %)") from None
        problem = ranges.FRACTION.problem(v)
        if problem is not None:
            raise argparse.ArgumentTypeError(
                f"{text!r}: the fraction {problem}, got {value}\n  hint: e.g. {example} (±10 %)")
        return text
    convert.__name__ = option.lstrip("-")
    return convert


def values_type(option: str):
    """NAME=v1,v2,... with at least one value (numbers, or expressions parsed later)."""
    example = EXAMPLES.get(option, f"{option} M=1,2")

    def convert(text: str) -> str:
        _, value = split_assignment(assignment_type(option)(text), option)
        if not any(v.strip() for v in value.split(",")):
            raise argparse.ArgumentTypeError(f"{text!r} has no values\n  hint: e.g. {example}")
        return text
    convert.__name__ = option.lstrip("-")
    return convert


def resolver(model, *, allow_time: bool):
    from .. import expr as ex
    params = {p.name: p for p, _ in model.parameters}

    def resolve(name: str, order: int, col: int):
        if order:
            raise ExpressionErrorAt(f"derivative {name}{chr(39) * order} is not allowed here",
                                    col, "give a number or an expression of the parameters")
        if name == "t" and allow_time:
            return ex.TIME
        if name == "t":
            raise ExpressionErrorAt("time 't' cannot appear here", col,
                                    "only --input values may depend on t; give a constant")
        if name in params:
            return params[name]
        known = list(params) + (["t"] if allow_time else [])
        guess = ex.suggest(name, known)
        raise ExpressionErrorAt(
            f"unknown name {name!r}", col,
            f"did you mean {guess!r}?" if guess else
            "use numbers, pi and the parameters: " + ", ".join(params) if params else
            "use numbers and pi")
    return resolve


def ExpressionErrorAt(message: str, col: int, hint: str):
    from .. import expr as ex
    return ex.ExpressionError(f"{message} (column {col})", column=col, hint=hint)


def parse_value(model, name: str, text: str, *, allow_time: bool = False,
                option: str | None = None):
    """A command-line expression, through the model-file whitelist parser; errors
    name the option it came from."""
    from .. import expr as ex
    try:
        return ex.parse(text, resolver(model, allow_time=allow_time), allow_step=allow_time)
    except ex.ExpressionError as exc:
        where = f"{option} " if option else ""
        raise ModelError(f"{where}{name}={text}: {exc.message}", symbol=exc.symbol,
                         hint=exc.hint) from None


_COMPLEX_HINT = ("give a real number: check for the square root or log of a negative number, "
                 "or a division by zero")


def parse_number(model, name: str, text: str, option: str) -> float:
    """A constant from the command line (an expression of the parameters), as a
    finite real number at their nominal values."""
    import sympy as sp
    e = parse_value(model, name, text, option=option)
    _bounded(model, name, text, e, option)
    v = sp.N(e.subs(model.numeric_parameters()))
    if not (v.is_number and v.is_real and math.isfinite(float(v))):
        raise ModelError(f"{option} {name}={text} is not a finite real number (it is {v})",
                         symbol=name, hint=_COMPLEX_HINT)
    return float(v)


def _bounded(model, name: str, text: str, e, option: str) -> None:
    """Refuse a value that overflows a double on the way, before SymPy's evalf,
    which would never return on it (sin(exp(exp(20))))."""
    from .. import expr as ex
    try:
        ex.approximate(e, model.numeric_parameters())
    except OverflowError:
        raise ModelError(f"{option} {name}={text} overflows a double", symbol=name,
                         hint="numbers are limited to about 1.8e308, and so are the values "
                              "of functions of numbers") from None


def _check_real(model, name: str, text: str, e, option: str) -> None:
    """A value that may depend on t: no imaginary unit, and a constant one finite."""
    import sympy as sp
    if not (e.free_symbols - set(model.parameter_values)):
        _bounded(model, name, text, e, option)
    v = e.subs(model.numeric_parameters())
    if v.has(sp.I, sp.zoo, sp.nan, sp.oo, -sp.oo) or (not v.free_symbols and not (
            sp.N(v).is_real and math.isfinite(float(sp.N(v))))):
        raise ModelError(f"{option} {name}={text} is not a finite real number",
                         symbol=name, hint=_COMPLEX_HINT)


def parse_inputs(model, items) -> dict:
    from .. import expr as ex
    out = {}
    known = set(model.input_names) | set(model.disturbance_names)
    for item in items:
        name, text = split_assignment(item, "--input")
        ex.check_names(model.name, [name], known, option="--input", what="an input",
                       plural="inputs")
        out[name] = parse_value(model, name, text, allow_time=True, option="--input")
        _check_real(model, name, text, out[name], "--input")
    return out


def parse_initial(model, items, option: str = "--initial") -> dict:
    from .. import expr as ex
    out = {}
    for item in items:
        name, text = split_assignment(item, option)
        ex.check_names(model.name, [name], model.state_names, option=option, what="a state",
                       plural="states")
        out[name] = parse_value(model, name, text, option=option)
        _check_real(model, name, text, out[name], option)
    return out


def parse_parameters(model, items) -> dict[str, float]:
    from .. import expr as ex
    out = {}
    known = {p.name for p, _ in model.parameters} | {u.name for u in model.unknowns}
    for item in items:
        name, text = split_assignment(item, "--parameter")
        ex.check_names(model.name, [name], known, option="--parameter", what="a parameter",
                       plural="parameters")
        out[name] = parse_number(model, name, text, "--parameter")
    return out


def load_controller(model, given: str | None):
    """The loop's controller: the model's [controller], else ``--controller`` as a
    controller file (a `setpoint design --json` document) or, when no such file
    exists, a transfer function in s ("12*(s + 0.5)/(s*(s + 5))", unity feedback)."""
    from .. import controller as ctl
    if given is None:
        return ctl.from_model(model)
    if Path(given).exists() or given.lower().endswith(".json"):
        K = read_controller(given)
        ctl.check_fits(model, K, given)
        return K
    try:
        return ctl.as_controller(given, model)
    except ModelError as exc:
        raise ModelError(f"--controller {given!r}: no such file, and not a transfer function "
                         f"in s: {exc.message}", symbol=exc.symbol,
                         hint="give a `setpoint design --json` file, or a transfer function "
                              "in s such as \"12*(s + 0.5)/(s*(s + 5))\"") from None


CONTROLLER_KEYS = ("A", "B", "C", "D", "inputs", "outputs")
_CONTROLLER_HINT = ("give the JSON of `setpoint design MODEL --json > K.json` (or its "
                    "'controller' object: A, B, C, D, inputs, outputs)")


def read_controller(path: str):
    """A controller from a `setpoint design --json` document (or its 'controller'
    object); every failure names the file and says what it should hold."""
    from .. import controller as ctl
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelError("controller file not found", file=path,
                         hint="write one with `setpoint design MODEL --json > K.json`, or "
                              "leave out --controller to use the model's [controller]") from None
    except IsADirectoryError:
        raise ModelError("this is a directory, not a controller file", file=path,
                         hint=_CONTROLLER_HINT) from None
    except OSError as exc:
        raise ModelError(f"cannot read the controller file: {exc.strerror}", file=path,
                         hint=_CONTROLLER_HINT) from None
    except UnicodeDecodeError:
        raise ModelError("the controller file is not UTF-8 text", file=path,
                         hint=_CONTROLLER_HINT) from None
    try:
        doc = json.loads(text)
    except RecursionError:
        raise ModelError("the controller file is not a controller document: its JSON is "
                         "nested too deeply", file=path, hint=_CONTROLLER_HINT) from None
    except ValueError as exc:
        raise ModelError(f"the controller file is not JSON: {getattr(exc, 'msg', exc)}",
                         file=path, line=getattr(exc, "lineno", None),
                         column=getattr(exc, "colno", None), hint=_CONTROLLER_HINT) from None
    if isinstance(doc, dict) and "controller" in doc:
        doc = doc["controller"]
        if doc is None:
            raise ModelError("the design document has no controller (the design found none)",
                             file=path, hint="design one that meets the requirements first, "
                                             "or relax the requirements")
    if not isinstance(doc, dict):
        raise ModelError(f"not a controller document: the JSON is a {type(doc).__name__}",
                         file=path, hint=_CONTROLLER_HINT)
    missing = [k for k in CONTROLLER_KEYS if k not in doc]
    if missing:
        raise ModelError("not a controller document: no " + ", ".join(map(repr, missing)),
                         file=path, hint=_CONTROLLER_HINT)
    try:
        return ctl.Controller.from_json(doc)
    except ModelError as exc:
        raise exc.located(file=path) from None
    except ValueError as exc:            # the record's own checks (non-finite entries, ...)
        raise ModelError(f"bad controller: {exc}", file=path, hint=_CONTROLLER_HINT) from None


def compile_ahead() -> None:
    """Start compiling the integrator (if it is not cached) before the model loads:
    on a first run the compiler then works while SymPy imports."""
    from ..sim.build import start_runtime
    start_runtime()


def tolerances(args, model=None, *, defaults: tuple | None = None) -> tuple[float, float]:
    """--rtol/--atol, else the model's [simulation] values (or ``defaults``, the
    pair stored with a cached plan), else 1e-6 and 1e-9."""
    if defaults is None:
        sim = model.sections.simulation
        defaults = (sim.rtol, sim.atol)
    rtol = args.rtol if args.rtol is not None else (defaults[0] or 1e-6)
    atol = args.atol if args.atol is not None else (defaults[1] or 1e-9)
    if not (0 < rtol < 1 and atol > 0):
        raise ModelError(f"tolerances must be 0 < rtol < 1 and atol > 0 (got {rtol}, {atol})",
                         hint="e.g. --rtol 1e-6 --atol 1e-9, or fix [simulation] rtol/atol")
    return rtol, atol


def note(text: str) -> None:
    print(text, file=sys.stderr)
