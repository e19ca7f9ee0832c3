"""setpoint.lti.TransferFunction: coefficients, roots, K0, type, Bode gain and factors,
operators; python-control is the referee."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from setpoint import lti

# the ROV's G(s) (tests/test_seed_rov.py): -2.49306 (1 + 0.662358 s)(1 − 0.728166 s) /
# (s (1 + 8.01611 s)(1 + 2·0.558316 s/0.205977 + s²/0.205977²))
ROV = lti.TransferFunction.zpk([-1 / 0.662358, 1 / 0.728166],
                               [0, -1 / 8.01611, 0.205977 * (-0.558316 + 1j * np.sqrt(1 - 0.558316 ** 2)),
                                0.205977 * (-0.558316 - 1j * np.sqrt(1 - 0.558316 ** 2))], 1.0)


def test_coefficients_are_stored_with_a_monic_denominator():
    G = lti.TransferFunction((0.0, 4.0, 2.0), (2.0, 6.0, 4.0))
    assert G.num == (2.0, 1.0) and G.den == (1.0, 3.0, 2.0)
    assert G.poles == (-2.0, -1.0) and G.zeros == (-0.5,)
    assert G.gain == 2.0 and G.type == 0 and G.bode_gain == 0.5


def test_type_and_bode_gain_of_an_integrating_plant():
    G = lti.TransferFunction((3.0, 6.0), (1.0, 4.0, 0.0, 0.0))    # 3(s + 2)/(s²(s + 4))
    assert G.type == 2
    assert G.bode_gain == pytest.approx(1.5)
    kinds = sorted((f.role, f.kind, f.multiplicity) for f in G.factors)
    assert kinds == [("pole", "origin", 2), ("pole", "real", 1), ("zero", "real", 1)]
    assert [f.tau for f in G.factors if f.kind == "real" and f.role == "pole"] == [0.25]


def test_the_rov_plant_has_its_bode_factors():
    k = ROV.bode_gain
    pair = [f for f in ROV.factors if f.kind == "complex"]
    assert len(pair) == 1
    assert pair[0].wn == pytest.approx(0.205977) and pair[0].zeta == pytest.approx(0.558316)
    assert not ROV.minimum_phase and ROV.type == 1
    # the Bode form evaluates to G(s)
    s = 0.3j
    bode = k * (1 + 0.662358 * s) * (1 - 0.728166 * s) / (
        s * (1 + 8.01611 * s) * (1 + 2 * 0.558316 * s / 0.205977 + s ** 2 / 0.205977 ** 2))
    assert ROV(s) == pytest.approx(bode, rel=1e-9)


def test_a_repeated_root_is_reported_once_with_its_multiplicity():
    G = lti.TransferFunction.zpk([], [-2.0, -2.0, -2.0], 8.0)
    G = lti.TransferFunction(G.num, G.den)            # roots from the coefficients
    assert G.poles == pytest.approx((-2.0, -2.0, -2.0), rel=1e-12)
    assert all(p.imag == 0 for p in G.poles)
    (f,) = G.factors
    assert (f.kind, f.multiplicity) == ("real", 3) and f.tau == pytest.approx(0.5, rel=1e-12)


def test_minreal_cancels_a_pole_with_a_zero():
    G = lti.TransferFunction.zpk([-1.0 + 1e-9], [-1.0, -3.0], 2.0)
    assert G.minreal().poles == (-3.0,) and G.minreal().zeros == ()
    assert G.minreal()(1j) == pytest.approx(G(1j), rel=1e-6)


def test_discrete_type_counts_poles_at_one():
    G = lti.TransferFunction((0.5,), (1.0, -1.0), lti.TimeBase(0.1))
    assert G.type == 1 and G.bode_gain == pytest.approx(0.5)
    assert G.frequency_response([1.0])[0] == pytest.approx(0.5 / (np.exp(0.1j) - 1))


coefficient = st.floats(-5, 5, allow_nan=False).filter(lambda v: abs(v) > 1e-2)


def _tf(draw_num, draw_den):
    return lti.TransferFunction(tuple(draw_num), (1.0,) + tuple(draw_den))


polys = st.lists(coefficient, min_size=1, max_size=3)


@settings(max_examples=40, deadline=None)
@given(polys, polys, polys, polys, st.floats(0.05, 20))
@pytest.mark.slow
def test_operators_agree_with_python_control(n1, d1, n2, d2, w):
    G, H = _tf(n1, d1), _tf(n2, d2)
    Gc, Hc = G.to_control(), H.to_control()
    s = 1j * w
    for ours, ref in ((G * H, Gc * Hc), (G + H, Gc + Hc), (G.feedback(H), control.feedback(Gc, Hc)),
                      (2.0 * G, 2.0 * Gc), (G - H, Gc - Hc)):
        expected = complex(control.evalfr(ref, s))
        if abs(expected) < 1e6:
            assert ours(s) == pytest.approx(expected, rel=1e-7, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.lists(coefficient, min_size=1, max_size=4), st.lists(coefficient, min_size=1, max_size=4),
       st.floats(0.05, 20))
@pytest.mark.slow
def test_state_space_realization_has_the_same_response(n, d, w):
    G = lti.TransferFunction(tuple(n[:len(d) + 1]), (1.0,) + tuple(d))
    ss = G.to_state_space()
    assert ss.frequency_response([w])[0, 0, 0] == pytest.approx(G(1j * w), rel=1e-8, abs=1e-10)
    back = ss.transfer_function(G.output, G.input)
    assert back(1j * w) == pytest.approx(G(1j * w), rel=1e-6, abs=1e-9)


def test_to_control_keeps_the_names():
    G = lti.TransferFunction((1.0,), (1.0, 2.0), input="F", output="theta")
    Gc = G.to_control()
    assert Gc.input_labels == ["F"] and Gc.output_labels == ["theta"]
    assert control.poles(Gc) == pytest.approx([-2.0])
    assert lti.TransferFunction((1.0,), (1.0, -1.0), lti.TimeBase(0.5)).to_control().dt == 0.5


def test_an_improper_transfer_function_has_no_state_space():
    from setpoint.errors import ModelError
    with pytest.raises(ModelError, match="improper"):
        lti.TransferFunction((1.0, 0.0, 0.0), (1.0, 1.0)).to_state_space()
