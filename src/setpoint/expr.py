"""Whitelist parser for model-file expressions.

A model file is data, so its text never reaches ``eval``, ``sympify``,
``parse_expr`` or ``lambdify``: all of them execute code.  We let Python's
``ast`` tokenize and parse (it runs nothing), walk the tree accepting only
the node types the format allows, and build SymPy objects ourselves.

Primes become a letter that is legal in a Python identifier but not in a
model name (U+02B9, MODIFIER LETTER PRIME), so ``theta''`` parses as one
name and comes back as the derivative of ``theta`` of order 2.
"""

from __future__ import annotations

import ast
import cmath
import keyword
import math
import re
from collections.abc import Callable, Iterable, Mapping

import sympy as sp

from .errors import ExpressionError, ModelError

IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_PRIME = "\u02b9"
# A number as docs/reference/model-format.md writes them (1, 0.5, 7.2e10), and the run of
# characters Python would read as one number token (0x10, 1_0, 2e-3, 2x).
NUMBER = re.compile(r"(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_NUMBER_TOKEN = re.compile(r"(?<![A-Za-z0-9_.])(\d|\.\d)[0-9A-Za-z_.]*"
                           r"(?:(?<=[eE])[+-][0-9A-Za-z_.]*)?")
SMALLEST = 2.2250738585072014e-308      # the smallest normal double

MAX_LENGTH = 4000        # characters in one expression
MAX_NODES = 2000         # AST nodes in one expression
MAX_DEPTH = 60           # nesting of the tree
MAX_EXPONENT = 64        # |n| for a numeric exponent
MAX_DIGITS = 300         # of a number built from numeric powers

# name -> (arity range, builder)
FUNCTIONS: dict[str, tuple[tuple[int, int], Callable[..., sp.Expr]]] = {
    "sin": ((1, 1), sp.sin), "cos": ((1, 1), sp.cos), "tan": ((1, 1), sp.tan),
    "asin": ((1, 1), sp.asin), "acos": ((1, 1), sp.acos), "atan": ((1, 1), sp.atan),
    "atan2": ((2, 2), sp.atan2),
    "sinh": ((1, 1), sp.sinh), "cosh": ((1, 1), sp.cosh), "tanh": ((1, 1), sp.tanh),
    "exp": ((1, 1), sp.exp), "log": ((1, 1), sp.log), "sqrt": ((1, 1), sp.sqrt),
    "abs": ((1, 1), sp.Abs), "sign": ((1, 1), sp.sign),
    "min": ((2, 16), sp.Min), "max": ((2, 16), sp.Max),
}
STEP_FUNCTION = "step"
RESERVED = frozenset(FUNCTIONS) | {STEP_FUNCTION, "pi", "t"}
TIME = sp.Symbol("t", real=True)


def heaviside(arg: sp.Expr) -> sp.Expr:
    """step(x): 1 for x >= 0, matching Simulink's Step block at t0."""
    return sp.Heaviside(arg, 1)


# A resolver maps (name, derivative order, column) to a SymPy object or raises.
Resolver = Callable[[str, int, int], sp.Expr]


def check_identifier(name: str, what: str = "name") -> str:
    if not isinstance(name, str) or not IDENTIFIER.match(name):
        raise ExpressionError(
            f"{what} {name!r} is not a valid identifier",
            symbol=str(name),
            hint="names are letters, digits and '_', starting with a letter (e.g. k_theta)",
        )
    if len(name) > 64:
        raise ExpressionError(f"{what} {name[:20]!r}... is longer than 64 characters",
                              symbol=name, hint="use a shorter name (64 characters at most)")
    if keyword.iskeyword(name):
        # Expressions are read with Python's own parser: 'lambda*T' (a thermal
        # conductivity) would be a syntax error far from the cause, with a hint
        # about a missing '*'.
        raise ExpressionError(
            f"{what} {name!r} is a reserved word of the expression syntax",
            symbol=name, hint=f"rename it, e.g. {name}_")
    return name


def suggest(name: str, known: Iterable[str]) -> str | None:
    import difflib  # only for error messages

    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.5)
    return close[0] if close else None


# Characters Python's tokenizer would hide from the tree walk below: it folds
# look-alikes into ASCII names (NFKC: 'ｋ' -> 'k', '𝐱' -> 'x'), drops '#' comments,
# joins lines inside parentheses and after a backslash. Refused on the raw text,
# before the tokenizer sees it; everything else is judged by the tree walk.
_HIDDEN = frozenset("#\\")


def _check_characters(text: str) -> None:
    for i, ch in enumerate(text):
        if ch.isascii() and ch not in _HIDDEN and (ch.isprintable() or ch == "\t"):
            continue
        if ch == _PRIME:
            continue                      # _mangle says how to write a derivative
        shown = f"U+{ord(ch):04X}" + (f" {ch!r}" if ch.isprintable() else "")
        if not ch.isascii() and ch.isalnum():
            raise ExpressionError(f"{shown} at column {i + 1} is not a valid name character",
                                  column=i + 1, hint="names are ASCII letters, digits and '_', "
                                                     "e.g. theta for θ")
        raise ExpressionError(f"unexpected character {shown} at column {i + 1} in an "
                              "expression", column=i + 1,
                              hint="an expression is one line of names, numbers, "
                                   "+ - * / ^ ( ) and commas; no comments")


def check_names(model_name: str, given: Iterable[str], known: Iterable[str], *,
                option: str, what: str, plural: str) -> None:
    """Every name given is one of ``known``; else a ModelError naming it, the option it
    came through, the model and the closest known name."""
    known = list(known)
    for name in given:
        if name not in known:
            guess = suggest(name, known)
            raise ModelError(f"{option} {name}: not {what} of {model_name}", symbol=name,
                             hint=f"did you mean {guess!r}?" if guess else
                             f"{plural}: " + ", ".join(sorted(known)))


def _check_parentheses(text: str) -> None:
    stack: list[int] = []
    for i, ch in enumerate(text):
        if ch == "(":
            stack.append(i)
        elif ch == ")":
            if not stack:
                raise ExpressionError(
                    f"unbalanced parentheses: ')' at column {i + 1} closes nothing",
                    column=i + 1, hint="remove it or add the matching '('")
            stack.pop()
    if stack:
        raise ExpressionError(
            f"unbalanced parentheses: '(' at column {stack[-1] + 1} is never closed",
            column=stack[-1] + 1, hint="add the matching ')'")


def check_number(literal: str, column: int | None = None) -> float:
    """A number as the format defines it, finite and not below the smallest normal
    double unless it is 0 (1e-400 would silently be 0, 1e-320 a subnormal with
    few digits left, 1e309 infinite)."""
    at = f" at column {column}" if column else ""
    if not NUMBER.fullmatch(literal):
        raise ExpressionError(
            f"{literal!r}{at} is not a number of the model format", column=column,
            hint="write decimal numbers such as 16, 0.5 or 7.2e10 (no 0x, 0b, 0o or '_'); "
                 "a '*' may be missing between a number and a name")
    value = float(literal)
    if math.isinf(value):
        raise ExpressionError(f"number {literal}{at} is too large for a double", column=column,
                              hint="numbers must be finite (below about 1.8e308)")
    mantissa = NUMBER.fullmatch(literal).group(1)
    if value < SMALLEST and mantissa.strip("0.") != "":
        raise ExpressionError(f"number {literal}{at} is below the smallest normal double "
                              f"({SMALLEST:.1e})", column=column,
                              hint="rescale the model's units, or write 0 if 0 is meant")
    return value


def _check_numbers(text: str) -> None:
    for m in _NUMBER_TOKEN.finditer(text):
        token = m.group()
        lead = NUMBER.match(token)
        rest = token[lead.end():]
        prefixed = lead.group() == "0" and rest[:1] in ("x", "X", "b", "B", "o", "O")
        if not rest or prefixed or rest[0] in "_.":
            check_number(token, m.start() + 1)
        # else "2x", "2sin(x)", "1e5j": Python's parser says what is wrong (a '*'
        # missing) and the builder refuses complex literals


def _mangle(text: str) -> str:
    if _PRIME in text:
        raise ExpressionError("unexpected character U+02B9 in expression",
                              hint="write derivatives with the ASCII apostrophe: x'")
    # A quote is a derivative mark only right after a name or another quote;
    # anywhere else it would start a Python string, which we refuse below.
    out = re.sub(r"(?<=[A-Za-z0-9_'])'", _PRIME, text).replace("^", "**")
    for quote in ("'", '"'):
        if quote in out:
            col = out.index(quote) + 1
            raise ExpressionError(
                f"strings are not allowed in a model expression (quote at column {col})",
                column=col, hint="a prime marks a derivative only right after a name: x'")
    return out


_OPERATORS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "^"}
_GROUP = {"+": "sum", "-": "sum", "*": "product", "/": "product"}


class _Builder:
    def __init__(self, resolve: Resolver, allow_step: bool) -> None:
        self.resolve = resolve
        self.allow_step = allow_step
        self.nodes = 0

    def _count(self) -> None:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise ExpressionError(f"expression too large (more than {MAX_NODES} terms)",
                                  hint="split it with [model] definitions")

    def build(self, node: ast.AST, depth: int) -> sp.Expr:
        self._count()
        if depth > MAX_DEPTH:
            raise ExpressionError(f"expression nested deeper than {MAX_DEPTH} levels",
                                  hint="split it with [model] definitions")
        col = getattr(node, "col_offset", 0) + 1
        if isinstance(node, ast.Expression):
            return self.build(node.body, depth + 1)
        if isinstance(node, ast.Constant):
            return self._number(node.value, col)
        if isinstance(node, ast.Name):
            return self._name(node.id, col)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
            inner = self.build(node.operand, depth + 1)
            return -inner if isinstance(node.op, ast.USub) else inner
        if isinstance(node, ast.BinOp):
            return self._binop(node, depth, col)
        if isinstance(node, ast.Call):
            return self._call(node, depth, col)
        raise ExpressionError(
            f"{_describe(node)} is not allowed in a model expression (column {col})",
            column=col,
            hint="use numbers, names, + - * / ^, parentheses and the listed functions")

    def _number(self, value: object, col: int) -> sp.Expr:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExpressionError(
                f"{type(value).__name__} literal is not allowed (column {col})",
                column=col, hint="strings, bytes and complex numbers are not model data")
        if isinstance(value, float):
            if not math.isfinite(value):
                raise ExpressionError(f"number out of range at column {col}", column=col,
                                      hint="numbers must be finite (below about 1.8e308)")
            # repr is the shortest text that round-trips, so 0.1912 stays 239/1250.
            return sp.Rational(repr(value))
        if abs(value) > 10**MAX_DIGITS:
            raise ExpressionError(f"integer too large at column {col}", column=col,
                                  hint=f"integers are limited to {MAX_DIGITS} digits; "
                                       "write it as 1e300 if you mean it")
        return sp.Integer(value)

    def _name(self, ident: str, col: int) -> sp.Expr:
        order = len(ident) - len(ident.rstrip(_PRIME))
        base = ident[: len(ident) - order]
        if _PRIME in base:
            raise ExpressionError(f"misplaced prime in {base.replace(_PRIME, chr(39))!r}",
                                  column=col, symbol=base.replace(_PRIME, "'"),
                                  hint="primes go at the end of a name: x' or x''")
        if not IDENTIFIER.match(base):
            raise ExpressionError(f"{base!r} is not a valid name (column {col})",
                                  column=col, symbol=base,
                                  hint="names are ASCII letters, digits and '_', starting with a letter")
        if order == 0 and base == "pi":
            return sp.pi
        if base in FUNCTIONS or base == STEP_FUNCTION:
            raise ExpressionError(f"function {base!r} used as a value (column {col})",
                                  column=col, symbol=base, hint=f"call it: {base}(...)")
        return self.resolve(base, order, col)

    def _binop(self, node: ast.BinOp, depth: int, col: int) -> sp.Expr:
        kind = _OPERATORS.get(type(node.op))
        if kind is None:
            raise ExpressionError(
                f"operator {type(node.op).__name__} is not allowed (column {col})",
                column=col, hint="only + - * / and ^ (or **)")
        if kind == "^":
            return self._power(self.build(node.left, depth + 1),
                               self.build(node.right, depth + 1), col)
        # a + b - c + ... is a left-leaning chain of BinOps, one per term: walk it as
        # one level (a flat sum of 58 terms is not nested 58 deep), without recursion
        group = _GROUP[kind]
        chain = [node]
        while (isinstance(chain[-1].left, ast.BinOp)
               and _GROUP.get(_OPERATORS.get(type(chain[-1].left.op))) == group):
            chain.append(chain[-1].left)
            self._count()
        value = self.build(chain[-1].left, depth + 1)
        for link in reversed(chain):
            right = self.build(link.right, depth + 1)
            value = self._apply(_OPERATORS[type(link.op)], value, right,
                                getattr(link, "col_offset", 0) + 1)
        return value

    @staticmethod
    def _apply(kind: str, left: sp.Expr, right: sp.Expr, col: int) -> sp.Expr:
        if kind == "+":
            return left + right
        if kind == "-":
            return left - right
        if kind == "*":
            return left * right
        if right == 0:
            raise ExpressionError(f"division by zero at column {col}", column=col,
                                  hint="the denominator simplifies to 0; check the "
                                       "expression after the '/'")
        return left / right

    def _power(self, base: sp.Expr, exponent: sp.Expr, col: int) -> sp.Expr:
        if exponent.is_number:
            if not exponent.is_real or abs(float(exponent)) > MAX_EXPONENT:
                raise ExpressionError(
                    f"exponent {exponent} out of range at column {col}", column=col,
                    hint=f"numeric exponents are limited to ±{MAX_EXPONENT}")
            if base.is_number:
                # Numeric powers evaluate eagerly: bound the size of the result.
                try:
                    magnitude = abs(approximate(base))
                except OverflowError:
                    magnitude = math.inf
                if magnitude > 0 and abs(float(exponent)) * abs(math.log10(magnitude)) > MAX_DIGITS:
                    raise ExpressionError(f"number too large at column {col}", column=col,
                                          hint=f"numeric powers are limited to {MAX_DIGITS} "
                                               "digits")
                if base == 0 and exponent.is_negative:
                    raise ExpressionError(f"division by zero at column {col}", column=col,
                                          hint="0 raised to a negative power is 1/0")
        return sp.Pow(base, exponent)

    def _call(self, node: ast.Call, depth: int, col: int) -> sp.Expr:
        if not isinstance(node.func, ast.Name):
            raise ExpressionError(f"only plain function names can be called (column {col})",
                                  column=col, hint="e.g. sin(x); a '*' may be missing before "
                                                   "a '('")
        name = node.func.id
        if node.keywords:
            raise ExpressionError(f"keyword arguments are not allowed in {name}() (column {col})",
                                  column=col, symbol=name, hint=f"pass values only: {name}(x)")
        if any(isinstance(a, ast.Starred) for a in node.args):
            raise ExpressionError(f"'*' arguments are not allowed (column {col})", column=col,
                                  hint="write each argument out")
        if name == STEP_FUNCTION:
            if not self.allow_step:
                raise ExpressionError(
                    f"step() is only allowed in simulation inputs (column {col})",
                    column=col, symbol=name,
                    hint="give time-varying inputs in [simulation] input or --input")
            if len(node.args) != 1:
                raise ExpressionError(f"step() takes one argument (column {col})", column=col,
                                      symbol=name, hint="step(t - t0) is 1 from t0 on; "
                                                        "scale it: 2*step(t - 1)")
            return heaviside(self.build(node.args[0], depth + 1))
        entry = FUNCTIONS.get(name)
        if entry is None:
            guess = suggest(name, FUNCTIONS)
            raise ExpressionError(
                f"unknown function {name!r} (column {col})", column=col, symbol=name,
                hint=(f"did you mean '{guess}'?" if guess else
                      "available: " + " ".join(sorted(FUNCTIONS))))
        (lo, hi), make = entry
        if not lo <= len(node.args) <= hi:
            want = str(lo) if lo == hi else f"{lo} to {hi}"
            raise ExpressionError(
                f"{name}() takes {want} argument(s), got {len(node.args)} (column {col})",
                column=col, symbol=name,
                hint="separate arguments with ','" if len(node.args) < lo else
                f"give {name}() {want} argument(s)")
        args = [self.build(a, depth + 1) for a in node.args]
        try:
            value = make(*args)
        except (ValueError, TypeError) as exc:
            # SymPy refuses some argument values outright, e.g. max() of a number
            # that is not real (max(x, sqrt(cos(2)))): that is the user's input.
            raise ExpressionError(f"{name}() cannot take these arguments (column {col}): {exc}",
                                  column=col, symbol=name,
                                  hint=f"check that the arguments of {name}() are real") from None
        if value.is_number:
            # a value evalf could not bound later (sin(exp(exp(20))) never returns)
            try:
                approximate(value)
            except OverflowError:
                raise ExpressionError(f"{name}() at column {col} overflows a double",
                                      column=col, symbol=name,
                                      hint="numbers are limited to about 1.8e308, and so are "
                                           "the values of functions of numbers") from None
        return value


def _describe(node: ast.AST) -> str:
    names = {ast.Attribute: "attribute access", ast.Subscript: "indexing",
             ast.Lambda: "lambda", ast.Compare: "a comparison", ast.BoolOp: "and/or",
             ast.IfExp: "if/else", ast.List: "a list", ast.Tuple: "a tuple",
             ast.Dict: "a dict", ast.Set: "a set", ast.JoinedStr: "an f-string",
             ast.NamedExpr: "':='", ast.Await: "await", ast.Starred: "'*'"}
    for kind, text in names.items():
        if isinstance(node, kind):
            return text
    return type(node).__name__


def parse(text: str, resolve: Resolver, *, allow_step: bool = False) -> sp.Expr:
    """Parse one expression; ``resolve`` turns each name into a SymPy object."""
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression as a string, got {type(text).__name__}",
                              hint='write it in quotes, e.g. "2*x + 1"')
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters",
                              hint="split it with [model] definitions")
    if not text.strip():
        raise ExpressionError("empty expression", hint="write a number or an expression, "
                                                        "e.g. \"0\"")
    if "=" in text:
        col = text.index("=") + 1
        raise ExpressionError(f"unexpected '=' at column {col} in an expression", column=col,
                              hint="an equation has exactly one '='; comparisons are not allowed")
    _check_characters(text)
    _check_numbers(text)
    _check_parentheses(text)
    mangled = _mangle(text)
    try:
        tree = ast.parse(mangled.strip(), mode="eval")
    except SyntaxError as exc:
        col = exc.offset or None
        raise ExpressionError(f"cannot parse {text.strip()!r}: {exc.msg}"
                              + (f" (column {col})" if col else ""),
                              column=col,
                              hint="check for a missing operator such as '*' between factors") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError("expression too deeply nested or too large",
                              hint="split it with [model] definitions") from None
    try:
        return _Builder(resolve, allow_step).build(tree, 0)
    except RecursionError:
        raise ExpressionError("expression too deeply nested",
                              hint="split it with [model] definitions") from None


# ---------------------------------------------------------------- bounded evaluation
_CMATH = {sp.sin: cmath.sin, sp.cos: cmath.cos, sp.tan: cmath.tan, sp.asin: cmath.asin,
          sp.acos: cmath.acos, sp.atan: cmath.atan, sp.sinh: cmath.sinh, sp.cosh: cmath.cosh,
          sp.tanh: cmath.tanh, sp.exp: cmath.exp, sp.log: cmath.log}


def approximate(e: sp.Expr, values: Mapping[sp.Basic, float] | None = None) -> complex:
    """``e`` in double precision, with ``values`` for its symbols; OverflowError when
    a value on the way leaves the doubles' range (nan where it has none, 1/0).

    SymPy's evalf works at a precision that grows with the magnitude of what it
    evaluates: sin(exp(exp(20))) never returns.  When every intermediate value is a
    finite double, evalf needs a few hundred digits at most, so a model's numbers
    are checked here first and an overflow is the model's error, not a hang."""
    values = values or {}

    def ev(x: sp.Basic) -> complex:
        if x in (sp.nan, sp.zoo):
            return complex("nan")
        if x.is_Number or x.is_NumberSymbol:
            out = complex(float(x))
        elif x is sp.I:
            return 1j
        elif x in values:
            out = complex(values[x])
        elif x.is_Add:
            out = sum((ev(a) for a in x.args), 0j)
        elif x.is_Mul:
            out = 1 + 0j
            for a in x.args:
                out *= ev(a)
        elif x.is_Pow:
            out = _power(ev(x.base), ev(x.exp))
        else:
            out = _function(x, [ev(a) for a in x.args])
        if cmath.isinf(out):
            raise OverflowError(f"{to_text(x)[:80]} overflows a double")
        return out

    try:
        return ev(e)
    except RecursionError:
        raise OverflowError("the expression is nested too deeply to evaluate") from None


def _power(base: complex, exponent: complex) -> complex:
    if exponent.imag == 0 and exponent.real == int(exponent.real) and base.imag == 0:
        try:
            return complex(math.pow(base.real, exponent.real))
        except ZeroDivisionError:
            return complex("nan")
        except ValueError:
            pass
    try:
        return base ** exponent
    except ZeroDivisionError:
        return complex("nan")


def _function(x: sp.Basic, args: list[complex]) -> complex:
    kind = type(x)
    try:
        if kind in _CMATH:
            return _CMATH[kind](*args)
        re = [a.real for a in args]
        if isinstance(x, sp.Abs):
            return complex(abs(args[0]))
        if isinstance(x, sp.sign):
            return complex((re[0] > 0) - (re[0] < 0))
        if isinstance(x, sp.atan2):
            return complex(math.atan2(re[0], re[1]))
        if isinstance(x, sp.Min):
            return complex(min(re))
        if isinstance(x, sp.Max):
            return complex(max(re))
        if isinstance(x, sp.Heaviside):
            return complex(1.0 if re[0] > 0 else (re[1] if re[0] == 0 else 0.0))
    except ValueError:              # log(0), a domain error: no value there
        return complex("nan")
    raise TypeError(f"no double-precision form for {kind.__name__}")


def overflows(e: sp.Expr, values: Mapping[sp.Basic, float]) -> bool:
    """Whether a part of ``e`` that has a value at ``values`` overflows a double.
    SymPy evaluates numeric parts on its own (asking whether sin(exp(exp(20))) is
    positive runs evalf, which never returns), so a part without symbols left counts
    even when the whole has unknowns."""
    try:
        approximate(e, values)
    except OverflowError:
        return True
    except TypeError:       # symbols without values, or a function with no double form
        return any(overflows(a, values) for a in e.args)
    return False


def is_finite_real(z: complex) -> bool:
    return cmath.isfinite(z) and abs(z.imag) <= 1e-12 * max(1.0, abs(z.real))


def derivative_name(base: str, order: int) -> str:
    return base + "'" * order


def split_derivative(name: str) -> tuple[str, int]:
    base = name.rstrip("'")
    return base, len(name) - len(base)


# ---------------------------------------------------------------- printing
from sympy.printing.str import StrPrinter  # noqa: E402


class ModelPrinter(StrPrinter):
    """Prints SymPy back in model-file syntax, so print → parse round-trips."""

    def _print_Abs(self, expr):
        return f"abs({self._print(expr.args[0])})"

    def _print_Min(self, expr):
        return "min(" + ", ".join(self._print(a) for a in expr.args) + ")"

    def _print_Max(self, expr):
        return "max(" + ", ".join(self._print(a) for a in expr.args) + ")"

    def _print_Heaviside(self, expr):
        return f"step({self._print(expr.args[0])})"

    def _print_Exp1(self, expr):
        return "exp(1)"

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Mul(self, expr):
        # StrPrinter folds a rational coefficient into the denominator,
        # 1/(2*(x + y)); parsed back, 2*(x + y) distributes to 2*x + 2*y, another
        # object.  Writing the coefficient first, 1/2*1/(x + y), round-trips.
        c, rest = expr.as_coeff_Mul()
        if c == -1 and isinstance(rest, sp.Mul):
            # -(a + b)*(c + d) would parse as (−a − b)*(c + d): negate the product.
            return f"-({self._print(rest)})"
        if c.is_Rational and not c.is_Integer and rest != 1:
            body = self._print(rest)
            if isinstance(rest, (sp.Add, sp.Mul)):
                # a rational times an Add distributes; times a Mul it does not
                body = f"({body})"
            return f"{self._print(c)}*{body}"
        return super()._print_Mul(expr)


def to_text(expr: sp.Expr) -> str:
    return ModelPrinter({"order": "none"}).doprint(expr)


def as_sympy(value) -> sp.Basic:
    """A SymPy object from a SymPy object or a number, never from text.

    Internal code calls this where SymPy's ``sympify`` would be tempting: sympify
    of a string runs it through ``eval``, so a model's text must never get there."""
    if isinstance(value, sp.Basic):
        return value
    if isinstance(value, bool):
        return sp.Integer(int(value))
    if isinstance(value, int):
        return sp.Integer(value)
    if isinstance(value, float):
        return sp.Float(value)
    try:
        import numpy as np

        if isinstance(value, np.integer):
            return sp.Integer(int(value))
        if isinstance(value, np.floating):
            return sp.Float(float(value))
    except ImportError:  # pragma: no cover
        pass
    raise TypeError(f"expected a SymPy expression or a number, got {type(value).__name__}"
                    " (text goes through setpoint.expr.parse)")


def sparse_jacobian(vec: sp.Matrix, wrt: list) -> sp.Matrix:
    """vec.jacobian(wrt) differentiating only where the variable appears: most
    entries of a large model's Jacobian are structurally zero (80 states: 6400
    derivatives for ~240 entries)."""
    J = sp.zeros(len(vec), len(wrt))
    index = {v: j for j, v in enumerate(wrt)}
    for i, e in enumerate(vec):
        for v in e.free_symbols & set(index):
            J[i, index[v]] = sp.diff(e, v)
    return J
