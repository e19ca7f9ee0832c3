"""One exception hierarchy for everything setpoint raises on purpose.

Each class also subclasses the built-in a Python user would expect
(``ValueError`` for bad input, ``ArithmeticError`` for a failed solve, ...),
so ``except ValueError`` keeps working.  Every error carries the values
involved and a hint for the next step; the CLI maps ``exit_code`` to the
process status (click's design: 2 for bad input, 1 for a failed computation).
"""

from __future__ import annotations


class SetpointError(Exception):
    """Base class: a message, the location it refers to, and a hint."""

    exit_code = 1

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        line: int | None = None,
        column: int | None = None,
        symbol: str | None = None,
        hint: str | None = None,
        values: dict | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.symbol = symbol
        self.hint = hint
        self.values = dict(values or {})

    def located(self, *, file: str | None = None, line: int | None = None,
                column: int | None = None) -> "SetpointError":
        """Fill in a location the raiser did not know (never overwrite one)."""
        if self.file is None:
            self.file = file
        if self.line is None:
            self.line = line
            if self.column is None:
                self.column = column
        return self

    def __str__(self) -> str:
        where = ""
        if self.file:
            where = self.file
            if self.line is not None:
                where += f":{self.line}"
                if self.column is not None:
                    where += f":{self.column}"
            where += ": "
        text = where + self.message
        if self.hint:
            text += f"\n  hint: {self.hint}"
        return text


class ModelError(SetpointError, ValueError):
    """The model file is wrong: bad TOML, bad expression, bad structure."""

    exit_code = 2


class ExpressionError(ModelError):
    """An expression string that our whitelist parser rejects."""


class EquilibriumError(SetpointError, ArithmeticError):
    """No operating point, infinitely many, or fixed values that are none."""

    exit_code = 2


class AnalysisError(SetpointError, ArithmeticError):
    """The linearization, the modes or the transfer functions cannot be computed
    for this model at this operating point (a library failed on its mathematics)."""

    exit_code = 2


class SolverError(SetpointError, ArithmeticError):
    """A numeric solver or integrator failed (NaN, Inf, no convergence)."""

    exit_code = 1


class CompileError(SolverError):
    """The C compiler rejected the generated simulation code (the simulation
    package then runs the same System with SciPy)."""


class SymbolicTimeout(SetpointError, TimeoutError):
    """A symbolic step that can blow up ran past its time limit."""

    exit_code = 1


class DesignError(SetpointError, ArithmeticError):
    """Requirements that cannot be met by the controller structures we try."""

    exit_code = 1


class OutputExistsError(SetpointError, FileExistsError):
    """Refusing to overwrite a user's file without --force."""

    exit_code = 2


class CacheError(SetpointError, OSError):
    """The cache of compiled libraries cannot be used: not safe, not writable, or an
    entry that is damaged (a stored plan naming one is rebuilt)."""

    exit_code = 2


class OutputPathError(SetpointError, OSError):
    """An output that cannot go where it was asked: its directory is missing or not
    writable, or a directory stands where a file goes (found before the work)."""

    exit_code = 2


class MissingDependencyError(SetpointError, ImportError):
    """An optional package a function needs is not installed (pandas, python-control)."""

    exit_code = 2


class LinearSystemError(SetpointError, ValueError):
    """A linear system that is malformed (matrix shapes, non-finite entries, a signal
    name it does not have) or two that cannot be connected (setpoint.lti)."""

    exit_code = 2


class TimeBaseError(LinearSystemError):
    """Two linear systems on different time bases (continuous and discrete, or two
    sample times) asked to be connected or compared."""
