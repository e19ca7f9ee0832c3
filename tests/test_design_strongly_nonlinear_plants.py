"""Independent check of `setpoint design MODEL --json` on five plants
(tests/plants/, listed in PLANT_FUNCS below).  The CLI's JSON is the claim; everything it is
compared with is computed here WITHOUT setpoint's code: the equations are
written out by hand below (with their own equilibrium and Jacobians), the
linear loop is closed with python-control, the nonlinear one is integrated
with scipy's solve_ivp in deviation variables (u = ū + δu, δy = y − ȳ), and
the step figures follow the definitions of docs/reference/json-output.md
("Step-response figures"), coded again here.
"""

import json
import math
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

control = pytest.importorskip("control")
from scipy.integrate import solve_ivp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ROOT / "tests" / "plants"


# ----------------------------------------------------------------- the plants, by hand
@dataclass(frozen=True)
class Plant:
    f: Callable            # ẋ = f(x, u, w)
    h: Callable            # y = h(x)
    jac: Callable          # (A, B, C, D) at the equilibrium, derived by hand
    xbar: np.ndarray
    ubar: float
    wbar: float = 0.0
    ts: float = 0.0        # [requirements], repeated here (the claim is not the source)
    band: float = 0.02
    overshoot: float = 0.0
    reference: float = 0.0
    max_control: float | None = None
    bound: float = 0.0     # max_step


def duffing():
    m, c, k, k3 = 1.0, 0.2, 4.0, 4.0
    xb = 0.5
    f = lambda x, u, w: np.array([x[1], (u - c * x[1] - k * x[0] - k3 * x[0] ** 3) / m])
    jac = lambda: (np.array([[0, 1], [-(k + 3 * k3 * xb ** 2) / m, -c / m]]),
                   np.array([[0], [1 / m]]), np.array([[1.0, 0]]), np.zeros((1, 1)))
    return Plant(f, lambda x: x[0], jac, np.array([xb, 0.0]), k * xb + k3 * xb ** 3,
                 ts=3, overshoot=0.05, reference=0.1, bound=6)


def thermal():
    Cth, hA, Ta, Pm = 200.0, 1.0, 20.0, 100.0
    Tb = 60.0
    ub = Pm * math.atanh(hA * (Tb - Ta) / Pm)
    f = lambda x, u, w: np.array([(Pm * math.tanh(u / Pm) - hA * (x[0] - Ta)) / Cth])
    jac = lambda: (np.array([[-hA / Cth]]), np.array([[(1 - math.tanh(ub / Pm) ** 2) / Cth]]),
                   np.eye(1), np.zeros((1, 1)))
    return Plant(f, lambda x: x[0], jac, np.array([Tb]), ub,
                 ts=100, overshoot=0.05, reference=5, bound=60)


def unstable():
    a, b = 1.0, 0.5
    f = lambda x, u, w: np.array([a * x[0] + b * x[0] ** 2 - u])
    jac = lambda: (np.array([[a + 2 * b]]), np.array([[-1.0]]), np.eye(1), np.zeros((1, 1)))
    return Plant(f, lambda x: x[0], jac, np.array([1.0]), a + b,
                 ts=1.5, overshoot=0.1, reference=0.2, bound=4)


def pendulum():
    J, b, fc, wf, m, g, l, Kt, Ke, R, L = 0.01, 0.002, 0.01, 0.5, 0.2, 9.81, 0.2, 0.05, 0.05, 2, 0.01
    thb = 0.6
    ib = m * g * l * math.sin(thb) / Kt

    def f(x, u, w):
        th, om, i = x
        return np.array([om, (Kt * i - b * om - fc * math.tanh(om / wf) - m * g * l * math.sin(th)) / J,
                         (u - R * i - Ke * om) / L])
    jac = lambda: (np.array([[0, 1, 0],
                             [-m * g * l * math.cos(thb) / J, -(b + fc / wf) / J, Kt / J],
                             [0, -Ke / L, -R / L]]),
                   np.array([[0], [0], [1 / L]]), np.array([[1.0, 0, 0]]), np.zeros((1, 1)))
    return Plant(f, lambda x: x[0], jac, np.array([thb, 0.0, ib]), R * ib,
                 ts=1, overshoot=0.05, reference=0.1, max_control=10, bound=2.4)


def drum():
    A, tb, kv, qs, qb = 2.0, 2.0, 2.0, 1.0, 1.0
    f = lambda x, u, w: np.array([(u - w) / A, (-x[1] - kv * qs * math.tanh((u - qb) / qs)) / tb])
    jac = lambda: (np.array([[0, 0], [0, -1 / tb]]), np.array([[1 / A], [-kv / tb]]),
                   np.array([[1.0, 1.0]]), np.zeros((1, 1)))
    return Plant(f, lambda x: x[0] + x[1], jac, np.array([1.0, 0.0]), qb, wbar=1.0,
                 ts=30, overshoot=0.1, reference=0.1, bound=3)


PLANT_FUNCS = {"duffing_spring": duffing, "thermal_tanh": thermal,
               "unstable_first_order": unstable, "pendulum_motor": pendulum, "drum_level": drum}


# ------------------------------------------------------- figures, from the spec's text
def figures(t, dy, a, band, yf=None):
    """Settling time, overshoot, steady-state error of a step of amplitude a."""
    yf = float(dy[-1]) if yf is None else yf
    out = np.flatnonzero(np.abs(dy - yf) > band * abs(yf))
    if out.size == 0:
        ts = 0.0
    elif out[-1] == t.size - 1:
        ts = math.inf
    else:   # the band is crossed between two samples: interpolate the crossing
        k = out[-1]
        e0, e1 = abs(dy[k] - yf) - band * abs(yf), abs(dy[k + 1] - yf) - band * abs(yf)
        ts = float(t[k] + (t[k + 1] - t[k]) * e0 / (e0 - e1))
    os_ = max(0.0, float(np.max(np.sign(yf) * (dy - yf)))) / abs(yf)
    us_ = max(0.0, float(np.max(-np.sign(yf) * dy))) / abs(yf)
    return {"settling_time": ts, "overshoot": os_, "undershoot": us_,
            "steady_state_error": abs(a - yf) / abs(a)}


def meets(fig, p, peak_u, slack=0.0):
    ok = (fig["settling_time"] <= p.ts * (1 + slack) and fig["overshoot"] <= p.overshoot + slack
          and fig["steady_state_error"] <= 0.1 * p.band)
    return ok and (p.max_control is None or peak_u <= p.max_control * (1 + slack))


# ---------------------------------------------------------------- the claim
_CACHE = {}


def claim(name):
    if name not in _CACHE:
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        r = subprocess.run([sys.executable, "-m", "setpoint", "design",
                            str(PLANTS / f"{name}.toml"), "--json"],
                           capture_output=True, text=True, env=env, timeout=300)
        assert r.returncode in (0, 1), r.stderr
        _CACHE[name] = json.loads(r.stdout)
    return _CACHE[name]


def controller(doc):
    K = doc["controller"]
    assert K["inputs"] == ["r", "y"] and len(K["outputs"]) == 1
    A, B, C, D = (np.asarray(K[k], float).reshape(s) for k, s in
                  zip("ABCD", [(len(K["A"]), len(K["A"])), (len(K["A"]), 2), (1, len(K["A"])), (1, 2)]))
    return A, B, C, D


def closed_loop(p, doc):
    """[r; w] → [δy; δu] with δu = Cc xc + Dc [r; δy] around the hand-derived linearization."""
    Ap, Bp, Cp, Dp = p.jac()
    Ac, Bc, Cc, Dc = controller(doc)
    assert np.all(Dp == 0)
    n, nc = Ap.shape[0], Ac.shape[0]
    dky = Dc[:, 1:2]
    Acl = np.block([[Ap + Bp @ dky @ Cp, Bp @ Cc], [Bc[:, 1:2] @ Cp, Ac]])
    Bcl = np.vstack([Bp @ Dc[:, 0:1], Bc[:, 0:1]])
    Ccl = np.vstack([np.hstack([Cp, np.zeros((1, nc))]), np.hstack([dky @ Cp, Cc])])
    Dcl = np.vstack([[[0.0]], Dc[:, 0:1]])
    return control.ss(Acl, Bcl, Ccl, Dcl)


def linear_step(p, doc):
    cl = closed_loop(p, doc)
    a = p.reference
    T = 10 * p.ts
    t = np.linspace(0, T, 40001)
    r = control.forced_response(cl, t, a * np.ones_like(t))
    yf = float(np.ravel(control.dcgain(cl))[0]) * a
    fig = figures(t, r.outputs[0], a, p.band, yf)
    return fig, float(np.max(np.abs(r.outputs[1]))), cl


def nonlinear_step(p, doc, a, T=None, disturbance=0.0):
    """The nonlinear loop, reference step a (or disturbance step, reference 0)."""
    Ac, Bc, Cc, Dc = controller(doc)
    n, nc = p.xbar.size, Ac.shape[0]
    ybar = p.h(p.xbar)
    ref = 0.0 if disturbance else a
    w = p.wbar + disturbance

    def du(z):
        v = np.array([ref, p.h(z[:n]) - ybar])
        return float((Cc @ z[n:] + Dc @ v)[0])

    def rhs(t, z):
        v = np.array([ref, p.h(z[:n]) - ybar])
        return np.concatenate([p.f(z[:n], p.ubar + du(z), w), Ac @ z[n:] + Bc @ v])

    T = T or 10 * p.ts
    t = np.linspace(0, T, 20001)
    sol = solve_ivp(rhs, (0, T), np.concatenate([p.xbar, np.zeros(nc)]), method="LSODA",
                    t_eval=t, rtol=1e-9, atol=1e-11)
    assert sol.success, sol.message
    dy = np.array([p.h(z) for z in sol.y[:n].T]) - ybar
    peak_u = max(abs(du(z)) for z in sol.y.T)
    return sol.t, dy, peak_u


NAMES = list(PLANT_FUNCS)


# ------------------------------------------------------------------- the checks
@pytest.mark.parametrize("name", NAMES)
def test_the_controller_is_what_the_json_says(name):
    p, doc = PLANT_FUNCS[name](), claim(name)
    Ac, Bc, Cc, Dc = controller(doc)
    Kr = control.ss(Ac, Bc[:, :1], Cc, Dc[:, :1])
    Ky = control.ss(Ac, Bc[:, 1:], Cc, Dc[:, 1:])
    w = np.logspace(-3, 3, 61)
    resp = lambda sys_: np.array([complex(sys_(1j * x)) for x in w])
    # closed-loop poles: the hand-built loop's eigenvalues against the claimed ones
    mine = np.sort_complex(np.linalg.eigvals(closed_loop(p, doc).A))
    claimed = np.sort_complex(np.array([complex(*z) for z in doc["closed_loop_poles"]]))
    assert mine.size == claimed.size
    for z in claimed:
        assert np.min(np.abs(mine - z)) <= 1e-6 * max(1.0, abs(z)), (z, mine)
    assert all(z.real < 0 for z in mine)
    if doc["structure"] == "unity":
        tf = doc["transfer_function"]
        C = control.tf(tf["num"], tf["den"])
        assert np.allclose(resp(Kr), resp(C), rtol=1e-7) and np.allclose(resp(Ky), -resp(C), rtol=1e-7)
        for key, roots in (("zeros", np.roots(tf["num"])), ("poles", np.roots(tf["den"]))):
            ours = np.sort_complex(roots)
            theirs = np.sort_complex(np.array([complex(*z) for z in tf[key]]))
            assert ours.size == theirs.size and np.allclose(ours, theirs, rtol=1e-6, atol=1e-9)
        # the state-space realization has exactly these poles (minimal realization)
        assert np.allclose(np.sort_complex(np.linalg.eigvals(Ac)), np.sort_complex(np.roots(tf["den"])),
                           rtol=1e-6, atol=1e-9)
    elif doc["structure"] == "inner-outer":
        # δu = v − Ci δy, v = C (r − δy): K_r = C, K_y = −(C + Ci)
        tf, ti = doc["transfer_function"], doc["inner_transfer_function"]
        C, Ci = control.tf(tf["num"], tf["den"]), control.tf(ti["num"], ti["den"])
        assert np.allclose(resp(Kr), resp(C), rtol=1e-7)
        assert np.allclose(resp(Ky), -(resp(C) + resp(Ci)), rtol=1e-7)
        # the inner loop alone stabilizes the plant, as an inner loop should
        Ap, Bp, Cp, _ = p.jac()
        Gi = control.ss(Ap, Bp, Cp, 0)
        inner = control.feedback(Gi, Ci)
        assert np.all(np.real(control.poles(inner)) < 0)


@pytest.mark.parametrize("name", NAMES)
def test_linear_figures_and_margins(name):
    p, doc = PLANT_FUNCS[name](), claim(name)
    fig, peak_u, cl = linear_step(p, doc)
    lin = doc["linear"]
    assert lin["amplitude"] == pytest.approx(p.reference)
    assert lin["settling_time"] == pytest.approx(fig["settling_time"], rel=0.01), (lin, fig)
    assert abs(lin["overshoot"] - fig["overshoot"]) <= 0.005, (lin, fig)
    assert abs(lin["undershoot"] - fig["undershoot"]) <= 0.005, (lin, fig)
    assert abs(lin["steady_state_error"] - fig["steady_state_error"]) <= 1e-6
    assert lin["peak_control"] == pytest.approx(peak_u, rel=0.01)
    assert lin["meets"] == meets(fig, p, peak_u)
    # margins on the loop broken at the plant input, L = −K_y G
    Ap, Bp, Cp, Dp = p.jac()
    Ac, Bc, Cc, Dc = controller(doc)
    L = -control.ss(Ac, Bc[:, 1:], Cc, Dc[:, 1:]) * control.ss(Ap, Bp, Cp, Dp)
    gm, pm, wcg, wcp = control.margin(L)
    m = doc["margins"]
    assert m["phase_margin_deg"] == pytest.approx(pm, abs=0.5), (m, pm)
    assert m["crossover_rad_s"] == pytest.approx(wcp, rel=0.01), (m, wcp)
    if m["gain_margin"] is None:
        assert not math.isfinite(gm)
    else:
        assert m["gain_margin"] == pytest.approx(gm, rel=0.01), (m, gm)


@pytest.mark.parametrize("name", NAMES)
def test_nonlinear_figures_and_largest_step(name):
    p, doc = PLANT_FUNCS[name](), claim(name)
    nl = doc["nonlinear"]
    t, dy, pu = nonlinear_step(p, doc, p.reference)
    fig = figures(t, dy, p.reference, p.band)
    assert nl["settling_time"] == pytest.approx(fig["settling_time"], rel=0.01), (nl, fig)
    assert abs(nl["overshoot"] - fig["overshoot"]) <= 0.005, (nl, fig)
    assert abs(nl["undershoot"] - fig["undershoot"]) <= 0.005, (nl, fig)
    assert abs(nl["steady_state_error"] - fig["steady_state_error"]) <= 1e-4, (nl, fig)
    assert nl["meets"] == meets(fig, p, pu) and doc["meets"] == (doc["linear"]["meets"] and nl["meets"]
                                                                  and doc.get("disturbance", {}).get("meets", True))
    amax, afail = nl["max_amplitude_meeting"], nl["min_amplitude_failing"]
    assert nl["max_amplitude_bound"] == pytest.approx(p.bound)
    # the claimed largest step meets (a hair of slack: it sits on the boundary) ...
    t, dy, pu = nonlinear_step(p, doc, amax)
    assert meets(figures(t, dy, amax, p.band), p, pu, slack=2e-3), figures(t, dy, amax, p.band)
    t, dy, pu = nonlinear_step(p, doc, 0.97 * amax)
    assert meets(figures(t, dy, 0.97 * amax, p.band), p, pu)
    if afail is None:
        # ... up to the search bound, and the claim says so
        assert amax == pytest.approx(p.bound) and "search bound" in nl["beyond"]
    else:
        # ... and 20 % more fails, for the reason the claim gives
        assert afail <= 1.02 * amax
        t, dy, pu = nonlinear_step(p, doc, 1.2 * amax)
        f = figures(t, dy, 1.2 * amax, p.band)
        assert not meets(f, p, pu), f
        reason = nl["beyond"]
        if "settling time" in reason:
            assert f["settling_time"] > p.ts
        if "overshoot" in reason:
            assert f["overshoot"] > p.overshoot
        if "max_control" in reason:
            assert pu > p.max_control
        # the figures it quotes exceed the bounds as printed (it once read "settling time 3 > 3")
        pairs = re.findall(r"(\d[\d.e+-]*) (?:% )?> (?:max_control )?(\d[\d.e+-]*)", reason)
        assert pairs and all(float(x) > float(b) for x, b in pairs), reason


def test_drum_level_disturbance_recovery():
    # the steam-draw step the JSON reports (10 % of the nominal 1 m^3/s), reference held:
    # recovery time to within band × peak of the final value, residual / peak
    p, doc = drum(), claim("drum_level")
    d = doc["disturbance"]
    t, dy, _ = nonlinear_step(p, doc, 0.0, disturbance=d["amplitude"])
    peak = float(np.max(np.abs(dy)))
    out = np.flatnonzero(np.abs(dy - dy[-1]) > p.band * peak)
    rec = float(t[out[-1] + 1])
    assert d["peak"] == pytest.approx(peak, rel=0.01)
    assert d["settling_time"] == pytest.approx(rec, rel=0.01), (d, rec)
    assert d["meets"] == (rec <= p.ts and abs(dy[-1]) <= p.band * peak)
