"""The compiled simulation core against the reference runs and failing models."""

from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint.expr import TIME, heaviside
from setpoint.sim import simulate, simulate_batch

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def cartpole():
    return setpoint.load_model(EXAMPLES / "cartpole.toml")


def write(tmp_path, text, name="m.toml"):
    p = tmp_path / name
    p.write_text(text)
    return setpoint.load_model(p)


def test_cartpole_run1_matches_reference_table(cartpole):
    # tests/seed-reference.md, cart-pole run 1 (DOP853, rtol 1e-11): t, theta, theta', x, x'
    table = [(1, 3.310921, 9.208462, 0.446885, 0.496511),
             (5, 4.222026, 7.458806, 11.323538, 4.385787),
             (10, 6.016224, -0.685946, 45.442554, 9.060834),
             (20, 0.472350, 2.532498, 181.838863, 18.284327)]
    tr = simulate(cartpole, t_final=20, inputs={"F": 1}, initial={"theta": 0},
                  t_eval=[0] + [row[0] for row in table], rtol=1e-10, atol=1e-12)
    assert tr.ok, tr.message
    for i, (t, th, thd, x, xd) in enumerate(table, 1):
        got = [tr.states["theta"][i], tr.states["theta'"][i], tr.states["x"][i],
               tr.states["x'"][i]]
        for g, want in zip(got, (th, thd, x, xd)):
            assert abs(g - want) <= 2e-4 * abs(want), (t, g, want)


def test_cartpole_phase_run_stays_in_stated_ranges(cartpole):
    # tests/seed-reference.md, phase-plane run: F=0, theta0=pi/5, 20 s
    tr = simulate(cartpole, t_final=20, inputs={"F": 0}, initial={"theta": np.pi / 5},
                  points=20001, rtol=1e-10, atol=1e-12)
    assert tr.ok
    th, x = tr.states["theta"], tr.states["x"]
    assert th.min() >= 0.628319 - 1e-6 and th.max() <= 5.654867 + 1e-6
    assert th.max() > 5.65 and th.min() < 0.6284       # it swings all the way round
    assert x.min() == pytest.approx(-0.072172, abs=2e-5)
    assert x.max() == pytest.approx(0.018737, abs=2e-5)
    end = {"theta": 4.344599, "theta'": -6.811758, "x": -0.069132, "x'": 0.111327}
    for k, v in end.items():
        assert tr.states[k][-1] == pytest.approx(v, rel=2e-4), k


def test_parameters_and_constant_inputs_vary_without_recompiling(cartpole):
    runs = simulate_batch(cartpole, [{"m": 0.3}, {"F": 2.0}, {}], t_final=2,
                          inputs={"F": 1}, points=21)
    assert all(r.ok for r in runs)
    # F = 2 doubles the initial acceleration of the cart: x ≈ F t²/(2(M+m)) at first
    assert runs[1].states["x"][1] == pytest.approx(2 * runs[2].states["x"][1], rel=1e-2)
    assert runs[0].parameters == {"m": 0.3}
    assert not np.allclose(runs[0].states["theta"], runs[2].states["theta"])


def test_step_input_is_exact_at_its_breakpoint(tmp_path):
    m = write(tmp_path, 'name = "ramp"\n[model]\ninputs = ["u"]\n'
                        'equations = ["x\' = u"]\noutputs = ["y = x"]\n')
    tr = simulate(m, t_final=3, inputs={"u": 2 * heaviside(TIME - 1.25)}, points=301)
    assert tr.ok
    exact = 2 * np.maximum(tr.t - 1.25, 0)
    assert np.max(np.abs(tr.states["x"] - exact)) < 1e-12
    assert tr.inputs["u"][0] == 0 and tr.inputs["u"][-1] == 2


BLOW = """name = "blow-up"
[parameters]
a = 1
[model]
inputs = ["u"]
equations = ["x' = a*x^2 + u"]
outputs = ["y = x"]
"""


def test_finite_time_blow_up_is_a_failed_run_with_its_time(tmp_path):
    m = write(tmp_path, BLOW)
    tr = simulate(m, t_final=3, initial={"x": 1})       # x = 1/(1 - t)
    assert not tr.ok
    assert tr.failed_at == pytest.approx(1.0, abs=1e-3)
    assert "blow-up" in tr.message or "step size" in tr.message
    assert tr.t[-1] < 1.0 and np.all(np.isfinite(tr.states["x"]))
    with pytest.raises(setpoint.errors.SolverError, match="failed at t = 1"):
        tr.raise_if_failed()


def test_a_batch_goes_on_after_failures(tmp_path):
    m = write(tmp_path, BLOW)
    runs = simulate_batch(m, [{"a": a} for a in (1, -1, 0.2, 0.5)], t_final=3,
                          initial={"x": 1})
    assert [r.ok for r in runs] == [False, True, True, False]
    assert runs[3].failed_at == pytest.approx(2.0, abs=1e-3)     # 1/(1 - t/2)
    assert runs[1].states["x"][-1] == pytest.approx(1 / (1 + 3), rel=1e-5)


def test_nan_from_sqrt_of_a_negative_is_reported(tmp_path):
    m = write(tmp_path, 'name = "sqrt"\n[model]\ninputs = ["u"]\n'
                        'equations = ["x\' = -1 + u", "v\' = sqrt(x)"]\noutputs = ["y = v"]\n')
    tr = simulate(m, t_final=3, initial={"x": 1})       # x = 1 - t < 0 after t = 1
    assert not tr.ok
    assert "NaN" in tr.message
    assert tr.failed_at == pytest.approx(1.0, abs=1e-6)
    assert np.all(np.isfinite(tr.states["v"]))


def test_scipy_fallback_agrees_and_reports_failures(cartpole, tmp_path, monkeypatch):
    # the path taken when no C compiler is found
    monkeypatch.setenv("SETPOINT_SIM_BACKEND", "scipy")
    tr = simulate(cartpole, t_final=1, inputs={"F": 1}, t_eval=[0, 1], rtol=1e-10, atol=1e-12)
    assert tr.ok
    assert tr.states["theta"][1] == pytest.approx(3.310921, rel=2e-4)  # tests/seed-reference.md run 1
    m = write(tmp_path, 'name = "sqrt"\n[model]\ninputs = ["u"]\n'
                        'equations = ["x\' = -1 + u", "v\' = sqrt(x)"]\noutputs = ["y = v"]\n')
    bad = simulate(m, t_final=3, initial={"x": 1})
    assert not bad.ok and "NaN" in bad.message
    assert bad.failed_at == pytest.approx(1.0, abs=1e-6)
