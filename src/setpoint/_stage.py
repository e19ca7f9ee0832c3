"""Stage boundaries: an exception from SymPy, NumPy or SciPy inside a stage is
that stage failing, said in one line with the stage, the expression and a hint.

Each stage (loading, equilibrium, linearization, modes, transfer functions,
design, simulation) puts ``@stage(...)`` on its entry point, once, instead of
guarding every library call: SymPy alone raises ZeroDivisionError from a
Gröbner basis, NameError from a lambdified DiracDelta, TypeError from a complex
number met where a real one was expected, and more, on models nobody tried.
Our own errors pass through untouched (an inner stage already said which one
failed), and so do file-system errors and Ctrl-C, which are not the model's
mathematics.  ``--debug`` still shows the library's traceback: it is the
error's ``__cause__``.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from typing import TypeVar

from .errors import SetpointError

F = TypeVar("F", bound=Callable)

# What a stage was working on: (file, line, the expression(s) in question), from
# the stage's own arguments.
Where = tuple[str | None, int | None, str | None]
Subject = Callable[..., Where]

_LIBRARIES = {"sympy": "SymPy", "mpmath": "SymPy", "numpy": "NumPy", "scipy": "SciPy"}
_SHOWN = 240        # characters of an expression or a library message in the line


def one_line(text: str, limit: int = _SHOWN) -> str:
    """Text fit for the single error line: control characters and runs of white
    space become one space, and it is cut at ``limit`` characters."""
    flat = re.sub(r"[\x00-\x1f\x7f-\x9f\s]+", " ", str(text)).strip()
    return flat if len(flat) <= limit else flat[: limit - 1] + "…"


def _origin(exc: BaseException) -> str:
    """Which library raised ``exc``: the module of the innermost frame."""
    tb = exc.__traceback__
    module = ""
    while tb is not None:
        module = tb.tb_frame.f_globals.get("__name__", "") or module
        tb = tb.tb_next
    return _LIBRARIES.get(module.split(".")[0], "setpoint")


def failure(name: str, error: type[SetpointError], exc: Exception, where: Where,
            hint: str) -> SetpointError:
    """The stage error for a library exception ``exc``."""
    file, line, expression = where
    who = _origin(exc)
    detail = one_line(exc, 160) if str(exc) else ""
    message = (f"{name} failed: {who} raised {type(exc).__name__}"
               + (f" ({detail})" if detail else "")
               + (f" on {one_line(expression)}" if expression else ""))
    if who == "setpoint":
        hint += ("; if the model is valid, please report this with the model file "
                 "(--debug shows where it happened)")
    return error(message, file=file, line=line, hint=hint,
                 values={"stage": name, "exception": type(exc).__name__})


def stage(name: str, error: type[SetpointError], hint: str,
          subject: Subject | None = None) -> Callable[[F], F]:
    """Turn any exception but ours (and OSError, which is the file system's) that
    escapes the decorated function into ``error``: "<name> failed: SymPy raised
    ZeroDivisionError (…) on <expression>", with ``hint``.  ``subject`` gets the
    function's arguments and names the file and the expression in question."""
    def wrap(fn: F) -> F:
        @functools.wraps(fn)
        def run(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except (SetpointError, OSError):
                raise
            except RecursionError as exc:
                file, line, expression = _subject(subject, args, kwargs)
                raise error(f"{name} failed: the expressions are nested too deeply "
                            "for SymPy" + (f" ({one_line(expression)})" if expression else ""),
                            file=file, line=line,
                            hint="split long expressions with [model] definitions",
                            values={"stage": name, "exception": "RecursionError"}) from exc
            except Exception as exc:
                raise failure(name, error, exc, _subject(subject, args, kwargs), hint) from exc
        return run  # type: ignore[return-value]
    return wrap


def _subject(subject: Subject | None, args, kwargs) -> Where:
    if subject is None:
        return None, None, None
    try:
        return subject(*args, **kwargs)
    except Exception:           # describing the failure must never hide it
        return None, None, None


# ---------------------------------------------------------------- subjects
def model_equations(model) -> Where:
    """The model's file and its state equations and outputs, as the stage saw them."""
    from .expr import to_text

    parts = [f"{q.name} = {to_text(e)}" for q, e in model.explicit]
    parts += [f"{o.name} = {to_text(e)}" for o, e in zip(model.outputs, model.h)]
    return model.source, None, "; ".join(parts)


def of_model(model, *args, **kwargs):
    return model_equations(model)


def of_operating_point(op, *args, **kwargs):
    return model_equations(op.model)


def of_linear(lin, *args, **kwargs):
    return model_equations(lin.op.model)


def of_analysis(analysis, *args, **kwargs):
    return model_equations(analysis.model)

