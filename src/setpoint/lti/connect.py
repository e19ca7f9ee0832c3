"""Connecting state-space systems: ``series``, ``parallel``, ``feedback``.

Signals are matched by name where the names say how (the outputs of the first
system are the inputs of the second, in any order), and by position where they
share no name.  The systems must be on one time base (TimeBaseError otherwise).
A delay inside a connection has no state-space form: refused.
"""

from __future__ import annotations

import numpy as np

from ..errors import LinearSystemError
from .state_space import StateSpace


def _match(src: tuple[str, ...], dst: tuple[str, ...], what: str) -> list[int]:
    """For each name of ``dst``, the index in ``src`` it connects to."""
    if set(src) == set(dst) and len(src) == len(dst):
        return [src.index(v) for v in dst]
    if set(src) & set(dst):
        raise LinearSystemError(f"cannot connect {what}: the signals {src} and {dst} share "
                                "some names but not all",
                                hint="rename them (StateSpace.renamed) so all match or none")
    if len(src) != len(dst):
        raise LinearSystemError(f"cannot connect {what}: {len(src)} signals {src} to "
                                f"{len(dst)} {dst}")
    return list(range(len(dst)))


def _no_inner_delay(*delays) -> None:
    if any(any(d) for d in delays):
        raise LinearSystemError("a delay inside a connection has no state-space form",
                                hint="approximate the delay (Padé) before connecting")


def series(first: StateSpace, second: StateSpace) -> StateSpace:
    """``second`` after ``first``: first's outputs drive second's inputs.  Inputs are
    first's, outputs second's, states first's then second's."""
    first.timebase.require_same(second.timebase)
    _no_inner_delay(first.output_delay, second.input_delay)
    k = _match(first.outputs, second.inputs, "in series")
    C1, D1 = first.C[k, :], first.D[k, :]
    A2, B2, C2, D2 = second.A, second.B, second.C, second.D
    n1, n2 = first.n, second.n
    A = np.block([[first.A, np.zeros((n1, n2))], [B2 @ C1, A2]])
    B = np.vstack([first.B, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return StateSpace(A, B, C, D2 @ D1, first.inputs, second.outputs,
                      first.states + second.states, first.timebase,
                      first.input_delay, second.output_delay)


def parallel(a: StateSpace, b: StateSpace, sign: int = 1) -> StateSpace:
    """a + sign·b: the same inputs into both, the outputs added (names and delays are
    a's; b's signals are matched to them)."""
    a.timebase.require_same(b.timebase)
    j = _match(b.inputs, a.inputs, "in parallel")
    i = _match(b.outputs, a.outputs, "in parallel")
    if [b.input_delay[v] for v in j] != list(a.input_delay) or \
            [b.output_delay[v] for v in i] != list(a.output_delay):
        raise LinearSystemError("systems in parallel must have the same delays")
    Bb, Cb, Db = b.B[:, j], b.C[i, :], b.D[np.ix_(i, j)]
    A = np.block([[a.A, np.zeros((a.n, b.n))], [np.zeros((b.n, a.n)), b.A]])
    return StateSpace(A, np.vstack([a.B, Bb]), np.hstack([a.C, sign * Cb]), a.D + sign * Db,
                      a.inputs, a.outputs, a.states + b.states, a.timebase,
                      a.input_delay, a.output_delay)


def feedback(sys: StateSpace, k: StateSpace | None = None, sign: int = -1) -> StateSpace:
    """The loop u = r + sign·k(y) closed around ``sys`` (u → y); ``k`` reads sys's
    outputs and drives its inputs (unity feedback when None).  The result maps r (named
    as sys's inputs) to y; states are sys's then k's."""
    if k is None:
        m = len(sys.inputs)
        if len(sys.outputs) != m:
            raise LinearSystemError(f"unity feedback needs as many outputs as inputs, "
                                    f"got {len(sys.outputs)} and {m}")
        k = StateSpace(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), np.eye(m),
                       sys.outputs, sys.inputs, (), sys.timebase)
    sys.timebase.require_same(k.timebase)
    _no_inner_delay(sys.input_delay, sys.output_delay, k.input_delay, k.output_delay)
    jin = _match(sys.outputs, k.inputs, "in feedback")     # k's inputs from sys's outputs
    jout = _match(k.outputs, sys.inputs, "in feedback")    # sys's inputs from k's outputs
    # k as a map from sys's outputs (in sys's order) to sys's inputs (in sys's order)
    order_in = np.argsort(jin)
    B2, D2 = k.B[:, order_in], k.D[np.ix_(jout, order_in)]
    C2 = k.C[jout, :]
    A1, B1, C1, D1 = sys.A, sys.B, sys.C, sys.D
    m = B1.shape[1]
    try:
        Q = np.linalg.inv(np.eye(m) - sign * D2 @ D1)
    except np.linalg.LinAlgError:
        raise LinearSystemError("the feedback loop is algebraic and ill-posed: "
                                "I − sign·D_k·D is singular") from None
    # u = Q (r + sign·D2 C1 x1 + sign·C2 x2);  y = C1 x1 + D1 u
    Ux = sign * Q @ D2 @ C1
    Uk = sign * Q @ C2
    Cy = np.hstack([C1 + D1 @ Ux, D1 @ Uk])
    A = np.block([[A1 + B1 @ Ux, B1 @ Uk],
                  [B2 @ (C1 + D1 @ Ux), k.A + B2 @ D1 @ Uk]])
    B = np.vstack([B1 @ Q, B2 @ D1 @ Q])
    return StateSpace(A, B, Cy, D1 @ Q, sys.inputs, sys.outputs, sys.states + k.states,
                      sys.timebase)
