"""Designs for plants a user might bring (tests/plants/), each checked by
simulating the NONLINEAR model in closed loop with the designed controller; the
designer's own verdict is not trusted."""

from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint.design.designer import analysis_for_design, design
from setpoint.sim import simulate_closed_loop
from setpoint.response import step_figures

from .reference_loop import simulated_step_meets

pytestmark = pytest.mark.slow      # a design per test (20-180 s each)

PLANTS = Path(__file__).resolve().parent / "plants"


def _prep(name):
    return analysis_for_design(setpoint.load_model(PLANTS / f"{name}.toml"))


def _ybar(a, out):
    return float(a.linear.y_bar[list(a.linear.outputs).index(out)])


def test_cart_position_is_controlled_with_the_angle_measured_too():
    # cartpole_position.toml: from F to the cart position a pole at +6.74 and a
    # zero at +5.72; a loop on p alone cannot stabilize robustly, but the angle (also
    # measured) does not share the zero.  The controller must read both.
    a = _prep("cartpole_position")
    d = design(a, verify_nonlinear=False)
    assert d.specs.feasible, d.specs.conflicts
    assert d.controller.inputs == ("r", "p", "th")
    assert all(p.real < 0 for p in d.poles)
    simulated_step_meets(a, d)


def _recovery(a, d, name, amount):
    """A disturbance step on the nonlinear loop (reference held): the time after which
    the output stays within settling_band × its peak deviation of its final value."""
    req = a.model.sections.requirements
    out = req.output or a.model.output_names[0]
    tr = simulate_closed_loop(a.op, d.controller, reference=0.0, t_final=10 * req.settling_time,
                         disturbance={name: amount}, points=4001)
    assert tr.ok, tr.message
    dy = tr.outputs[out] - _ybar(a, out)
    peak = np.max(np.abs(dy))
    assert peak > 0 and abs(dy[-1]) <= req.settling_band * peak     # integral action
    outside = np.flatnonzero(np.abs(dy - dy[-1]) > req.settling_band * peak)
    return float(tr.t[outside[-1] + 1]) if outside.size else 0.0


def test_dc_motor_rejects_a_load_torque_within_the_settling_time():
    # dc_motor_speed.toml: a PI zero on the slow mechanical pole (-1.31 rad/s) tracks the
    # speed in 0.19 s but leaves that pole in the load-torque response: 3.2 s to recover
    # where 0.3 s is required.  The design has to weigh the declared disturbance.
    a = _prep("dc_motor_speed")
    d = design(a, verify_nonlinear=False)
    simulated_step_meets(a, d)
    assert _recovery(a, d, "T_L", 0.02) <= 0.3       # 10 % of the running torque 0.2 N m


def test_tanks_reject_the_leak_within_the_settling_time():
    # examples/tanks.toml: settling ≤ 300 s (5 %); the leak step used to take 417 s.
    a = analysis_for_design(setpoint.load_model(PLANTS.parents[1] / "examples" / "tanks.toml"))
    d = design(a, verify_nonlinear=False)
    simulated_step_meets(a, d)
    assert _recovery(a, d, "q_leak", 3e-6) <= 300


def test_a_control_bound_too_tight_for_the_settling_time_is_explained():
    # dc_motor_speed.toml with max_control = 5 V: the fastest bounded input (here V̄ + 5 V
    # held, the motor's impulse response being positive) cannot bring the speed within
    # 2 % of a 20 rad/s step in 0.3 s: the designer must say so, not claim a design.
    from dataclasses import replace

    from setpoint.controller import Controller
    from setpoint.lti import StateSpace
    a = _prep("dc_motor_speed")
    req = replace(a.model.sections.requirements, max_control=5.0)
    d = design(a, requirements=req, verify_nonlinear=False)
    assert not d.specs.feasible and not d.meets
    assert any("max_control = 5" in c for c in d.specs.conflicts), d.specs.conflicts
    assert d.verdict.startswith("DOES NOT MEET") and "conflict" in d.verdict
    # the bound is real: full positive effort from the operating point, nonlinear plant
    hold = Controller(StateSpace(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)),
                                 np.array([[5.0, 0.0]]), ("r", "y"), ("V",)))
    tr = simulate_closed_loop(a.op, hold, reference=1.0, t_final=0.3, points=301)
    assert tr.ok and tr.outputs["y"][-1] - 100.0 < 0.98 * 20


def test_steady_effort_beyond_max_control_is_a_conflict():
    # heated_tank.toml: 5 °C more at steady state needs r/|G(0)| = 814 W of heating
    from setpoint.design.specs import Limits, specifications
    a = _prep("heated_tank")
    req = a.model.sections.requirements
    sp_ = specifications(req, a.tf(), Limits(max_control=500.0))
    assert not sp_.feasible
    assert any("814.4" in c and "max_control = 500" in c for c in sp_.conflicts)
    assert specifications(req, a.tf(), Limits(max_control=900.0)).feasible


def test_meeting_beyond_a_rule_of_thumb_conflict_says_so():
    # van_de_vusse.toml asked to settle in 0.015 h: ln(1/b)/T_s = 200 rad/h against the
    # z/2 = 125 rad/h estimate of the zero at +250 — a conflict by the rules of thumb,
    # yet a controller meets.  Meeting and "infeasible" must not stand uncommented.
    from dataclasses import replace
    a = _prep("van_de_vusse")
    req = replace(a.model.sections.requirements, settling_time=0.015)
    d = design(a, requirements=req, verify_nonlinear=False)
    assert d.specs.conflicts and d.meets
    out = "y"
    tr = simulate_closed_loop(a.op, d.controller, reference=req.reference, t_final=0.15, points=4001)
    f = step_figures(tr.t, tr.outputs[out] - _ybar(a, out), amplitude=req.reference, band=req.settling_band)
    assert tr.ok and f.settling_time <= 0.015 and f.overshoot <= req.overshoot, f
    assert "rule-of-thumb" in d.verdict
    assert any("meets the requirements nonetheless" in e for e in d.explanation)


def test_regulating_against_a_constant_disturbance_gets_integral_action():
    # heated_tank.toml with tracking = "none": hold 60 °C against a colder inlet.  A
    # loop without an integrator leaves 95 % of the peak deviation for ever, which the
    # verification (output back within the band of its peak) rightly refuses.
    from dataclasses import replace
    a = _prep("heated_tank")
    req = replace(a.model.sections.requirements, tracking="none")
    d = design(a, requirements=req, verify_nonlinear=False)
    assert d.specs.controller_type == 1
    assert all(p.real < 0 for p in d.poles)
    assert _recovery(a, d, "T_in", -5.0) <= req.settling_time


def test_max_bandwidth_holds_on_the_loop_itself():
    # dc_motor_speed.toml with max_bandwidth = 24 rad/s (settling needs about 13): the
    # refinement read the crossover off a coarse grid (6 % low) and the verification did
    # not look, so a loop crossing at 25.1 rad/s was called MEETS.
    from dataclasses import replace
    a = _prep("dc_motor_speed")
    req = replace(a.model.sections.requirements, max_bandwidth=24.0)
    d = design(a, requirements=req, verify_nonlinear=False)
    # L(jω) = −K_y(jω) G_m(jω) from the controller matrices and the linearization
    K, lin = d.controller.system, a.linear
    rows = [list(lin.outputs).index(o) for o in K.inputs[1:]]
    A, B, C = (np.asarray(m, float) for m in (lin.A, lin.B, lin.C))
    B, C = B[:, [list(lin.inputs).index("V")]], C[rows]
    w = np.logspace(0, 3, 3001)
    L = np.empty(w.size, complex)
    for k, wk in enumerate(w):
        G = C @ np.linalg.solve(1j * wk * np.eye(A.shape[0]) - A, B)
        Ky = K.C @ np.linalg.solve(1j * wk * np.eye(K.order) - K.A, K.B[:, 1:]) + K.D[:, 1:]
        L[k] = -(Ky @ G)[0, 0]
    top = w[np.flatnonzero(np.abs(L) >= 1)[-1]]
    assert top <= 24.0 or not d.meets, top
    if d.meets:
        simulated_step_meets(a, d)


def test_a_disturbance_that_misses_the_output_does_not_blind_the_search():
    # w drives a state the output never sees: its "recovery" is not a requirement the
    # refinement can score (it used to read it as never settling: every candidate 541)
    text = "\n".join([
        'name = "disturbance that misses the output"', "[parameters]", "w = 0", "[model]",
        'inputs = ["u"]', 'disturbances = ["w"]', "equations = [\"x' = -x + u\", \"z' = -z + w\"]",
        'outputs = ["y = x"]', "[operating_point]", "fixed = { x = 1 }", 'solve = ["u", "z"]',
        "[requirements]", "settling_time = 1", "overshoot = 0.05", 'tracking = "step"',
        "reference = 0.1"])
    a = analysis_for_design(setpoint.model_from_text(text))
    d = design(a, verify_nonlinear=False)
    assert any(ok for _, _, ok in d.candidates), d.candidates
    assert min(score for _, score, _ in d.candidates) < 2
    simulated_step_meets(a, d)


def test_a_resonance_near_the_crossover_gets_a_notch():
    # flexible_shaft.toml: a load speed through a flexible shaft, resonance at
    # −0.65 ± 20.17j (ζ = 0.032, from the file's comment and eig(A)), ten times the
    # crossover the 2 s settling time needs.  The plain loop-shaping family cannot reach
    # it (worst ratio 3: the resonance's peak limits the gain); a notch (zeros on the
    # resonance, poles at the same ω_n with ζ = 0.7) gives a classical C(s) that meets,
    # where before only observer-based state feedback did.
    a = _prep("flexible_shaft")
    d = design(a)
    assert d.meets and d.structure == "unity", d.verdict
    zeros = sorted(d.C.zeros, key=lambda z: z.imag)
    res = [z for z in zeros if abs(z.imag) > 1]
    assert len(res) == 2 and abs(abs(res[1]) - abs(complex(-0.65, 20.17))) < 0.05
    assert abs(-res[1].real / abs(res[1]) - 0.032) < 0.003
    notch_poles = [p for p in d.C.poles if abs(p.imag) > 1]
    assert len(notch_poles) == 2
    assert all(abs(abs(p) - abs(res[1])) < 1e-6 * abs(res[1]) for p in notch_poles)
    assert all(abs(-p.real / abs(p) - 0.7) < 1e-9 for p in notch_poles)
    simulated_step_meets(a, d)                                  # the nonlinear plant, simulated here
    assert any("notch" in s.text for s in d.steps)


def test_a_notch_that_fails_on_the_nonlinear_plant_falls_back_to_state_feedback():
    # galvo_flexure.toml: ζ = 0.052 at 9.586 rad/s; the notched C(s) meets on the
    # linear model but the softening flexure shifts the resonance under a step
    # (nonlinear settling past 1 s), so the designer tries state feedback, which meets.
    a = _prep("galvo_flexure")
    d = design(a)
    assert d.meets and d.structure == "state-feedback", d.verdict
    choice = next(s.text for s in d.steps if s.title == "Choice")
    assert "notch" in choice and "nonlinear fails" in choice
    simulated_step_meets(a, d)


def test_when_every_candidate_fails_on_the_nonlinear_plant_the_weights_are_retuned_on_it():
    # ball_beam.toml: every candidate of the linear objective met on the
    # linear model and failed on the nonlinear one (the best throws the ball off the
    # beam: a blow-up); the coarse scan of state-feedback weights, checked on the
    # nonlinear model in the objective's order, finds one that meets on both
    a = _prep("ball_beam")
    d = design(a)
    assert d.meets and d.structure == "state-feedback", d.verdict
    choice = next(s.text for s in d.steps if s.title == "Choice")
    assert "observer-based state feedback: " in choice and "nonlinear fails" in choice
    assert "Chosen: observer-based state feedback, retuned on the nonlinear model" in choice
    simulated_step_meets(a, d)                                  # the nonlinear plant, simulated here
    # it meets, with little to spare: the explanation says so (no other plant here has it)
    assert d.margins.sensitivity_peak > 2 and any(e.startswith("thin margins (sensitivity peak")
                                                  for e in d.explanation)
