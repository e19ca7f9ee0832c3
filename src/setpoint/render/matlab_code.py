"""Expressions as MATLAB/Octave code whose every number is the correctly rounded
double that setpoint's C core and NumPy use (issue 10).

SymPy's Octave printer writes a rational as ``p/q`` and splits a product's
rational coefficient into a numerator and a denominator factor: past 1.8e308
either becomes Inf (``Inf/Inf`` is NaN), and an integer of 2**53 or more is
rounded before the division, so the script computed another number than
setpoint.  Here each number is one literal, ``render.quote.matlab_double`` of
its exact value, and a value no double holds is a ModelError.
"""

from __future__ import annotations

from fractions import Fraction

import sympy as sp
from sympy.printing.octave import OctaveCodePrinter
from sympy.printing.precedence import PRECEDENCE

from ..errors import ModelError
from .quote import matlab_double


class _Printer(OctaveCodePrinter):
    def __init__(self):
        super().__init__({"inline": True})

    def _print_Integer(self, expr):
        return matlab_double(int(expr))

    def _print_Rational(self, expr):
        return matlab_double(Fraction(int(expr.p), int(expr.q)))

    def _print_Float(self, expr):
        if not expr.is_finite:
            return self._print_not_finite(expr)
        return self._print_Rational(sp.Rational(expr))     # the Float's exact value

    def _print_not_finite(self, expr):
        raise ModelError(f"the model's equations contain {expr}, which is not a finite number",
                         hint="check divisions by zero and infinite parameter values")

    _print_Zero = _print_One = _print_NegativeOne = _print_Integer
    _print_Half = _print_Rational
    _print_Infinity = _print_NegativeInfinity = _print_not_finite
    _print_NaN = _print_ComplexInfinity = _print_not_finite

    def _print_Mul(self, expr):
        # The base printer writes (p/q)*x as p*x/q: the coefficient goes first,
        # as one number, and the rest is printed as SymPy would.
        c, rest = expr.as_coeff_Mul()
        if not c.is_Rational or c.is_Integer or rest == 1:
            return super()._print_Mul(expr)
        sign, c = ("-", -c) if c < 0 else ("", c)
        return f"{sign}{self._print(c)}*{self.parenthesize(rest, PRECEDENCE['Mul'], strict=True)}"


def matlab_code(expr: sp.Expr) -> str:
    """``expr`` as one MATLAB/Octave expression (element-wise operators)."""
    return _Printer().doprint(expr)
