"""PID form (design.pid): a P, PI, PD or PID with a derivative filter recognized in
C(s), its parallel (MATLAB pid: Kp, Ki, Kd, Tf) and standard (pidstd: Kp, Ti, Td, N)
gains, and --structure pid restricting the designer to that family."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from setpoint.design.pid import PIDForm, pid_form

ROOT = Path(__file__).resolve().parents[1]


def value(num, den, s):
    return np.polyval(num, s) / np.polyval(den, s)


@pytest.mark.parametrize("form", [PIDForm(2.0, 0.5, 0.3, 0.02), PIDForm(-1.5, 0.2, 0.0, 0.0),
                                  PIDForm(3.0, 0.0, 0.7, 0.05), PIDForm(0.4, 0.0, 0.0, 0.0)])
def test_pid_form_round_trips_through_c_of_s(form):
    num, den = form.transfer()
    got = pid_form(num * 3.0, den * 3.0)           # any scaling of num/den
    assert got is not None and got.kind == form.kind
    for k in ("Kp", "Ki", "Kd", "Tf"):
        assert getattr(got, k) == pytest.approx(getattr(form, k), rel=1e-12, abs=1e-15)


def test_the_forms_are_the_same_controller():
    f = PIDForm(2.0, 0.5, 0.3, 0.02)
    num, den = f.transfer()
    s = np.array([0.3j, 2j, 40j])
    parallel = f.Kp + f.Ki / s + f.Kd * s / (f.Tf * s + 1)
    standard = f.Kp * (1 + 1 / (f.Ti * s) + f.Td * s / ((f.Td / f.N_standard) * s + 1))
    assert value(num, den, s) == pytest.approx(parallel)
    assert standard == pytest.approx(parallel)
    assert f.Ti == pytest.approx(4.0) and f.Td == pytest.approx(0.15)
    assert f.N == pytest.approx(50.0) and f.N_standard == pytest.approx(7.5)


@pytest.mark.parametrize("num, den", [([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]),       # no integrator
                                      ([1.0, 1.0], [1.0, -2.0]),                # unstable filter
                                      ([1.0], [1.0, 2.0, 3.0, 0.0]),            # third order
                                      ([1.0, 0.0, 0.0], [1.0, 0.0])])           # improper
def test_what_is_no_pid_is_not_called_one(num, den):
    assert pid_form(num, den) is None


@pytest.mark.slow
def test_structure_pid_designs_a_pid_and_prints_both_forms():
    from tests.conftest import run_cli
    r = run_cli("design", ROOT / "tests" / "plants" / "hardware" / "dead_time.toml",
                "--structure", "pid", "--json")
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(r.stdout)
    p = doc["pid"]
    assert p["kind"] == "PID" and p["standard"]["N"] == pytest.approx(10.0)
    par, std = p["parallel"], p["standard"]
    assert std["Ti"] == pytest.approx(par["Kp"] / par["Ki"])
    assert std["Td"] == pytest.approx(par["Kd"] / par["Kp"])
    tf = doc["transfer_function"]
    s = 1.3j
    c = par["Kp"] + par["Ki"] / s + par["Kd"] * s / (par["Tf"] * s + 1)
    assert value(tf["num"], tf["den"], s) == pytest.approx(c, rel=1e-9)
    assert doc["meets"] is True


def test_structure_option_refuses_an_unknown_family():
    from tests.conftest import run_cli
    r = run_cli("design", ROOT / "examples" / "rov.toml", "--structure", "lqg")
    assert r.returncode == 2 and "--structure" in r.stderr
