"""The ROV of the founding exam: the exam's own C(s) checked, and a designed C(s)
that meets R1 on the linear and on the nonlinear model (checked here by simulating
the nonlinear plant, not by reading the designer's verdict)."""

import math
from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint.controller import from_model
from setpoint.design import closed_loop as cloop
from setpoint.design.designer import analysis_for_design, design
from setpoint.sim import simulate_closed_loop
from setpoint.response import step_figures

from .reference_loop import step_info_agrees

pytestmark = pytest.mark.slow      # the ROV's design

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def rov():
    model = setpoint.load_model(ROOT / "examples" / "rov.toml")
    return analysis_for_design(model)


def test_exam_controller_reproduces_seed_reference(rov):
    K = from_model(rov.model, rov.op.parameter_values)
    d = design(rov, controller=K)
    m = d.margins
    # tests/seed-reference.md, ROV: GM 2.835 (9.05 dB) at 2.531 rad/s, PM 63.46° at 0.5033 rad/s
    assert m.gain_margin == pytest.approx(2.835, abs=2e-3)
    assert m.gain_margin_db == pytest.approx(9.05, abs=0.01)
    assert m.phase_crossover == pytest.approx(2.531, abs=2e-3)
    assert m.phase_margin == pytest.approx(63.46, abs=0.02)
    assert m.crossover == pytest.approx(0.5033, abs=2e-4)
    # tests/seed-reference.md, ROV: linear step settles (5 %) in 3.83 s, 0.19 % overshoot, 25.5 % undershoot
    f = d.linear.figures
    assert f["settling_time"] == pytest.approx(3.83, abs=0.02)
    assert f["overshoot"] == pytest.approx(0.0019, abs=0.0002)
    assert f["undershoot"] == pytest.approx(0.255, abs=0.002)
    step_info_agrees(d.linear, 0.05)          # python-control's step_info on the same samples
    step_info_agrees(d.nonlinear, 0.05)
    # tests/seed-reference.md, ROV: nonlinear meets R1 up to about 2 m, fails by 5 m
    assert d.nonlinear.meets
    assert 1.9 <= d.max_step.amplitude < 5.0
    assert all(p.real < 0 for p in d.poles)


def test_python_control_agrees_on_margins(rov):
    control = pytest.importorskip("control")
    K = from_model(rov.model, rov.op.parameter_values)
    P = cloop.plant_from_linear(rov.linear, "F", "y")
    g = rov.tf("F", "y")
    L = K.transfer_function.to_control() * control.tf(list(g.num), list(g.den))
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
    m = cloop.margins(P, K)
    assert m.gain_margin == pytest.approx(gm, rel=1e-6)
    assert m.phase_margin == pytest.approx(pm, rel=1e-6)
    assert m.crossover == pytest.approx(wgc, rel=1e-6)
    assert m.phase_crossover == pytest.approx(wpc, rel=1e-6)


def test_designed_controller_meets_R1_on_the_nonlinear_rov(rov):
    d = design(rov, verify_nonlinear=False)
    # the RHP zero (1.373) bounds the crossover: the design must respect ω_c ≲ z/2
    assert d.specs.wc_max == pytest.approx(1.3733 / 2, rel=1e-3)
    assert any("Right-half-plane zero" in s.title for s in d.specs.steps)
    assert d.margins.crossover <= d.specs.wc_max
    assert all(p.real < 0 for p in d.poles)
    sim = simulate_closed_loop
    ybar = -math.sqrt(2)   # tests/seed-reference.md: ȳ = −√2
    for a in (1.0, 2.0):
        tr = sim(rov.op, d.controller, reference=a, t_final=70, points=2801)
        assert tr.ok
        f = step_figures(tr.t, tr.outputs["y"] - ybar, amplitude=a, band=0.05)
        # R1 (examples/rov.toml): 5 % settling ≤ 7 s, overshoot ≤ 5 %, zero error
        assert f.settling_time <= 7.0, (a, f)
        assert f.overshoot <= 0.05, (a, f)
        assert f.steady_state_error <= 1e-3, (a, f)
