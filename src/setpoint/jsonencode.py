"""The one JSON encoder of every document setpoint writes (docs/reference/json-output.md).

Policy for numbers that are not finite: JSON has no NaN or Infinity (``json.dumps``
writes them, and strict readers — JavaScript's ``JSON.parse``, jq, Go — refuse the
document), so a NaN or ±∞ is written ``null``.  Which one it was is the key's
meaning, stated in the reference: an undefined step figure, a gain margin when the
phase never crosses −180°, a crossover that does not exist.  Numbers that must be
finite (a linear model's matrices, an equilibrium) are checked by their stage, which
stops with a typed error before any document is made.

``finite(document)`` applies the policy (and turns NumPy scalars and arrays into
Python numbers and lists), so ``to_json()`` hands a Python user the same values the
CLI prints; ``dumps(document)`` is the text, with ``allow_nan=False`` as the guard.
No SymPy here: a sweep from a stored plan writes its document without it.
"""

from __future__ import annotations

import json
import math

import numpy as np


def finite(value):
    """``value`` (dicts, lists, tuples, numbers, NumPy values) with every NaN and ±∞
    as None, NumPy scalars and arrays as Python numbers and lists; keys kept."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return finite(value.tolist())
    return value


def dumps(document, indent: int | None = None) -> str:
    """The JSON text of ``document`` under the policy above."""
    return json.dumps(finite(document), indent=indent, allow_nan=False)
