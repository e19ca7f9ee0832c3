"""The compiled sampled-data loop (setpoint.sim.sampled) against an independent
SciPy loop written in the tests (tests/sampled_reference.py): the plant by hand,
solve_ivp between samples, the controller discretized with SciPy's cont2discrete."""

from pathlib import Path

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete

import setpoint
from setpoint import controller as ctl
from setpoint.equilibrium import find_operating_point
from setpoint.errors import ModelError
from setpoint.hardware import Actuator, DeadTime, Hardware, Sampling, Sensor
from setpoint.sim.sampled import AntiWindup, DiscreteLaw, simulate_sampled

from .sampled_reference import maglev_plant, reference_loop, rov_plant, tank_plant

ROOT = Path(__file__).resolve().parents[1]
TIGHT = dict(rtol=1e-12, atol=1e-12)


def setup(path, plant):
    model = setpoint.load_model(path)
    op = find_operating_point(model)
    K = ctl.from_model(model)
    return model, op, K, plant(op.values)


@pytest.fixture(scope="module")
def rov():
    return setup(ROOT / "examples" / "rov.toml", rov_plant)


@pytest.fixture(scope="module")
def tank():
    return setup(ROOT / "tests" / "plants" / "hardware" / "pi_tank.toml", tank_plant)


def scipy_law(K, Ts) -> DiscreteLaw:
    Ad, Bd, Cd, Dd, _ = cont2discrete((K.system.A, K.system.B, K.system.C, K.system.D), Ts, method="bilinear")
    return DiscreteLaw(Ad, Bd, Cd, Dd, K.inputs, K.outputs, Ts)


def compare(model, op, K, plant, hw, *, t_final, reference, law=None, aw=None, **ref_kw):
    law = law or scipy_law(K, hw.sampling.sample_time)
    run = simulate_sampled(op, law, hw, reference=reference, t_final=t_final,
                           points=int(t_final / law.dt) + 1, anti_windup=aw, **TIGHT)
    assert run.ok, run.trajectory.message
    u, y = model.input_names[0], model.output_names[0]
    x0 = [op.values[s] for s in model.state_names]
    ybar = plant[1](x0, [op.values[u]])[0]
    times, cmds, raws = reference_loop(*plant, x0, law, t_final=t_final, ubar=op.values[u],
                                       ybar=ybar, reference=reference, **ref_kw)
    assert run.sample_times == pytest.approx(times, abs=1e-12)
    return run, cmds, raws


@pytest.mark.slow
def test_rov_sampled_equals_scipy_loop(rov):
    model, op, K, plant = rov
    hw = Hardware(sampling=Sampling(0.1))
    run, cmds, _ = compare(model, op, K, plant, hw, t_final=30, reference=1.0)
    scale = np.max(np.abs(cmds))
    assert np.max(np.abs(run.commands[:, 0] - cmds)) < 1e-8 * scale
    # the held command is what the plant got: the recorded input at each sample
    assert run.trajectory.inputs["F"] == pytest.approx(run.commands[:, 0], rel=0, abs=1e-9)


@pytest.mark.slow
def test_rov_with_delays_quantization_and_rate_equals_scipy_loop(rov):
    model, op, K, plant = rov
    hw = Hardware(actuators=(Actuator("F", rate=20000.0, resolution=0.5),),
                  sensors=(Sensor("y", 1e-3),), sampling=Sampling(0.1, computation_delay=1),
                  delays=(DeadTime("F", 0.037), DeadTime("y", 0.25)))
    run, cmds, _ = compare(model, op, K, plant, hw, t_final=20, reference=1.0, rate=20000.0,
                           ures=0.5, yres=1e-3, comp_delay=1, udelay=0.037, ydelay=0.25)
    assert np.max(np.abs(run.commands[:, 0] - cmds)) < 1e-8 * np.max(np.abs(cmds))
    # the rate limit held: |u[k] - u[k-1]| <= rate*Ts (plus half a quantization step)
    assert np.max(np.abs(np.diff(run.commands[:, 0]))) <= 20000.0 * 0.1 + 0.5
    assert np.allclose(run.commands[:, 0] / 0.5, np.round(run.commands[:, 0] / 0.5))


@pytest.mark.parametrize("aw", [None, "back-calculation", "conditional"])
@pytest.mark.slow
def test_saturating_pi_tank_equals_scipy_loop(tank, aw):
    model, op, K, plant = tank
    hw = Hardware(actuators=(Actuator("q", min=0.0, max=0.6),), sampling=Sampling(0.05))
    law = scipy_law(K, 0.05)
    gain = np.full((law.order, 1), 0.5) if aw == "back-calculation" else None
    windup = AntiWindup(aw, gain) if aw else None
    run, cmds, raws = compare(model, op, K, plant, hw, t_final=30, reference=0.5, law=law,
                              aw=windup, umin=0.0, umax=0.6, antiwindup=aw, gain=gain)
    assert run.saturated
    assert np.max(np.abs(run.commands[:, 0] - cmds)) < 1e-8
    assert np.max(np.abs(run.unlimited[:, 0] - raws)) < 1e-8 * np.max(np.abs(raws))
    assert run.commands.max() == 0.6


def test_anti_windup_shortens_the_saturated_step(tank):
    # without it the integrator winds up while the pump is at 0.6 and the level
    # overshoots; both anti-windup methods overshoot less
    model, op, K, _ = tank
    hw = Hardware(actuators=(Actuator("q", min=0.0, max=0.6),), sampling=Sampling(0.05))
    law = scipy_law(K, 0.05)

    def overshoot(aw):
        run = simulate_sampled(op, law, hw, reference=0.5, t_final=40, points=801,
                               anti_windup=aw)
        return run.trajectory.outputs["y"].max() - 1.5
    plain = overshoot(None)
    assert plain > 0.05
    assert overshoot(AntiWindup("conditional")) < 0.5 * plain
    assert overshoot(AntiWindup("back-calculation", np.full((law.order, 1), 1.0))) < 0.5 * plain


@pytest.mark.slow
def test_maglev_sampled_equals_scipy_loop():
    model, op, K, plant = setup(ROOT / "tests" / "plants" / "hardware" / "maglev_lead.toml",
                                maglev_plant)
    hw = Hardware(sampling=Sampling(0.001))
    run, cmds, _ = compare(model, op, K, plant, hw, t_final=0.3, reference=0.001)
    assert np.max(np.abs(run.commands[:, 0] - cmds)) < 1e-8 * np.max(np.abs(cmds))
    y = run.trajectory.outputs["y"]
    # it holds the ball (a type-0 loop, off the reference by its static error)
    assert 0.009 < y.min() and y.max() < 0.016


def test_a_continuous_controller_is_discretized_at_the_hardware_sample_time(rov):
    model, op, K, _ = rov
    hw = Hardware(sampling=Sampling(0.1))
    a = simulate_sampled(op, K, hw, reference=1.0, t_final=5, points=51)
    b = simulate_sampled(op, scipy_law(K, 0.1), hw, reference=1.0, t_final=5, points=51)
    assert np.allclose(a.commands, b.commands, rtol=1e-12, atol=1e-9)


def test_a_law_at_another_sample_time_is_refused(rov):
    model, op, K, _ = rov
    with pytest.raises(ModelError, match="samples every"):
        simulate_sampled(op, scipy_law(K, 0.1), Hardware(sampling=Sampling(0.05)),
                         reference=1.0, t_final=1)
    with pytest.raises(ModelError, match="needs a sample time"):
        simulate_sampled(op, K, Hardware(), reference=1.0, t_final=1)


def test_a_delay_on_a_signal_outside_the_loop_is_refused(rov):
    model, op, K, _ = rov
    hw = Hardware(sampling=Sampling(0.1), delays=(DeadTime("F_L", 0.2),))
    with pytest.raises(ModelError, match="neither drives nor measures"):
        simulate_sampled(op, K, hw, reference=1.0, t_final=1)


def test_the_integrator_stops_at_every_sample(rov):
    # a sample instant between two output points: the recorded input switches
    # exactly there (the grid point right after it holds the new command)
    model, op, K, _ = rov
    hw = Hardware(sampling=Sampling(0.1))
    run = simulate_sampled(op, K, hw, reference=1.0, t_final=1.0, t_eval=np.linspace(0, 1, 31))
    t, F = run.trajectory.t, run.trajectory.inputs["F"]
    for j, tj in enumerate(t):
        k = int(math.floor(tj / 0.1 + 1e-9))
        assert F[j] == run.commands[k, 0]


def test_the_evaluator_reads_the_same_run_between_points(rov):
    from setpoint.sim.sampled import sampled_evaluator
    model, op, K, _ = rov
    hw = Hardware(sampling=Sampling(0.1))
    run = simulate_sampled(op, K, hw, reference=1.0, t_final=10, points=101)
    ybar = run.trajectory.outputs["y"][0]
    dy, du = sampled_evaluator(op, K, hw, 1.0, "y", ybar, "F")(run.trajectory.t[1:51])
    assert dy == pytest.approx(run.trajectory.outputs["y"][1:51] - ybar, abs=1e-12)
    assert du == pytest.approx(run.trajectory.inputs["F"][1:51] - op.values["F"], abs=1e-9)


@pytest.mark.slow
def test_continuous_loop_saturates_inside_the_rhs_like_scipy(tank):
    # a continuous PI on the tank, the pump within [0, 0.6]: setpoint's compiled closed
    # loop against solve_ivp of the plant and the controller's states, u clipped
    from scipy.integrate import solve_ivp
    from setpoint.sim import simulate_closed_loop
    model, op, K, (f, h) = tank
    hw = Hardware(actuators=(Actuator("q", min=0.0, max=0.6),))
    tr = simulate_closed_loop(op, K, reference=0.5, t_final=30, points=301, hardware=hw,
                              rtol=1e-10, atol=1e-12)
    assert tr.ok and tr.inputs["q"].max() == 0.6
    ubar, ybar, n = op.values["q"], 1.0, K.order
    k = K.system

    def u_of(z):
        v = np.array([0.5, h(z[:1], None)[0] - ybar])
        return min(max(ubar + float((k.C @ z[1:] + k.D @ v)[0]), 0.0), 0.6), v

    def rhs(t, z):
        u, v = u_of(z)
        return np.concatenate([f(t, z[:1], [u]), k.A @ z[1:] + k.B @ v])
    sol = solve_ivp(rhs, (0, 30), np.r_[1.0, np.zeros(n)], method="DOP853", rtol=1e-11,
                    atol=1e-12, t_eval=tr.t)
    assert np.max(np.abs(sol.y[0] - tr.outputs["y"])) < 1e-7
    free = simulate_closed_loop(op, K, reference=0.5, t_final=30, points=301)
    assert free.inputs["q"].max() > 0.7           # without the limit it asks for more


def test_continuous_loop_refuses_what_only_a_sampled_loop_runs(tank):
    from setpoint.sim import simulate_closed_loop
    model, op, K, _ = tank
    for hw in (Hardware(actuators=(Actuator("q", rate=1.0),)), Hardware(sampling=Sampling(0.1)),
               Hardware(sensors=(Sensor("y", 0.01),))):
        with pytest.raises(ModelError, match="sampled-data loop"):
            simulate_closed_loop(op, K, reference=0.5, t_final=1, hardware=hw)


@pytest.mark.slow
def test_simulate_runs_a_sampled_model_in_the_sampled_loop(write_model):
    # the model file's [controller] sample_time and [actuator.q]: `simulate` runs the
    # sampled-data loop with them (a held, saturated command), not the ideal one
    text = (ROOT / "tests" / "plants" / "hardware" / "pi_tank.toml").read_text()
    text = text.replace("[controller]", "[actuator.q]\nmin = 0\nmax = 0.6\n\n[controller]\n"
                        "sample_time = 0.5")
    model = setpoint.load_model(write_model(text))
    run = setpoint.simulate(model, closed_loop=True, reference=0.5, points=301)
    assert run.ok and "sampled-data" in run.title
    q, t = run.trajectory.inputs["q"], run.trajectory.t
    assert q.max() == 0.6
    k = np.floor(t / 0.5 + 1e-9)
    for j in range(len(t) - 1):
        if k[j] == k[j + 1]:
            assert q[j] == q[j + 1]              # held between samples
    assert run.figures["settling_time"] is not None


def test_a_batch_on_threads_equals_the_runs_one_by_one(rov):
    from setpoint.sim.sampled import sampled_closed_loop_batch
    model, op, K, _ = rov
    hw = Hardware(actuators=(Actuator("F", min=-3000, max=3000),), sampling=Sampling(0.1))
    refs = [0.5, 1.0, 2.0, 5.0]
    many = sampled_closed_loop_batch(op, K, hw, references=refs, t_final=10, threads=2)
    alone = [simulate_sampled(op, K, hw, reference=r, t_final=10) for r in refs]
    for a, b in zip(many, alone):
        assert np.array_equal(a.commands, b.commands)
        assert np.array_equal(a.trajectory.outputs["y"], b.trajectory.outputs["y"])


def test_a_sweep_saturates_at_the_actuator_and_refuses_a_sampled_model(write_model):
    text = (ROOT / "tests" / "plants" / "hardware" / "pi_tank.toml").read_text()
    limited = text.replace("[controller]", "[actuator.q]\nmin = 0\nmax = 0.6\n\n[controller]")
    model = setpoint.load_model(write_model(limited, "limited.toml"))
    from setpoint.workflow import sweep_plan
    plan, nominal, op = sweep_plan(model, closed_loop=True, controller=ctl.from_model(model))
    runs = plan.run([{"a": 0.1}, {"a": 0.12}], np.linspace(0, 30, 301),
                    setpoint.sim.core.Options(), references=[0.5, 0.5])
    assert all(r.ok for r in runs) and max(r.inputs["q"].max() for r in runs) == 0.6
    sampled = limited.replace("[controller]", "[controller]\nsample_time = 0.1")
    model = setpoint.load_model(write_model(sampled, "sampled.toml"))
    with pytest.raises(ModelError, match="sampled-data loop"):
        sweep_plan(model, closed_loop=True, controller=ctl.from_model(model))


def test_the_continuous_loop_refuses_a_discrete_controller(rov):
    from dataclasses import replace
    from setpoint.lti import TimeBase
    from setpoint.sim import simulate_closed_loop
    model, op, K, _ = rov
    law = scipy_law(K, 0.1)
    Kd = replace(K, system=replace(K.system, A=law.A, B=law.B, C=law.C, D=law.D,
                                   timebase=TimeBase(0.1)))
    with pytest.raises(ModelError, match="discrete controller"):
        simulate_closed_loop(op, Kd, reference=1.0, t_final=1)
    # the sampled loop takes it as it is (no second discretization)
    run = simulate_sampled(op, Kd, Hardware(), reference=1.0, t_final=5)
    ref = simulate_sampled(op, law, Hardware(sampling=Sampling(0.1)), reference=1.0, t_final=5)
    assert np.array_equal(run.commands, ref.commands)
