"""The same System run by SciPy, for machines without a C compiler.

About a hundred times slower than the compiled core, but the same interface
and the same failure reports: SciPy's RK45 is the same Dormand–Prince pair.
Selected automatically when no compiler is found, or with
SETPOINT_SIM_BACKEND=scipy.
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from .core import RawBatch
from .system import TIME, System


def _heaviside(x, h0=0.5):
    return 1.0 if x > 0 else (0.0 if x < 0 else float(h0))


_FUNCS = {"Heaviside": _heaviside, "sign": lambda v: float((v > 0) - (v < 0)),
          "Min": min, "Max": max}


class PythonCore:
    def __init__(self, system: System):
        self.system = system
        xs = sp.symbols(f"x0:{system.n_plant}")
        us = sp.symbols(f"u0:{len(system.inputs)}")
        ps = sp.symbols(f"p0:{len(system.slots)}")
        sub = {**dict(zip(system.states, xs)), **dict(zip(system.inputs, us)),
               **dict(zip(system.slots, ps))}
        mods = [_FUNCS, "numpy"]     # NaN (not an exception) out of the domain
        args = [TIME, xs, us, ps]
        self.given = [(j, sp.lambdify(args, e.xreplace(sub), modules=mods))
                      for j, e in enumerate(system.input_exprs) if e is not None]
        self.h = sp.lambdify(args, [e.xreplace(sub) for e in system.h], modules=mods)
        self.f = sp.lambdify(args, [e.xreplace(sub) for e in system.f], modules=mods)

    def _eval(self, t, z, p, k):
        s, lay = self.system, self.system.controller
        x = z[:s.n_plant]
        u = [0.0] * len(s.inputs)
        for j, fn in self.given:
            u[j] = fn(t, x, u, p)
        y = self.h(t, x, u, p)
        if lay is None:
            return u, y, None, None
        nk, ne, nc = lay.order, lay.n_in, lay.n_out
        A = k[:nk * nk].reshape(nk, nk)
        B = k[nk * nk:nk * nk + nk * ne].reshape(nk, ne)
        C = k[nk * (nk + ne):nk * (nk + ne) + nc * nk].reshape(nc, nk)
        D = k[nk * (nk + ne) + nc * nk:].reshape(nc, ne)
        e = np.array([p[a] if kind == "r" else y[a] - p[b] for kind, a, b in lay.sources])
        xk = np.asarray(z[s.n_plant:])
        du = C @ xk + D @ e
        for i, (j, ubar) in enumerate(lay.targets):
            lo, hi = lay.limits[i] if lay.limits else (-np.inf, np.inf)
            u[j] = min(max(p[ubar] + du[i], lo), hi)
        if s.late_outputs:      # outputs with feedthrough of a controlled input
            y = self.h(t, x, u, p)
        return u, y, A @ xk + B @ e, e

    def rhs(self, t, z, p, k):
        try:
            u, y, dxk, _ = self._eval(t, z, p, k)
            dx = self.f(t, z[:self.system.n_plant], u, p)
        except (ArithmeticError, ValueError):
            self.nonfinite = True
            return np.full(self.system.n, np.nan)
        out = np.concatenate([dx, dxk]) if dxk is not None else np.asarray(dx, float)
        if not np.all(np.isfinite(out)):
            self.nonfinite = True     # SciPy then only sees its step size collapse
        return out

    def run(self, P, K, X0, B, t, options, *, progress=None, stop=None, done=None
            ) -> RawBatch:
        """As core.run_batch: ``stop`` (a nonzero stop[0]) ends the batch between runs,
        ``done[0]`` counts the finished ones."""
        from scipy.integrate import solve_ivp

        s = self.system
        nrun, npts, n = P.shape[0], len(t), s.n
        ny = len(s.record_names)
        K = np.atleast_2d(K)
        X0 = np.atleast_2d(X0)
        X = np.full((nrun, npts, n), np.nan)
        Y = np.full((nrun, npts, ny), np.nan)
        status = np.full(nrun, -1, dtype=np.intc)
        tfail = np.full(nrun, np.nan)
        nout = np.zeros(nrun, dtype=np.intc)
        B = np.atleast_2d(B) if np.size(B) else np.zeros((1, 0))
        interrupted = False
        for r in range(nrun):
            if stop is not None and stop[0]:
                break
            # this run's step times (each run's parameters may move them)
            cuts = [b for b in B[r if B.shape[0] == nrun else 0] if t[0] < b < t[-1]]
            edges = [t[0], *cuts, t[-1]]
            p = P[r]
            k = K[r if K.shape[0] == nrun else 0]
            z = np.array(X0[r if X0.shape[0] == nrun else 0], float)

            def blow(tt, zz):
                return options.blowup - np.max(np.abs(zz))
            blow.terminal = True
            code, fail, filled = 0, math.nan, 0
            self.nonfinite = False
            if not np.all(np.isfinite(z)):      # as the C core: status 6, nothing run
                status[r], tfail[r] = 6, t[0]
                if progress is not None:
                    progress(r + 1, nrun)
                continue
            try:
                for a, b in zip(edges[:-1], edges[1:]):
                    # stages at the right end see the left limit of a step input
                    bl = np.nextafter(b, a)
                    sel = (t >= a) & (t <= b) if a == t[0] else (t > a) & (t <= b)
                    with np.errstate(all="ignore"):
                        sol = solve_ivp(lambda tt, zz: self.rhs(min(tt, bl), zz, p, k), (a, b),
                                        z, method="RK45", rtol=options.rtol, atol=options.atol,
                                        dense_output=True, events=blow,
                                        max_step=options.hmax or np.inf)
                    end = sol.t[-1]
                    pts = np.flatnonzero(sel & (t <= end))
                    if pts.size:
                        X[r, pts] = sol.sol(t[pts]).T
                        filled = int(pts[-1]) + 1
                    if sol.status == 1:
                        code, fail = 2, float(end)
                        break
                    if sol.status != 0 or not np.all(np.isfinite(sol.y[:, -1])):
                        code = 1 if self.nonfinite or not np.all(np.isfinite(sol.y)) else 3
                        fail = float(end)
                        break
                    z = sol.y[:, -1]
            except KeyboardInterrupt:
                interrupted = True
                code = 5
            good = np.isfinite(X[r, :filled]).all(axis=1)
            if not good.all():
                filled = int(np.argmin(good))
                code, fail = 1, float(t[filled])
            status[r], tfail[r], nout[r] = code, fail, filled
            for i in range(filled):
                u, y, _, _ = self._eval(t[i], X[r, i], p, k)
                Y[r, i] = list(y) + list(u)
            if progress is not None:
                progress(r + 1, nrun)
            if done is not None:
                done[0] += 1
            if interrupted:
                break
        return RawBatch(X, Y, status, tfail, nout, interrupted)
