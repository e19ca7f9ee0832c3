"""The result of one simulation run."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError


def _ro(a) -> np.ndarray:
    """A read-only view (no copy: a batch's trajectories share its arrays)."""
    arr = np.asarray(a, dtype=float).view()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, repr=False)
class Trajectory:
    """Samples on the requested grid, up to the failure time if the run failed.

    ``ok`` is False whenever the integrator stopped early or produced a
    non-finite value; ``message`` says why and ``failed_at`` when.  The arrays
    then hold the samples reached before the failure (never NaN padding).
    """
    t: np.ndarray
    states: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]
    controller_states: np.ndarray          # (order, len(t)); empty in open loop
    ok: bool
    message: str
    failed_at: float | None = None
    parameters: dict[str, float] = field(default_factory=dict)
    reference: float | None = None
    label: str = ""

    def __len__(self) -> int:
        return len(self.t)

    def __repr__(self) -> str:
        """One line (a batch holds thousands; the samples are the arrays)."""
        end = f" to t = {self.t[-1]:g}" if len(self.t) else ""
        state = "ok" if self.ok else f"FAILED at t = {self.failed_at}: {self.message}"
        return f"<Trajectory {self.label or 'run'}: {len(self.t)} points{end}, {state}>"

    def raise_if_failed(self) -> "Trajectory":
        if not self.ok:
            raise SolverError(f"simulation failed at t = {self.failed_at:.6g}: {self.message}",
                              values={"failed_at": self.failed_at, "parameters": self.parameters},
                              hint="check the initial state and inputs; loosen --rtol, or "
                                   "shorten --t-final to see the trajectory up to the failure")
        return self

    def at(self, name: str) -> np.ndarray:
        for group in (self.states, self.outputs, self.inputs):
            if name in group:
                return group[name]
        raise KeyError(name)


def _all_finite(a: np.ndarray) -> bool:
    # A finite sum proves every term finite (NaN and ±Inf propagate), at a third of
    # the cost of isfinite; a sum that overflowed is settled by the exact test.
    return math.isfinite(float(a.sum())) or bool(np.isfinite(a).all())


def from_raw(system, t, X, Y, status, tfail, nout, options, *, parameters, reference=None
             ) -> Trajectory:
    npts = int(nout)
    code = int(status)
    X, Y = _ro(X[:npts]), _ro(Y[:npts])      # the views taken below are read-only too
    finite = _all_finite(X) and _all_finite(Y)
    ok = code == 0 and npts == len(t) and finite
    if code == 0 and not finite:
        # Belt and braces: the integrator checks every step, the recorded
        # outputs/inputs are checked here.
        bad = np.flatnonzero(~(np.isfinite(X).all(1) & np.isfinite(Y).all(1)))
        message = "a recorded output or input is NaN or Inf"
        failed = float(t[bad[0]])
        npts = int(bad[0])
        X, Y = X[:npts], Y[:npts]
    elif code == 0:
        message, failed = "ok", None
    else:
        message = options.message(code)
        failed = float(tfail) if np.isfinite(tfail) else None
    names = system.state_names
    npl = system.n_plant
    states = {nm: X[:, i] for i, nm in enumerate(names[:npl])}
    ny = len(system.outputs)
    outputs = {nm: Y[:, i] for i, nm in enumerate(system.outputs)}
    inputs = {u: Y[:, ny + j] for j, u in enumerate(system.input_names)}
    return Trajectory(_ro(t[:npts]), states, inputs, outputs, X[:, npl:].T, ok, message,
                      failed, dict(parameters), reference, system.label)
