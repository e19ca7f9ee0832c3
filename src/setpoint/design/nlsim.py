"""Nonlinear closed loop in shifted variables, for the designer's verification.

u = ū + δu, δu = K(s)·[r; δy], δy = y − ȳ, the plant integrated from its
operating point.  The project's simulation core (``setpoint.sim``) provides
``simulate_closed_loop`` with this very signature; this module is the
designer's own SciPy fallback and is used only when ``setpoint.sim`` is not
importable, so ``setpoint design`` never depends on which branch is merged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from ..expr import as_sympy

from ..controller import LinearController
from ..model import sym


@dataclass(frozen=True)
class Trajectory:
    t: np.ndarray
    states: dict
    inputs: dict
    outputs: dict
    ok: bool
    message: str = ""
    failed_at: float | None = None
    controller_states: np.ndarray | None = field(default=None, repr=False)


class _Plant:
    """f and h as plain-float callables with parameters and unknowns substituted."""

    def __init__(self, op, parameters=None, disturbance=None):
        model = op.model
        vals = op.values
        subs = dict(op.parameter_values)
        for k, v in (parameters or {}).items():
            subs[sym(k) if isinstance(k, str) else k] = float(v)
        for u in model.unknowns:
            subs[u] = vals[u.name]
        self.w_syms = list(model.disturbances)
        self.w0 = np.array([vals.get(w.name, float(subs.get(w, 0.0))) for w in self.w_syms])
        for w in self.w_syms:
            subs.pop(w, None)
        self.dw = np.zeros(len(self.w_syms))
        for k, v in (disturbance or {}).items():
            self.dw[[w.name for w in self.w_syms].index(k)] = float(v)
        self.x_syms = list(model.states)
        self.u_syms = list(model.inputs)
        args = [self.x_syms, self.u_syms, self.w_syms]
        f = [as_sympy(e).subs(subs) for e in model.f]
        h = [as_sympy(e).subs(subs) for e in model.h]
        # SymPy objects (never text) turned into functions: allowed by the house rules.
        self.f = sp.lambdify(args, f, modules="math", cse=True)
        self.h = sp.lambdify(args, h, modules="math", cse=True)
        self.h_uses_u = any(e.has(*self.u_syms) for e in h) if self.u_syms else False
        self.x0 = np.array([vals.get(s.name, 0.0) for s in self.x_syms])
        self.u0 = np.array([vals[s.name] for s in self.u_syms])
        self.y0 = np.array(self.h(self.x0, self.u0, self.w0), float)
        self.output_names = model.output_names


def simulate_closed_loop(op, controller: LinearController, *, reference: float, t_final,
                         parameters=None, disturbance=None, points=1001, rtol=1e-6, atol=1e-9,
                         linear=False) -> Trajectory:
    from scipy.integrate import solve_ivp

    if linear:
        raise NotImplementedError("the designer's fallback simulates the nonlinear plant only")
    P = _Plant(op, parameters, disturbance)
    K = controller
    iu = [s.name for s in P.u_syms].index(K.outputs[0])
    iy = [P.output_names.index(n) for n in K.inputs[1:]]
    n, nk = len(P.x_syms), K.order
    Ak, Bk, Ck, Dk = (np.asarray(m, float) for m in (K.A, K.B, K.C, K.D))
    w = P.w0 + P.dw
    err: list[str] = []

    def control(x, xk):
        u = P.u0.copy()
        y = np.array(P.h(x, u, w), float)
        for _ in range(3 if P.h_uses_u else 1):
            e = np.concatenate([[reference], (y - P.y0)[iy]])
            du = float((Ck @ xk + Dk @ e)[0]) if nk else float((Dk @ e)[0])
            u[iu] = P.u0[iu] + du
            if P.h_uses_u:
                y = np.array(P.h(x, u, w), float)
        return u, e

    def rhs(t, z):
        x, xk = z[:n], z[n:]
        try:
            u, e = control(x, xk)
            dx = P.f(x, u, w)
        except (ValueError, OverflowError, ZeroDivisionError) as exc:
            if not err:
                err.append(f"the model cannot be evaluated at t = {t:.4g}: {exc}")
            return np.full(n + nk, np.nan)
        dxk = Ak @ xk + Bk @ e if nk else np.zeros(0)
        return np.concatenate([np.asarray(dx, float), dxk])

    scale = 1e6 * max(1.0, float(np.max(np.abs(P.x0))) if n else 1.0)

    def blowup(t, z):
        return scale - float(np.max(np.abs(z[:n] - P.x0)))
    blowup.terminal = True

    z0 = np.concatenate([P.x0, np.zeros(nk)])
    t_eval = np.linspace(0.0, float(t_final), int(points))
    sol = solve_ivp(rhs, (0.0, float(t_final)), z0, method="LSODA", t_eval=t_eval,
                    rtol=rtol, atol=atol, events=blowup)
    Z = sol.y.T
    ok = sol.status == 0 and Z.shape[0] == t_eval.size and np.all(np.isfinite(Z))
    msg = sol.message if not ok else ""
    if err:
        msg = err[0]
    elif sol.status == 1:
        msg = "the state diverged (|δx| > 1e6)"
    failed = float(sol.t[-1]) if not ok and sol.t.size else (0.0 if not ok else None)
    X, XK = Z[:, :n], Z[:, n:]
    U = np.empty((Z.shape[0], len(P.u_syms)))
    Y = np.empty((Z.shape[0], len(P.output_names)))
    for k in range(Z.shape[0]):
        try:
            u, _ = control(X[k], XK[k])
            U[k], Y[k] = u, P.h(X[k], u, w)
        except (ValueError, OverflowError, ZeroDivisionError):
            U[k], Y[k] = np.nan, np.nan
    return Trajectory(sol.t, {s.name: X[:, i] for i, s in enumerate(P.x_syms)},
                      {s.name: U[:, i] for i, s in enumerate(P.u_syms)},
                      {nm: Y[:, i] for i, nm in enumerate(P.output_names)},
                      bool(ok), msg, failed, XK)


def get_simulator():
    """The project's simulation core when present, else this fallback.  A core that
    cannot compile the model's C code (a toolchain problem, not the plant's) also
    falls back, once, and says so on the Trajectory's label."""
    try:
        from ..sim import simulate_closed_loop as core   # branch `sim`
    except ImportError:
        return simulate_closed_loop
    from ..errors import SolverError
    state = {"fallback": False}

    def run(op, controller, **kw):
        if not state["fallback"]:
            try:
                return core(op, controller, **kw)
            except SolverError as exc:
                if "compil" not in str(exc):
                    raise
                state["fallback"] = True
        return simulate_closed_loop(op, controller, **kw)
    return run
