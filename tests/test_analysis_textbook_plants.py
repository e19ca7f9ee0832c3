"""`setpoint analyze --json` against an independent reference, plant by plant.

The reference never calls setpoint's own linearization or transfer functions:
each plant's f(x, u, w) and h(x, u, w) are written here by hand from the physics
(the Euler–Lagrange equations of the Lagrangian plants derived on paper), the
equilibrium is found with scipy.optimize, A..F are central finite differences of
those functions, eigenvalues come from numpy, transfer functions from
python-control (ss2tf + minreal), the free evolution from scipy.linalg.expm.
The model files are in tests/plants/.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from setpoint.analysis import analyze
from setpoint.modelfile import load_model

from .conftest import run_cli

pytestmark = pytest.mark.slow      # every plant is analysed symbolically and through the CLI

PLANTS = Path(__file__).resolve().parent / "plants"
RTOL = 1e-6


@dataclass
class Plant:
    states: list[str]                     # expected order (coordinates, then derivatives)
    inputs: list[str]
    outputs: list[str]
    f: Callable[[dict], dict]             # name -> value  ->  state -> derivative
    h: Callable[[dict], dict]             # name -> value  ->  output -> value
    fixed: dict[str, float]
    solve: list[str] = field(default_factory=list)
    guess: dict[str, float] = field(default_factory=dict)
    disturbances: dict[str, float] = field(default_factory=dict)   # nominal values
    stability: str = ""
    equilibria: int | tuple[int, ...] = 1   # a tuple: any of these (timing-dependent)
    exact: list[complex] | None = None    # the spectrum on paper, multiplicities included
    slow: bool = False                    # symbolic timeouts (~10 s): JSON checks only
    free: list[str] = field(default_factory=list)


def _second_order(coord_acc: dict[str, Callable[[dict], float]], first: dict | None = None):
    """f for coordinates q with q'' = acc(v) (states q, q'), plus first-order states."""
    def f(v):
        out = {}
        for q, acc in coord_acc.items():
            out[q] = v[q + "'"]
            out[q + "'"] = acc(v)
        for x, rhs in (first or {}).items():
            out[x] = rhs(v)
        return out
    return f


# --- the plants, from the physics -------------------------------------------------

def _msd():
    m, c, k = 2.0, 3.0, 5.0                     # m = 2*m0 with m0 = 1
    return Plant(["x", "x'"], ["F"], ["y"],
                 _second_order({"x": lambda v: (v["F"] - c * v["x'"] - k * v["x"]) / m}),
                 lambda v: {"y": v["x"]}, {"F": 1.0}, ["x"],
                 stability="asymptotically stable")


def _dc_motor():
    # dc_motor_speed.toml (also a design plant): J w' = Kt i − b w − d w² − T_L,
    # L i' = V − R i − Kt w; at w = 100: i = (b w + d w²)/Kt = 2, V = R i + Kt w = 12
    J, b, d, Kt, R, L = 0.01, 0.001, 1e-5, 0.1, 1.0, 0.005
    f = lambda v: {"w": (Kt * v["i"] - b * v["w"] - d * v["w"] ** 2 - v["T_L"]) / J,
                   "i": (v["V"] - R * v["i"] - Kt * v["w"]) / L}
    return Plant(["w", "i"], ["V"], ["y"], f, lambda v: {"y": v["w"]},
                 {"w": 100.0}, ["V", "i"], {"V": 10.0, "i": 1.0}, {"T_L": 0.0},
                 stability="asymptotically stable")


def _double_integrator():
    return Plant(["x", "x'"], ["u"], ["y"], _second_order({"x": lambda v: v["u"]}),
                 lambda v: {"y": v["x"]}, {"u": 0.0}, stability="unstable",
                 exact=[0, 0], free=["x"])


def _oscillator():
    w0 = 2.0
    return Plant(["x", "x'"], ["u"], ["y", "v"],
                 _second_order({"x": lambda v: -w0 ** 2 * v["x"] + v["u"]}),
                 lambda v: {"y": v["x"], "v": v["x'"]}, {"u": 0.8}, ["x"],
                 stability="marginally stable")


def _pendulum(sign, m, l, g, c, theta, yfun, stability):
    # T = m l² θ'²/2, V = ∓m g l cos θ, R = c θ'²/2, Q = τ:  m l² θ'' = ∓m g l sin θ − c θ' + τ
    acc = lambda v: (-sign * m * g * l * math.sin(v["theta"]) - c * v["theta'"] + v["tau"]) / (m * l * l)
    return Plant(["theta", "theta'"], ["tau"], ["y"], _second_order({"theta": acc}),
                 lambda v: {"y": yfun(v)}, {"theta": theta}, ["tau"], stability=stability)


def _pendulum_hanging():
    l = 0.8
    return _pendulum(+1, 0.5, l, 9.81, 0.2, math.pi / 6, lambda v: l * math.sin(v["theta"]),
                     "asymptotically stable")


def _pendulum_upright():
    return _pendulum(-1, 1.2, 0.7, 9.81, 0.05, 0.1, lambda v: v["theta"], "unstable")


def _double_pendulum():
    m1, m2, l1, l2, g, c1, c2 = 1.0, 0.6, 1.0, 0.8, 9.81, 0.3, 0.2

    def f(v):
        a, b, ad, bd = v["a"], v["b"], v["a'"], v["b'"]
        # Euler–Lagrange by hand:
        # (m1+m2) l1² a'' + m2 l1 l2 cos(a−b) b'' = −m2 l1 l2 sin(a−b) b'² − (m1+m2) g l1 sin a − c1 a' + c2 (b'−a') + τ1 − τ2
        # m2 l1 l2 cos(a−b) a'' + m2 l2² b''      =  m2 l1 l2 sin(a−b) a'² − m2 g l2 sin b − c2 (b'−a') + τ2
        M = np.array([[(m1 + m2) * l1 ** 2, m2 * l1 * l2 * math.cos(a - b)],
                      [m2 * l1 * l2 * math.cos(a - b), m2 * l2 ** 2]])
        r = np.array([
            -m2 * l1 * l2 * math.sin(a - b) * bd ** 2 - (m1 + m2) * g * l1 * math.sin(a)
            - c1 * ad + c2 * (bd - ad) + v["tau1"] - v["tau2"],
            m2 * l1 * l2 * math.sin(a - b) * ad ** 2 - m2 * g * l2 * math.sin(b)
            - c2 * (bd - ad) + v["tau2"]])
        acc = np.linalg.solve(M, r)
        return {"a": ad, "b": bd, "a'": acc[0], "b'": acc[1]}
    return Plant(["a", "b", "a'", "b'"], ["tau1", "tau2"], ["y1", "y2"], f,
                 lambda v: {"y1": v["a"], "y2": l1 * math.sin(v["a"]) + l2 * math.sin(v["b"])},
                 {"a": 0.4, "b": -0.2}, ["tau1", "tau2"], stability="asymptotically stable")


def _tanks():
    A1, A2, k1, k2 = 1.5, 1.0, 0.4, 0.3
    def f(v):
        q12 = k1 * math.sqrt(v["h1"] - v["h2"])
        return {"h1": (v["q1"] + v["d"] - q12) / A1,
                "h2": (v["q2"] + q12 - k2 * math.sqrt(v["h2"])) / A2}
    return Plant(["h1", "h2"], ["q1", "q2"], ["y1", "y2"], f,
                 lambda v: {"y1": v["h1"], "y2": v["h2"] + v["d"]},
                 {"h1": 2.0, "h2": 1.0}, ["q1", "q2"], disturbances={"d": 0.05},
                 stability="asymptotically stable")


def _feedthrough():
    a, k = 2.0, 0.5
    return Plant(["x"], ["u"], ["y", "z"], lambda v: {"x": -a * v["x"] + v["u"]},
                 lambda v: {"y": v["x"] + k * v["u"] ** 2, "z": v["u"] * v["x"]},
                 {"u": 1.0}, ["x"], stability="asymptotically stable")


def _transcendental():
    return Plant(["x", "z"], ["u"], ["y"],
                 lambda v: {"x": -v["x"] - math.exp(v["x"]) / 10 - math.sin(v["x"]) / 5 + v["u"],
                            "z": v["x"] - 2 * v["z"]},
                 lambda v: {"y": v["z"]}, {"u": 1.0}, ["x", "z"], {"x": 0.5, "z": 0.2},
                 stability="asymptotically stable", slow=True)


def _duffing():
    c = 0.4
    return Plant(["x", "x'"], ["u"], ["y"],
                 _second_order({"x": lambda v: -c * v["x'"] + v["x"] - v["x"] ** 3 + v["u"]}),
                 lambda v: {"y": v["x"]}, {"u": 0.0}, ["x"], {"x": -0.8},
                 stability="asymptotically stable", equilibria=3)


def _hidden_mode():
    return Plant(["x1", "x2", "x3"], ["u"], ["y1", "y2"],
                 lambda v: {"x1": v["x2"], "x2": -2 * math.sin(v["x1"]) - 3 * v["x2"] + v["u"],
                            "x3": -4 * v["x3"] + v["x1"]},
                 lambda v: {"y1": v["x1"] + v["x2"], "y2": v["x3"]},
                 {"x1": 0.0}, ["u", "x2", "x3"], stability="asymptotically stable",
                 exact=[-4, -2, -1])


def _nmp():
    return Plant(["x1", "x2"], ["u"], ["y"],
                 lambda v: {"x1": -v["x1"] ** 2 + v["u"], "x2": -6 * v["x2"] + v["u"]},
                 lambda v: {"y": 2 * v["x1"] - 4 * v["x2"]},
                 {"u": 1.0}, ["x1", "x2"], {"x1": 1.0}, stability="asymptotically stable",
                 equilibria=2)


def _triple():
    def f(v):
        return {"x": v["x'"], "x'": v["x''"],
                "x''": v["u"] - 3 * v["x''"] - 3 * v["x'"] - math.sin(v["x"])}
    return Plant(["x", "x'", "x''"], ["u"], ["y"], f, lambda v: {"y": v["x"]},
                 {"x": 0.0}, ["u"], stability="asymptotically stable",
                 exact=[-1, -1, -1])


def _integrators():
    return Plant(["p", "q"], ["u"], ["y"], lambda v: {"p": v["u"], "q": v["w"]},
                 lambda v: {"y": v["p"] + v["q"]}, {"u": 0.0}, disturbances={"w": 0.0},
                 stability="marginally stable", exact=[0, 0], free=["p", "q"])


def _resonant_chain():
    return Plant(["x", "z", "x'", "z'"], ["u"], ["y"],
                 _second_order({"x": lambda v: -v["x"] + v["z"], "z": lambda v: -v["z"] + v["u"]}),
                 lambda v: {"y": v["x"]}, {"u": 0.0}, ["x", "z"], stability="unstable",
                 exact=[-1j, -1j, 1j, 1j])


def _critical():
    return Plant(["x", "x'"], ["F"], ["y", "v"],
                 _second_order({"x": lambda v: v["F"] - 2 * v["x'"] - v["x"]}),
                 lambda v: {"y": v["x"], "v": v["x'"]}, {"F": 0.0}, ["x"],
                 stability="asymptotically stable", exact=[-1, -1])


def _twin():
    return Plant(["x1", "x2", "x3"], ["u"], ["y", "y2"],
                 lambda v: {"x1": -v["x1"] + v["u"], "x2": -v["x2"] + v["u"], "x3": -3 * v["x3"]},
                 lambda v: {"y": v["x1"] + 2 * v["x2"], "y2": v["x3"]},
                 {"u": 0.5}, ["x1", "x2", "x3"], stability="asymptotically stable",
                 exact=[-3, -1, -1])


def _rate_output():
    # the disturbance w is fixed at 2 in [operating_point] (nominal 1)
    return Plant(["x", "x'"], ["u"], ["y", "p"],
                 _second_order({"x": lambda v: -v["w"] * v["x'"] + v["u"] - v["w"]}),
                 lambda v: {"y": v["x'"], "p": v["x"] * v["w"]},
                 {"w": 2.0, "x": 0.3}, ["u"], disturbances={"w": 1.0},
                 stability="marginally stable", exact=[-2, 0])


def _rov_like():
    M, c, g, k = 10.0, 2.0, 9.81, 3.0          # k = 3 overrides the file's 4
    return Plant(["z", "th", "z'"], ["F"], ["y", "a"],
                 _second_order({"z": lambda v: (v["F"] + v["F0"] - M * g - c * v["z'"]) / M},
                               {"th": lambda v: -k * math.sin(v["th"]) + v["F"] / M - v["F0"] / (M * g)}),
                 lambda v: {"y": v["z"], "a": v["th"]},
                 {"th": 0.2}, ["F", "F0"], {"F": 10.0, "F0": 80.0},
                 stability="marginally stable", free=["z"])


def _pure_gain():
    return Plant(["x"], ["u"], ["y", "e"], lambda v: {"x": -v["x"] + v["u"]},
                 lambda v: {"y": 3 * v["u"], "e": v["x"] - v["u"]}, {"u": 2.0}, ["x"],
                 stability="asymptotically stable")


# --- plants a user might bring (second batch) ---------------------------------------

def _ball_beam():
    # ball_beam.toml (also a design plant): a ball (point mass) on a beam tilted by a
    # under a torque tau.  Euler–Lagrange on paper, T = m (r'² + r² a'²)/2 + J a'²/2,
    # V = m g r sin a, R = c a'²/2, Q_a = tau:
    # r'' = r a'² − g sin a
    # (J + m r²) a'' = tau − c a' − 2 m r r' a' − m g r cos a
    m, g, J, c, r0 = 0.1, 9.81, 0.02, 0.05, 0.2
    f = _second_order({
        "r": lambda v: v["r"] * v["a'"] ** 2 - g * math.sin(v["a"]),
        "a": lambda v: (v["tau"] - c * v["a'"] - 2 * m * v["r"] * v["r'"] * v["a'"]
                        - m * g * v["r"] * math.cos(v["a"])) / (J + m * v["r"] ** 2)})
    # sin a = 0 at rest: a = 0 and a = π are both equilibria; setpoint reports a = 0 first
    return Plant(["r", "a", "r'", "a'"], ["tau"], ["y"], f, lambda v: {"y": v["r"]},
                 {"r": r0}, ["a", "tau"], {"a": 0.0, "tau": 0.3},
                 stability="unstable", equilibria=2)


def _pvtol():
    m, J, g, c = 1.2, 0.015, 9.81, 0.3

    def f(v):
        T, th = v["T"], v["theta"]
        return {"x": v["x'"], "theta": v["theta'"], "z": v["z'"],
                "x'": (-T * math.sin(th) + v["F_w"] - c * v["x'"]) / m,
                "theta'": v["M"] / J,
                "z'": (T * math.cos(th) - m * g - c * v["z'"]) / m}
    # Coordinates in order of first use (theta appears in the first equation, z in
    # the second).  Hover tilted into the wind: T sin θ = F_w, T cos θ = m g.  SymPy
    # needs ~3.5 s for the closed form (two solutions, T < 0 upside down); under its
    # 4 s limit or not depends on the machine, so 1 (numeric) or 2 are both right.
    return Plant(["x", "theta", "z", "x'", "theta'", "z'"], ["T", "M"], ["px", "pz", "att"], f,
                 lambda v: {"px": v["x"], "pz": v["z"], "att": v["theta"]},
                 {"x": 1.0, "z": 2.0}, ["T", "theta", "M"], {"T": 12.0, "theta": 0.1},
                 {"F_w": 1.5}, stability="unstable", equilibria=(1, 2), slow=True)


def _cstr():
    q, V, rho, Cp, dH, E_R, k0, UA, C_Af = 100, 100, 1000, 0.239, -5e4, 8750, 7.2e10, 5e4, 1.0

    def f(v):
        r = k0 * math.exp(-E_R / v["T"]) * v["C_A"]
        return {"C_A": q / V * (C_Af - v["C_A"]) - r,
                "T": q / V * (v["T_f"] - v["T"]) - dH / (rho * Cp) * r
                + UA / (V * rho * Cp) * (v["Tc"] - v["T"])}
    # Seborg, Edgar & Mellichamp's CSTR: C_A ≈ 0.5, T ≈ 350 K at Tc = 300 K (their
    # rounded figures); no closed form, found numerically.
    return Plant(["C_A", "T"], ["Tc"], ["y", "conc"], f,
                 lambda v: {"y": v["T"], "conc": v["C_A"]},
                 {"Tc": 300.0}, ["C_A", "T"], {"C_A": 0.5, "T": 350.0}, {"T_f": 350.0},
                 stability="unstable", slow=True)


def _van_der_pol():
    mu = 1.5
    return Plant(["x", "x'"], ["u"], ["y", "energy"],
                 _second_order({"x": lambda v: v["u"] - v["x"] + mu * (1 - v["x"] ** 2) * v["x'"]}),
                 lambda v: {"y": v["x"], "energy": v["x'"] ** 2 / 2 + v["x"] ** 2 / 2},
                 {"u": 0.4}, ["x"], stability="unstable")


def _furuta():
    Jr, m, r, l, g, br, bp = 0.002, 0.05, 0.1, 0.15, 9.81, 0.004, 0.0005

    def f(v):
        a, pd, ad = v["alpha"], v["phi'"], v["alpha'"]
        sa, ca = math.sin(a), math.cos(a)
        # Euler–Lagrange on paper with M11 = Jr + m r² + m l² sin²α, M12 = m r l cos α,
        # M22 = m l²:
        # M11 φ'' + M12 α'' = τ − br φ' − 2 m l² sinα cosα α' φ' + m r l sinα α'²
        # M12 φ'' + M22 α'' = m l² sinα cosα φ'² + m g l sinα − bp α'
        M = np.array([[Jr + m * r * r + m * l * l * sa * sa, m * r * l * ca],
                      [m * r * l * ca, m * l * l]])
        rhs = np.array([v["tau"] - br * pd - 2 * m * l * l * sa * ca * ad * pd + m * r * l * sa * ad ** 2,
                        m * l * l * sa * ca * pd ** 2 + m * g * l * sa - bp * ad])
        acc = np.linalg.solve(M, rhs)
        return {"phi": pd, "alpha": ad, "phi'": acc[0], "alpha'": acc[1]}
    return Plant(["phi", "alpha", "phi'", "alpha'"], ["tau"], ["arm", "pend"], f,
                 lambda v: {"arm": v["phi"], "pend": v["alpha"]},
                 {"alpha": 0.0}, ["tau"], stability="unstable", free=["phi"])


def _two_mass():
    J1, J2, k, d, b1, b2 = 0.01, 0.04, 50.0, 0.02, 0.001, 0.002

    def f(v):
        Ts = k * v["phi"] + d * (v["w1"] - v["w2"])
        return {"w1": (v["T_m"] - Ts - b1 * v["w1"]) / J1,
                "w2": (Ts - b2 * v["w2"] - v["T_L"]) / J2,
                "phi": v["w1"] - v["w2"]}
    return Plant(["w1", "w2", "phi"], ["T_m"], ["load", "motor", "shaft"], f,
                 lambda v: {"load": v["w2"], "motor": v["w1"],
                            "shaft": k * v["phi"] + d * (v["w1"] - v["w2"])},
                 {"w2": 100.0}, ["T_m", "w1", "phi"], {"T_m": 1.0, "w1": 100.0},
                 {"T_L": 0.5}, stability="asymptotically stable")


def _boost():
    L, C, r_L = 100e-6, 470e-6, 0.05
    R = 24.0 ** 2 / 48.0

    def f(v):
        return {"i": (v["V_in"] - r_L * v["i"] - (1 - v["d"]) * v["v"]) / L,
                "v": ((1 - v["d"]) * v["i"] - v["v"] / R) / C}
    # r_L i² − V_in i + v²/R = 0: two equilibria, the guess picks the low current one
    return Plant(["i", "v"], ["d"], ["vo", "iL", "P_in"], f,
                 lambda v: {"vo": v["v"], "iL": v["i"], "P_in": v["V_in"] * v["i"]},
                 {"v": 24.0}, ["d", "i"], {"d": 0.5, "i": 4.0}, {"V_in": 12.0},
                 stability="asymptotically stable", equilibria=2)


def _thermal_chain():
    C1, C2, C3, R12, R23, R1a, R3a, sigma, epsA = 50, 200, 80, 0.5, 1.2, 4, 6, 5.67e-8, 0.02

    def f(v):
        T1, T2, T3, Ta = v["T1"], v["T2"], v["T3"], v["T_a"]
        return {"T1": (v["P"] - (T1 - T2) / R12 - (T1 - Ta) / R1a - sigma * epsA * (T1 ** 4 - Ta ** 4)) / C1,
                "T2": ((T1 - T2) / R12 - (T2 - T3) / R23) / C2,
                "T3": ((T2 - T3) / R23 - (T3 - Ta) / R3a) / C3}
    return Plant(["T1", "T2", "T3"], ["P"], ["y", "heater"], f,
                 lambda v: {"y": v["T3"], "heater": v["T1"] - 273.15},
                 {"T3": 333.15}, ["P", "T1", "T2"], {"P": 20.0, "T1": 340.0, "T2": 340.0},
                 {"T_a": 293.15}, stability="asymptotically stable")


def _thruster():
    m, k_t, d1, d2, tau_n, n_max, V0 = 150, 0.8, 10, 25, 0.3, 20, 6

    def f(v):
        n, s = v["n"], v["v"]
        return {"v": (k_t * n * abs(n) - d1 * s - d2 * s * abs(s)) / m,
                "n": (n_max * math.tanh(v["V"] / V0) - n) / tau_n}
    return Plant(["v", "n"], ["V"], ["speed", "thrust", "power"], f,
                 lambda v: {"speed": v["v"], "thrust": k_t * v["n"] * abs(v["n"]),
                            "power": k_t * v["n"] * abs(v["n"]) * v["v"]},
                 {"v": 1.5}, ["n", "V"], {"n": 5.0, "V": 1.0},
                 stability="asymptotically stable")


def _maglev():
    k = 4 * math.pi * 1e-7 * 400 ** 2 * 1e-4 / 4
    m, g, Rc, Lc = 0.02, 9.81, 2.0, 0.05
    # states in order of first use: i (second equation), then z (in a definition)
    f = _second_order({"z": lambda v: g - k * (v["i"] / v["z"]) ** 2 / m},
                      {"i": lambda v: (v["V"] - Rc * v["i"]) / Lc})
    return Plant(["i", "z", "z'"], ["V"], ["gap", "sensor", "force"], f,
                 lambda v: {"gap": v["z"], "sensor": 1 / v["z"], "force": k * (v["i"] / v["z"]) ** 2},
                 {"z": 0.008}, ["i", "V"], {"i": 1.0, "V": 2.0},
                 stability="unstable", equilibria=2)


CASES = {
    "msd": _msd,
    "dc_motor_speed": _dc_motor,
    "double_integrator": _double_integrator,
    "oscillator": _oscillator,
    "pendulum_hanging": _pendulum_hanging,
    "pendulum_upright_lagrange": _pendulum_upright,
    "double_pendulum": _double_pendulum,
    "tanks": _tanks,
    "feedthrough": _feedthrough,
    "transcendental": _transcendental,
    "duffing": _duffing,
    "hidden_mode": _hidden_mode,
    "nmp": _nmp,
    "triple": _triple,
    "integrators": _integrators,
    "resonant_chain": _resonant_chain,
    "critical": _critical,
    "twin": _twin,
    "rate_output": _rate_output,
    "rov_like": _rov_like,
    "pure_gain": _pure_gain,
    "ball_beam": _ball_beam,
    "pvtol": _pvtol,
    "cstr": _cstr,
    "van_der_pol": _van_der_pol,
    "furuta": _furuta,
    "two_mass": _two_mass,
    "boost": _boost,
    "thermal_chain": _thermal_chain,
    "thruster": _thruster,
    "maglev": _maglev,
}


# --- the reference ------------------------------------------------------------------

def reference_equilibrium(p: Plant) -> dict[str, float]:
    base = {s: 0.0 for s in p.states}
    base.update(p.disturbances)
    base.update({u: 0.0 for u in p.inputs})
    base.update(p.fixed)

    def residual(z):
        v = dict(base, **dict(zip(p.solve, z)))
        return np.array(list(p.f(v).values()))

    if p.solve:
        z0 = np.array([p.guess.get(n, 0.1) for n in p.solve])
        sol = scipy.optimize.least_squares(residual, z0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        # relative to the size of the terms (1/L = 10⁴ for the boost converter)
        scale = max(1.0, float(np.max(np.abs(sol.jac))) * max(1.0, float(np.max(np.abs(sol.x)))))
        assert np.max(np.abs(residual(sol.x))) < 1e-12 * scale
        base.update(dict(zip(p.solve, sol.x)))
    return base


def _fixed_but_free(p: Plant, v0: dict) -> set[str]:
    """Fixed coordinates that the hand-written f at rest does not depend on."""
    out = set()
    rest = np.array(list(p.f(v0).values()))
    for q in p.fixed:
        if q not in p.states or q.endswith("'"):
            continue
        try:
            moved = [np.array(list(p.f(dict(v0, **{q: v0[q] + d})).values()))
                     for d in (0.037, -0.011)]
        except (ValueError, ZeroDivisionError):   # √ of a negative level: it matters
            continue
        if all(np.allclose(m, rest, rtol=1e-12, atol=1e-12) for m in moved):
            out.add(q)
    return out


def jacobians(p: Plant, v0: dict):
    """Central differences of the hand-written f, h in states, inputs, disturbances."""
    groups = [p.states, p.inputs, list(p.disturbances)]

    def J(fun, keys, wrt):
        cols = []
        for n in wrt:
            # relative to the value when it is small: the maglev gap is 8 mm, and 1/z²
            # with a 1e-6 step has a truncation error that moves a double zero at 0
            e = 1e-6 * max(1e-2, abs(v0[n]))
            hi, lo = dict(v0), dict(v0)
            hi[n] += e
            lo[n] -= e
            fh, fl = fun(hi), fun(lo)
            cols.append([(fh[k] - fl[k]) / (2 * e) for k in keys])
        return np.array(cols, dtype=float).T.reshape(len(keys), len(wrt))

    A, B, E = (J(p.f, p.states, g) for g in groups)
    C, D, F = (J(p.h, p.outputs, g) for g in groups)
    return A, B, C, D, E, F


def _sorted(z):
    return sorted((complex(v) for v in z), key=lambda v: (round(v.real, 6), round(v.imag, 6)))


def close_sets(got, want, tol):
    """Multisets of complex numbers equal within tol (relative to max(1, |z|))."""
    got = [complex(*g) if isinstance(g, (list, tuple)) else complex(g) for g in got]
    want = list(want)
    assert len(got) == len(want), (got, want)
    left = list(got)
    for w in want:
        best = min(left, key=lambda g: abs(g - w))
        assert abs(best - w) <= tol * max(1.0, abs(w)), (got, want)
        left.remove(best)


def close_roots(got, want, coeffs):
    """got are the roots of the polynomial coeffs: near the reference roots, or, where
    those are ill-conditioned (a double zero at the origin, computed from
    finite-difference entries that cancel: ±3e-4 for the maglev force), roots of
    the reference polynomial to within its coefficient accuracy (backward error)."""
    try:
        close_sets(got, want, 1e-4)
    except AssertionError:
        assert len(got) == len(want), (got, want)
        c = np.asarray(coeffs, dtype=float)
        for z in got:
            # the accuracy the coefficients themselves are checked to (RTOL)
            bound = RTOL * np.max(np.abs(c)) * max(1.0, abs(z)) ** (len(c) - 1)
            assert abs(np.polyval(c, z)) <= bound, (z, got, want)


def origin_count(c):
    """(roots at s = 0, lowest non-vanishing coefficient) of a reference polynomial."""
    c = np.asarray(c, dtype=float)
    tol = RTOL * np.max(np.abs(c)) if c.size else 0.0
    k = 0
    while k < len(c) - 1 and abs(c[len(c) - 1 - k]) <= tol:
        k += 1
    return k, c[len(c) - 1 - k]


def reference_tf(A, b, c, d):
    """Lowest terms with python-control: ss2tf, then minreal (cancels common factors)."""
    import control

    n = A.shape[0]
    sys = control.ss(A, b.reshape(n, 1), c.reshape(1, n), np.array([[d]]))
    g = control.minreal(control.ss2tf(sys), tol=1e-7, verbose=False)
    num = np.atleast_1d(np.squeeze(g.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(g.den[0][0])).astype(float)
    num = np.trim_zeros(np.where(np.abs(num) < 1e-10 * max(1.0, np.max(np.abs(num))), 0, num), "f")
    if num.size == 0:
        num = np.array([0.0])
    num, den = num / den[0], den / den[0]
    return num, den


def expected_stability(A) -> str:
    lam = np.linalg.eigvals(A)
    scale = max(1.0, np.max(np.abs(lam))) if lam.size else 1.0
    if np.any(lam.real > 1e-6 * scale):
        return "unstable"
    axis = [z for z in lam if abs(z.real) <= 1e-6 * scale]
    if not axis:
        return "asymptotically stable"
    n = A.shape[0]
    for z in axis:
        N = A - z * np.eye(n)
        # simple in the minimal polynomial  <=>  rank(A − λI) = rank((A − λI)²)
        if np.linalg.matrix_rank(N, tol=1e-7) != np.linalg.matrix_rank(N @ N, tol=1e-7):
            return "unstable"
    return "marginally stable"


# --- the checks -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def documents():
    """One CLI call per plant, started in the background one at a time when the
    module starts, so they run while the in-process tests (first in the file) do."""
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(max_workers=1)
    futures = {n: pool.submit(run_cli, "analyze", PLANTS / f"{n}.toml", "--json")
               for n in sorted(CASES)}
    yield futures
    pool.shutdown(cancel_futures=True)


def _allclose(got, want, what):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, (what, got.shape, want.shape)
    scale = max(1.0, float(np.max(np.abs(want)))) if want.size else 1.0
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=RTOL * scale, err_msg=what)


@pytest.mark.parametrize("name", sorted(CASES))
def test_library_free_evolution_and_reports(name, documents):
    from setpoint.commands.analyze import latex_report, text_report

    if CASES[name]().slow:
        pytest.skip("symbolic stages time out (~15 s): checked through the JSON modes only")
    a = analyze(load_model(PLANTS / f"{name}.toml"))
    A = np.asarray(a.linear.A)
    rng = np.random.default_rng(len(name))
    x0 = rng.normal(size=A.shape[0])
    for t in (0.0, 0.37, 2.0):
        want = scipy.linalg.expm(A * t) @ x0
        got = a.free.evolve(x0, t)
        assert np.allclose(got, want, rtol=1e-6, atol=1e-6 * max(1.0, np.max(np.abs(want)))), (t, got, want)
    # eigenvalue multiplicities against the exact structure of A (numpy's ranks)
    n = A.shape[0]
    for e in a.free.eigenvalues:
        N = A - e.value * np.eye(n)
        assert e.geometric == n - np.linalg.matrix_rank(N, tol=1e-6)
    assert sum(e.algebraic for e in a.free.eigenvalues) == n
    text = text_report(a)
    assert a.model.name in text and "Stability" in text
    tex = latex_report(a)
    assert "\\section*" in tex and not re.search(r"\b(nan|inf)\b", tex, re.I)
    assert not re.search(r"\b(nan|inf)\b", text, re.I)


@pytest.mark.parametrize("name", sorted(CASES))
def test_cli_json_matches_reference(name, documents):
    res = documents[name].result()
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    check_document(name, CASES[name](), json.loads(res.stdout))


def check_document(name: str, p: Plant, doc: dict) -> None:
    """`setpoint analyze --json` against the plant's independent reference (also used by
    the later batches of plants, test_analysis_equilibrium_edge_cases.py)."""
    assert doc["schema"] == "setpoint.analysis/1"
    assert doc["states"] == p.states
    assert doc["inputs"] == p.inputs and doc["outputs"] == p.outputs
    assert doc["disturbances"] == list(p.disturbances)

    v0 = reference_equilibrium(p)
    for k, v in v0.items():
        assert k in doc["equilibrium"], k
        assert doc["equilibrium"][k] == pytest.approx(v, rel=RTOL, abs=1e-9), k
    allowed = p.equilibria if isinstance(p.equilibria, tuple) else (p.equilibria,)
    assert doc["equilibria_found"] in allowed, doc["equilibria_found"]
    assert len(doc["equilibria"]) == doc["equilibria_found"]
    # docs/reference/model-format.md: a coordinate absent at rest is free, "reported as arbitrary and set
    # to its fixed value or 0" — so a fixed one the physics at rest ignores is free too.
    assert sorted(doc["free"]) == sorted(set(p.free) | _fixed_but_free(p, v0))

    A, B, C, D, E, F = jacobians(p, v0)
    for key, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        _allclose(doc[key], M, key)
    if p.disturbances:
        _allclose(doc["E"], E, "E")
        _allclose(doc["F"], F, "F")

    lam = np.linalg.eigvals(A)
    got = [complex(*z) for z in doc["eigenvalues"]]
    # sorted by (re, im), as the spec says
    assert got == sorted(got, key=lambda z: (z.real, z.imag))
    # the JSON values are more accurate than numpy's split of a multiple eigenvalue,
    # so the comparison tolerance follows numpy (~eps^(1/k))
    close_sets(got, lam, 1e-4)
    if p.exact is not None:
        close_sets(got, p.exact, 1e-9)
    # x(t) = M(A, x0) m(t) from the document's modes equals e^{At} x0
    x0 = np.linspace(-1.0, 1.3, len(p.states))
    for t in (0.0, 0.6, 2.5):
        x = np.zeros(len(p.states))
        for md in doc["modes"]:
            sigma, omega = md["eigenvalue"][0], abs(md["eigenvalue"][1])
            m = t ** md["power"] * math.exp(sigma * t) * {"exp": 1.0, "cos": math.cos(omega * t),
                                                          "sin": math.sin(omega * t)}[md["kind"]]
            x += m * (np.array(md["coefficient"]) @ x0)
        want = scipy.linalg.expm(A * t) @ x0
        assert np.allclose(x, want, rtol=1e-6, atol=1e-6 * max(1.0, np.max(np.abs(want)))), (t, x, want)
    # docs/reference/json-output.md: exactly these three words
    assert doc["stability"] in ("asymptotically stable", "marginally stable", "unstable")
    assert doc["stability"] == expected_stability(A) == p.stability
    assert doc["attractive"] is (p.stability == "asymptotically stable")

    pairs = [(j, u, B, D) for j, u in enumerate(p.inputs)]
    pairs += [(j, w, E, F) for j, w in enumerate(p.disturbances)]
    tfs = {(g["input"], g["output"]): g for g in doc["transfer_functions"] + doc["disturbance_transfer_functions"]}
    assert len(tfs) == len(pairs) * len(p.outputs)
    # docs/reference/json-output.md: transfer_functions has one entry per (input, output) pair
    assert len(doc["transfer_functions"]) == len(p.inputs) * len(p.outputs)
    for j, u, Bm, Dm in pairs:
        for i, y in enumerate(p.outputs):
            g = tfs[(u, y)]
            num, den = reference_tf(A, Bm[:, j], C[i], Dm[i, j])
            where = f"{name} {y}/{u}"
            assert g["den"][0] == 1.0, where
            _allclose(g["den"], den, where + " den")
            _allclose(g["num"], num, where + " num")
            poles = np.roots(den) if den.size > 1 else []
            zeros = np.roots(num) if num.size > 1 else []
            for key, ref in (("poles", poles), ("zeros", zeros)):
                vals = [complex(*z) for z in g[key]]
                assert vals == sorted(vals, key=lambda z: (z.real, z.imag)), (where, key)
                close_roots(vals, ref, num if key == "zeros" else den)
            # the modes that are not poles are the hidden ones
            close_sets([complex(*z) for z in g["poles"]] + [complex(*z) for z in g["hidden_modes"]],
                       got, 1e-9)
            if p.exact is not None:
                for z in g["poles"]:
                    assert min(abs(complex(*z) - e) for e in p.exact) <= 1e-9, (where, z)
            assert g["gain"] == pytest.approx(num[0], rel=RTOL), where
            # docs/reference/json-output.md: type = number of poles at the origin; bode_gain =
            # lim s→0 s^type G(s) (0 when zeros sit at the origin); the Bode form's
            # s^(−h) with h = poles − zeros at the origin is under bode_form.
            # Roots at the origin counted as trailing coefficients that vanish to the
            # accuracy of the reference (the maglev force has s² in the numerator, whose
            # constant term comes out of finite differences as 9e-8 of the leading one).
            p0, dl = origin_count(den)
            z0, nl = origin_count(num)
            assert g["type"] == p0, where
            assert g["bode_form"]["h"] == p0 - z0, where
            if np.any(num):
                assert g["bode_form"]["gain"] == pytest.approx(nl / dl, rel=RTOL), where
                if z0 == 0:
                    assert g["bode_gain"] == pytest.approx(nl / dl, rel=RTOL), where
                else:
                    assert g["bode_gain"] == 0.0, where
            else:
                assert g["bode_gain"] == 0.0 and g["den"] == [1.0], where
            assert sum(1 for z in g["zeros"] if z == [0.0, 0.0]) == z0, where
            # minimum phase: no zero and no pole in the right half-plane (the reference's
            # roots come from finite differences: a zero on the imaginary axis, the double
            # pendulum's ±2.43j, has a real part of their accuracy)
            mp = all(z.real <= 1e-6 * max(1.0, abs(z)) for z in zeros) and \
                all(q.real <= 1e-6 * max(1.0, abs(q)) for q in poles)
            assert g["minimum_phase"] is mp, where
            # the closed form carries no floating-point residue of an exact cancellation
            # (a numeric T̄ substituted into the CSTR's Jacobian left 1e-19·E_R·UA)
            if g["symbolic"] is not None:
                text = g["symbolic"]["num"] + " " + g["symbolic"]["den"]
                assert not re.search(r"\de-(1\d|[2-9]\d|\d{3})", text), (where, text)
            # and the TF itself, at a few points, against C (sI − A)^-1 B + D
            n = A.shape[0]
            for s in (0.3 + 1.7j, -0.45 + 0.2j, 3.0j):
                ref = (C[i] @ np.linalg.solve(s * np.eye(n) - A, Bm[:, j]) + Dm[i, j])
                val = np.polyval(g["num"], s) / np.polyval(g["den"], s)
                assert abs(val - ref) <= 1e-6 * max(1.0, abs(ref)), (where, s)


# --- variations that must fail cleanly: exit 2, the file named, no traceback ------

HOSTILE = {
    # √h and 1/(x − 1) are not differentiable at the point asked for
    "sqrt_at_zero": ('["q"]', "h' = q - sqrt(h)", "y = h", "fixed = { h = 0 }\nsolve = [\"q\"]",
                     "A[h, h]"),
    "output_pole": ('["u"]', "x' = -1/x + u", "y = 1/(x - 1)", "fixed = { x = 1 }\nsolve = [\"u\"]",
                    "C[y, x]"),
    "log_negative": ('["u"]', "x' = -log(x) + u", "y = x", "fixed = { x = -1 }\nsolve = [\"u\"]",
                     "no real equilibrium"),
    "undetermined": ('["u1", "u2"]', "x' = -x + u1 + u2", "y = x",
                     "fixed = { x = 1 }\nsolve = [\"u1\", \"u2\"]", "infinitely many"),
    # SymPy's solve without its own check returns x = 1 (squaring): the residual
    # √1 + 1 = 2 ≠ 0 must drop it
    "spurious_root": ('["u"]', "x' = sqrt(x) + u", "y = x",
                      "fixed = { u = 1 }\nsolve = [\"x\"]", "no equilibrium"),
    "no_root": ('["u"]', "x' = exp(x) + 1 + u^2", "y = x",
                "fixed = { u = 0 }\nsolve = [\"x\"]\nguess = { x = 0 }", "no real equilibrium"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_bad_operating_points_fail_cleanly(case, tmp_path):
    inputs, eq, out, op, needle = HOSTILE[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(f'name = "{case}"\n[model]\ninputs = {inputs}\nequations = ["{eq}"]\n'
                    f'outputs = ["{out}"]\n[operating_point]\n{op}\n')
    res = run_cli("analyze", path, "--json")
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert str(path) in res.stderr and needle in res.stderr, res.stderr


def test_oversized_closed_forms_are_skipped_with_the_reason():
    """The tilted double pendulum's symbolic A has hundreds of operations: its G(s) in
    the parameters would be thousands of terms, so it is not attempted (before, the
    analysis waited out ~8 s of time limits for it); the reason is recorded in the
    steps and in the text, the numeric results are complete."""
    from setpoint.commands.analyze import text_report

    a = analyze(load_model(PLANTS / "double_pendulum.toml"))
    assert a.linear.closed_forms_skipped()
    assert all(g.num_sym is None and "operations" in g.symbolic_note for g in a.transfer)
    assert all(len(g.poles) == 4 for g in a.transfer)
    assert any("Not in closed form" in s.text for s in a.steps)
    assert "not computed" in text_report(a)
    from setpoint.jsonout import analysis_document
    doc = analysis_document(a)
    assert all(t["symbolic"] is None and "operations" in t["symbolic_note"]
               for t in doc["transfer_functions"])
    # ...and a plant of ordinary size keeps its closed forms.
    rov = analyze(load_model(PLANTS / "rov_like.toml"))
    assert not rov.linear.closed_forms_skipped()
    assert all(g.num_sym is not None for g in rov.transfer)
