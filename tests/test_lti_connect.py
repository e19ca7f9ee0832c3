"""setpoint.lti series/parallel/feedback: laws (associativity, agreement with the transfer
functions' operators at random frequencies) and python-control as the referee."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from setpoint import lti
from setpoint.errors import LinearSystemError

coef = st.floats(-4, 4, allow_nan=False).filter(lambda v: abs(v) > 1e-2)


@st.composite
def tfs(draw, input="u", output="y"):
    """A proper SISO transfer function of order 1 to 3."""
    d = draw(st.lists(coef, min_size=1, max_size=3))
    n = draw(st.lists(coef, min_size=1, max_size=len(d) + 1))
    return lti.TransferFunction(tuple(n), (1.0,) + tuple(d), input=input, output=output)


def at(sys, w):
    return sys.frequency_response([w])[0, 0, 0]


def close(a, b):
    return a == pytest.approx(b, rel=1e-6, abs=1e-8) if abs(b) < 1e6 else True


@settings(max_examples=40, deadline=None)
@given(tfs(), tfs(), tfs(), st.floats(0.05, 30))
@pytest.mark.slow
def test_series_is_associative_and_agrees_with_the_product(g, h, k, w):
    G, H, K = (t.to_state_space() for t in (g, h, k))
    left = lti.series(lti.series(G, H), K)
    right = lti.series(G, lti.series(H, K))
    assert close(at(left, w), at(right, w))
    assert close(at(left, w), (k * h * g)(1j * w))


@settings(max_examples=40, deadline=None)
@given(tfs(), tfs(), st.floats(0.05, 30))
@pytest.mark.slow
def test_parallel_and_feedback_agree_with_the_transfer_function_operators(g, h, w):
    G, H = g.to_state_space(), h.to_state_space()
    assert close(at(lti.parallel(G, H), w), (g + h)(1j * w))
    assert close(at(lti.parallel(G, H, sign=-1), w), (g - h)(1j * w))
    fb = lti.feedback(G, H.renamed(inputs=G.outputs, outputs=G.inputs))
    assert close(at(fb, w), g.feedback(h)(1j * w))
    assert close(at(lti.feedback(G, sign=1), w), g.feedback(1.0, sign=1)(1j * w))


def test_feedback_matches_python_control_on_a_mimo_loop():
    rng = np.random.default_rng(3)
    A, B, C, D = rng.normal(size=(3, 3)), rng.normal(size=(3, 2)), rng.normal(size=(2, 3)), \
        0.1 * rng.normal(size=(2, 2))
    Ak, Bk, Ck, Dk = rng.normal(size=(1, 1)), rng.normal(size=(1, 2)), rng.normal(size=(2, 1)), \
        0.2 * rng.normal(size=(2, 2))
    P = lti.StateSpace(A, B, C, D, ("u1", "u2"), ("y1", "y2"))
    # the controller's signals by name, listed in another order than the plant's
    K = lti.StateSpace(Ak, Bk[:, ::-1], Ck[::-1], Dk[::-1, ::-1], ("y2", "y1"), ("u2", "u1"))
    ours = lti.feedback(P, K)
    ref = control.feedback(control.ss(A, B, C, D), control.ss(Ak, Bk, Ck, Dk))
    for w in (0.3, 2.0):
        assert ours.frequency_response([w])[0] == pytest.approx(
            np.asarray(control.evalfr(ref, 1j * w)), rel=1e-9)
    assert ours.inputs == ("u1", "u2") and ours.outputs == ("y1", "y2")


def test_series_connects_by_name():
    G = lti.StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((2, 0)), [[2.0], [3.0]],
                       ("u",), ("a", "b"))
    H = lti.StateSpace(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, 10.0]],
                       ("b", "a"), ("y",))
    assert lti.series(G, H).D.tolist() == [[3.0 + 20.0]]
    half = H.renamed(inputs=("b", "c"))
    with pytest.raises(LinearSystemError, match="share"):
        lti.series(G, half)


def test_a_delay_inside_a_connection_is_refused():
    G = lti.TransferFunction((1.0,), (1.0, 1.0)).to_state_space()
    import dataclasses
    late = dataclasses.replace(G, output_delay=(0.1,))
    with pytest.raises(LinearSystemError, match="delay"):
        lti.series(late, G)
    assert lti.series(G, late).output_delay == (0.1,)
