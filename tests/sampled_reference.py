"""An independent sampled-data loop for the tests: the plant's equations written
here by hand in NumPy, integrated by SciPy's solve_ivp between events, the
controller run in Python.  It shares nothing with setpoint's compiled loop but
the semantics (sampled.c's header): ZOH commands, saturation, rate limit per
sample, quantization (round half away from zero) then saturation again,
computation delay, exact dead times, back-calculation / conditional anti-windup.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def rov_plant(values):
    """examples/rov.toml by hand: states z, θ, z', θ'; input F; output y = z − b sin θ."""
    M, J, B, b = 1000.0, 500.0, 1500.0, 2.0
    k_z, k_r, k_th, D, W, alpha, d = 35.0, 15.0, 30.0, 100.0, 200.0, math.pi / 6, 1.0
    F_L = values["F_L"]

    def f(t, x, u):
        z, th, dz, dth = x
        F = u[0]
        ddz = (F * math.cos(th) - k_z * dz * math.cos(th) - F_L * math.sin(th) ** 2 - B
               - D * dz - W * math.sin(alpha) ** 2) / M
        ddth = (-k_r * dth - k_th * math.sin(th) - F * b - D * dth - W * d * math.cos(alpha)) / J
        return [dz, dth, ddz, ddth]

    def h(x, u):
        return [x[0] - b * math.sin(x[1])]
    return f, h


def tank_plant(values):
    """tests/plants/hardware/pi_tank.toml: A h' = q − a sqrt(2 g h)."""
    A, a, g = 1.0, 0.1, 9.81

    def f(t, x, u):
        return [(u[0] - a * math.sqrt(2 * g * x[0])) / A]

    def h(x, u):
        return [x[0]]
    return f, h


def maglev_plant(values):
    """tests/plants/hardware/maglev_lead.toml: m z'' = m g − k i²/z², L i' = V − R i."""
    m, g, k, L, R = 0.05, 9.81, 2.0e-5, 0.5, 10.0

    def f(t, x, u):
        z, i, dz = x
        return [dz, (u[0] - R * i) / L, g - k * i * i / (m * z * z)]

    def h(x, u):
        return [x[0]]
    return f, h


def quantize(v: float, q: float | None) -> float:
    if not q:
        return v
    w = v / q
    return q * math.copysign(math.floor(abs(w) + 0.5), w)


def reference_loop(f, h, x0, law, *, t_final, ubar, ybar, reference, umin=-math.inf,
                   umax=math.inf, rate=None, ures=None, yres=None, comp_delay=0,
                   udelay=0.0, ydelay=0.0, antiwindup=None, gain=None, rtol=1e-12,
                   atol=1e-12):
    """SISO loop v = [r; y_q − ȳ] → u: returns (sample times, commands, unlimited)."""
    A, B, C, D, Ts = law.A, law.B, law.C, law.D, law.dt
    ns = int(math.floor(t_final / Ts * (1 + 1e-12) + 1e-9)) + 1
    events = sorted({round(k * Ts, 12) for k in range(ns)}
                    | {round((k + comp_delay) * Ts + udelay, 12) for k in range(ns)}
                    | {round(k * Ts - ydelay, 12) for k in range(ns)} | {t_final})
    events = [e for e in events if 0 <= e <= t_final + 1e-12]
    x = np.array(x0, float)
    xk = np.zeros(A.shape[0])
    u_applied, uprev = ubar, ubar
    cmds, raws, snaps = [], [], {}
    k = 0
    for i, te in enumerate(events):
        for m in range(ns):                          # snapshots due now
            if m not in snaps and m * Ts - ydelay <= te + 1e-12:
                snaps[m] = h(x, [u_applied])[0]
        if k < ns and k * Ts <= te + 1e-12:          # the sample due now
            y = snaps[k] if ydelay else h(x, [u_applied])[0]
            v = np.array([reference, quantize(y, yres) - ybar])
            w = ubar + float((C @ xk + D @ v)[0])
            s = min(max(w, umin), umax)
            if rate:
                s = min(max(s, uprev - rate * Ts), uprev + rate * Ts)
            s = min(max(quantize(s, ures), umin), umax)
            uprev = s
            xn = A @ xk + B @ v
            if antiwindup == "back-calculation":
                xn = xn + np.ravel(gain) * (s - w)
            if antiwindup == "conditional":
                out = 1.0 if w > umax else (-1.0 if w < umin else 0.0)
                if out * float((C @ (xn - xk))[0]) > 0:
                    xn = xk
            xk = xn
            cmds.append(s)
            raws.append(w)
            k += 1
        # the command reaching the plant now: the last one whose time has come
        due = [j for j in range(len(cmds)) if (j + comp_delay) * Ts + udelay <= te + 1e-12]
        if due:
            u_applied = cmds[due[-1]]
        if i + 1 < len(events):
            sol = solve_ivp(f, (te, events[i + 1]), x, method="DOP853", rtol=rtol, atol=atol,
                            args=([u_applied],))
            x = sol.y[:, -1]
    return np.arange(ns) * Ts, np.array(cmds), np.array(raws)
