"""Independent check of `setpoint design MODEL --json` on six more plants
(tests/plants/, listed in PLANT_FUNCS below): a slow reactor in minutes with a hand PI in its
[controller], a lightly damped galvanometer (zeta 0.05), an unstable exothermic
CSTR with two measured outputs, a hydro turbine (right-half-plane zero), a
quadrotor whose input enters as w*|w| (type 2), and a third-order antenna servo
with an integrator, a free coordinate and a wind-torque disturbance.

The CLI's JSON is the claim; everything it is compared with is computed here
WITHOUT setpoint's code: the equations are written out by hand below (with
their own equilibrium and Jacobians, derived on paper), the linear loop is closed
with python-control, the nonlinear one is integrated with scipy's solve_ivp in
deviation variables (u = ū + δu, δy = y − ȳ), and the step figures follow the
definitions of docs/reference/json-output.md ("Step-response figures"),
coded again: the harness is tests/reference_loop.py, the plants are here.
"""

import json
import math
import re
from dataclasses import replace

import numpy as np
import pytest

control = pytest.importorskip("control")
from scipy.signal import ss2tf  # noqa: E402

from .conftest import run_cli  # noqa: E402
from .reference_loop import (  # noqa: E402
    PLANTS, Plant, claim, closed_loop, controller, figures, linear_step, loop_gain, meets,
    nonlinear_step, recovery)

pytestmark = pytest.mark.slow      # a design per plant (10-30 s each)


# ----------------------------------------------------------------- the plants, by hand
def reactor():
    # V c' = F (cin - c) - k V c^2, tau_a cm' = c - cm.  At c = 1: F = k V c^2/(cin - c)
    # = 0.05*10/2 = 0.25; ∂ċ/∂c = -(F/V + 2 k c) = -0.125, ∂ċ/∂F = (cin - c)/V = 0.2.
    V, cin, k, ta = 10.0, 3.0, 0.05, 2.0
    cb = 1.0
    Fb = k * V * cb ** 2 / (cin - cb)
    f = lambda x, u, w: np.array([(u * (cin - x[0]) - k * V * x[0] ** 2) / V, (x[0] - x[1]) / ta])
    return Plant(("c", "cm"), f, {"y": lambda x: x[1]}, "y",
                 np.array([[-(Fb / V + 2 * k * cb), 0], [1 / ta, -1 / ta]]),
                 np.array([[(cin - cb) / V], [0]]), {"y": [0.0, 1.0]},
                 np.array([cb, cb]), Fb, "F",
                 ts=40, overshoot=0.05, reference=0.1, bound=1.2)


def galvo():
    # J th'' = Kt u cos th - c th' - k th + k3 th^3.  At th = 0.2: u = (k th - k3 th^3)/(Kt cos th);
    # ∂/∂th = -Kt u sin th - k + 3 k3 th^2, ∂/∂u = Kt cos th.
    J, c, k, k3, Kt = 1.0, 1.0, 100.0, 100.0, 1.0
    tb = 0.2
    ub = (k * tb - k3 * tb ** 3) / (Kt * math.cos(tb))
    f = lambda x, u, w: np.array([x[1], (Kt * u * math.cos(x[0]) - c * x[1] - k * x[0]
                                         + k3 * x[0] ** 3) / J])
    return Plant(("th", "th'"), f, {"y": lambda x: x[0]}, "y",
                 np.array([[0, 1], [(-Kt * ub * math.sin(tb) - k + 3 * k3 * tb ** 2) / J, -c / J]]),
                 np.array([[0], [Kt * math.cos(tb) / J]]), {"y": [1.0, 0.0]},
                 np.array([tb, 0.0]), ub, "u",
                 ts=1, overshoot=0.05, reference=0.05, bound=0.3)


def cstr():
    # x1' = -x1 + Da (1 - x1) e^x2, x2' = -x2 + B Da (1 - x1) e^x2 - beta (x2 - u).
    # At x2 = 2.75: E = Da e^x2, x1 = E/(1 + E), r = Da (1 - x1) e^x2 (= x1),
    # u = x2 - (B r - x2)/beta; A = [[-1 - E, r], [-B E, -1 + B r - beta]], B = [0, beta].
    Da, Bc, beta = 0.072, 8.0, 0.3
    x2 = 2.75
    E = Da * math.exp(x2)
    x1 = E / (1 + E)
    r = Da * (1 - x1) * math.exp(x2)
    ub = x2 - (Bc * r - x2) / beta

    def f(x, u, w):
        rr = Da * (1 - x[0]) * math.exp(x[1])
        return np.array([-x[0] + rr, -x[1] + Bc * rr - beta * (x[1] - u)])
    return Plant(("x1", "x2"), f, {"y": lambda x: x[0], "T": lambda x: x[1]}, "y",
                 np.array([[-1 - E, r], [-Bc * E, -1 + Bc * r - beta]]),
                 np.array([[0], [beta]]), {"y": [1.0, 0.0], "T": [0.0, 1.0]},
                 np.array([x1, x2]), ub, "u",
                 ts=4, overshoot=0.1, reference=0.02, bound=0.3)


def hydro():
    # Tw q' = 1 - (q/G)^2, Tg G' = u - G, P = q^3/G^2.  At G = 0.8: q = G, u = G, P = 0.8;
    # ∂q'/∂q = -2/(G Tw), ∂q'/∂G = 2/(G Tw); ∂P/∂q = 3, ∂P/∂G = -2.
    Tw, Tg = 2.0, 0.2
    G0 = 0.8
    f = lambda x, u, w: np.array([(1 - (x[0] / x[1]) ** 2) / Tw, (u - x[1]) / Tg])
    return Plant(("q", "G"), f, {"P": lambda x: x[0] ** 3 / x[1] ** 2}, "P",
                 np.array([[-2 / (G0 * Tw), 2 / (G0 * Tw)], [0, -1 / Tg]]),
                 np.array([[0], [1 / Tg]]), {"P": [3.0, -2.0]},
                 np.array([G0, G0]), G0, "u",
                 ts=20, overshoot=0.05, reference=0.05, bound=0.3)


def quad():
    # m z'' = kT w|w| - m g - cd z'|z'|, tau_b zm' = z - zm.  Hover: w = sqrt(m g/kT) = 200;
    # ∂/∂z' = -2 cd |z'|/m = 0 there, ∂/∂w = 2 kT |w|/m = 0.0981.
    m, g, kT, cd, tau = 1.0, 9.81, 2.4525e-4, 0.5, 0.1
    wb = math.sqrt(m * g / kT)
    f = lambda x, u, w: np.array([x[2], (x[0] - x[1]) / tau,
                                  (kT * u * abs(u) - m * g - cd * x[2] * abs(x[2])) / m])
    return Plant(("z", "zm", "z'"), f, {"y": lambda x: x[1]}, "y",
                 np.array([[0, 0, 1], [1 / tau, -1 / tau, 0], [0, 0, 0]]),
                 np.array([[0], [0], [2 * kT * wb / m]]), {"y": [0.0, 1.0, 0.0]},
                 np.zeros(3), wb, "w",
                 ts=4, overshoot=0.1, reference=0.5, bound=5)


def antenna():
    # J th'' = Kt i - b th' - d th'|th'| - T_w, L i' = V - R i - Ke th'.  At rest:
    # i = T_w/Kt = 0.04, V = R i = 0.08 (th free, 0); ∂/∂th' of the drag is 0 at rest.
    J, b, d, Kt, Ke, R, L, Tw = 0.05, 0.01, 0.005, 0.5, 0.5, 2.0, 0.02, 0.02
    ib = Tw / Kt
    f = lambda x, u, w: np.array([x[2], (u - R * x[1] - Ke * x[2]) / L,
                                  (Kt * x[1] - b * x[2] - d * x[2] * abs(x[2]) - w) / J])
    return Plant(("th", "i", "th'"), f, {"y": lambda x: x[0]}, "y",
                 np.array([[0, 0, 1], [0, -R / L, -Ke / L], [0, Kt / J, -b / J]]),
                 np.array([[0], [1 / L], [0]]), {"y": [1.0, 0.0, 0.0]},
                 np.array([0.0, ib, 0.0]), R * ib, "V", wbar=Tw,
                 E=np.array([[0], [0], [-1 / J]]),
                 ts=2, overshoot=0.05, reference=0.2, max_control=24, bound=3,
                 extra={"T_w": Tw})


PLANT_FUNCS = {"reactor_minutes": reactor, "galvo_flexure": galvo, "exothermic_cstr": cstr,
               "hydro_turbine": hydro, "quad_altitude": quad, "antenna_azimuth": antenna}
# (name, extra CLI flags): the reactor's [controller] is checked, and a design is asked too
CASES = [("reactor_minutes", ()), ("reactor_minutes", ("--design",)), ("galvo_flexure", ()),
         ("exothermic_cstr", ()), ("hydro_turbine", ()), ("quad_altitude", ()),
         ("antenna_azimuth", ())]


def _grouped(cases):
    """The xdist group keeps a plant's tests on one worker (scripts/test.sh: --dist
    loadgroup), where reference_loop.designed() has its design already."""
    return [pytest.param(n, f, marks=pytest.mark.xdist_group(n), id=n + "".join(f)) for n, f in cases]


# ------------------------------------------------------------------- the checks
def _num(x):
    return isinstance(x, float) or (isinstance(x, int) and not isinstance(x, bool))


@pytest.mark.parametrize("name,flags", _grouped(CASES))
def test_json_conforms_to_the_spec(name, flags):
    p, doc = PLANT_FUNCS[name](), claim(name, flags)
    assert doc["schema"] == "setpoint.design/1"
    assert doc["structure"] in ("unity", "inner-outer", "state-feedback")
    K = doc["controller"]
    assert K["outputs"] == [p.input] and K["inputs"][0] == "r"
    assert set(K["inputs"][1:]) <= set(p.outputs) and p.controlled in K["inputs"][1:]
    n = len(K["A"])
    assert all(len(row) == n for row in K["A"]) and len(K["B"]) == n and len(K["C"]) == 1
    assert all(len(row) == len(K["inputs"]) for row in K["B"] + K["D"])
    assert all(_num(x) for m in "ABCD" for row in K[m] for x in row)
    if doc["structure"] == "unity":
        assert _num(doc["transfer_function"]["num"][0]) and doc["transfer_function"]["den"]
    for k in ("gain_margin_db", "phase_margin_deg", "crossover_rad_s"):
        assert k in doc["margins"] and (doc["margins"][k] is None or _num(doc["margins"][k]))
    for part in ("linear", "nonlinear"):
        for k in ("settling_time", "overshoot", "steady_state_error"):
            assert _num(doc[part][k]), (part, k, doc[part][k])
        assert isinstance(doc[part]["meets"], bool)
    assert doc["nonlinear"]["amplitude"] == pytest.approx(p.reference)
    if doc["nonlinear"]["meets"]:
        assert _num(doc["nonlinear"]["max_amplitude_meeting"])
    # poles are [re, im] pairs sorted by (real part, imaginary part)
    poles = [tuple(z) for z in doc["closed_loop_poles"]]
    assert all(len(z) == 2 for z in poles)
    assert poles == sorted(poles, key=lambda z: (round(z[0], 9), z[1]))


_ANALYSIS = {}


def analysis(name):
    if name not in _ANALYSIS:
        r = run_cli("analyze", PLANTS / f"{name}.toml", "--json")
        assert r.returncode == 0, r.stderr
        _ANALYSIS[name] = json.loads(r.stdout)
    return _ANALYSIS[name]


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xdist_group(n)) for n in PLANT_FUNCS])
def test_equilibrium_and_linearization(name):
    p, doc = PLANT_FUNCS[name](), analysis(name)
    assert sorted(doc["states"]) == sorted(p.states)
    eq = doc["equilibrium"]
    for s, v in zip(p.states, p.xbar):
        assert eq.get(s, 0.0) == pytest.approx(v, rel=1e-8, abs=1e-10), s
    assert eq[p.input] == pytest.approx(p.ubar, rel=1e-8, abs=1e-10)
    for k, v in p.extra.items():
        assert eq[k] == pytest.approx(v, rel=1e-8)
    perm = [p.states.index(s) for s in doc["states"]]        # their order → ours
    A, B, C = (np.asarray(doc[k], float) for k in "ABC")
    assert np.allclose(A, p.A[np.ix_(perm, perm)], rtol=1e-8, atol=1e-10), (A, p.A)
    assert np.allclose(B, p.B[perm], rtol=1e-8, atol=1e-10)
    rows = np.array([p.C[o] for o in doc["outputs"]])
    assert np.allclose(C, rows[:, perm], rtol=1e-8, atol=1e-10)
    assert np.allclose(np.asarray(doc["D"], float), 0.0)
    # the controlled transfer function's poles/zeros against scipy's ss2tf of our A, B, C
    tf = next(t for t in doc["transfer_functions"] if t["output"] == p.controlled)
    # (every hand realization here is minimal: controllable and observable, so nothing cancels)
    cy = np.array([p.C[p.controlled]])
    n = p.A.shape[0]
    assert np.linalg.matrix_rank(control.ctrb(p.A, p.B)) == n
    assert np.linalg.matrix_rank(control.obsv(p.A, cy)) == n
    num, den = ss2tf(p.A, p.B, cy, np.zeros((1, 1)))
    num = np.trim_zeros(np.where(np.abs(num[0]) < 1e-12 * np.max(np.abs(num[0])), 0.0, num[0]), "f")
    mine = np.sort_complex(np.roots(den))
    theirs = np.sort_complex(np.array([complex(*z) for z in tf["poles"]]))
    assert np.allclose(mine, theirs, rtol=1e-6, atol=1e-8), (mine, theirs)
    mz = np.sort_complex(np.roots(num))
    tz = np.sort_complex(np.array([complex(*z) for z in tf["zeros"]], dtype=complex))
    assert mz.size == tz.size and np.allclose(mz, tz, rtol=1e-6, atol=1e-8), (mz, tz)
    # bode_gain = lim s→0 s^type G(s): the trailing non-zero coefficients' ratio
    k = tf["type"]
    assert np.sum(np.abs(np.roots(den)) < 1e-9) == k
    assert tf["bode_gain"] == pytest.approx(num[-1] / den[-1 - k], rel=1e-6)


def test_the_reactor_controller_is_the_hand_pi():
    # [controller] transfer_function = 0.5 (1 + 8 s)/(8 s) = 0.5 + 0.0625/s, s per minute
    doc = claim("reactor_minutes")
    assert doc["designed"] is False
    Ac, Bc, Cc, Dc, _ = controller(doc)
    C = control.tf([0.5 * 8, 0.5], [8, 0])
    Kr = control.ss(Ac, Bc[:, :1], Cc, Dc[:, :1])
    for w in (1e-3, 0.01, 0.1, 1.0, 10.0):
        assert complex(Kr(1j * w)) == pytest.approx(complex(C(1j * w)), rel=1e-9)


@pytest.mark.parametrize("name,flags", _grouped(CASES))
def test_the_controller_is_what_the_json_says(name, flags):
    p, doc = PLANT_FUNCS[name](), claim(name, flags)
    Ac, Bc, Cc, Dc, meas = controller(doc)
    Kr = control.ss(Ac, Bc[:, :1], Cc, Dc[:, :1])
    w = np.logspace(-3, 3, 61)
    resp = lambda sys_: np.array([complex(sys_(1j * x)) for x in w])
    mine = np.sort_complex(np.linalg.eigvals(closed_loop(p, doc).A))
    claimed = np.sort_complex(np.array([complex(*z) for z in doc["closed_loop_poles"]]))
    assert mine.size == claimed.size
    for z in claimed:
        assert np.min(np.abs(mine - z)) <= 1e-6 * max(1.0, abs(z)), (z, mine)
    assert all(z.real < 0 for z in mine) == doc["internally_stable"]
    if doc["structure"] == "unity":
        assert meas == [p.controlled]
        Ky = control.ss(Ac, Bc[:, 1:], Cc, Dc[:, 1:])
        tf = doc["transfer_function"]
        C = control.tf(tf["num"], tf["den"])
        assert np.allclose(resp(Kr), resp(C), rtol=1e-7) and np.allclose(resp(Ky), -resp(C), rtol=1e-7)
        assert np.allclose(np.sort_complex(np.linalg.eigvals(Ac)), np.sort_complex(np.roots(tf["den"])),
                           rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("name,flags", _grouped(CASES))
def test_linear_figures_and_margins(name, flags):
    p, doc = PLANT_FUNCS[name](), claim(name, flags)
    fig, peak_u, cl = linear_step(p, doc)
    lin = doc["linear"]
    assert lin["amplitude"] == pytest.approx(p.reference)
    assert lin["settling_time"] == pytest.approx(fig["settling_time"], rel=0.01), (lin, fig)
    assert abs(lin["overshoot"] - fig["overshoot"]) <= 0.005, (lin, fig)
    assert abs(lin["undershoot"] - fig["undershoot"]) <= 0.005, (lin, fig)
    assert abs(lin["steady_state_error"] - fig["steady_state_error"]) <= 1e-6
    assert lin["peak_control"] == pytest.approx(peak_u, rel=0.01)
    assert lin["meets"] == meets(fig, p, peak_u)
    # margins on the loop broken at the plant input, L = −K_y G (G to every measured output)
    gm, pm, wcg, wcp = control.margin(loop_gain(p, doc))
    m = doc["margins"]
    assert m["phase_margin_deg"] == pytest.approx(pm, abs=0.5), (m, pm)
    assert m["crossover_rad_s"] == pytest.approx(wcp, rel=0.01), (m, wcp)
    if m["gain_margin"] is None:
        # no phase crossover (a PI on a lag plant tends to −180° only as ω → ∞): python-control
        # returns inf, or a huge number from the asymptote
        assert not math.isfinite(gm) or gm > 1e6, gm
    else:
        assert m["gain_margin"] == pytest.approx(gm, rel=0.01), (m, gm)


_NL = {}


def _nonlinear_figures(p, doc):
    key = id(doc)       # the claims are cached: one simulation per claim
    if key not in _NL:
        t, dy, pu = nonlinear_step(p, doc, p.reference)
        _NL[key] = (figures(t, dy, p.reference, p.band), pu)
    return _NL[key]


@pytest.mark.parametrize("name,flags", _grouped(CASES))
def test_nonlinear_figures(name, flags):
    p, doc = PLANT_FUNCS[name](), claim(name, flags)
    nl = doc["nonlinear"]
    fig, pu = _nonlinear_figures(p, doc)
    assert nl["settling_time"] == pytest.approx(fig["settling_time"], rel=0.01), (nl, fig)
    assert abs(nl["overshoot"] - fig["overshoot"]) <= 0.005, (nl, fig)
    assert abs(nl["undershoot"] - fig["undershoot"]) <= 0.005, (nl, fig)
    assert abs(nl["steady_state_error"] - fig["steady_state_error"]) <= 1e-4, (nl, fig)
    assert nl["peak_control"] == pytest.approx(pu, rel=0.01)
    assert nl["meets"] == meets(fig, p, pu)
    assert doc["meets"] == (doc["linear"]["meets"] and nl["meets"]
                            and doc.get("disturbance", {}).get("meets", True))


# a designed controller should meet the (feasible) requirements on the nonlinear plant
DESIGNED = [c for c in CASES if c != ("reactor_minutes", ())]


@pytest.mark.parametrize("name,flags", _grouped(DESIGNED))
def test_the_design_meets_the_feasible_requirements(name, flags):
    p, doc = PLANT_FUNCS[name](), claim(name, flags)
    assert doc["designed"] is True and doc["specifications"]["feasible"] is True
    fig, pu = _nonlinear_figures(p, doc)
    assert meets(fig, p, pu), (fig, doc["verdict"])
    lfig, lpu, _ = linear_step(p, doc)
    assert meets(lfig, p, lpu), lfig


@pytest.mark.parametrize("name,flags", _grouped(DESIGNED))
def test_largest_step(name, flags):
    p, doc = PLANT_FUNCS[name](), claim(name, flags)
    nl = doc["nonlinear"]
    if not nl["meets"]:
        pytest.skip("no largest step is searched when the nominal step fails "
                    "(covered by test_the_design_meets_the_feasible_requirements)")
    amax, afail = nl["max_amplitude_meeting"], nl["min_amplitude_failing"]
    assert nl["max_amplitude_bound"] == pytest.approx(p.bound)
    # the claimed largest step meets (a hair of slack: it sits on the boundary) ...
    t, dy, pu = nonlinear_step(p, doc, amax)
    assert meets(figures(t, dy, amax, p.band), p, pu, slack=2e-3), figures(t, dy, amax, p.band)
    if afail is None:
        # ... up to the search bound, and the claim says so
        assert amax == pytest.approx(p.bound) and "search bound" in nl["beyond"]
    else:
        # ... and 20 % more fails, for the reason the claim gives
        assert amax < afail <= 1.02 * amax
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
        pairs = re.findall(r"(\d[\d.e+-]*) (?:% )?> (?:max_control )?(\d[\d.e+-]*)", reason)
        assert pairs and all(float(x) > float(b) for x, b in pairs), reason


def test_antenna_wind_gust_recovery():
    # the wind-torque step the JSON reports (10 % of the nominal 0.02 N m), reference held:
    # recovery time to within band × peak of the final value, residual / peak.  A constant
    # torque reaches the angle through an integrator: the controller needs one of its own.
    p, doc = antenna(), claim("antenna_azimuth")
    d = doc["disturbance"]
    assert d["amplitude"] == pytest.approx(0.1 * p.wbar)
    t, dy, _ = nonlinear_step(p, doc, 0.0, disturbance=d["amplitude"])
    rec, peak = recovery(t, dy, p.band)
    assert d["peak"] == pytest.approx(peak, rel=0.01)
    assert d["settling_time"] == pytest.approx(rec, rel=0.02, abs=p.ts / 500), (d, rec)
    assert abs(dy[-1]) <= 1e-3 * peak                       # the torque's effect dies out
    assert d["meets"] == (rec <= p.ts and abs(dy[-1]) <= p.band * peak)
    # linear: the disturbance-to-angle gain at DC is zero (an integrator in K)
    cl = closed_loop(p, doc)
    assert abs(float(np.asarray(control.dcgain(cl))[0, 1])) <= 1e-6


def test_an_infeasible_settling_time_is_explained(tmp_path):
    # The turbine asked to settle in 3 s: ln(1/0.02)/3 = 1.304 rad/s of crossover, but the
    # water-hammer zero at 1/(G0 Tw) = 0.625 rad/s (derived in hydro()) caps it near z/2 =
    # 0.3125 rad/s, i.e. a settling time of about ln(50)/0.3125 = 12.5 s.  The design must
    # say so (the reason and what to change), and its verdict must be right on our loop.
    src = (PLANTS / "hydro_turbine.toml").read_text()
    assert "settling_time = 20\n" in src
    f = tmp_path / "hydro_fast.toml"
    f.write_text(src.replace("settling_time = 20\n", "settling_time = 3\n"))
    r = run_cli("design", f, "--json")
    assert r.returncode == 1, r.stderr
    doc = json.loads(r.stdout)
    assert doc["meets"] is False and doc["specifications"]["feasible"] is False
    text = " ".join(doc["explanation"])
    assert "right-half-plane zero at 0.625" in text and "0.3125" in text, text
    assert re.search(r"settling_time to about 12\.5 s", text), text     # the next step
    assert doc["specifications"]["crossover_max_rad_s"] == pytest.approx(0.3125, rel=1e-6)
    assert doc["specifications"]["crossover_min_rad_s"] == pytest.approx(math.log(50) / 3, rel=1e-6)
    p = replace(hydro(), ts=3.0)
    fig, pu, _ = linear_step(p, doc)
    assert not meets(fig, p, pu) and fig["settling_time"] > 3
    assert doc["linear"]["settling_time"] == pytest.approx(fig["settling_time"], rel=0.01)
