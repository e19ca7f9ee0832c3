"""Designs for the test plants of tests/plants and the upright cart-pole.  Each
test closes the loop on the NONLINEAR model itself (simulation core) and checks
the requirements of the model file; the designer's own claim is not trusted."""

import math
from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint.design.designer import analysis_for_design, design
from setpoint.sim import simulate_closed_loop
from setpoint.errors import DesignError
from setpoint.specs import Requirements
from setpoint.response import step_figures

from .reference_loop import simulated_step_meets, step_info_agrees

pytestmark = pytest.mark.slow      # a design per test

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ROOT / "tests" / "plants"


def _prep(path):
    return analysis_for_design(setpoint.load_model(path))


@pytest.mark.parametrize("name, what", [
    ("pendulum_upright", "open-loop unstable, type 0"),
    ("unstable_lhp_zero", "unstable with a left-half-plane zero"),
    ("rhp_zero", "right-half-plane zero"),
    ("flexible", "lightly damped poles with nearby zeros"),
    ("tank", "type 0 needing integral action"),
    ("cubic_actuator", "nonlinearity that makes a large step fail"),
])
def test_design_meets_requirements_on_the_nonlinear_plant(name, what):
    a = _prep(PLANTS / f"{name}.toml")
    d = design(a, verify_nonlinear=(name == "cubic_actuator"))
    assert all(p.real < 0 for p in d.poles), f"{what}: not internally stable"
    g = a.tf()
    if g.type == 0:
        # integral action where the plant has none
        assert any(abs(p) < 1e-9 for p in np.linalg.eigvals(d.controller.system.A)), what
    simulated_step_meets(a, d)
    # the linear and the nonlinear column come from one function, which python-control's
    # step_info referees on the same samples
    band = a.model.sections.requirements.settling_band
    step_info_agrees(d.linear, band)
    if d.nonlinear is not None and d.nonlinear.t is not None:
        step_info_agrees(d.nonlinear, band)
    if name == "flexible":
        # lightly damped roots (ζ < 0.3) are never cancelled by the controller
        lightly = [p for p in g.poles if p.real < 0 and -p.real / abs(p) < 0.3]
        cz = np.linalg.eigvals(d.controller.system.A)
        for p in lightly:
            assert not any(abs(p - c) < 1e-3 * abs(p) for c in cz)
    if name == "rhp_zero":
        z = max(z.real for z in g.zeros)   # (3.76 − 2s)/((s + 1.06)(s + 4)): zero at 1.88
        assert z == pytest.approx(1.88, rel=1e-6)
        assert d.specs.wc_max == pytest.approx(z / 2, rel=1e-6)   # ω_c ≲ z/2
        assert d.margins.crossover <= d.specs.wc_max
    if name == "cubic_actuator":
        ms = d.max_step
        assert ms.failing is not None and ms.amplitude > 0.5
        # the search's boundary is real: simulate just beyond it ourselves
        tr = simulate_closed_loop(a.op, d.controller, reference=1.2 * ms.failing, t_final=30,
                             points=4001)
        f = step_figures(tr.t, tr.outputs["y"] - 1.0, amplitude=1.2 * ms.failing, band=0.05)
        assert not (f.settling_time <= 3 and f.overshoot <= 0.05)
        assert "v ranges over" in ms.reason


def test_unreachable_settling_time_with_rhp_zero_is_explained():
    a = _prep(PLANTS / "rhp_zero.toml")
    req = Requirements(settling_time=0.5, settling_band=0.05, overshoot=0.05,
                       tracking="step", reference=0.5)
    d = design(a, requirements=req, verify_nonlinear=False)
    assert not d.specs.feasible
    assert any("right-half-plane zero" in c for c in d.specs.conflicts)
    assert not d.meets
    assert d.verdict.startswith("DOES NOT MEET")
    # the best attempt really misses: its linear settling time exceeds 0.5 s
    assert d.linear.figures["settling_time"] > 0.5


def test_cartpole_upright_state_feedback_rejects_a_push():
    a = _prep(ROOT / "examples" / "cartpole.toml")
    d = design(a)
    assert d.structure == "state-feedback"
    assert d.controller.inputs == ("r", "y", "p")
    assert all(p.real < 0 for p in d.poles)     # cart modes included
    req = a.model.sections.requirements
    tr = simulate_closed_loop(a.op, d.controller, reference=0.0, t_final=15,
                         disturbance={"w": 1.0}, points=3001)
    assert tr.ok
    th = tr.outputs["y"]
    peak = np.max(np.abs(th))
    late = tr.t >= req.settling_time
    # θ back within 2 % of its peak deviation after 3 s; cart stays bounded
    assert np.max(np.abs(th[late])) <= req.settling_band * peak
    assert np.max(np.abs(tr.states["x"])) < 10
    # Regulation has no reference step: the linear verification is the same
    # disturbance step on the linear loop (JSON "linear"), close to the nonlinear one.
    from setpoint.design.render import to_json
    doc = to_json(d)
    assert doc["linear"]["amplitude"] == doc["nonlinear"]["amplitude"]
    assert doc["linear"]["meets"] is True
    assert abs(doc["linear"]["peak"] - doc["nonlinear"]["peak"]) <= 0.02 * doc["nonlinear"]["peak"]
    # ...and the largest disturbance step the nonlinear loop still rejects was searched.
    nl = doc["nonlinear"]
    assert nl["max_amplitude_meeting"] >= nl["amplitude"] > 0
    assert d.max_step is not None and d.max_step.runs > 1


def test_theta_only_cartpole_is_refused_with_a_reason():
    text = (ROOT / "examples" / "cartpole.toml").read_text()
    text = text.replace('outputs = ["y = theta", "p = x"]', 'outputs = ["y = theta"]')
    text = text.replace('\np = "m"\n', "\n")     # its unit goes with the output (a stale one is an error)
    a = analysis_for_design(setpoint.model_from_text(text))
    with pytest.raises(DesignError, match="cannot be seen from the measured outputs"):
        design(a)


def test_maglev_design_meets_on_the_nonlinear_model_with_sane_effort():
    # examples/maglev.toml: unstable (pole at 44.3 rad/s), settling ≤ 0.5 s (2 %),
    # overshoot ≤ 10 %, reference step 1 mm.  The refinement used to buy speed without
    # limit (crossover 253 rad/s, peak |δu| ≈ 1e5 V) and the nonlinear run blew up.
    from setpoint.sim import simulate_closed_loop
    from setpoint.response import meets

    a = _prep(ROOT / "examples" / "maglev.toml")
    req = a.model.sections.requirements
    d = design(a, verify_nonlinear=False)
    assert all(p.real < 0 for p in d.poles)
    ybar, ubar = 0.01, a.op.values["V"]      # fixed gap z = 0.01 m; ū = R·i = 15.66 V
    assert ubar == pytest.approx(15.66, rel=1e-3)
    tr = simulate_closed_loop(a.op, d.controller, reference=req.reference,
                              t_final=10 * req.settling_time, points=5001)
    assert tr.ok, tr.message
    f = step_figures(tr.t, tr.outputs["y"] - ybar, amplitude=req.reference, band=req.settling_band)
    assert meets(f, req), f
    assert f.settling_time <= req.settling_time and f.overshoot <= req.overshoot, f
    peak = float(np.max(np.abs(tr.inputs["V"] - ubar)))
    assert peak < 20 * abs(ubar), peak


def test_objective_does_not_reward_margin_beyond_the_target():
    from setpoint.design.refine import TARGET, objective
    # settling met 2× or 40× over: the same requirement part of the objective
    v2, _ = objective({"settling_time": 0.5, "overshoot": 0.3}, 1.2, math.nan)
    v40, _ = objective({"settling_time": 0.025, "overshoot": 0.3}, 1.2, math.nan)
    assert 0.5 < TARGET and v2 == v40
    # then effort decides: 1000× the natural effort loses to 2×
    lo, _ = objective({"settling_time": 0.5}, 1.2, 2.0)
    hi, _ = objective({"settling_time": 0.025}, 1.2, 1000.0)
    assert lo < hi
    # and a missed requirement loses to any met one, whatever the effort
    miss, _ = objective({"settling_time": 1.05}, 1.1, 1.0)
    met, _ = objective({"settling_time": 0.9, "sensitivity_peak": 0.95}, 1.9, 1e9)
    assert met < miss
