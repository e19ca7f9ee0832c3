"""python-control both ways (issue 11, "Python users"): to_control() on a linear
model, a transfer function and a controller keeps the signal names and the
dynamics; a python-control or SciPy LTI object, or a transfer function in s as
text, is a controller that design, simulate and the CLI check.  The referee is
python-control itself (its stability_margins and frequency responses)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import setpoint

from .conftest import run_cli
from .test_api import analysis, checked, spring, spring_file  # noqa: F401 (fixtures)

control = pytest.importorskip("control")
ROOT = Path(__file__).resolve().parents[1]
W = np.array([0.05, 0.3, 1.0, 4.0, 25.0])          # rad/s, across the crossovers


@pytest.fixture(scope="module")
def rov():
    a = setpoint.analyze(setpoint.load_model(ROOT / "examples" / "rov.toml"))
    return a, setpoint.design_controller(a)


def response(sys_, w) -> np.ndarray:
    """The frequency response of a SISO python-control system at w (rad/s)."""
    return np.array([complex(sys_(1j * x)) for x in w])


def loop_margins(design, G_measured):
    """python-control's margins of the loop broken at the plant input, L = −K_y G
    (setpoint's controller is δu = K_r r + K_y δy)."""
    K = design.controller.to_control()
    L = -K[0, 1] * G_measured
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
    return gm, pm, wgc


# ------------------------------------------------------------------ setpoint → python-control
def test_linear_model_keeps_names_and_matrices(analysis):
    lin = analysis.linear
    sys_ = lin.to_control()
    assert isinstance(sys_, control.StateSpace)
    assert sys_.state_labels == ["x", "x'"]
    assert sys_.input_labels == ["u"] and sys_.output_labels == ["y"]
    assert np.array_equal(sys_.A, lin.A) and np.array_equal(sys_.B, lin.B)
    assert np.array_equal(sys_.C, lin.C) and np.array_equal(sys_.D, lin.D)


def test_transfer_function_has_the_same_frequency_response(analysis):
    g = analysis.tf("u", "y")
    G = g.to_control()
    assert isinstance(G, control.TransferFunction)
    assert G.input_labels == ["u"] and G.output_labels == ["y"]
    assert response(G, W) == pytest.approx(np.array([g(1j * x) for x in W]), rel=1e-12)


def test_controller_keeps_its_signal_names_and_dynamics(checked):
    K = checked.controller
    sys_ = K.to_control()
    assert sys_.input_labels == ["r", "y"] and sys_.output_labels == ["u"]
    # the model's C(s) = 2 (1 + s)/s in unity feedback: δu = C (r − δy)
    C = np.array([2 * (1 + 1j * x) / (1j * x) for x in W])
    assert response(sys_[0, 0], W) == pytest.approx(C, rel=1e-12)
    assert response(sys_[0, 1], W) == pytest.approx(-C, rel=1e-12)


@pytest.mark.slow
def test_rov_margins_through_python_control_equal_setpoints(rov):
    a, d = rov
    gm, pm, wgc = loop_margins(d, a.tf("F", "y").to_control())
    m = d.margins
    assert pm == pytest.approx(m.phase_margin, rel=1e-6)
    assert wgc == pytest.approx(m.crossover, rel=1e-6)
    assert gm == pytest.approx(m.gain_margin, rel=1e-6) or not np.isfinite(m.gain_margin)


def test_without_python_control_the_error_says_what_to_install(analysis, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(setpoint.MissingDependencyError, match="needs control") as info:
        analysis.tf("u", "y").to_control()
    assert isinstance(info.value, ImportError)
    assert "setpoint[control]" in info.value.hint


# ------------------------------------------------------------------ python-control → setpoint
def test_a_python_control_state_space_round_trips(checked):
    K = checked.controller
    back = setpoint.as_controller(K.to_control(), checked.analysis.model)
    assert back.inputs == K.inputs and back.outputs == K.outputs
    for name in "ABCD":
        assert np.array_equal(getattr(back.system, name), getattr(K.system, name)), name


@pytest.mark.parametrize("make", [
    lambda: control.tf([2.0, 2.0], [1.0, 0.0]),
    lambda: control.ss(control.tf([2.0, 2.0], [1.0, 0.0])),
    lambda: __import__("scipy.signal", fromlist=["lti"]).lti([2.0, 2.0], [1.0, 0.0]),
    lambda: "2*(1 + s)/s",
], ids=["control-tf", "control-ss", "scipy-lti", "text"])
def test_an_lti_controller_is_checked_like_the_models_own(analysis, checked, make):
    d = setpoint.design_controller(analysis, controller=make())
    assert d.checked_only
    assert d.margins.phase_margin == pytest.approx(checked.margins.phase_margin, rel=1e-9)
    assert d.margins.crossover == pytest.approx(checked.margins.crossover, rel=1e-9)
    assert d.meets == checked.meets


def test_simulate_closes_the_loop_with_a_python_control_controller(analysis, checked):
    ours = setpoint.simulate(checked)
    theirs = setpoint.simulate(analysis, controller=control.tf([2.0, 2.0], [1.0, 0.0]))
    assert theirs.figures["settling_time"] == pytest.approx(ours.figures["settling_time"],
                                                            rel=1e-6)
    assert theirs["y"] == pytest.approx(ours["y"], rel=1e-6, abs=1e-9)


def test_a_discrete_time_controller_is_refused(analysis):
    with pytest.raises(setpoint.ModelError, match="discrete-time"):
        setpoint.design_controller(analysis, controller=control.tf([1.0], [1.0, -0.5], 0.1))


def test_a_mimo_controller_without_names_is_refused(analysis):
    K = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]])
    with pytest.raises(setpoint.ModelError, match="needs its signals named"):
        setpoint.as_controller(K, analysis.model)


def test_a_transfer_function_text_is_parsed_not_evaluated(analysis):
    for hostile in ("__import__('os').system('true')*s", "__import__(os)*s", "s.__class__"):
        with pytest.raises(setpoint.ModelError):
            setpoint.as_controller(hostile, analysis.model)
    with pytest.raises(setpoint.ModelError, match="q: not s or a parameter") as info:
        setpoint.as_controller("12*(q + 1)/s", analysis.model)
    assert "transfer function in s" in info.value.hint
    K = setpoint.as_controller("k*(1 + s)/s", analysis.model)      # a parameter, k = 2
    C = K.transfer_function
    assert C.num == pytest.approx((2.0, 2.0)) and C.den == pytest.approx((1.0, 0.0))


# ------------------------------------------------------------------ the CLI
def test_cli_design_checks_a_transfer_function_in_s(spring_file, checked):
    res = run_cli("design", spring_file, "--controller", "2*(s + 1)/s", "--json")
    doc = json.loads(res.stdout)
    assert doc["designed"] is False
    assert doc["margins"]["phase_margin_deg"] == pytest.approx(
        checked.to_json()["margins"]["phase_margin_deg"], rel=1e-9)


def test_cli_simulate_takes_a_transfer_function_in_s(spring_file, checked):
    res = run_cli("simulate", spring_file, "--closed-loop", "--controller", "2*(s + 1)/s",
                  "--json")
    assert res.returncode in (0, 1), res.stderr
    doc = json.loads(res.stdout)
    assert doc["step"]["settling_time"] == pytest.approx(
        setpoint.simulate(checked).figures["settling_time"], rel=1e-9)


def test_cli_controller_neither_file_nor_transfer_function(spring_file):
    res = run_cli("design", spring_file, "--controller", "12*(q + 1)/s")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "--controller" in res.stderr and "transfer function in s" in res.stderr


@pytest.mark.slow
def test_write_report_checks_a_python_control_controller(analysis, tmp_path):
    setpoint.write_report(analysis, tmp_path, controller=control.tf([2.0, 2.0], [1.0, 0.0]))
    text = (tmp_path / "report.md").read_text()
    assert "checked, not designed" in text
