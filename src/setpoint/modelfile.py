"""Reading a model file: TOML → validated names and expressions → Model.

Every error names the file, the line (found by locating the offending text in
the source) and the symbol, and suggests a fix.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import sympy as sp

from . import expr as ex
from . import hardware_keys, specs
from ._stage import stage
from .errors import ExpressionError, ModelError, SetpointError
from .model import Equation, Model, sym
from .budget import DEFAULT, Budget
from .statespace import build_state_space

MAX_FILE_BYTES = 1_000_000
MAX_NAMES = 500
# Free text is shown in every output (the terminal, each report, the script):
# bounded so a model file cannot flood them (names are bounded in expr: 64).
MAX_TEXT = {"name": 200, "description": 2000, "time_unit": 32, "unit": 64}

TOP_KEYS = {"name", "description", "time_unit", "format", "parameters", "model",
            "operating_point", "requirements", "controller", "simulation", "study",
            "plot", "phase", "units", "actuator", "sensor"}
MODEL_KEYS = {"inputs", "unknowns", "disturbances", "definitions", "equations",
              "outputs", "lagrangian", "delay"}
LAGRANGE_KEYS = {"coordinates", "kinetic", "potential", "dissipation", "forces"}
OPERATING_KEYS = {"fixed", "solve", "guess"}
REQUIREMENT_KEYS = {"settling_time", "settling_band", "overshoot", "tracking", "reference",
                    "output", "input", "max_control", "max_bandwidth", "max_step"}
CONTROLLER_KEYS = {"transfer_function", "inner_transfer_function"} | hardware_keys.SAMPLING_KEYS
SIMULATION_KEYS = {"t_final", "initial", "input", "rtol", "atol", "points"}
PHASE_KEYS = {"planes", "initial", "input", "t_final"}
# where each key of a section belongs, for a key written in the wrong one
SECTIONS = {"the model file": TOP_KEYS - {"parameters", "units"}, "[model]": MODEL_KEYS,
            "[model.lagrangian]": LAGRANGE_KEYS, "[operating_point]": OPERATING_KEYS,
            "[requirements]": REQUIREMENT_KEYS, "[controller]": CONTROLLER_KEYS,
            "[simulation]": SIMULATION_KEYS, "[study]": {"vary", "mode"}, "[plot]": {"paths"},
            "[phase]": PHASE_KEYS, "[actuator.NAME]": hardware_keys.ACTUATOR_KEYS,
            "[sensor.NAME]": hardware_keys.SENSOR_KEYS}

# A value to show in the hint when a number is wrong (what a typical model writes).
EXAMPLES = {"settling_time": "7", "settling_band": "0.02", "overshoot": "0.05",
            "reference": "1.0", "max_control": "100", "max_bandwidth": "10", "max_step": "5",
            "t_final": "20", "rtol": "1e-6", "atol": "1e-9", "points": "1001",
            "sample_time": "0.1", "min": "-400", "max": "400", "rate": "1000",
            "resolution": "0.5", "delay": "{ F = 0.2 }"}


class Source:
    """The text of a model file, to turn a value back into its line and column."""

    def __init__(self, text: str, path: str) -> None:
        self.text = text
        self.path = path
        self.lines = text.splitlines()
        self._headers: dict[str, int] = {}
        for i, line in enumerate(self.lines):
            m = re.match(r"\s*\[\s*([A-Za-z0-9_.\s]+?)\s*\]", line)
            if m:
                self._headers.setdefault(re.sub(r"\s+", "", m.group(1)), i)

    def locate(self, needle: str, section: str | None = None, key: str | None = None,
               column_in: int | None = None) -> tuple[int | None, int | None]:
        """(line, column) of ``needle`` in the file, 1-based, searching after the
        section header and the key when given."""
        start = 0
        if section is not None and section in self._headers:
            start = self._headers[section]
        if key is not None:
            line, _ = self.key_position(section, key)
            if line is not None:
                start = line - 1
        for quoted in (f'"{needle}"', f"'{needle}'", needle):
            for i in range(start, len(self.lines)):
                col = self.lines[i].find(quoted)
                if col >= 0:
                    inner = col + (1 if quoted != needle else 0)
                    return i + 1, inner + (column_in or 1)
        return None, None

    def key_position(self, section: str | None, key: str) -> tuple[int | None, int | None]:
        """(line, column) where ``key =`` is written (bare, quoted or in an inline
        table) at or after the section's header."""
        start = self._headers.get(section, 0) if section is not None else 0
        k = rf"""["']?{re.escape(key)}["']?\s*="""
        for i in range(start, len(self.lines)):
            m = re.match(rf"(\s*){k}", self.lines[i]) or \
                re.search(rf"([{{,]\s*){k}", self.lines[i])
            if m:
                return i + 1, m.end(1) + 1
        return None, None

    def error(self, exc: SetpointError, needle: str | None = None, section: str | None = None,
              key: str | None = None) -> SetpointError:
        line = col = None
        if needle is not None:
            line, col = self.locate(needle, section, key, exc.column)
        elif key is not None:
            # the key's own line: a search for its text would stop at the first
            # "k" in "k_z = 35", or at a quoted "x" further down
            line, col = self.key_position(section, key)
            if line is None:
                line, col = self.locate(key, section)
        elif section is not None and section in self._headers:
            line = self._headers[section] + 1
        return exc.located(file=self.path, line=line, column=col)


def load_model(path: str | Path, *, budget: Budget | None = None) -> Model:
    """Read and validate a model file; raise ModelError naming file and line.
    ``budget`` bounds the symbolic steps of the state form (setpoint.budget)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ModelError(f"model file not found: {p}", file=str(p),
                         hint="check the path; examples live in examples/") from None
    except IsADirectoryError:
        raise ModelError("this is a directory, not a model file", file=str(p),
                         hint="give the .toml file itself, e.g. examples/rov.toml") from None
    except OSError as exc:
        raise ModelError(f"cannot read {p}: {exc.strerror}", file=str(p),
                         hint="check that the file exists and that you may read it") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ModelError(f"model file larger than {MAX_FILE_BYTES} bytes", file=str(p),
                         hint="a model file is a short text; is this the right file?")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ModelError(f"model file is not UTF-8 text (byte {exc.start})", file=str(p),
                         hint="save it as UTF-8 (plain text), or give the .toml file") from None
    return model_from_text(text, str(p), budget=budget)


def model_from_text(text: str, path: str = "<model>", *,
                    budget: Budget | None = None) -> Model:
    """Validate a model file's text (``path`` names it in errors)."""
    if not isinstance(text, str):
        raise ModelError(f"a model is text, got {type(text).__name__}", file=path,
                         hint="read the file as UTF-8 text, or call load_model(path)")
    if len(text.encode("utf-8", "surrogatepass")) > MAX_FILE_BYTES:
        raise ModelError(f"model file larger than {MAX_FILE_BYTES} bytes", file=path,
                         hint="a model file is a short text; is this the right file?")
    source = Source(text, path)
    try:
        data = tomllib.loads(text, parse_float=_toml_float)
    except ExpressionError as exc:        # from _toml_float: a number out of range
        line, col = source.locate(exc.symbol)
        raise exc.located(file=path, line=line, column=col) from None
    except RecursionError:                # tomllib recurses once per [ or { level
        raise ModelError("bad TOML: arrays or inline tables nested too deeply", file=path,
                         hint="a model file nests a few levels at most; is this the right "
                              "file?") from None
    except ValueError as exc:
        if not isinstance(exc, tomllib.TOMLDecodeError):
            # Python refuses to read integers of more than 4300 digits (CVE-2020-10735)
            raise ModelError("bad TOML: a number is too long to read", file=path,
                             hint="integers are limited to 300 digits; write a float "
                                  "such as 1e300 if you mean it") from None
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        line, col = (int(m.group(1)), int(m.group(2))) if m else (None, None)
        raise ModelError(f"bad TOML: {re.sub(r' ?[(]at line.*[)]', '', msg)}", file=path,
                         line=line, column=col,
                         hint="check quotes, '=' and brackets on that line; "
                              "expressions must be quoted strings") from None
    return _Loader(data, source, budget or DEFAULT).load()


class _Loader:
    def __init__(self, data: dict[str, Any], source: Source, budget: Budget) -> None:
        self.data = data
        self.src = source
        self.budget = budget
        self.kinds: dict[str, str] = {}      # name -> what it is
        self.params: list[tuple[sp.Symbol, sp.Expr]] = []
        self.values: dict[sp.Symbol, float] = {}     # the parameters' values, as doubles
        # (section, key, text) of the expression read last: where a failure is
        self.current: tuple[str | None, str | None, Any] = (None, None, None)

    def where(self) -> tuple[str, int | None, str | None]:
        """The file, line and text of the expression being read, for a stage error."""
        section, key, text = self.current
        if isinstance(text, str):
            line, _ = self.src.locate(text, section, key)
        else:
            line, _ = self.src.key_position(section, key) if key else (None, None)
        label = f"[{section}] {key}" if section else key
        return self.src.path, line, (f"{label} = {text}" if label else None)

    # ------------------------------------------------------------ helpers
    def fail(self, message: str, *, needle: str | None = None, section: str | None = None,
             key: str | None = None, symbol: str | None = None, hint: str | None = None,
             exc_type: type[SetpointError] = ModelError) -> SetpointError:
        return self.src.error(exc_type(message, symbol=symbol, hint=hint), needle, section, key)

    def check_length(self, kind: str, text: str, key: str, section: str | None = None) -> None:
        limit = MAX_TEXT[kind]
        if len(text) > limit:
            what = f"the unit of {key!r}" if kind == "unit" else key
            raise self.fail(f"{what} is {len(text)} characters long, more than {limit}",
                            section=section, key=key, symbol=key,
                            hint=f"shorten it to {limit} characters at most"
                                 + ("; put the details in description" if kind == "name" else ""))
        # One line of printable text: a line break or an escape sequence in a name would
        # reach the terminal and every report (the writers quote it; this refuses it).
        multiline = kind == "description"
        for i, ch in enumerate(text):
            if not (ch.isprintable() or (multiline and ch in "\n\t")):
                what = f"the unit of {key!r}" if kind == "unit" else key
                raise self.fail(f"{what} holds the control character U+{ord(ch):04X} at "
                                f"position {i + 1}", section=section, key=key, symbol=key,
                                hint="write it on one line of printable text"
                                     if not multiline else "remove the control character")

    def check_keys(self, table: dict, allowed: set[str], where: str, section: str | None) -> None:
        for key in table:
            if key not in allowed:
                guess = ex.suggest(key, allowed)
                homes = [name for name, keys in SECTIONS.items()
                         if key in keys and name != where]
                near = guess is not None and guess.lower().rstrip("s") == key.lower().rstrip("s")
                if homes and not near:      # a key of another section: say where it goes
                    hint = f"{key!r} belongs in {' or '.join(homes)}"
                elif guess:
                    hint = f"did you mean {guess!r}?" + (
                        f" ({key!r} itself belongs in {' or '.join(homes)})" if homes else "")
                else:
                    hint = f"allowed keys: {', '.join(sorted(allowed))}"
                raise self.fail(f"unknown key {key!r} in {where}", key=key, section=section,
                                symbol=key, hint=hint)

    def table(self, obj: Any, where: str, section: str | None, key: str | None = None) -> dict:
        if obj is None:
            return {}
        if not isinstance(obj, dict):
            raise self.fail(f"{where} must be a table", section=section, key=key,
                            hint=f"write it as [{where}] or {{ key = value }}")
        return obj

    def names(self, obj: Any, where: str, section: str, key: str, *,
              required: bool = False) -> list[str]:
        if obj is None:
            obj = []
        if isinstance(obj, str):
            obj = [obj]
        if not isinstance(obj, list) or not all(isinstance(x, str) for x in obj):
            raise self.fail(f"{where} must be a list of names", section=section, key=key,
                            hint=f'{key} = ["a", "b"]')
        if required and not obj:
            raise self.fail(f"{where} needs at least one name", section=section, key=key,
                            hint=f'{key} = ["u"]')
        if len(obj) > MAX_NAMES:
            raise self.fail(f"{where} has more than {MAX_NAMES} names", section=section, key=key,
                            hint="split the model, or check that this list is what you meant")
        what = where[:-1] if where.endswith("s") else where
        seen: set[str] = set()
        for name in obj:
            try:
                ex.check_identifier(name, what)
            except ExpressionError as exc:
                raise self.src.error(exc, name, section, key) from None
            if name in seen:
                raise self.fail(f"{name!r} is listed twice in {key}", needle=name,
                                section=section, key=key, symbol=name,
                                hint=f"list each name once: remove the second {name!r}")
            seen.add(name)
        return list(obj)

    def declare(self, name: str, kind: str, section: str, key: str | None = None,
                needle: str | None = None) -> None:
        def a(k: str) -> str:
            return ("an " if k[0] in "aeiou" else "a ") + k
        if name in ex.RESERVED:
            raise self.fail(f"{name!r} is reserved and cannot be {a(kind)}", needle=needle or name,
                            section=section, key=key, symbol=name,
                            hint="t is time, pi is π, and function names are taken; rename it")
        if name in self.kinds:
            raise self.fail(f"name {name!r} is used twice: as {a(self.kinds[name])} and as "
                            f"{a(kind)}", needle=needle or name, section=section, key=key,
                            symbol=name,
                            hint="every name means one thing; rename one of them")
        self.kinds[name] = kind

    def parse(self, text: Any, where: str, resolve: ex.Resolver, *, section: str,
              key: str | None = None, allow_step: bool = False) -> sp.Expr:
        if isinstance(text, bool):
            raise self.fail(f"{where}: expected a number or an expression, got a boolean",
                            section=section, key=key,
                            hint="write a number, or an expression in quotes, e.g. \"2*x\"")
        if isinstance(text, (int, float)):
            text = repr(text)
        self.current = (section, key, text)
        try:
            e = ex.parse(text, resolve, allow_step=allow_step)
        except ExpressionError as exc:
            exc.message = f"{exc.message} in {where}"
            raise self.src.error(exc, text if isinstance(text, str) else None, section, key) from None
        if e.has(sp.I):     # sqrt(-1), log(-2): SymPy evaluates them to complex numbers
            raise self.fail(f"{where} is complex: {text} = {ex.to_text(e)}", needle=text,
                            section=section, key=key, hint=_COMPLEX_HINT)
        return e

    def value(self, text: Any, name: str, where: str, resolve: ex.Resolver, *, section: str,
              key: str | None = None) -> sp.Expr:
        """A value given for ``name`` (a parameter, a fixed value, a guess, an initial
        value): an expression, or one followed by ``deg`` for an angle in degrees,
        converted to radians (sin and cos, and so every angle in a model, are in rad)."""
        m = _DEGREES.fullmatch(text) if isinstance(text, str) else None
        if m is None:
            return self.parse(text, where, resolve, section=section, key=key)
        unit = self.unit_of(name)
        if unit not in (None, "rad", "deg"):
            raise self.fail(f"{where} is in degrees ({text!r}), but [units] gives {name} in "
                            f"{unit!r}", needle=text, section=section, key=key, symbol=name,
                            hint="'deg' is for angles (converted to rad): drop it, or fix "
                                 f"the unit of {name} in [units]")
        return self.parse(m.group(1), where, resolve, section=section, key=key) * sp.pi / 180

    def unit_of(self, name: str) -> str | None:
        """The unit [units] gives ``name`` (labels, and the check of 'deg' values)."""
        units = self.data.get("units")
        unit = units.get(name) if isinstance(units, dict) else None
        return unit.strip() if isinstance(unit, str) else None

    def nominal(self) -> dict[sp.Symbol, sp.Expr]:
        """The parameters' exact values (each may use earlier ones)."""
        memo = getattr(self, "_nominal", None)
        if memo is not None and memo[0] == len(self.params):
            return memo[1]
        values: dict[sp.Symbol, sp.Expr] = {}
        for p, v in self.params:
            # xreplace, not subs: the values hold no parameters, so replacing all at
            # once is the same substitution, ~6x faster (subs rebuilds per symbol)
            values[p] = v.xreplace(values)
        self._nominal = (len(self.params), values)
        return values

    def approximate(self, e: sp.Expr) -> complex:
        """``e`` at the parameters' values in doubles (infinite on an overflow)."""
        try:
            return ex.approximate(e, self.values)
        except OverflowError:
            return complex("inf")

    def real_value(self, e: sp.Expr, text: Any, where: str, section: str, key: str, *,
                   varying: bool = False) -> None:
        """A value (fixed, guess, initial, input) at the nominal parameters must be a
        finite real number: a complex one fails later, deep in a solver or compiler."""
        v = e.xreplace(self.nominal())
        if v.has(sp.I, sp.zoo, sp.nan, sp.oo, -sp.oo):
            bad = True
        elif varying and v.free_symbols:
            return                       # a function of t: checked as it is simulated
        else:
            bad = not ex.is_finite_real(self.approximate(e))
        if bad:
            raise self.fail(f"{where} is not a finite real number at the parameters' values: "
                            f"{text}", needle=text if isinstance(text, str) else None,
                            section=section, key=key, hint=_COMPLEX_HINT)

    def resolver(self, allowed: dict[str, sp.Expr], *, derivatives: set[str] | None = None,
                 what: str = "expression", allow_time: bool = False,
                 defined: dict[str, sp.Expr] | None = None) -> ex.Resolver:
        derivatives = derivatives or set()
        defined = defined or {}

        def resolve(name: str, order: int, col: int) -> sp.Expr:
            if order:
                if name in derivatives:
                    return sym(ex.derivative_name(name, order))
                if name in defined:
                    varying = {n for n, k in self.kinds.items() if k in ("input", "disturbance")}
                    return _time_derivative(defined[name], order, derivatives, varying, name, col)
                kind = self.kinds.get(name)
                primes = chr(39) * order
                if kind is None and name not in allowed:
                    # Not a name of the model at all: most likely a misspelt coordinate.
                    guess = ex.suggest(name, sorted(derivatives))
                    raise ExpressionError(
                        f"unknown name {name!r} in {name}{primes}", column=col, symbol=name,
                        hint=(f"did you mean {guess}{primes}?" if guess else
                              "only the coordinates (states) have derivatives"))
                raise ExpressionError(
                    f"derivative {name}{primes} is not allowed"
                    + (f" ({name!r} is a {kind})" if kind else ""),
                    column=col, symbol=name,
                    hint="derivatives of coordinates may appear in the equations and definitions")
            if name == "t":
                if allow_time:
                    return ex.TIME
                raise ExpressionError(
                    "time 't' cannot appear", column=col, symbol="t",
                    hint=f"t belongs in [simulation] and [phase] inputs only, not in {what}: "
                         "make a time-varying term an input and give it there")
            if name in allowed:
                return allowed[name]
            known = list(allowed) + (["t"] if allow_time else [])
            guess = ex.suggest(name, known)
            kind = self.kinds.get(name)
            raise ExpressionError(
                f"unknown name {name!r}" + (f" (a {kind} cannot be used here)" if kind else ""),
                column=col, symbol=name,
                hint=(f"did you mean {guess!r}?" if guess else
                      "declare it in [parameters] or in [model] inputs/unknowns"))

        return resolve

    def laplace_resolver(self, params: dict[str, sp.Expr], *, discrete: bool = False
                         ) -> ex.Resolver:
        """Names in a transfer function: s and the parameters, and z when the
        controller has a sample time (``discrete``).  A wrong variable (z, p, w, t)
        is the likely mistake, so the hint says which one to use."""
        laplace = dict(params)
        for v in ("s", "z") if discrete else ("s",):
            laplace[v] = sp.Symbol(v)
        example = 'transfer_function = "2*(1 + s)/s"'

        def resolve(name: str, order: int, col: int) -> sp.Expr:
            if order:
                raise ExpressionError(
                    f"derivative {name}{chr(39) * order} in a transfer function", column=col,
                    symbol=name, hint=f"a derivative is a factor s in C(s): {example}")
            if name in laplace:
                return laplace[name]
            if name == "t":
                raise ExpressionError(
                    "time 't' cannot appear", column=col, symbol="t",
                    hint=f"C(s) is in the Laplace variable s: {example}")
            if name == "z" and "z" not in params:
                raise ExpressionError(
                    "z in a controller without a sample time", column=col, symbol="z",
                    hint="a controller in z needs [controller] sample_time = Ts (a number: "
                         "the Ts its coefficients were computed for); or write C(s) in s")
            guess = ex.suggest(name, laplace)
            kind = self.kinds.get(name)
            raise ExpressionError(
                f"unknown name {name!r}" + (f" (a {kind} cannot appear in C(s))" if kind else ""),
                column=col, symbol=name,
                hint=f"did you mean {guess!r}?" if guess else
                f"the Laplace variable is s: write C(s) in s ({example}), or declare "
                f"{name} in [parameters]")
        return resolve

    def check_proper(self, e: sp.Expr, key: str, variable: str = "s") -> None:
        """Improper (in z: non-causal) or zero-denominator C at the nominal parameters,
        named here rather than when a command realizes it (without a file and line)."""
        s = sp.Symbol(variable)
        e = e.xreplace(self.nominal())
        if e.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            raise self.fail(f"controller {key} divides by zero with the parameters' values",
                            section="controller", key=key, symbol=key,
                            hint="check the parameters in its denominator")
        if e.has(sp.I):
            raise self.fail(f"controller {key} has complex coefficients at the parameters' "
                            "values", section="controller", key=key, symbol=key,
                            hint=_COMPLEX_HINT)
        num, den = (sp.expand(x) for x in sp.fraction(sp.together(e)))
        if den == 0:
            raise self.fail(f"controller {key} has a zero denominator with the parameters' "
                            "values", section="controller", key=key, symbol=key,
                            hint="check the parameters in its denominator")
        dn, dd = (sp.degree(x, s) if x != 0 else 0 for x in (num, den))
        if dn > dd and variable == "z":
            raise self.fail(f"controller {key} is not causal: numerator of degree {dn} in z "
                            f"over a denominator of degree {dd}", section="controller",
                            key=key, symbol=key,
                            hint="u[k] cannot depend on e[k+1]: multiply the denominator by "
                                 "z (one sample of delay) per extra degree")
        if dn > dd:
            raise self.fail(f"controller {key} is improper: numerator of degree {dn} in s over "
                            f"a denominator of degree {dd}", section="controller", key=key,
                            symbol=key,
                            hint="a realizable C(s) has at least as many poles as zeros: add "
                                 "poles at high frequency, e.g. divide by (1 + s/100)")

    # ------------------------------------------------------------ sections
    @stage("reading the model", ModelError, subject=lambda self: self.where(),
           hint="rewrite the expression (e.g. move a singular point away), or split it "
                "with [model] definitions")
    def load(self) -> Model:
        d = self.data
        self.check_keys(d, TOP_KEYS, "the model file", None)
        name = d.get("name")
        if not isinstance(name, str) or not name.strip():
            raise self.fail("the model needs a name", hint='add  name = "My plant"  at the top')
        description = d.get("description", "")
        time_unit = d.get("time_unit", "s")
        for key, val in (("description", description), ("time_unit", time_unit)):
            if not isinstance(val, str):
                raise self.fail(f"{key} must be a string, got {val!r}", key=key, symbol=key,
                                hint=f'quote it: {key} = "{val}"')
        for key, val in (("name", name), ("description", description), ("time_unit", time_unit)):
            self.check_length(key, val, key)
        self.load_parameters()
        m = self.table(d.get("model"), "model", "model")
        if not m:
            raise self.fail("missing [model] section",
                            hint="add [model] with inputs, equations (or [model.lagrangian]) and outputs")
        self.check_keys(m, MODEL_KEYS, "[model]", "model")
        inputs = self.names(m.get("inputs"), "inputs", "model", "inputs", required=True)
        unknowns = self.names(m.get("unknowns"), "unknowns", "model", "unknowns")
        disturbances = self.names(m.get("disturbances"), "disturbances", "model", "disturbances")
        for n in inputs:
            self.declare(n, "input", "model", "inputs")
        for n in unknowns:
            self.declare(n, "unknown", "model", "unknowns")
        for n in disturbances:
            if self.kinds.get(n) != "parameter":
                raise self.fail(f"disturbance {n!r} has no nominal value",
                                needle=n, section="model", key="disturbances", symbol=n,
                                hint=f"give it one in [parameters], e.g. {n} = 0")
            self.kinds[n] = "disturbance"
        has_eq = "equations" in m
        has_lag = "lagrangian" in m
        if has_eq == has_lag:
            raise self.fail("[model] needs either equations or [model.lagrangian], not "
                            + ("both" if has_eq else "neither"), section="model",
                            hint="write the equations of motion, or the energies in [model.lagrangian]")
        base = {p.name: p for p, _ in self.params}
        base.update({n: sym(n) for n in inputs + unknowns})

        equations, coord_order, definitions, lag_steps = (
            self.load_equations(m, base) if has_eq else self.load_lagrangian(m, base))
        for c in coord_order:
            self.declare(c, "coordinate", "model")
        outputs, h_exprs = self.load_outputs(m, base, coord_order, definitions)
        model_syms = dict(base)
        model_syms.update({c: sym(c) for c in coord_order})
        try:
            built = build_state_space(equations, coord_order, [sym(n) for n in inputs],
                                      h_exprs, base_order=coord_order, budget=self.budget)
        except SetpointError as exc:
            line = exc.values.get("equation_line")
            if line is None:   # too few equations, a coordinate without derivative: the list
                line = (self.src.locate("equations", "model") if has_eq else
                        self.src.locate("coordinates", "model.lagrangian"))[0]
            raise exc.located(file=self.src.path, line=line) from None
        # after the state space: a phase plane or an initial value must name a state
        # (x'' of a second-order x is not one), which only the built model knows
        self.state_names = [s.name for s in built.states]
        sections = self.load_sections(model_syms, inputs, outputs, coord_order)
        units = tuple(sorted(self.table(d.get("units"), "units", "units").items()))
        for k, v in units:
            if not isinstance(v, str):
                raise self.fail(f"unit of {k!r} must be a string, got {v!r}", section="units",
                                key=k, symbol=k, hint=f'quote it: {k} = "m"')
            self.check_length("unit", v, k, section="units")
            # a misspelt name would silently lose its unit on every label
            known = set(self.kinds) | set(coord_order) | {"t"}
            if k.rstrip("'") not in known:
                guess = ex.suggest(k, known)
                raise self.fail(f"unit for {k!r}, which is not a name of the model",
                                section="units", key=k, symbol=k,
                                hint=f"did you mean {guess!r}?" if guess else
                                "give units of states, inputs, unknowns, parameters or outputs")
        return Model(
            name=name.strip(), source=self.src.path, description=description,
            time_unit=time_unit, parameters=tuple(self.params),
            inputs=tuple(sym(n) for n in inputs), unknowns=tuple(sym(n) for n in unknowns),
            disturbances=tuple(sym(n) for n in disturbances),
            coordinates=built.coordinates, states=built.states, f=built.f,
            outputs=tuple(sym(n) for n in outputs), h=built.h,
            equations=tuple(equations), explicit=built.explicit,
            definitions=tuple(definitions), sections=sections,
            form="equations" if has_eq else "lagrangian", units=units,
            steps=tuple(lag_steps) + built.steps,
        )

    def load_parameters(self) -> None:
        table = self.table(self.data.get("parameters"), "parameters", "parameters")
        # built as the table is read, not per parameter: 5,000 parameters took minutes
        allowed: dict[str, sp.Symbol] = {}
        names = set(table)
        for name, value in table.items():
            try:
                ex.check_identifier(name, "parameter")
            except ExpressionError as exc:
                raise self.src.error(exc, None, "parameters", name) from None
            self.declare(name, "parameter", "parameters", name)
            if isinstance(value, bool) or not isinstance(value, (int, float, str)):
                raise self.fail(f"parameter {name!r} must be a number or an expression string, "
                                f"not {type(value).__name__}", section="parameters", key=name,
                                symbol=name, hint=f'{name} = 1.5   or   {name} = "pi/6"')
            resolve = _in_order(self.resolver(allowed, what="a parameter"), "parameter", name,
                                allowed, names)
            expr = self.value(value, name, f"parameter {name!r}", resolve,
                              section="parameters", key=name)
            # in doubles, from the earlier parameters' doubles: bounded (evalf of
            # sin(exp(exp(20))) never returns) and linear in the file (substituting
            # every earlier parameter into each was quadratic)
            z = self.approximate(expr)
            if not ex.is_finite_real(z):
                raise self.fail(f"parameter {name!r} = {value!r} is not a finite real number",
                                section="parameters", key=name, symbol=name,
                                hint="check for a division by zero, sqrt or log of a negative "
                                     "number, or an overflow in its value")
            p = sym(name)
            self.params.append((p, expr))
            self.values[p] = z.real
            allowed[name] = p

    def _primed_names(self, texts: Iterable[str]) -> list[str]:
        seen: list[str] = []
        for text in texts:
            if isinstance(text, str):
                for m in re.finditer(r"(?<![A-Za-z0-9_])([A-Za-z][A-Za-z0-9_]*)'", text):
                    if m.group(1) not in seen:
                        seen.append(m.group(1))
        return seen

    def _first_use_order(self, names: list[str], texts: Iterable[str]) -> list[str]:
        first: dict[str, int] = {}
        offset = 0
        for text in texts:
            for m in re.finditer(r"(?<![A-Za-z0-9_])([A-Za-z][A-Za-z0-9_]*)", text):
                if m.group(1) in names and m.group(1) not in first:
                    first[m.group(1)] = offset + m.start()
            offset += len(text) + 1
        return sorted(names, key=lambda n: first.get(n, 1 << 30))

    def _split_equation(self, text: Any, where: str, section: str, key: str) -> tuple[str, str]:
        if not isinstance(text, str):
            raise self.fail(f"{where} must be a string, got {text!r}", section=section, key=key,
                            hint='write it in quotes as "lhs = rhs"')
        count = text.count("=")
        if count != 1:
            raise self.fail(
                f"{where} needs exactly one '=' (found {count}): {text.strip()!r}",
                needle=text, section=section, key=key,
                hint=("write it as  lhs = rhs" if count == 0 else
                      "an equation has one '='; '==' and chained '=' are not allowed"))
        lhs, rhs = text.split("=")
        if not lhs.strip() or not rhs.strip():
            raise self.fail(f"{where} has an empty side: {text.strip()!r}", needle=text,
                            section=section, key=key,
                            hint="write both sides of '=': lhs = rhs (0 for a zero side)")
        return lhs, rhs

    def load_definitions(self, m: dict, base: dict[str, sp.Expr], coords: set[str]
                         ) -> list[tuple[sp.Symbol, sp.Expr]]:
        defs: list[tuple[sp.Symbol, sp.Expr]] = []
        raw = m.get("definitions", [])
        if not isinstance(raw, list):
            raise self.fail("definitions must be a list of 'name = expression'",
                            section="model", key="definitions",
                            hint='definitions = ["v = z\'"]')
        for i, text in enumerate(raw, 1):
            lhs, rhs = self._split_equation(text, f"definition {i}", "model", "definitions")
            dname = lhs.strip()
            try:
                ex.check_identifier(dname, "definition")
            except ExpressionError as exc:
                raise self.src.error(exc, text, "model", "definitions") from None
            self.declare(dname, "definition", "model", "definitions")
            allowed = dict(base)
            allowed.update({c: sym(c) for c in coords})
            allowed.update({d.name: e for d, e in defs})
            later = [m_.group(1) for t in raw if isinstance(t, str)
                     if (m_ := re.match(r"\s*([A-Za-z][A-Za-z0-9_]*)\s*=", t))]
            resolve = _in_order(self.resolver(allowed, derivatives=coords, what="a definition"),
                                "definition", dname, allowed, later)
            value = self.parse(rhs, f"definition {i} ({dname})", resolve,
                               section="model", key="definitions")
            defs.append((sym(dname), value))
        return defs

    def load_equations(self, m: dict, base: dict[str, sp.Expr]):
        raw = m["equations"]
        if isinstance(raw, str):
            raw = [raw]
        if not isinstance(raw, list) or not raw:
            raise self.fail("equations must be a non-empty list of strings",
                            section="model", key="equations",
                            hint='equations = ["m*x\'\' = -k*x + F"]')
        texts = [t for t in raw if isinstance(t, str)]
        defs_raw = [t for t in m.get("definitions", []) if isinstance(t, str)] \
            if isinstance(m.get("definitions", []), list) else []
        # v' of a definition v = z' is its time derivative (z''), not a new coordinate.
        def_names = {m_.group(1) for t in defs_raw
                     if (m_ := re.match(r"\s*([A-Za-z][A-Za-z0-9_]*)\s*=", t))}
        primed = [c for c in self._primed_names(texts + defs_raw) if c not in def_names]
        for c in primed:
            if c in self.kinds:
                raise self.fail(f"{c!r} is a {self.kinds[c]}, so {c}' has no meaning",
                                needle=c + "'", section="model", symbol=c,
                                hint="only coordinates (names not declared elsewhere) have derivatives")
        coords = self._first_use_order(primed, texts + defs_raw)
        defs = self.load_definitions(m, base, set(coords))
        allowed = dict(base)
        allowed.update({c: sym(c) for c in coords})
        allowed.update({d.name: e for d, e in defs})
        defined = {d.name: e for d, e in defs}
        # "T_s = k*phi + ..." among the equations: an algebraic relation for an
        # undeclared name, which belongs in definitions (the plain "unknown name
        # 'T_s', did you mean 'T_m'?" sends the user the wrong way).
        algebraic = {m_.group(1): (i, t.strip()) for i, t in enumerate(raw, 1)
                     if isinstance(t, str) and "'" not in t
                     and (m_ := re.match(r"\s*([A-Za-z][A-Za-z0-9_]*)\s*=", t))
                     and m_.group(1) not in allowed}
        if not coords:
            raise self._no_derivative(texts, allowed)
        mentions = self._state_mentions(allowed)
        equations = []
        for i, text in enumerate(raw, 1):
            lhs, rhs = self._split_equation(text, f"equation {i}", "model", "equations")
            where = f"equation {i}"
            resolve = _algebraic_hint(_missing_equation_hint(
                self.resolver(allowed, derivatives=set(coords), what=where, defined=defined),
                mentions), algebraic)
            L = self.parse(lhs, where, resolve, section="model", key="equations")
            R = self.parse(rhs, where, resolve, section="model", key="equations")
            line, _ = self.src.locate(text, "model", "equations")
            equations.append(Equation(text.strip(), line, L, R))
        return equations, coords, defs, []

    def _no_derivative(self, texts: list[str], allowed: dict) -> ModelError:
        """Equations without a single primed name: they are algebraic, and the names
        they leave undeclared would be coordinates (checked before the names, since
        "unknown name 'theta', did you mean 'tau'?" sends the user the wrong way)."""
        undeclared = [n for n in dict.fromkeys(re.findall(r"(?<![A-Za-z0-9_.])[A-Za-z][A-Za-z0-9_]*",
                                                          " ".join(texts)))
                      if n not in allowed and n not in ex.RESERVED]
        sides = [side.strip() for side in texts[0].split("=", 1)] if texts else []
        rhs = next((x for x in sides[::-1] if x not in ("0", "")), "...")
        name = undeclared[0] if undeclared else "x"
        return self.fail(
            "no equation has a time derivative (x' or x''), so nothing evolves in time"
            + (f": {texts[0].strip()!r} is algebraic" if len(texts) == 1 else
               ": every equation is algebraic")
            + (f" and {', '.join(map(repr, undeclared))} would be "
               + ("its coordinate" if len(undeclared) == 1 else "its coordinates")
               if undeclared else ""),
            section="model", key="equations", symbol=name,
            hint=f"write the equation of motion of {name} with its derivative marked by primes, "
                 f"e.g. J*{name}'' = {rhs} ({name}'' for a second-order, {name}' for a "
                 "first-order state; an algebraic relation goes in definitions)")

    def _state_mentions(self, allowed: dict) -> dict[str, str]:
        """Undeclared names that the rest of the file treats as states (fixed at the
        operating point, given a unit, an initial value or a phase plane), each with
        where: a name there that no equation differentiates has lost its equation."""
        d = self.data
        places = {"[operating_point] fixed": (d.get("operating_point"), "fixed"),
                  "[operating_point] guess": (d.get("operating_point"), "guess"),
                  "[simulation] initial": (d.get("simulation"), "initial"),
                  "[phase] initial": (d.get("phase"), "initial"),
                  "[units]": ({"": d.get("units")}, "")}
        outs = (d.get("model") or {}).get("outputs") if isinstance(d.get("model"), dict) else None
        outputs = {t.split("=", 1)[0].strip() for t in (outs if isinstance(outs, list) else [outs])
                   if isinstance(t, str)}
        mentions: dict[str, list[str]] = {}
        for where, (section, key) in places.items():
            table = section.get(key) if isinstance(section, dict) else None
            for name in table if isinstance(table, dict) else ():
                base = ex.split_derivative(name)[0] if isinstance(name, str) else None
                if base and base not in allowed and base not in self.kinds.keys() | outputs:
                    mentions.setdefault(base, []).append(where)
        return {n: " and ".join(w) for n, w in mentions.items()}

    def load_lagrangian(self, m: dict, base: dict[str, sp.Expr]):
        from .lagrange import euler_lagrange

        lag = self.table(m["lagrangian"], "model.lagrangian", "model.lagrangian")
        self.check_keys(lag, LAGRANGE_KEYS, "[model.lagrangian]", "model.lagrangian")
        coords = self.names(lag.get("coordinates"), "coordinates", "model.lagrangian",
                            "coordinates", required=True)
        for c in coords:
            if c in self.kinds:
                raise self.fail(f"name {c!r} is used twice: as a {self.kinds[c]} and as a coordinate",
                                needle=c, section="model.lagrangian", key="coordinates", symbol=c,
                                hint="every name means one thing; rename one of them")
        if "kinetic" not in lag:
            raise self.fail("[model.lagrangian] needs the kinetic energy", section="model.lagrangian",
                            hint='kinetic = "1/2*m*x\'^2"')
        defs = self.load_definitions(m, base, set(coords))
        allowed = dict(base)
        allowed.update({c: sym(c) for c in coords})
        allowed.update({d.name: e for d, e in defs})

        def energy(key: str) -> sp.Expr:
            if key not in lag:
                return sp.Integer(0)
            resolve = self.resolver(allowed, derivatives=set(coords), what=f"the {key} energy")
            value = self.parse(lag[key], f"the {key} term", resolve, section="model.lagrangian",
                               key=key)
            for s in value.free_symbols:
                base_name, order = ex.split_derivative(s.name)
                if order > 1:
                    raise self.fail(f"{s.name} in the {key} term: energies depend on "
                                    "coordinates and velocities only", needle=lag[key],
                                    section="model.lagrangian", key=key, symbol=s.name,
                                    hint=f"use at most first derivatives ({base_name}') in "
                                         "the energies")
            return value

        T, V, R = energy("kinetic"), energy("potential"), energy("dissipation")
        forces_raw = self.table(lag.get("forces"), "forces", "model.lagrangian", "forces")
        forces: dict[str, sp.Expr] = {}
        for q, text in forces_raw.items():
            if q not in coords:
                guess = ex.suggest(q, coords)
                raise self.fail(f"force on {q!r}, which is not a coordinate", needle=q,
                                section="model.lagrangian", key="forces", symbol=q,
                                hint=f"did you mean {guess!r}?" if guess else
                                f"coordinates are {', '.join(coords)}")
            resolve = self.resolver(allowed, derivatives=set(coords), what=f"the force on {q}")
            forces[q] = self.parse(text, f"the force on {q}", resolve,
                                   section="model.lagrangian", key="forces")
        line, _ = self.src.locate("kinetic", "model.lagrangian")
        equations, steps = euler_lagrange(coords, T, V, R, forces, line)
        return equations, coords, defs, steps

    def load_outputs(self, m: dict, base: dict[str, sp.Expr], coords: list[str],
                     defs: list[tuple[sp.Symbol, sp.Expr]]):
        raw = m.get("outputs")
        if isinstance(raw, str):
            raw = [raw]
        if not isinstance(raw, list) or not raw:
            raise self.fail("the model needs at least one output", section="model",
                            hint='outputs = ["y = x"]')
        allowed = dict(base)
        allowed.update({c: sym(c) for c in coords})
        allowed.update({d.name: e for d, e in defs})
        names, exprs = [], []
        for i, text in enumerate(raw, 1):
            lhs, rhs = self._split_equation(text, f"output {i}", "model", "outputs")
            oname = lhs.strip()
            try:
                ex.check_identifier(oname, "output")
            except ExpressionError as exc:
                raise self.src.error(exc, text, "model", "outputs") from None
            # the whole "y = ..." text: a bare "y" is found first in [requirements] output = "y"
            self.declare(oname, "output", "model", "outputs", needle=text)
            value = self.parse(rhs, f"output {oname!r}", _missing_equation_hint(
                               self.resolver(allowed, derivatives=set(coords),
                                             what=f"output {oname!r}"),
                               self._state_mentions(allowed)),
                               section="model", key="outputs")
            names.append(oname)
            exprs.append(value)
        return names, exprs

    # ------------------------------------------------------------ optional
    def load_controller(self, param_syms: dict[str, sp.Expr], sampling
                        ) -> specs.ControllerSpec | None:
        """[controller]: C (and Ci) in s, or in z when the section gives a sample time;
        a section with only the sampling keys asks design for a discrete controller."""
        d = self.data
        if "controller" not in d:
            return None
        c = self.table(d["controller"], "controller", "controller")
        self.check_keys(c, CONTROLLER_KEYS, "[controller]", "controller")
        if "transfer_function" not in c:
            if sampling is not None and "inner_transfer_function" not in c:
                return None
            raise self.fail("[controller] needs transfer_function", section="controller",
                            hint='transfer_function = "2*(1 + s)/s"')
        ts = sampling.sample_time if sampling is not None else None
        resolve = self.laplace_resolver(param_syms, discrete=ts is not None)
        exprs = {}
        for key, what in (("transfer_function", "the controller"),
                          ("inner_transfer_function", "the inner controller")):
            if key in c:
                exprs[key] = self.parse(c[key], what, resolve, section="controller", key=key)
        variable = self.controller_variable(exprs)
        for name, e in exprs.items():
            if not _is_rational_in(e, variable):
                raise self.fail(f"controller {name} is not a ratio of polynomials in {variable}",
                                section="controller", key=name, symbol=name,
                                hint=f"use products and sums of {variable}, numbers and "
                                     "parameters")
            self.check_proper(e, name, variable)
        return specs.ControllerSpec(exprs["transfer_function"],
                                    exprs.get("inner_transfer_function"),
                                    str(c["transfer_function"]),
                                    str(c.get("inner_transfer_function", "")),
                                    variable=variable, sample_time=ts if variable == "z" else None)

    def controller_variable(self, exprs: dict[str, sp.Expr]) -> str:
        """"s" or "z": the one variable the controller's expressions are written in."""
        used = {v for e in exprs.values() for v in ("s", "z") if e.has(sp.Symbol(v))}
        if used == {"s", "z"}:
            key = next(k for k, e in exprs.items() if e.has(sp.Symbol("z")))
            raise self.fail("the controller mixes s and z", section="controller", key=key,
                            symbol="z", hint="write C(s) in s (setpoint discretizes it with "
                                             "[controller] discretization), or C(z) all in z")
        return used.pop() if used else "s"

    def number(self, value: Any, where: str, section: str, key: str, *,
               positive: bool = False, fraction: bool = False, minimum: float | None = None,
               integer: bool = False) -> float:
        example = f"{key} = {EXAMPLES.get(key, '1')}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            quoted = isinstance(value, str) and _NUMBER.fullmatch(value.strip())
            raise self.fail(f"[{section}] {where} must be a number, got {value!r}",
                            section=section, key=key, symbol=key,
                            hint=f"remove the quotes: {key} = {value.strip()}" if quoted else
                            f"write a plain number, without quotes: {example}")
        v = _float(value)
        if not math.isfinite(v):
            raise self.fail(f"[{section}] {where} must be finite, got {v:g}", section=section,
                            key=key, symbol=key, hint=f"give a finite number: {example}")
        if integer and v != int(v):
            raise self.fail(f"[{section}] {where} must be a whole number, got {v:g}",
                            section=section, key=key, symbol=key, hint=example)
        if positive and v <= 0:
            raise self.fail(f"[{section}] {where} must be positive, got {v:g}", section=section,
                            key=key, symbol=key, hint=f"give a number above 0: {example}")
        if fraction and not 0 <= v < 1:
            raise self.fail(f"[{section}] {where} is a fraction: 0.05 means 5 %, got {v:g}",
                            section=section, key=key, symbol=key,
                            hint="write percentages as fractions (5 % → 0.05)")
        if minimum is not None and v < minimum:
            why = " (the first and the last time)" if key == "points" else ""
            raise self.fail(f"[{section}] {where} must be at least {minimum:g}{why}, got {v:g}",
                            section=section, key=key, symbol=key, hint=example)
        return v

    def check_radians(self, name: str, text: Any, value: sp.Expr) -> None:
        """A bare number beyond a full turn fixed for an angle in rad is degrees
        written without their unit (theta = 45): refused, since one turn covers every
        equilibrium angle and 45 rad is never what was meant."""
        if self.unit_of(name) != "rad" or isinstance(text, str) and _DEGREES.fullmatch(text):
            return
        v = self.approximate(value).real
        if abs(v) > 2 * math.pi:
            raise self.fail(f"fixed value of {name} is {v:g} rad, more than a full turn: "
                            "degrees without their unit?", needle=name,
                            section="operating_point", key="fixed", symbol=name,
                            hint=f'[units] gives {name} in rad: write {name} = "{v:g} deg" for '
                                 f"degrees (converted to rad), or the angle in rad "
                                 f"({math.radians(v):.6g})")

    def load_sections(self, model_syms: dict[str, sp.Expr], inputs: list[str],
                      outputs: list[str], coords: list[str]) -> specs.Sections:
        d = self.data
        param_syms = {p.name: p for p, _ in self.params}

        # operating point
        op = self.table(d.get("operating_point"), "operating_point", "operating_point")
        self.check_keys(op, OPERATING_KEYS, "[operating_point]", "operating_point")
        fixable = set(model_syms)
        fixed = []
        for k, v in self.table(op.get("fixed"), "fixed", "operating_point", "fixed").items():
            base_name, order = ex.split_derivative(k)
            if order and base_name in coords:
                raise self.fail(f"{k!r} is a derivative: it is 0 at every equilibrium, so it "
                                "cannot be fixed", needle=k, section="operating_point",
                                key="fixed", symbol=k,
                                hint=f"to hold a constant {k}, write the model in rate form: "
                                     f"a state v with v' = ... in place of {base_name}'' = ..., "
                                     f"then fix v (a drifting {base_name} has no equilibrium: "
                                     "leave it out)")
            if k not in fixable:
                guess = ex.suggest(k, fixable)
                raise self.fail(f"cannot fix unknown name {k!r}", needle=k, section="operating_point",
                                key="fixed", symbol=k,
                                hint=f"did you mean {guess!r}?" if guess else
                                "fix coordinates, inputs, unknowns, disturbances or parameters")
            value = self.value(v, k, f"fixed value of {k}",
                               self.resolver(param_syms, what="a fixed value"),
                               section="operating_point", key="fixed")
            self.real_value(value, v, f"fixed value of {k}", "operating_point", "fixed")
            self.check_radians(k, v, value)
            fixed.append((k, value))
        solve = self.names(op.get("solve"), "solve", "operating_point", "solve")
        disturbance_names = {n for n, kind in self.kinds.items() if kind == "disturbance"}
        solvable = set(coords) | set(inputs) | disturbance_names | {
            n for n, kind in self.kinds.items() if kind == "unknown"}
        for k in solve:
            if k not in solvable:
                if k in param_syms:
                    raise self.fail(f"parameter {k!r} has a value and cannot be solved for",
                                    needle=k, section="operating_point", key="solve", symbol=k,
                                    hint="declare it in [model] unknowns instead of [parameters]")
                guess = ex.suggest(k, solvable)
                raise self.fail(f"cannot solve for unknown name {k!r}", needle=k,
                                section="operating_point", key="solve", symbol=k,
                                hint=f"did you mean {guess!r}?" if guess else
                                "solve for coordinates, inputs, unknowns or disturbances")
            if k in dict(fixed):
                raise self.fail(f"{k!r} is both fixed and solved for", needle=k,
                                section="operating_point", key="solve", symbol=k,
                                hint=f"remove {k} from fixed or from solve")
        guess_tab = self.table(op.get("guess"), "guess", "operating_point", "guess")
        guesses = []
        for k, v in guess_tab.items():
            if k not in fixable:
                guess = ex.suggest(k, fixable)
                raise self.fail(f"guess for unknown name {k!r}", needle=k, section="operating_point",
                                key="guess", symbol=k,
                                hint=f"did you mean {guess!r}?" if guess else
                                "guess values of coordinates, inputs or unknowns")
            val = self.value(v, k, f"guess for {k}", self.resolver(param_syms, what="a guess"),
                             section="operating_point", key="guess")
            self.real_value(val, v, f"guess for {k}", "operating_point", "guess")
            guesses.append((k, self.approximate(val).real))
        operating = specs.OperatingSpec(tuple(fixed), tuple(solve), tuple(guesses))

        # requirements
        requirements = None
        if "requirements" in d:
            r = self.table(d["requirements"], "requirements", "requirements")
            self.check_keys(r, REQUIREMENT_KEYS, "[requirements]", "requirements")
            kw: dict[str, Any] = {}
            if "settling_time" in r:
                kw["settling_time"] = self.number(r["settling_time"], "settling_time",
                                                  "requirements", "settling_time", positive=True)
            if "settling_band" in r:
                kw["settling_band"] = self.number(r["settling_band"], "settling_band",
                                                  "requirements", "settling_band", fraction=True)
                if kw["settling_band"] == 0:
                    raise self.fail("settling_band must be above 0", section="requirements",
                                    key="settling_band", symbol="settling_band",
                                    hint="settling_band = 0.02 (within 2 % of the final value)")
            if "overshoot" in r:
                kw["overshoot"] = self.number(r["overshoot"], "overshoot", "requirements",
                                              "overshoot", minimum=0)
                if kw["overshoot"] >= 1:
                    raise self.fail(f"overshoot is a fraction: 0.05 means 5 %, got {kw['overshoot']:g}",
                                    section="requirements", key="overshoot",
                                    hint="write percentages as fractions (5 % → 0.05)")
            for key in ("reference", "max_control", "max_bandwidth", "max_step"):
                if key in r:
                    kw[key] = self.number(r[key], key, "requirements", key,
                                          positive=key != "reference")
            if kw.get("reference", 1.0) == 0:
                raise self.fail("reference must not be 0", section="requirements", key="reference",
                                symbol="reference",
                                hint="the step amplitude used to verify, in output units: "
                                     "reference = 1.0")
            if "tracking" in r:
                if r["tracking"] not in ("step", "none"):
                    raise self.fail(f"tracking must be \"step\" or \"none\", got {r['tracking']!r}",
                                    section="requirements", key="tracking", symbol="tracking",
                                    hint='tracking = "step" (zero error to constant references)')
                kw["tracking"] = r["tracking"]
            for key, pool in (("output", outputs), ("input", inputs)):
                if key in r:
                    if r[key] not in pool:
                        guess = ex.suggest(str(r[key]), pool)
                        raise self.fail(f"{key} {r[key]!r} is not one of the model's {key}s",
                                        section="requirements", key=key, symbol=str(r[key]),
                                        hint=(f"did you mean {guess!r}? " if guess else "")
                                        + f"{key}s: {', '.join(pool)}")
                    kw[key] = r[key]
            requirements = specs.Requirements(**kw)

        # hardware (before the controller: a sample time lets C be written in z)
        hardware = hardware_keys.load_hardware(self, inputs, outputs)
        controller = self.load_controller(param_syms, hardware.sampling)

        # simulation
        sim = self.table(d.get("simulation"), "simulation", "simulation")
        self.check_keys(sim, SIMULATION_KEYS,
                        "[simulation]", "simulation")
        simkw: dict[str, Any] = {}
        if "t_final" in sim:
            simkw["t_final"] = self.number(sim["t_final"], "t_final", "simulation", "t_final",
                                           positive=True)
        for key in ("rtol", "atol"):
            if key in sim:
                simkw[key] = self.number(sim[key], key, "simulation", key, positive=True)
        if simkw.get("rtol", 0) >= 1:
            raise self.fail(f"[simulation] rtol is a relative tolerance below 1, got "
                            f"{simkw['rtol']:g}", section="simulation", key="rtol",
                            symbol="rtol", hint="rtol = 1e-6")
        if "points" in sim:
            simkw["points"] = int(self.number(sim["points"], "points", "simulation", "points",
                                              minimum=2, integer=True))
        simkw["initial"] = self.initial_values(sim.get("initial"), "simulation")
        simkw["input"] = self.input_values(sim.get("input"), inputs, "simulation")
        simulation = specs.SimulationSpec(**simkw)

        # study
        study = None
        if "study" in d:
            st = self.table(d["study"], "study", "study")
            self.check_keys(st, {"vary", "mode"}, "[study]", "study")
            vary = []
            for k, vals in self.table(st.get("vary"), "vary", "study", "vary").items():
                if k not in param_syms and k not in inputs:
                    guess = ex.suggest(k, list(param_syms) + inputs)
                    raise self.fail(f"cannot vary {k!r}: not a parameter or input", needle=k,
                                    section="study", key="vary", symbol=k,
                                    hint=f"did you mean {guess!r}?" if guess else
                                    "vary parameters or inputs: "
                                    + ", ".join(list(param_syms) + inputs))
                example = f"vary = {{ {k} = [0.5, 1, 2] }}"
                if not isinstance(vals, list):
                    raise self.fail(f"[study] vary {k!r} must be a list of numbers, got {vals!r}",
                                    section="study", key="vary", symbol=k,
                                    hint=f"put the values in brackets: vary = {{ {k} = [{vals}] }}"
                                    if isinstance(vals, (int, float)) and not isinstance(vals, bool)
                                    else example)
                if not vals:
                    raise self.fail(f"[study] vary {k!r} is an empty list", section="study",
                                    key="vary", symbol=k,
                                    hint=f"give at least one value: {example}")
                if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
                    bad = next(v for v in vals if isinstance(v, bool)
                               or not isinstance(v, (int, float)))
                    raise self.fail(f"[study] vary {k!r}: {bad!r} is not a number",
                                    section="study", key="vary", symbol=k,
                                    hint="plain numbers only, without quotes (pi/6 → 0.5236): "
                                         + example)
                values = tuple(_float(v) for v in vals)
                if not all(map(math.isfinite, values)):
                    raise self.fail(f"[study] vary {k!r}: every value must be a finite number",
                                    section="study", key="vary", symbol=k,
                                    hint="numbers are limited to about 1.8e308: " + example)
                vary.append((k, values))
            mode = st.get("mode", "one-at-a-time")
            if mode not in ("one-at-a-time", "grid"):
                raise self.fail(f"study mode must be \"one-at-a-time\" or \"grid\", got {mode!r}",
                                section="study", key="mode", symbol="mode",
                                hint='mode = "one-at-a-time" (each name alone) or "grid" '
                                     '(every combination)')
            study = specs.StudySpec(tuple(vary), mode)

        # plot
        pl = self.table(d.get("plot"), "plot", "plot")
        self.check_keys(pl, {"paths"}, "[plot]", "plot")
        paths = []
        plot_syms = dict(model_syms)
        for k, pair in self.table(pl.get("paths"), "paths", "plot", "paths").items():
            if not isinstance(pair, list) or len(pair) != 2:
                raise self.fail(f"path {k!r} needs [horizontal, vertical]", section="plot",
                                key="paths", symbol=k,
                                hint=f'paths = {{ {k} = ["x - l*sin(theta)", "l*cos(theta)"] }}')
            resolve = self.resolver(plot_syms, derivatives=set(coords), what=f"path {k}")
            paths.append((k, tuple(self.parse(p, f"path {k}", resolve, section="plot",
                                              key="paths") for p in pair)))
        plot = specs.PlotSpec(tuple(paths))

        # phase
        phase = None
        if "phase" in d:
            ph = self.table(d["phase"], "phase", "phase")
            self.check_keys(ph, PHASE_KEYS, "[phase]", "phase")
            planes = []
            raw_planes = ph.get("planes", [])
            states = self.state_names
            example = "planes = [[" + ", ".join(f'"{n}"' for n in states[:2]) + "]]"
            if not isinstance(raw_planes, list):
                raise self.fail("planes must be a list of [state, state(, state)], got "
                                f"{raw_planes!r}", section="phase", key="planes",
                                hint=f"a list of lists, even for one plane: {example}")
            for plane in raw_planes:
                if not isinstance(plane, list) or not all(isinstance(n, str) for n in plane):
                    raise self.fail(f"each plane is a list of 2 or 3 state names, got {plane!r}",
                                    section="phase", key="planes",
                                    hint=f"quote the names, in brackets: {example}")
                if len(plane) not in (2, 3):
                    raise self.fail(f"plane {plane!r} has {len(plane)} name"
                                    f"{'' if len(plane) == 1 else 's'}: a plane needs 2 "
                                    "states (3 for a phase space)", needle=plane[0] if plane
                                    else None, section="phase", key="planes",
                                    hint=f"{example}; states: {', '.join(states)}")
                for n in plane:
                    if n not in states:
                        guess = ex.suggest(n, states)
                        raise self.fail(f"{n!r} in a phase plane is not a state", needle=n,
                                        section="phase", key="planes", symbol=n,
                                        hint=(f"did you mean {guess!r}? " if guess else "")
                                        + f"states: {', '.join(states)}")
                planes.append(tuple(plane))
            inits = ph.get("initial", [])
            if isinstance(inits, dict):
                inits = [inits]
            if not isinstance(inits, list):
                raise self.fail(f"phase initial must be a list of tables, got {inits!r}",
                                section="phase", key="initial",
                                hint=f'initial = [{{ {self.state_names[0]} = 0.5 }}, '
                                     f'{{ {self.state_names[0]} = -0.5 }}]')
            init_specs = tuple(self.initial_values(i, "phase") for i in inits)
            phkw: dict[str, Any] = {}
            if "t_final" in ph:
                phkw["t_final"] = self.number(ph["t_final"], "t_final", "phase", "t_final",
                                              positive=True)
            phase = specs.PhaseSpec(tuple(planes), init_specs,
                                    self.input_values(ph.get("input"), inputs, "phase"), **phkw)
        return specs.Sections(operating, requirements, controller, simulation, study, plot, phase,
                              hardware)

    def initial_values(self, table: Any, section: str):
        out = []
        param_syms = {p.name: p for p, _ in self.params}
        for k, v in self.table(table, "initial", section, "initial").items():
            if k not in self.state_names:
                guess = ex.suggest(k, self.state_names)
                raise self.fail(f"initial value for {k!r}, which is not a state", needle=k,
                                section=section, key="initial", symbol=k,
                                hint=(f"did you mean {guess!r}? " if guess else "")
                                + f"states: {', '.join(self.state_names)} (quote primed "
                                  "names: initial = { \"x'\" = 1 })")
            value = self.value(v, k, f"initial value of {k}",
                               self.resolver(param_syms, what="an initial value"),
                               section=section, key="initial")
            self.real_value(value, v, f"initial value of {k}", section, "initial")
            out.append((k, value))
        return tuple(out)

    def input_values(self, table: Any, inputs: list[str], section: str):
        out = []
        param_syms = {p.name: p for p, _ in self.params}
        for k, v in self.table(table, "input", section, "input").items():
            if k not in inputs and self.kinds.get(k) != "disturbance":
                guess = ex.suggest(k, inputs)
                raise self.fail(f"{k!r} is not an input", needle=k, section=section, key="input",
                                symbol=k, hint=f"did you mean {guess!r}?" if guess else
                                "inputs: " + ", ".join(inputs))
            value = self.parse(v, f"input {k}",
                               self.resolver(param_syms, what="an input", allow_time=True),
                               section=section, key="input", allow_step=True)
            self.real_value(value, v, f"input {k}", section, "input", varying=True)
            out.append((k, value))
        return tuple(out)


def _in_order(resolve: ex.Resolver, kind: str, name: str, known: dict, names: list[str]
              ) -> ex.Resolver:
    """A resolver that says so when a name is one of the same table's, defined
    below (or is the name itself): "unknown name, declare it in [parameters]"
    misleads when it is declared, only later."""
    def checked(n: str, order: int, col: int) -> sp.Expr:
        if not order and n not in known and n in names:
            if n == name:
                raise ExpressionError(f"{name!r} refers to itself",
                                      column=col, symbol=n,
                                      hint=f"give {name} a value that does not use {name}")
            raise ExpressionError(
                f"name {n!r} is used before its definition", column=col, symbol=n,
                hint=f"{kind}s may only use earlier ones: move {name} below {n}")
        return resolve(n, order, col)
    return checked


def _algebraic_hint(resolve: ex.Resolver, algebraic: dict[str, tuple[int, str]]) -> ex.Resolver:
    def checked(n: str, order: int, col: int) -> sp.Expr:
        if not order and n in algebraic:
            i, text = algebraic[n]
            raise ExpressionError(
                f"undeclared {n!r}, given only by equation {i} ({text!r}), which has no "
                "derivative: an algebraic relation,", column=col, symbol=n,
                hint=f'move it to [model] definitions = ["{text}"] (equations are for '
                     "the dynamics; an output goes in outputs)")
        return resolve(n, order, col)
    return checked


def _missing_equation_hint(resolve: ex.Resolver, mentions: dict[str, str]) -> ex.Resolver:
    """An undeclared name that the file treats as a state elsewhere: its equation of
    motion is missing (a did-you-mean to a look-alike parameter, 'theta' → 'k_theta',
    would send the user the wrong way)."""
    def checked(n: str, order: int, col: int) -> sp.Expr:
        try:
            return resolve(n, order, col)
        except ExpressionError:
            if order or n not in mentions:
                raise
        raise ExpressionError(
            f"{n!r} has no equation of motion (no equation has {n}' or {n}''), yet it is used",
            column=col, symbol=n,
            hint=f"{mentions[n]} treat {n} as a coordinate: give its equation of motion "
                 f"({n}'' = ... or {n}' = ...) among the equations, or declare {n} in "
                 "[parameters] if it is a constant")
    return checked


def _time_derivative(e: sp.Expr, order: int, coords: set[str], varying: set[str],
                     name: str, col: int) -> sp.Expr:
    """d^k/dt^k of a definition by the chain rule through the coordinates; inputs
    have no known derivative, parameters and unknowns are constant."""
    for _ in range(order):
        stray = sorted(s.name for s in e.free_symbols if s.name in varying)
        if stray:
            raise ExpressionError(
                f"{name}' needs the derivative of {', '.join(stray)}, which is an input",
                column=col, symbol=name,
                hint="derivatives of definitions are taken through the coordinates only")
        out = sp.Integer(0)
        for s in e.free_symbols:
            base, k = ex.split_derivative(s.name)
            if base in coords:
                out += sp.diff(e, s) * sym(ex.derivative_name(base, k + 1))
        e = out
    return e


# "45 deg", "-30deg", "(pi/8) deg": a value in degrees (the name must not end in deg)
_DEGREES = re.compile(r"(.*[0-9.)\s])\s*deg\s*", re.S)


def _toml_float(literal: str) -> float:
    """A TOML float, refused when it is out of the doubles' range the way the
    expression parser refuses it: 1e-400 would silently be 0, 1e309 infinite."""
    digits = literal.replace("_", "").lstrip("+-")
    if digits in ("inf", "nan"):
        return float(literal.replace("_", ""))    # named by the checks of each value
    try:
        ex.check_number(digits)
    except ExpressionError as exc:
        exc.symbol = literal
        raise
    return float(literal.replace("_", ""))


def _float(value: int | float) -> float:
    """A TOML number as a float; an integer past the largest double is infinite
    (float() raises OverflowError), so the caller's finiteness check names it."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


_COMPLEX_HINT = ("values are real numbers: check for the square root or log of a negative "
                 "number, or a division by zero, at the parameters' values")
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def _is_rational_in(e: sp.Expr, variable: str) -> bool:
    s = sp.Symbol(variable)
    num, den = sp.fraction(sp.together(e))
    return bool(num.is_polynomial(s) and den.is_polynomial(s))
