"""Independent check of `setpoint design MODEL --json` on five plants
(tests/plants/, listed in PLANT_FUNCS below).  The CLI's JSON is the claim; everything it is
compared with is computed here WITHOUT setpoint's code: the equations are
written out by hand below (with their own equilibrium and Jacobians), the
linear loop is closed with python-control, the nonlinear one is integrated
with scipy's solve_ivp in deviation variables (u = ū + δu, δy = y − ȳ), and
the step figures follow the definitions of docs/reference/json-output.md
("Step-response figures"), coded again: the harness is tests/reference_loop.py
(shared with tests/test_design_difficult_loops.py), the plants are here.
"""

import math
import re

import numpy as np
import pytest

control = pytest.importorskip("control")

from .reference_loop import (  # noqa: E402
    Plant, claim, closed_loop, controller, figures, linear_step, loop_gain, meets,
    nonlinear_step, recovery)

pytestmark = pytest.mark.slow      # a design per plant (10-30 s each)


# ----------------------------------------------------------------- the plants, by hand
def _y(x):
    return x[0]


def duffing():
    m, c, k, k3 = 1.0, 0.2, 4.0, 4.0
    xb = 0.5
    f = lambda x, u, w: np.array([x[1], (u - c * x[1] - k * x[0] - k3 * x[0] ** 3) / m])
    return Plant(("x", "x'"), f, {"y": _y}, "y",
                 np.array([[0, 1], [-(k + 3 * k3 * xb ** 2) / m, -c / m]]),
                 np.array([[0], [1 / m]]), {"y": [1.0, 0.0]},
                 np.array([xb, 0.0]), k * xb + k3 * xb ** 3, "u",
                 ts=3, overshoot=0.05, reference=0.1, bound=6)


def thermal():
    Cth, hA, Ta, Pm = 200.0, 1.0, 20.0, 100.0
    Tb = 60.0
    ub = Pm * math.atanh(hA * (Tb - Ta) / Pm)
    f = lambda x, u, w: np.array([(Pm * math.tanh(u / Pm) - hA * (x[0] - Ta)) / Cth])
    return Plant(("T",), f, {"y": _y}, "y",
                 np.array([[-hA / Cth]]), np.array([[(1 - math.tanh(ub / Pm) ** 2) / Cth]]),
                 {"y": [1.0]}, np.array([Tb]), ub, "u",
                 ts=100, overshoot=0.05, reference=5, bound=60)


def unstable():
    a, b = 1.0, 0.5
    f = lambda x, u, w: np.array([a * x[0] + b * x[0] ** 2 - u])
    return Plant(("x",), f, {"y": _y}, "y",
                 np.array([[a + 2 * b]]), np.array([[-1.0]]), {"y": [1.0]},
                 np.array([1.0]), a + b, "u",
                 ts=1.5, overshoot=0.1, reference=0.2, bound=4)


def pendulum():
    J, b, fc, wf, m, g, l, Kt, Ke, R, L = 0.01, 0.002, 0.01, 0.5, 0.2, 9.81, 0.2, 0.05, 0.05, 2, 0.01
    thb = 0.6
    ib = m * g * l * math.sin(thb) / Kt

    def f(x, u, w):
        th, om, i = x
        return np.array([om, (Kt * i - b * om - fc * math.tanh(om / wf) - m * g * l * math.sin(th)) / J,
                         (u - R * i - Ke * om) / L])
    return Plant(("th", "th'", "i"), f, {"y": _y}, "y",
                 np.array([[0, 1, 0],
                           [-m * g * l * math.cos(thb) / J, -(b + fc / wf) / J, Kt / J],
                           [0, -Ke / L, -R / L]]),
                 np.array([[0], [0], [1 / L]]), {"y": [1.0, 0.0, 0.0]},
                 np.array([thb, 0.0, ib]), R * ib, "V",
                 ts=1, overshoot=0.05, reference=0.1, max_control=10, bound=2.4)


def drum():
    A, tb, kv, qs, qb = 2.0, 2.0, 2.0, 1.0, 1.0
    f = lambda x, u, w: np.array([(u - w) / A, (-x[1] - kv * qs * math.tanh((u - qb) / qs)) / tb])
    return Plant(("lw", "v"), f, {"y": lambda x: x[0] + x[1]}, "y",
                 np.array([[0, 0], [0, -1 / tb]]), np.array([[1 / A], [-kv / tb]]),
                 {"y": [1.0, 1.0]}, np.array([1.0, 0.0]), qb, "q", wbar=1.0,
                 E=np.array([[-1 / A], [0.0]]),
                 ts=30, overshoot=0.1, reference=0.1, bound=3)


PLANT_FUNCS = {"duffing_spring": duffing, "thermal_tanh": thermal,
               "unstable_first_order": unstable, "pendulum_motor": pendulum, "drum_level": drum}


# the xdist group keeps a plant's tests on one worker (scripts/test.sh: --dist loadgroup),
# where reference_loop.designed() has its design already
NAMES = [pytest.param(n, marks=pytest.mark.xdist_group(n)) for n in PLANT_FUNCS]


# ------------------------------------------------------------------- the checks
@pytest.mark.parametrize("name", NAMES)
def test_the_controller_is_what_the_json_says(name):
    p, doc = PLANT_FUNCS[name](), claim(name)
    Ac, Bc, Cc, Dc, meas = controller(doc)
    assert meas == ["y"] and doc["controller"]["outputs"] == [p.input]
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
        Gi = control.ss(p.A, p.B, np.array([p.C["y"]]), 0)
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
    gm, pm, wcg, wcp = control.margin(loop_gain(p, doc))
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
    rec, peak = recovery(t, dy, p.band)
    assert d["peak"] == pytest.approx(peak, rel=0.01)
    assert d["settling_time"] == pytest.approx(rec, rel=0.01), (d, rec)
    assert d["meets"] == (rec <= p.ts and abs(dy[-1]) <= p.band * peak)
