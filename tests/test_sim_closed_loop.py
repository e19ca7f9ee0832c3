"""ROV closed loop with the exam's controller (the model's [controller] section)."""

from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint import controller as ctl
from setpoint.equilibrium import find_operating_point
from setpoint.sim import closed_loop_batch, simulate_closed_loop
from setpoint.response import meets, step_figures

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def rov():
    model = setpoint.load_model(EXAMPLES / "rov.toml")
    op = find_operating_point(model)
    return model, op, ctl.from_model(model)


def figures(tr, amplitude, band=0.05):
    dy = tr.outputs["y"] - (-np.sqrt(2))          # ȳ = −√2 (tests/seed-reference.md, ROV)
    return step_figures(tr.t, dy, amplitude=amplitude, band=band)


@pytest.mark.slow
def test_linear_closed_loop_step(rov):
    # tests/seed-reference.md, ROV: settles (5 %) in 3.83 s, 0.19 % overshoot, 25.5 % undershoot
    model, op, K = rov
    tr = simulate_closed_loop(op, K, reference=1.0, t_final=150, points=15001, linear=True)
    assert tr.ok
    f = figures(tr, 1.0)
    assert f.settling_time == pytest.approx(3.83, abs=0.02)
    assert f.overshoot == pytest.approx(0.0019, abs=0.0002)
    assert f.undershoot == pytest.approx(0.255, abs=0.002)
    assert f.steady_state_error < 1e-4


def test_nonlinear_meets_r1_to_2m_and_fails_at_5m(rov):
    # tests/seed-reference.md, ROV: meets R1 up to about 2 m (6.3 s at 2 m), fails by 5 m (22.5 s)
    model, op, K = rov
    req = model.sections.requirements
    runs = closed_loop_batch(op, K, references=[1.0, 2.0, 5.0], t_final=30, points=3001)
    assert all(r.ok for r in runs)
    f1, f2, f5 = (figures(r, a) for r, a in zip(runs, (1.0, 2.0, 5.0)))
    assert meets(f1, req) and meets(f2, req)
    assert f2.settling_time == pytest.approx(6.3, abs=0.1)
    assert not meets(f5, req)
    assert f5.settling_time == pytest.approx(22.5, abs=0.3)
    # the plant starts at rest at the operating point with u = ū
    assert runs[0].inputs["F"][0] == pytest.approx(op.values["F"] + K.system.D[0, 0] * 1.0)
    assert runs[0].states["theta"][0] == pytest.approx(np.pi / 4)


def test_closed_loop_from_rest_stays_at_rest(rov):
    model, op, K = rov
    tr = simulate_closed_loop(op, K, reference=0.0, t_final=10, points=11)
    assert tr.ok
    assert np.max(np.abs(tr.outputs["y"] + np.sqrt(2))) < 1e-9


def test_parameter_spread_and_controller_document(rov):
    model, op, K = rov
    K2 = ctl.Controller.from_json(K.to_json())
    sets = [{"M": 800.0}, {"M": 1200.0, "D": 120.0}, {}]
    runs = closed_loop_batch(op, K2, parameter_sets=sets, reference=1.0, t_final=30)
    nominal = simulate_closed_loop(op, K, reference=1.0, t_final=30)
    assert np.allclose(runs[2].outputs["y"], nominal.outputs["y"], atol=1e-9)
    assert not np.allclose(runs[0].outputs["y"], nominal.outputs["y"], atol=1e-4)
    assert [r.parameters for r in runs] == sets


def test_linear_has_no_parameters_to_vary(rov):
    model, op, K = rov
    with pytest.raises(setpoint.errors.ModelError):
        closed_loop_batch(op, K, parameter_sets=[{"M": 900.0}], t_final=10, linear=True)
