"""setpoint.controller.Controller: K(s) from [r; δy] to δu held as an lti.StateSpace,
with C(s) (and Ci(s)) as lti.TransferFunction; the JSON form of the design document."""

import json

import numpy as np
import pytest

from setpoint import lti
from setpoint.controller import Controller, inner_outer, unity
from setpoint.errors import ModelError


def test_unity_feedback_is_c_on_r_and_minus_c_on_y():
    K = unity([2.0, 1.0], [1.0, 0.0], "theta", "F")              # C(s) = (2s + 1)/s
    assert K.inputs == ("r", "theta") and K.outputs == ("F",) and K.structure == "unity"
    C = K.transfer_function
    assert isinstance(K.system, lti.StateSpace) and isinstance(C, lti.TransferFunction)
    for w in (0.3, 4.0):
        G = K.system.frequency_response([w])[0, 0]
        assert G == pytest.approx([C(1j * w), -C(1j * w)], rel=1e-12)
        assert C(1j * w) == pytest.approx((2j * w + 1) / (1j * w))


def test_inner_outer_feeds_back_c_plus_ci():
    K = inner_outer([1.0], [1.0, 1.0], [3.0], [1.0], "y", "u")
    w = 0.7
    C, Ci = K.transfer_function, K.inner_transfer_function
    G = K.system.frequency_response([w])[0, 0]
    assert G == pytest.approx([C(1j * w), -C(1j * w) - Ci(1j * w)], rel=1e-12)


def test_json_round_trip_keeps_the_document_and_the_sample_time():
    K = unity([2.0, 1.0], [1.0, 0.0], "y", "u", lti.TimeBase(0.1))
    doc = K.to_json()
    assert list(doc) == ["A", "B", "C", "D", "inputs", "outputs", "sample_time"]
    assert doc["sample_time"] == 0.1 and K.discrete and K.sample_time == 0.1
    back = Controller.from_json(json.loads(json.dumps(doc)))
    assert back.system == K.system and back.to_json() == doc
    assert unity([1.0], [1.0, 1.0]).to_json()["sample_time"] is None


@pytest.mark.parametrize("doc", [{"A": [[1.0]], "B": [[1.0]], "C": [[1.0]], "D": [[0.0]],
                                  "inputs": ["r", "y"], "outputs": ["u"]},
                                 {"A": [], "B": [], "C": [[]], "D": [[np.inf, 0.0]],
                                  "inputs": ["r", "y"], "outputs": ["u"]},
                                 {"A": [], "B": [], "C": [[]], "D": [[1.0, 0.0]],
                                  "inputs": ["r", "y"], "outputs": ["u"], "sample_time": -1}])
def test_a_bad_controller_document_is_a_model_error(doc):
    with pytest.raises(ModelError, match="bad controller document"):
        Controller.from_json(doc)


def test_a_controller_holds_a_state_space():
    with pytest.raises(ModelError):
        Controller(np.eye(2))
