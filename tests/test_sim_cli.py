"""simulate / sweep / phase through the real entry point."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run(*args, cwd=None, check=True):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    res = subprocess.run([sys.executable, "-m", "setpoint", *map(str, args)], env=env,
                         capture_output=True, text=True, cwd=cwd, timeout=300)
    if check and res.returncode != 0:
        raise AssertionError(f"exit {res.returncode}\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}")
    return res


def test_simulate_json_cartpole_run1():
    res = run("simulate", EXAMPLES / "cartpole.toml", "--rtol", "1e-10", "--atol", "1e-12",
              "--json")
    doc = json.loads(res.stdout)
    assert doc["schema"] == "setpoint.simulation/1" and doc["ok"]
    assert set(doc["states"]) == {"x", "theta", "x'", "theta'"}
    assert doc["inputs"]["F"][0] == 1.0 and len(doc["t"]) == 2001    # [simulation] points
    i = doc["t"].index(20.0)
    # tests/seed-reference.md, cart-pole run 1 at t = 20
    assert doc["states"]["x"][i] == pytest.approx(181.838863, rel=2e-4)
    assert doc["states"]["theta"][i] == pytest.approx(0.472350, rel=2e-4)


def test_simulate_closed_loop_json_and_csv(tmp_path):
    res = run("simulate", EXAMPLES / "rov.toml", "--closed-loop", "--reference", "2", "--json")
    doc = json.loads(res.stdout)
    assert doc["closed_loop"] and doc["step"]["meets"]
    # tests/seed-reference.md, ROV: 5 % settling in 6.3 s for a 2 m step on the nonlinear model
    assert doc["step"]["settling_time"] == pytest.approx(6.3, abs=0.1)
    out = tmp_path / "run.csv"
    run("simulate", EXAMPLES / "cartpole.toml", "--input", "F=step(t - 1)", "--t-final", "3",
        "--csv", out)
    rows = list(csv.DictReader(out.open()))
    assert rows[0].keys() >= {"t", "x", "theta", "F", "y"}
    assert float(rows[0]["F"]) == 0.0 and float(rows[-1]["F"]) == 1.0
    again = run("simulate", EXAMPLES / "cartpole.toml", "--csv", out, check=False)
    assert again.returncode == 2 and "--force" in again.stderr


def test_simulate_failure_is_exit_1_with_the_time(tmp_path):
    m = tmp_path / "blow.toml"
    m.write_text('name = "blow"\n[model]\ninputs = ["u"]\nequations = ["x\' = x^2 + u"]\n'
                 'outputs = ["y = x"]\n')
    res = run("simulate", m, "--initial", "x=1", "--t-final", "3", "--json", check=False)
    assert res.returncode == 1
    doc = json.loads(res.stdout)
    assert doc["ok"] is False and doc["failed_at"] == pytest.approx(1.0, abs=1e-3)
    assert "failed at t = 1" in res.stderr


def test_sweep_json_study_and_monte_carlo(tmp_path):
    doc = json.loads(run("sweep", EXAMPLES / "cartpole.toml", "--json",
                         "--plot", tmp_path / "study.svg").stdout)
    assert doc["schema"] == "setpoint.sweep/1" and doc["failed"] == 0
    assert len(doc["runs"]) == 12 and doc["elapsed_s"] > 0
    assert {tuple(r["parameters"]) for r in doc["runs"]} == {("m",), ("l",), ("M",), ("F",)}
    for name in ("m", "l", "M", "F"):
        assert (tmp_path / f"study-{name}.svg").read_text().startswith("<?xml")
    mc = json.loads(run("sweep", EXAMPLES / "rov.toml", "--closed-loop", "--samples", "40",
                        "--perturb", "M=0.2", "--perturb", "D=0.2", "--seed", "3",
                        "--json").stdout)
    assert len(mc["runs"]) == 40 and mc["failed"] == 0
    r = mc["runs"][0]
    assert set(r["parameters"]) == {"M", "D"} and r["ok"]
    assert 0.8 * 1000 <= r["parameters"]["M"] <= 1.2 * 1000
    assert r["settling_time"] > 0 and "overshoot" in r and "meets" in r


def test_sweep_counts_failures_and_goes_on(tmp_path):
    m = tmp_path / "blow.toml"
    m.write_text('name = "blow"\n[parameters]\na = 1\n[model]\ninputs = ["u"]\n'
                 'equations = ["x\' = a*x^2 + u"]\noutputs = ["y = x"]\n'
                 '[simulation]\nt_final = 3\ninitial = { x = 1 }\n')
    res = run("sweep", m, "--vary", "a=1,-1,0.2", "--json")
    doc = json.loads(res.stdout)
    assert doc["failed"] == 1 and [r["ok"] for r in doc["runs"]] == [False, True, True]
    assert doc["runs"][0]["failed_at"] == pytest.approx(1.0, abs=1e-3)


def test_phase_writes_svg(tmp_path):
    res = run("phase", EXAMPLES / "cartpole.toml", "--plane", "theta,theta'", "--plane",
              "x,theta,theta'", "--plot", tmp_path / "ph.svg", "--json")
    doc = json.loads(res.stdout)
    files = [Path(p["file"]) for p in doc["planes"]]
    assert all(f.read_text().startswith("<?xml") for f in files)
    eq = doc["planes"][0]["equilibria"]
    assert any(abs(e[0] - 3.141592653589793) < 1e-6 and abs(e[1]) < 1e-9 for e in eq)
    # tests/seed-reference.md, phase run: theta stays within [pi/5, 2 pi - pi/5]
    first = doc["runs"][0]
    assert first["initial"] == {"theta": pytest.approx(0.6283185307179586)}
    assert first["range"]["theta"][0] >= 0.628318 and first["range"]["theta"][1] <= 5.654868


VDP = ('name = "vdp"\n[parameters]\nmu = 1.5\n[model]\ninputs = ["u"]\n'
       'equations = ["x\'\' - mu*(1 - x^2)*x\' + x = u"]\noutputs = ["y = x"]\n'
       '[operating_point]\nfixed = { u = 0.4 }\nsolve = ["x"]\n')


def test_phase_of_a_two_state_model_needs_no_planes(tmp_path):
    """Two states and no [phase]: the state plane is the portrait.  The input not given
    is held at ū (its value is in the title and the JSON), the equilibrium x̄ = ū = 0.4
    (x = u at rest, by hand) is marked, and no solver warning reaches the user."""
    m = tmp_path / "vdp.toml"
    m.write_text(VDP)
    res = run("phase", m, "--plot", tmp_path / "vdp.svg", "--json")
    assert res.returncode == 0, res.stderr
    assert "Warning" not in res.stderr
    doc = json.loads(res.stdout)
    assert doc["inputs"] == "u = 0.4 (ū)"
    (plane,) = doc["planes"]
    assert plane["axes"] == ["x", "x'"]
    assert plane["equilibria"] == [[pytest.approx(0.4, abs=1e-9), pytest.approx(0.0, abs=1e-9)]]
    assert "u = 0.4 (ū)" in Path(plane["file"]).read_text()


def test_phase_of_a_larger_model_names_its_states_in_the_hint(tmp_path):
    m = tmp_path / "four.toml"
    m.write_text('name = "four"\n[model]\ninputs = ["u"]\n'
                 'equations = ["p\'\' = -p + u", "q\'\' = -q"]\noutputs = ["y = p"]\n')
    res = run("phase", m, check=False)
    assert res.returncode == 2
    assert "4 states and no [phase] planes" in res.stderr
    assert "--plane \"p,q\"" in res.stderr and "p, q, p', q'" in res.stderr


def test_closed_loop_plot_draws_the_reference_on_the_controlled_output_only(tmp_path):
    # servo_friction: outputs speed (controlled, the [controller] loop) and power = V·i;
    # the reference ȳ + r and its band belong to speed's panel alone
    res = run("simulate", ROOT / "tests" / "plants" / "servo_friction.toml",
              "--closed-loop", "--plot", tmp_path / "cl.svg")
    svg = (tmp_path / "cl.svg").read_text()
    assert svg.count("reference ȳ + r") == 1 and svg.count("±2% band") == 1, res.stderr


def test_a_step_time_moved_by_a_parameter_moves_the_integrator_stop(tmp_path):
    """A 0.01 s pulse at t0 into x' = −0.01·x + u, from rest, 100 s.  The step times
    are the integrator's stops; taken at the nominal t0 = 5 only, a run with t0 = 50
    stepped over the pulse and ended at x = 0.  By hand: x(100) =
    (1 − e^(−0.01·0.01))/0.01 · e^(−0.01·(100 − t0 − 0.01))."""
    import math
    m = tmp_path / "pulse.toml"
    m.write_text('name = "pulse"\n[parameters]\nt0 = 5\n[model]\ninputs = ["u"]\n'
                 'equations = ["x\' = -0.01*x + u"]\noutputs = ["y = x"]\n'
                 '[simulation]\nt_final = 100\npoints = 11\n'
                 'input = { u = "step(t - t0) - step(t - t0 - 0.01)" }\n')

    def exact(t0):
        return (1 - math.exp(-1e-4)) / 0.01 * math.exp(-0.01 * (100 - t0 - 0.01))
    tight = ("--rtol", "1e-10", "--atol", "1e-14")
    doc = json.loads(run("simulate", m, "--parameter", "t0=50", "--json", *tight).stdout)
    assert doc["states"]["x"][-1] == pytest.approx(exact(50), rel=1e-6)
    env_cache = {"SETPOINT_CACHE": str(tmp_path / "cache")}
    for backend in ("c", "c", "scipy"):      # the second run reads the stored plan
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), SETPOINT_SIM_BACKEND=backend,
                   **env_cache)
        res = subprocess.run([sys.executable, "-m", "setpoint", "sweep", str(m), "--vary",
                              "t0=5,50,73.3", "--json", *tight], env=env, capture_output=True,
                             text=True, timeout=300)
        assert res.returncode == 0, res.stderr
        finals = [r["final"]["x"] for r in json.loads(res.stdout)["runs"]]
        assert finals == pytest.approx([exact(5), exact(50), exact(73.3)], rel=1e-6), backend
