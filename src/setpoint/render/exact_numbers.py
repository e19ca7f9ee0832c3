"""The numbers of a SymPy code printer, each the one literal of its exact value.

A code printer (the C source, the MATLAB/Octave script) that mixes this in
before SymPy's printer writes every Integer, Rational and Float through its
``literal`` (render.quote.c_double, matlab_double: the correctly rounded
double), never as SymPy's ``p/q`` or digits, and refuses oo, zoo and nan.
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction

import sympy as sp

from ..errors import ModelError


class ExactNumbers:
    literal: Callable[[Fraction], str]     # set by the printer: its language's double literal

    def _print_Integer(self, expr):
        return self.literal(Fraction(int(expr)))

    def _print_Rational(self, expr):
        return self.literal(Fraction(int(expr.p), int(expr.q)))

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
