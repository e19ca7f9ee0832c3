"""The one reference harness of the design tests: a plant written out by hand, the
closed loop built around it without setpoint's code, its linear and nonlinear steps,
the step figures re-coded from docs/reference/json-output.md ("Step-response
figures"), and python-control's ``step_info`` as the referee of setpoint's own figures.

What is independent of setpoint here: ``Plant`` (equations and Jacobians derived on
paper, in each test file), ``closed_loop`` (python-control), ``linear_step``
(``control.forced_response``), ``nonlinear_step`` (SciPy's ``solve_ivp`` in deviation
variables, u = ū + δu, δy = y − ȳ) and ``figures``/``meets``.  What is setpoint's:
``designed``/``claim`` (the design and the JSON document `setpoint design --json`
prints) and the samples ``step_info_agrees`` referees.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pytest

from .conftest import ROOT

PLANTS = ROOT / "tests" / "plants"


@dataclass(frozen=True)
class Plant:
    """A plant as the reference sees it: ẋ = f(x, u, w), measured outputs h(x), and its
    linearization at the equilibrium derived by hand; the [requirements] repeated (the
    claim is not the source)."""
    states: tuple          # names, in the order of f's components
    f: Callable            # ẋ = f(x, u, w)
    outputs: dict          # measured output name -> h(x)
    controlled: str        # [requirements] output
    A: np.ndarray          # Jacobians at the equilibrium, derived by hand (see each plant)
    B: np.ndarray
    C: dict                # output name -> row of C
    xbar: np.ndarray
    ubar: float
    input: str
    wbar: float = 0.0
    E: np.ndarray | None = None   # ∂f/∂w
    ts: float = 0.0
    band: float = 0.02
    overshoot: float = 0.0
    reference: float = 0.0
    max_control: float | None = None
    bound: float = 0.0     # max_step
    extra: dict = field(default_factory=dict)   # other equilibrium values (unknowns, w)


# ------------------------------------------------------- figures, from the spec's text
def figures(t, dy, a, band, yf=None):
    """Settling time, overshoot, undershoot, steady-state error of a step of amplitude a."""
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
@functools.cache
def designed(stem: str, redesign: bool = False):
    """``setpoint design tests/plants/STEM.toml [--design]`` as the command runs it — the
    library call it makes (workflow.design_controller on analysis_for_design) — once per
    test process: the Design, whose verification columns keep their samples."""
    import setpoint
    from setpoint import workflow
    from setpoint.design.designer import analysis_for_design
    model = setpoint.load_model(PLANTS / f"{stem}.toml")
    return workflow.design_controller(analysis_for_design(model), design=redesign)


def claim(stem, flags=()):
    """The setpoint.design/1 document `setpoint design tests/plants/STEM.toml --json`
    prints (the same encoder on the same Design; tests/test_api.py checks the command
    prints the library's document)."""
    assert set(flags) <= {"--design"}, flags
    return _document(stem, "--design" in flags)


@functools.cache
def _document(stem: str, redesign: bool) -> dict:
    # one document per design: tests key their own caches on it
    from setpoint.design.render import to_json
    from setpoint.jsonencode import dumps
    return json.loads(dumps(to_json(designed(stem, redesign))))


def controller(doc):
    """The JSON's controller: A, B, C, D on [r; measured outputs] and those outputs."""
    K = doc["controller"]
    ny = len(K["inputs"]) - 1
    n = len(K["A"])
    A, B, C, D = (np.asarray(K[k], float).reshape(s) for k, s in
                  zip("ABCD", [(n, n), (n, 1 + ny), (1, n), (1, 1 + ny)]))
    return A, B, C, D, list(K["inputs"][1:])


# ---------------------------------------------------------------- the loops
def closed_loop(p, doc):
    """[r; w] → [δy_controlled; δu] with δu = Cc xc + Dc [r; δy_meas] around the hand
    linearization (the plant has no feedthrough: y depends on the states only)."""
    import control
    Ac, Bc, Cc, Dc, meas = controller(doc)
    Cm = np.array([p.C[m] for m in meas])
    cy = np.array([p.C[p.controlled]])
    n, nc = p.A.shape[0], Ac.shape[0]
    dky = Dc[:, 1:]
    E = p.E if p.E is not None else np.zeros((n, 1))
    Acl = np.block([[p.A + p.B @ dky @ Cm, p.B @ Cc], [Bc[:, 1:] @ Cm, Ac]])
    Bcl = np.block([[p.B @ Dc[:, 0:1], E], [Bc[:, 0:1], np.zeros((nc, 1))]])
    Ccl = np.vstack([np.hstack([cy, np.zeros((1, nc))]), np.hstack([dky @ Cm, Cc])])
    Dcl = np.array([[0.0, 0.0], [Dc[0, 0], 0.0]])
    return control.ss(Acl, Bcl, Ccl, Dcl)


def loop_gain(p, doc):
    """L = −K_y G, the loop broken at the plant input (G to every measured output)."""
    import control
    Ac, Bc, Cc, Dc, meas = controller(doc)
    G = control.ss(p.A, p.B, np.array([p.C[m] for m in meas]), np.zeros((len(meas), 1)))
    return -control.ss(Ac, Bc[:, 1:], Cc, Dc[:, 1:]) * G


def linear_step(p, doc):
    """The reference step on the hand-built linear loop: its figures, peak |δu|, the loop."""
    import control
    cl = closed_loop(p, doc)
    a = p.reference
    t = np.linspace(0, 10 * p.ts, 40001)
    r = control.forced_response(cl[:, 0], t, a * np.ones_like(t))
    yf = float(np.asarray(control.dcgain(cl))[0, 0]) * a
    fig = figures(t, r.outputs[0], a, p.band, yf)
    return fig, float(np.max(np.abs(r.outputs[1]))), cl


def nonlinear_step(p, doc, a, T=None, disturbance=0.0):
    """The nonlinear loop, reference step a (or disturbance step, reference 0): t, δy of
    the controlled output, peak |δu|."""
    from scipy.integrate import solve_ivp
    Ac, Bc, Cc, Dc, meas = controller(doc)
    n, nc = p.xbar.size, Ac.shape[0]
    hs = [p.outputs[m] for m in meas]
    ybar_m = np.array([h(p.xbar) for h in hs])
    hc = p.outputs[p.controlled]
    ybar = hc(p.xbar)
    ref = 0.0 if disturbance else a
    w = p.wbar + disturbance

    def v(z):
        return np.concatenate([[ref], np.array([h(z[:n]) for h in hs]) - ybar_m])

    def du(z):
        return float((Cc @ z[n:] + Dc @ v(z))[0])

    def rhs(t, z):
        return np.concatenate([p.f(z[:n], p.ubar + du(z), w), Ac @ z[n:] + Bc @ v(z)])

    T = T or 10 * p.ts
    t = np.linspace(0, T, 20001)
    sol = solve_ivp(rhs, (0, T), np.concatenate([p.xbar, np.zeros(nc)]), method="LSODA",
                    t_eval=t, rtol=1e-9, atol=1e-11)
    assert sol.success, sol.message
    dy = np.array([hc(z) for z in sol.y[:n].T]) - ybar
    peak_u = max(abs(du(z)) for z in sol.y.T)
    return sol.t, dy, peak_u


def recovery(t, dy, band):
    """A disturbance step's recovery: the time after which δy stays within band × its
    peak of its final value, and that peak."""
    peak = float(np.max(np.abs(dy)))
    out = np.flatnonzero(np.abs(dy - dy[-1]) > band * peak)
    return (float(t[out[-1] + 1]) if out.size else 0.0), peak


# ------------------------------------------------- python-control referees setpoint
def step_info_agrees(check, band: float) -> None:
    """python-control's ``step_info`` on the very samples of a design's verification
    column (setpoint.design.verify.Check), with the same band and final value.

    setpoint's MATLAB definition must give step_info's numbers to rounding, and the
    reported figures (setpoint's definition, refined between samples) must lie within
    one sample interval of them (settling, rise) or agree to the sampling error
    (overshoot, undershoot)."""
    import control
    from setpoint.response import MATLAB, step_figures

    fig = check.figures
    t, y = np.asarray(check.t, float), np.asarray(check.y, float)
    yf = fig["final_value"]
    assert yf is not None and yf != 0, fig
    ref = control.step_info(y, t, yfinal=yf, SettlingTimeThreshold=band)
    m = step_figures(t, y, check.u, amplitude=check.amplitude, band=band, final=yf,
                     definition=MATLAB)
    if np.isfinite(ref["SettlingTime"]):
        assert m.settling_time == pytest.approx(ref["SettlingTime"] - t[0], abs=1e-9)
    else:
        assert m.settling_time is None
    assert 100 * m.overshoot == pytest.approx(ref["Overshoot"], abs=1e-7)
    assert 100 * m.undershoot == pytest.approx(ref["Undershoot"], abs=1e-7)
    assert m.peak_time == pytest.approx(ref["PeakTime"] - t[0], abs=1e-12)
    dt = float(np.max(np.diff(t)))
    if fig["settling_time"] is not None and m.settling_time is not None:
        assert abs(fig["settling_time"] - m.settling_time) <= dt + 1e-12, (fig, ref)
    if fig.get("rise_time") is not None and np.isfinite(ref["RiseTime"]):
        assert abs(fig["rise_time"] - ref["RiseTime"]) <= 2 * dt + 1e-12, (fig, ref)
    # refined peaks can only be larger than the sampled ones, by the sampling error
    assert fig["overshoot"] >= m.overshoot - 1e-12
    assert fig["overshoot"] - m.overshoot <= 0.01 + 0.05 * m.overshoot, (fig, ref)
    assert fig["undershoot"] >= m.undershoot - 1e-12


# ------------------------------------ setpoint's simulator, judged against [requirements]
def simulated_step_meets(a, d, amplitude=None):
    """The reference step on the NONLINEAR plant through setpoint's simulation core, with
    the designed controller; its figures must meet the model's [requirements] (the
    designer's own verdict is not trusted).  Returns the figures."""
    from setpoint.response import step_figures
    from setpoint.sim import simulate_closed_loop
    req = a.model.sections.requirements
    out = req.output or a.model.output_names[0]
    ybar = float(a.linear.y_bar[list(a.linear.outputs).index(out)])
    amplitude = req.reference if amplitude is None else amplitude
    tr = simulate_closed_loop(a.op, d.controller, reference=amplitude,
                              t_final=10 * req.settling_time, points=4001)
    assert tr.ok, tr.message
    f = step_figures(tr.t, tr.outputs[out] - ybar, amplitude=amplitude, band=req.settling_band)
    assert f.settling_time <= req.settling_time, f
    assert f.overshoot <= req.overshoot + 1e-9, f
    assert f.steady_state_error <= 0.01, f
    if req.max_control is not None:
        u = req.input or a.model.input_names[0]
        assert np.max(np.abs(tr.inputs[u] - a.op.values[u])) <= req.max_control
    return f
