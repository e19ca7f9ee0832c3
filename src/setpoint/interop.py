"""python-control objects from setpoint's linear systems, with the signal names.

python-control is optional (``pip install 'setpoint[control]'``): it is imported
here, when a conversion is asked for, never at module level.  The other way (a
python-control or SciPy LTI object as a controller) is
``setpoint.controller.as_controller``.  The conversions build from the public
attributes only (A, B, C, D and the names; num, den), so they survive a change of
the types that hold them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def control():
    """The python-control package, or MissingDependencyError saying how to get it."""
    from ._optional import require
    return require("control", "control", "to_control()")


def state_space(A, B, C, D, *, inputs: Sequence[str], outputs: Sequence[str],
                states: Sequence[str] | None = None, name: str | None = None,
                dt: float = 0):
    """control.StateSpace of (A, B, C, D) with named inputs, outputs and states
    (``dt`` > 0: discrete, python-control's convention)."""
    ct = control()
    A, B, C, D = (np.asarray(M, float) for M in (A, B, C, D))
    n = A.shape[0]
    kw = {"inputs": list(inputs), "outputs": list(outputs)}
    kw["states"] = list(states) if states is not None else [f"xk{i + 1}" for i in range(n)]
    if name is not None:
        kw["name"] = name
    if n == 0:                       # a static gain: python-control wants 0×0 A
        A, B, C = np.zeros((0, 0)), np.zeros((0, B.shape[1])), np.zeros((C.shape[0], 0))
    return ct.ss(A, B, C, D, dt, **kw)


def transfer_function(num, den, *, input: str, output: str, name: str | None = None, dt=0):
    """control.TransferFunction num/den (descending powers of s, or z when ``dt`` is a
    sample time) from input to output."""
    ct = control()
    kw = {"inputs": [input], "outputs": [output]}
    if name is not None:
        kw["name"] = name
    return ct.tf(np.asarray(num, float), np.asarray(den, float), dt, **kw)
