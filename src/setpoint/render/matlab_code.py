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

import sympy as sp
from sympy.printing.octave import OctaveCodePrinter
from sympy.printing.precedence import PRECEDENCE

from .exact_numbers import ExactNumbers
from .quote import matlab_double


class _Printer(ExactNumbers, OctaveCodePrinter):
    literal = staticmethod(matlab_double)

    def __init__(self):
        super().__init__({"inline": True})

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
