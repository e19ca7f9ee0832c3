"""Third batch of cross-check plants: `setpoint analyze --json` against a reference
computed here without setpoint (hand-written f/h, scipy.optimize for the equilibrium,
central differences for A..F, numpy eigenvalues, python-control ss2tf + minreal).

What the batch stresses that tests/test_analysis_textbook_plants.py does not: parameters
derived three deep with sqrt/atan2/exp feeding the equations and the fixed values;
a three-coordinate Lagrangian with forces on two coordinates; an input entering as
u², sin u, u·x with two equilibria; a nonlinear feedthrough output of two states and
the input; two parameter-like unknowns solved at once with the inputs fixed and a
time unit other than s; three equilibria of a rational system picked by `guess`; a
marginally stable plant with a pure integrator and a pair on the imaginary axis; an
exact pole–zero cancellation of an unstable pole.  Plants: tests/plants/.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from setpoint.analysis import analyze
from setpoint.modelfile import load_model

from .conftest import run_cli
from .test_analysis_textbook_plants import (
    PLANTS, RTOL, Plant, check_document, _allclose, _fixed_but_free, _second_order, close_roots, close_sets,
    expected_stability, jacobians, origin_count, reference_equilibrium, reference_tf)

pytestmark = pytest.mark.slow      # every plant is analysed symbolically and through the CLI


# --- the plants, from the physics (by hand) -----------------------------------------

def _chain3():
    a, b = 3.0, 4.0
    r = math.hypot(a, b)
    phi = math.atan2(b, a)
    k = r * math.exp(-phi)
    m = k / 2 + 1
    w0 = math.sqrt(k / m)
    zeta = phi / 4

    def acc(v):
        s = math.sqrt(v["x"] ** 2 + v["z"] ** 2)
        Fr = k * math.exp(-s / r) * math.cos(math.atan2(v["z"], v["x"]))
        return (-m * w0 ** 2 * v["x"] - 2 * zeta * w0 * m * v["x'"] + Fr + v["u"] * math.cos(phi)) / m

    f = _second_order({"x": acc}, {"z": lambda v: -v["z"] / zeta + v["x"] - w0 * v["z"] ** 3})
    return Plant(["x", "z", "x'"], ["u"], ["y", "d"], f,
                 lambda v: {"y": r * v["x"] + v["z"], "d": math.hypot(v["x"], v["z"])},
                 {"x": r / 10}, ["u", "z"], {"z": 0.5}, stability="asymptotically stable")


def _lagrange3():
    m1, m2, m, l, g, k, k0, c1, c2, ct = 1.5, 0.8, 0.3, 0.6, 9.81, 20.0, 5.0, 0.4, 0.25, 0.05

    def f(v):
        th, thd = v["theta"], v["theta'"]
        # Euler–Lagrange on paper (T, V, Rayleigh R of the model file):
        # (m1+m) x1'' + m l cosθ θ'' = m l θ'² sinθ + k (x2−x1) − k0 x1 − c1 x1' + F
        # m2 x2''                    = −k (x2−x1) − c2 x2'
        # m l cosθ x1'' + m l² θ''   = −m g l sinθ − ct θ' + τ
        M = np.array([[m1 + m, 0, m * l * math.cos(th)],
                      [0, m2, 0],
                      [m * l * math.cos(th), 0, m * l * l]])
        rhs = np.array([
            m * l * thd ** 2 * math.sin(th) + k * (v["x2"] - v["x1"]) - k0 * v["x1"]
            - c1 * v["x1'"] + v["F"],
            -k * (v["x2"] - v["x1"]) - c2 * v["x2'"],
            -m * g * l * math.sin(th) - ct * thd + v["tau"]])
        a = np.linalg.solve(M, rhs)
        return {"x1": v["x1'"], "x2": v["x2'"], "theta": thd,
                "x1'": a[0], "x2'": a[1], "theta'": a[2]}
    return Plant(["x1", "x2", "theta", "x1'", "x2'", "theta'"], ["F", "tau"], ["y1", "y2"], f,
                 lambda v: {"y1": v["x1"] + l * math.sin(v["theta"]), "y2": v["x2"] - v["x1"]},
                 {"theta": 0.3, "F": 2.0}, ["tau", "x1", "x2"], stability="asymptotically stable")


def _nonlinear_input():
    # u² = x1 = 1/2: u = ±1/√2, the guess picks +
    return Plant(["x1", "x2"], ["u"], ["y", "q"],
                 lambda v: {"x1": -v["x1"] + v["u"] ** 2,
                            "x2": -2 * v["x2"] + math.sin(v["u"]) + v["u"] * v["x1"]},
                 lambda v: {"y": v["x1"] * v["x2"] + v["u"] * math.exp(v["x2"]),
                            "q": math.atan2(v["x2"], v["x1"]) + v["u"] ** 3},
                 {"x1": 0.5}, ["u", "x2"], {"u": 0.7}, stability="asymptotically stable",
                 equilibria=2, exact=[-2, -1])


def _heated_tank():
    C, cp, A_t, T_in = 4.2e3, 4.18e3, 0.8, 288.15

    def f(v):
        return {"L": (v["q"] - v["kv"] * math.sqrt(v["L"])) / A_t,
                "T": (v["P"] - v["h"] * (v["T"] - v["T_a"]) - cp * v["q"] * (v["T"] - T_in))
                / (C * v["L"])}
    # states in order of first use: L appears before T' in "C*L*T' = ..."
    return Plant(["L", "T"], ["P", "q"], ["temp", "out"], f,
                 lambda v: {"temp": v["T"], "out": v["kv"] * math.sqrt(v["L"]) * (v["T"] - T_in)},
                 {"T": 330.0, "L": 1.2, "P": 9000.0, "q": 0.05}, ["h", "kv"],
                 {"h": 5.0, "kv": 0.05}, {"T_a": 293.15}, stability="asymptotically stable")


def _toggle():
    a = 3.0
    # three equilibria (x1 = x2 ≈ 1.2134, and (φ², φ⁻²) both ways round); without a
    # closed form in SymPy's time limit the numeric search finds only the guessed one
    return Plant(["x1", "x2"], ["u"], ["y"],
                 lambda v: {"x1": a / (1 + v["x2"] ** 2) - v["x1"] + v["u"],
                            "x2": a / (1 + v["x1"] ** 2) - v["x2"]},
                 lambda v: {"y": v["x1"] - v["x2"]},
                 {"u": 0.0}, ["x1", "x2"], {"x1": 2.6, "x2": 0.4},
                 stability="asymptotically stable", equilibria=(1, 3))


def _marginal():
    w0 = math.sqrt(8 / 2)
    f = _second_order({"q": lambda v: -w0 ** 2 * v["q"] + v["u"]},
                      {"p": lambda v: v["q"], "r": lambda v: -3 * v["r"] + v["q"]})
    return Plant(["q", "p", "r", "q'"], ["u"], ["y", "v"], f,
                 lambda v: {"y": v["p"], "v": v["q'"]},
                 {"u": 0.0, "p": 1.0}, ["q", "r"], stability="marginally stable",
                 exact=[-3, -2j, 0, 2j])


def _cancel():
    return Plant(["x1", "x2"], ["u"], ["y", "z"],
                 lambda v: {"x1": v["x2"], "x2": 2 * v["x1"] - v["x2"] + v["u"]},
                 lambda v: {"y": v["x2"] - v["x1"], "z": v["x1"]},
                 {"u": 0.0}, ["x1", "x2"], stability="unstable", exact=[-2, 1])


CASES = {
    "chain3": _chain3,
    "lagrange3": _lagrange3,
    "nonlinear_input": _nonlinear_input,
    "heated_draining_tank": _heated_tank,
    "toggle": _toggle,
    "marginal": _marginal,
    "cancel": _cancel,
}


@pytest.fixture(scope="module")
def documents():
    """One CLI call per plant, two at a time in the background (the slow ones first)."""
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(max_workers=2)
    order = ["lagrange3", "toggle", "chain3"] + sorted(set(CASES) - {"lagrange3", "toggle", "chain3"})
    futures = {n: pool.submit(run_cli, "analyze", PLANTS / f"{n}.toml", "--json") for n in order}
    yield futures
    pool.shutdown(cancel_futures=True)


def _doc(documents, name):
    res = documents[name].result()
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    return json.loads(res.stdout)


def _c(z):
    return complex(*z)


@pytest.mark.parametrize("name", sorted(CASES))
def test_cli_json_matches_reference(name, documents):
    check_document(name, CASES[name](), _doc(documents, name))


# --- plant-specific claims ----------------------------------------------------------

def test_two_roots_of_a_nonlinear_input_are_both_reported(documents):
    # u² = 1/2: docs/reference/model-format.md "When several solutions exist all are reported; the one
    # nearest to guess ... is used"
    doc = _doc(documents, "nonlinear_input")
    us = sorted(e["u"] for e in doc["equilibria"])
    assert us == pytest.approx([-math.sqrt(0.5), math.sqrt(0.5)], rel=1e-12)
    assert doc["equilibrium"]["u"] == pytest.approx(math.sqrt(0.5), rel=1e-12)
    # D ≠ 0: the output depends on u directly (feedthrough), so both G(s) are biproper
    for g in doc["transfer_functions"]:
        assert len(g["num"]) == len(g["den"]) == 3


def test_two_unknowns_solved_with_the_inputs_fixed(documents):
    doc = _doc(documents, "heated_draining_tank")
    # by hand: kv = q/√L, h = (P − cp q (T − T_in))/(T − T_a)
    eq = doc["equilibrium"]
    assert eq["kv"] == pytest.approx(0.05 / math.sqrt(1.2), rel=1e-12)
    assert eq["h"] == pytest.approx((9000 - 4.18e3 * 0.05 * (330 - 288.15)) / (330 - 293.15),
                                    rel=1e-12)
    assert eq["P"] == 9000 and eq["q"] == 0.05
    # ∂T'/∂L = −(T' numerator)/(C L²) vanishes at rest: exactly, as on paper
    assert doc["A"][1][0] == pytest.approx(0.0, abs=1e-12)


def test_time_unit_other_than_seconds_changes_no_number(tmp_path, documents):
    # time_unit is for labels (docs/reference/model-format.md): the same plant in seconds gives the
    # same matrices, eigenvalues and transfer functions
    text = (PLANTS / "heated_draining_tank.toml").read_text().replace('time_unit = "min"\n', "")
    path = tmp_path / "heated_tank_s.toml"
    path.write_text(text)
    res = run_cli("analyze", path, "--json")
    assert res.returncode == 0, res.stderr
    a, b = _doc(documents, "heated_draining_tank"), json.loads(res.stdout)
    for key in ("A", "B", "C", "D", "E", "F", "eigenvalues", "equilibrium"):
        assert a[key] == b[key], key
    assert [g["num"] for g in a["transfer_functions"]] == [g["num"] for g in b["transfer_functions"]]
    assert load_model(PLANTS / "heated_draining_tank.toml").time_unit == "min"


def test_guess_picks_among_three_equilibria(documents):
    doc = _doc(documents, "toggle")
    phi = (1 + math.sqrt(5)) / 2
    # x1 = 3/(1 + x2²), x2 = 3/(1 + x1²) with x1 ≠ x2: x1 x2 = 1, x1 + x2 = 3
    assert doc["equilibrium"]["x1"] == pytest.approx(phi ** 2, rel=1e-9)
    assert doc["equilibrium"]["x2"] == pytest.approx(phi ** -2, rel=1e-9)
    if doc["equilibria_found"] == 3:
        xs = sorted(e["x1"] for e in doc["equilibria"])
        sym = np.roots([1, 0, 1, -3])
        sym = float(sym[np.argmin(np.abs(sym.imag))].real)
        assert xs == pytest.approx([phi ** -2, sym, phi ** 2], rel=1e-9)
    else:
        assert doc["equilibrium_method"] == "numeric"


def test_marginal_verdict_is_not_asymptotic(documents):
    from setpoint.commands.analyze import text_report

    doc = _doc(documents, "marginal")
    assert doc["stability"] == "marginally stable" and doc["attractive"] is False
    assert "imaginary axis" in doc["stability_reason"]
    text = text_report(analyze(load_model(PLANTS / "marginal.toml")))
    stab = text.split("Stability", 1)[1].split("Transfer functions", 1)[0]
    assert "marginally stable" in stab and "not attractive" in stab
    assert "asymptotically stable" not in stab
    g = {t["output"]: t for t in doc["transfer_functions"]}
    # y/u = 1/(s (s² + 4)): type 1, Bode gain 1/4; v/u = s/(s² + 4): hidden 0 and −3
    assert g["y"]["type"] == 1 and g["y"]["bode_gain"] == pytest.approx(0.25, rel=1e-12)
    close_sets([_c(z) for z in g["v"]["hidden_modes"]], [-3, 0], 1e-12)
    assert g["v"]["type"] == 0 and g["v"]["bode_gain"] == 0.0


def test_exact_cancellation_of_an_unstable_pole(documents):
    # docs/reference/json-output.md: "common factors are cancelled" -- (s − 1)/((s − 1)(s + 2)) is
    # reported in lowest terms, 1/(s + 2); the unstable mode is hidden, not lost
    doc = _doc(documents, "cancel")
    assert doc["stability"] == "unstable"
    g = {t["output"]: t for t in doc["transfer_functions"]}["y"]
    assert g["num"] == [1.0] and g["den"] == [1.0, 2.0]
    assert [_c(z) for z in g["poles"]] == [-2] and g["zeros"] == []
    assert [_c(z) for z in g["hidden_modes"]] == [1]
    assert g["bode_gain"] == 0.5 and g["minimum_phase"] is True
    # no closed form in the parameters (it would not cancel for c ≠ 4): say why
    assert g["symbolic"] is None and g.get("symbolic_note")
