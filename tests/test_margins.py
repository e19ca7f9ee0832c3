"""Margins by one rule over every crossover (setpoint.lti.margins, through setpoint.design.closed_loop.margins), refereed by
python-control's stability_margins and by a Padé model of the delay."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from setpoint.controller import Controller
from setpoint.design import closed_loop as cloop
from setpoint.lti import StateSpace


def _loop(G, k: float):
    """The plant G (python-control) with unity feedback δu = k (r − δy): L = k·G."""
    G = control.ss(G)
    plant = StateSpace(*(np.asarray(M, float) for M in (G.A, G.B, G.C, G.D)), ("u",), ("y",))
    K = Controller(StateSpace(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)),
                              np.array([[k, -k]]), ("r", "y"), ("u",)))
    return plant, K


def test_a_phase_crossover_at_zero_frequency_is_found():
    """L(0) = −0.0993 is on the negative real axis at ω = 0: the gain may grow 10.07 times
    (the closed-loop pole −1 + 0.0993k crosses at k = 10.07); the grid never sees it."""
    plant, K = _loop(control.tf([1.0], [1.0, 1.0]), -0.0993)
    m = cloop.margins(plant, K)
    assert m.gain_margin == pytest.approx(1 / 0.0993, rel=1e-9)
    assert m.phase_crossover == 0.0
    # the gain margin is real: k·GM is the stability boundary
    for f, stable in ((0.99, True), (1.01, False)):
        A = plant.A + plant.B @ np.array([[0.0993 * m.gain_margin * f]]) @ plant.C
        assert (np.max(np.linalg.eigvals(A).real) < 0) == stable


def test_delay_margin_over_every_crossover_against_pade():
    """Two gain crossovers, one with a wrapped phase margin of −94.6° on a stable loop:
    the delay margin is the other one's 43.1°/3.57 rad/s = 0.211 s, not 0."""
    z, p, k = [0.00188735], [-0.73306204, -1.7574916, -0.33110304], 14.573158241639739
    G = control.zpk(z, p, 1.0)
    plant, K = _loop(G, k)
    m = cloop.margins(plant, K)
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(k * G, returnall=True)
    pms = (np.asarray(pm) + 180) % 360 - 180
    nearest = int(np.argmin(np.abs(pms)))
    assert m.crossover == pytest.approx(np.asarray(wgc)[nearest], rel=1e-6)
    assert m.highest_crossover == pytest.approx(np.max(wgc), rel=1e-6)
    assert m.phase_margin == pytest.approx(pms[nearest], abs=1e-4)
    expected = min(math.radians(p_ % 360) / w for p_, w in zip(pms, np.asarray(wgc)))
    assert m.delay_margin == pytest.approx(expected, rel=1e-6)
    assert m.delay_margin == pytest.approx(0.2108, abs=5e-4)
    # a 9th-order Padé delay of 0.99·DM leaves the loop stable, 1.01·DM does not
    for f, stable in ((0.99, True), (1.01, False)):
        num, den = control.pade(f * m.delay_margin, 9)
        cl = control.feedback(k * G * control.tf(num, den), 1)
        assert (np.max(control.poles(cl).real) < 0) == stable, f
    # the gain margin: of python-control's phase crossings and the one at ω = 0
    # (L(0) = −0.0647), the one nearest 1
    L0 = float(np.real(control.evalfr(k * G, 0)))
    candidates = [g for g in np.atleast_1d(gm) if np.isfinite(g) and g > 0] + [-1 / L0]
    assert m.gain_margin == pytest.approx(min(candidates, key=lambda g: abs(math.log(g))),
                                          rel=1e-6)



# L(s) of tests/plants/antenna_azimuth.toml's designed loop (state feedback with an
# integrator, broken at the plant input), as setpoint built it on 2026-12-18.
ANTENNA_LOOP = {"A": [[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0], [0.0, -100.0, -25.0, 0.0, 0.0, 0.0, 0.0], [0.0, 10.0, -0.19999999999999998, 0.0, 0.0, 0.0, 0.0], [150.1261766071804, 0.0, 0.0, -150.1261766071804, 0.0, 1.0, 0.0], [24374.60285398573, 0.0, 0.0, -24787.177466740184, -106.76699108049124, -94.95951796908535, 639.8080006160714], [11268.93445134017, 0.0, 0.0, -11268.93445134017, 10.0, -0.19999999999999998, 0.0], [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]], "B": [[0.0], [50.0], [0.0], [0.0], [0.0], [0.0], [0.0]], "C": [[0.0, 0.0, 0.0, 8.251492255089095, 0.13533982160982475, 1.399190359381707, -12.796160012321428]], "D": [[0.0]]}


def test_a_double_integrator_inside_a_loop_is_an_origin_pole():
    """eigvals of that A return its two exact zeros as ±1.5e-7j, which passed for a
    finite L(0); evaluating L(0) then raised "Singular matrix" and the antenna's design
    failed.  L(0) is infinite: no phase crossover at ω = 0, margins as python-control's."""
    from setpoint.lti import margins
    L = StateSpace(*(np.array(ANTENNA_LOOP[k]) for k in "ABCD"), ("u",), ("u",),
                   tuple(f"x{i}" for i in range(7)))
    m = margins(L)
    gm, pm, wg, wp = control.margin(control.ss(*(np.array(ANTENNA_LOOP[k]) for k in "ABCD")))
    assert math.isclose(m.phase_margin, pm, rel_tol=1e-4)
    assert math.isclose(m.crossover, wp, rel_tol=1e-4)
