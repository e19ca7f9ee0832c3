"""Phase planes: the vector field on a plane and the equilibria in it.

A plane of a larger system is a slice: the states not on the plane are held
at a reference point (the operating point, else 0) and the inputs at their
value at t = 0.  Equilibria are the points of the slice where the whole
right-hand side vanishes, found by Newton from a grid of starts.
"""

from __future__ import annotations

import warnings

import numpy as np
import sympy as sp
from ..expr import as_sympy

from ..model import sym
from .system import TIME


def box(runs, axes, margin=0.08) -> list[tuple[float, float]]:
    """The area the runs cover on ``axes``, with a margin: where a portrait is drawn."""
    box = []
    for a in axes:
        vals = np.concatenate([r.states[a] for r in runs if len(r.t)])
        lo, hi = float(vals.min()), float(vals.max())
        # a state the runs leave at rest drifts by round-off only: give it a real span
        flat = hi - lo <= 1e-9 * max(1.0, abs(lo), abs(hi))
        pad = max(abs(lo), 1.0) * 0.5 if flat else margin * (hi - lo)
        box.append((lo - pad, hi + pad))
    return box


def field_function(model, axes: tuple[str, ...], reference: dict[str, float],
                   inputs: dict, values: dict[str, float]):
    """F(*plane coordinates) -> (full ẋ as a list of arrays), numpy-vectorized."""
    subs = {sym(k): v for k, v in values.items()}
    # an input not given is held at the operating point, as the simulation holds it
    subs.update({u: as_sympy(inputs.get(u.name, reference.get(u.name, 0.0))).subs(subs)
                 .subs(TIME, 0)
                 for u in model.inputs})
    for s in model.states:
        if s.name not in axes:
            subs[s] = reference.get(s.name, 0.0)
    args = [sym(a) for a in axes]
    f = [as_sympy(e).xreplace(subs) for e in model.f]
    fn = sp.lambdify(args, f, modules="numpy")

    def F(*coords):
        out = fn(*coords)
        shape = np.broadcast(*coords).shape if coords else ()
        return [np.broadcast_to(np.asarray(o, float), shape) for o in out]
    return F


def equilibria(model, axes, F, box, *, starts: int | None = None
               ) -> tuple[list[np.ndarray], bool]:
    """Points in ``box`` (list of (lo, hi) per axis) where every component of the
    sliced ẋ vanishes.  The flag says whether some are not isolated (a line of
    equilibria, like the cart position x of the pendulum)."""
    from scipy.optimize import leastsq

    lo = np.array([b[0] for b in box], float)
    hi = np.array([b[1] for b in box], float)
    scale = np.maximum(hi - lo, 1e-12)
    starts = starts or (7 if len(axes) == 2 else 4)
    found: list[np.ndarray] = []
    singular = False

    def full(z):
        return np.array([float(v) for v in F(*z)])

    grids = np.meshgrid(*[np.linspace(a, b, starts) for a, b in box], indexing="ij")
    for z0 in np.stack([g.ravel() for g in grids], axis=1):
        with np.errstate(all="ignore"), warnings.catch_warnings():
            # MINPACK Levenberg–Marquardt on the whole ẋ (more equations than unknowns);
            # a start that does not converge warns, and its residual below drops it
            warnings.simplefilter("ignore", RuntimeWarning)
            z = leastsq(full, z0, xtol=1e-13, ftol=1e-13, maxfev=400)[0]
            r = full(z)
        if not np.all(np.isfinite(r)) or np.max(np.abs(r)) > 1e-9:
            continue
        if np.any(z < lo - 1e-9 * scale) or np.any(z > hi + 1e-9 * scale):
            continue
        if any(np.all(np.abs(z - e) <= 1e-6 * scale) for e in found):
            continue
        h = 1e-6 * scale
        J = np.column_stack([(full(z + h[i] * np.eye(len(z))[i]) -
                              full(z - h[i] * np.eye(len(z))[i])) / (2 * h[i])
                             for i in range(len(z))])
        if np.linalg.matrix_rank(J, tol=1e-7 * max(1.0, np.max(np.abs(J)))) < len(axes):
            singular = True
        found.append(z)
    return found, singular
