"""The one quoting function of each language that model text can reach.

A model file is data, and people share model files: its free text (the name,
the description, units, the file's own name) must never become code in the
C source, the MATLAB/Octave script, Markdown/HTML, LaTeX, the terminal or a
file name.  Every writer routes model text through the function here for its
language; tests/test_quoting.py attacks each one.  Identifiers are already
letters, digits and ``_`` (expr.check_identifier), so only free text and
numbers need care.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

from ..errors import ModelError

# ------------------------------------------------------------------ C
# A C comment closes at "*/" (also split by a backslash-newline, which C
# splices first, or by the trigraph ??/ for a backslash), so model text in the
# generated source keeps only characters that can form none of them.
_C_UNSAFE = re.compile(r"[^A-Za-z0-9 _.,:=+\-()]+")


def c_comment(text: str, limit: int = 80) -> str:
    """``/* text */`` with the text reduced to letters, digits and `` _.,:=+-()``."""
    safe = " ".join(_C_UNSAFE.sub(" ", text).split())[:limit]
    return f"/* {safe} */"


def c_double(value: int | float | Fraction) -> str:
    """A number as a C double literal, correctly rounded (an integer literal of
    2**64 or more would wrap in C; ``p.0/q.0`` would round twice).

    Integers and fractions are divided exactly by Python (int / int is correctly
    rounded) and printed with repr, the shortest text that reads back as the
    same double; repr always carries a '.' or an exponent, so C reads a double.
    A value no double holds is a ModelError, never inf or nan in the source."""
    if isinstance(value, float):
        x = value
    else:
        q = Fraction(value)
        try:
            x = q.numerator / q.denominator
        except OverflowError:
            x = math.inf
    if not math.isfinite(x):
        shown = f"{float(value)!r}" if isinstance(value, float) else _short(Fraction(value))
        raise ModelError(f"the constant {shown} is not a finite double (about ±1.8e308 at most)",
                         hint="rescale the model (other units) so its constants stay finite")
    text = repr(x)
    return f"({text})" if x < 0 or text.startswith("-") else text


def _short(q: Fraction) -> str:
    s = str(q)
    return s if len(s) <= 40 else f"{s[:20]}...({len(s)} characters)"
