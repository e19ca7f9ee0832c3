"""setpoint.lti.StateSpace: validation, named channels, frequency response, DC gain,
python-control both ways (names kept), JSON."""

import control
import numpy as np
import pytest
import scipy.signal

from setpoint import lti
from setpoint.errors import LinearSystemError

A = np.array([[0.0, 1.0], [-2.0, -3.0]])
B = np.array([[0.0, 0.0], [1.0, 0.5]])
C = np.array([[1.0, 0.0], [0.0, 1.0]])
D = np.array([[0.0, 0.0], [0.0, 0.1]])


def plant():
    return lti.StateSpace(A, B, C, D, ("F", "w"), ("x", "v"), ("x", "x'"))


def test_matrices_are_read_only_copies():
    M = A.copy()
    sys = lti.StateSpace(M, B, C, D)
    M[0, 0] = 5.0
    assert sys.A[0, 0] == 0.0
    with pytest.raises(ValueError):
        sys.A[0, 0] = 1.0
    assert sys.inputs == ("u1", "u2") and sys.states == ("x1", "x2")
    assert sys.input_delay == (0.0, 0.0) and sys.timebase == lti.CONTINUOUS


@pytest.mark.parametrize("change", [
    {"B": np.zeros((3, 2))}, {"A": np.zeros((2, 3))}, {"D": np.zeros((2, 3))},
    {"A": np.array([[np.nan, 0], [0, 1]])}, {"inputs": ("F",)}, {"outputs": ("y", "y")},
    {"input_delay": (0.1, -1.0)}, {"output_delay": (0.1,)}])
def test_shapes_names_delays_and_finiteness_are_validated(change):
    kw = dict(A=A, B=B, C=C, D=D, inputs=("F", "w"), outputs=("x", "v"))
    kw.update(change)
    with pytest.raises(LinearSystemError):
        lti.StateSpace(**kw)


def test_frequency_response_and_dc_gain_agree_with_python_control():
    sys = plant()
    ref = control.ss(A, B, C, D)
    w = np.array([0.1, 1.0, 7.0])
    G = sys.frequency_response(w)
    assert G.shape == (3, 2, 2)
    for k, wk in enumerate(w):
        assert G[k] == pytest.approx(np.asarray(control.evalfr(ref, 1j * wk)), rel=1e-12)
    assert sys.dc_gain() == pytest.approx(np.asarray(control.dcgain(ref)), rel=1e-12)
    assert sorted(sys.poles.real) == pytest.approx([-2.0, -1.0])


def test_a_pole_at_the_origin_has_no_dc_gain():
    with pytest.raises(LinearSystemError, match="s = 0"):
        lti.StateSpace([[0.0]], [[1.0]], [[1.0]], [[0.0]]).dc_gain()


def test_a_delay_lags_the_phase():
    sys = lti.StateSpace(A, B, C, D, input_delay=(0.2, 0.0))
    plain = plant().frequency_response([2.0])
    assert sys.frequency_response([2.0])[0, :, 0] == pytest.approx(plain[0, :, 0] * np.exp(-0.4j))
    assert sys.frequency_response([2.0])[0, :, 1] == pytest.approx(plain[0, :, 1])
    with pytest.raises(LinearSystemError):
        sys.transfer_function("y1", "u1")


def test_discrete_frequency_response_is_on_the_unit_circle():
    dt = 0.05
    sys = lti.StateSpace([[0.9]], [[1.0]], [[0.1]], [[0.0]], timebase=lti.TimeBase(dt))
    z = np.exp(1j * 3.0 * dt)
    assert sys.frequency_response([3.0])[0, 0, 0] == pytest.approx(0.1 / (z - 0.9))
    assert sys.dc_gain()[0, 0] == pytest.approx(1.0)


def test_subsystem_by_names_and_one_channel_transfer_function():
    sys = plant()
    sub = sys.subsystem(outputs=("v",), inputs=("w", "F"))
    assert sub.inputs == ("w", "F") and sub.outputs == ("v",)
    assert sub.D.tolist() == [[0.1, 0.0]]
    G = sys.transfer_function("v", "w")                   # 0.5 s/(s² + 3s + 2) + 0.1
    assert G(1.5j) == pytest.approx(0.5 * 1.5j / ((1.5j) ** 2 + 4.5j + 2) + 0.1)
    assert G.input == "w" and G.output == "v"
    with pytest.raises(LinearSystemError, match="no output 'theta'"):
        sys.subsystem(outputs=("theta",))


def test_python_control_round_trip_keeps_the_names():
    sys = plant()
    c = sys.to_control(name="plant")
    assert c.input_labels == ["F", "w"] and c.output_labels == ["x", "v"]
    assert c.state_labels == ["x", "x'"]
    back = lti.StateSpace.from_lti(c)
    assert back == sys
    assert back != sys.renamed(inputs=("F", "d"))
    d = lti.StateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], timebase=lti.TimeBase(0.1))
    assert lti.StateSpace.from_lti(d.to_control()).timebase == lti.TimeBase(0.1)


def test_scipy_and_python_control_transfer_functions_are_read():
    s1 = lti.StateSpace.from_lti(scipy.signal.TransferFunction([1.0], [1.0, 2.0]))
    s2 = lti.StateSpace.from_lti(control.tf([1.0], [1.0, 2.0], inputs=["e"], outputs=["u"]))
    for s in (s1, s2):
        assert s.frequency_response([1.0])[0, 0, 0] == pytest.approx(1 / (1j + 2))
    assert s2.inputs == ("e",) and s2.outputs == ("u",)
    with pytest.raises(LinearSystemError):
        lti.StateSpace.from_lti(object())


def test_json_round_trip():
    sys = lti.StateSpace(A, B, C, D, ("F", "w"), ("x", "v"), ("x", "x'"), lti.TimeBase(0.2),
                         input_delay=(0.1, 0.0))
    doc = sys.to_json()
    assert doc["dt"] == 0.2 and doc["input_delay_s"] == [0.1, 0.0]
    back = lti.StateSpace.from_json(doc)
    assert back.to_json() == doc


def test_the_linearization_and_its_transfer_functions_hold_lti_types():
    """LinearModel.system is the numeric linearization as one StateSpace (inputs, then
    disturbances); each analysis G(s) holds its numeric lti.TransferFunction, which agrees
    with the state space at any frequency."""
    import setpoint
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    a = setpoint.analyze(setpoint.load_model(root / "examples" / "rov.toml"))
    sys = a.linear.system
    assert sys.inputs == a.linear.inputs + a.linear.disturbances
    assert sys.outputs == a.linear.outputs and sys.states == a.linear.states
    assert np.array_equal(sys.A, a.linear.A)
    g = a.tf("F", "y")
    assert isinstance(g.numeric, lti.TransferFunction)
    assert (g.num, g.poles, g.bode_gain) == (g.numeric.num, g.numeric.poles, g.numeric.bode_gain)
    for w in (0.05, 0.4, 3.0):
        assert g(1j * w) == pytest.approx(
            sys.subsystem(outputs="y", inputs="F").frequency_response([w])[0, 0, 0], rel=1e-9)
