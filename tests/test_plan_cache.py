"""Batch plans: stored and reloaded plans run exactly like fresh ones, and a second
`setpoint sweep` of a model runs from its stored plan without SymPy."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint import controller as ctl
from setpoint.equilibrium import find_operating_point
from setpoint.errors import ModelError
from setpoint.sim import api
from setpoint.sim.core import Options
from setpoint.sim.plan import BatchPlan, Program, grid

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _roundtrip(plan: BatchPlan) -> BatchPlan:
    return BatchPlan.from_json(json.loads(json.dumps(plan.to_json())))


@pytest.mark.slow
def test_closed_loop_plan_roundtrip_runs_bitwise_equal():
    model = setpoint.load_model(EXAMPLES / "rov.toml")
    op = find_operating_point(model)
    K = ctl.from_model(model)
    plan = api.closed_loop_plan(op, K)
    again = _roundtrip(plan)
    assert again == plan
    sets = [{}, {"M": 900.0, "D": 110.0}]
    t = grid(30.0, None, 301)
    a = plan.run(sets, t, Options(), references=[1.0, 2.0])
    b = again.run(sets, t, Options(), references=[1.0, 2.0])
    ref = api.closed_loop_batch(op, K, parameter_sets=sets, references=[1.0, 2.0],
                                t_final=30.0, points=301)
    for x, y, z in zip(a, b, ref):
        assert x.ok and y.ok
        assert np.array_equal(x.outputs["y"], y.outputs["y"])
        assert np.array_equal(x.outputs["y"], z.outputs["y"])
    # the perturbed plant really differs from the nominal one
    assert not np.allclose(a[0].outputs["y"], a[1].outputs["y"] / 2)


@pytest.mark.slow
def test_open_loop_plan_recomputes_derived_parameters(write_model):
    # J is derived from m and l; overriding m must change J in the run, as in the
    # fresh path (a stored plan keeps the derivation, not the nominal number).
    path = write_model("""
name = "pendulum"
[parameters]
m = 2.0
l = 0.5
g = 9.81
J = "m*l^2"
c = 0.1

[model]
inputs = ["tau"]
equations = ["J*theta'' = -m*g*l*sin(theta) - c*theta' + tau"]
outputs = ["y = theta"]

[simulation]
t_final = 2.0
initial = { theta = "l/5" }
""")
    model = setpoint.load_model(path)
    plan = api.open_loop_plan(model, initial={"theta": model.sections.simulation.initial[0][1]})
    again = _roundtrip(plan)
    assert again.parameters({"m": 4.0})["J"] == pytest.approx(1.0)
    t = grid(2.0, None, 201)
    a = again.run([{"m": 4.0}, {"tau": 0.3}], t, Options())
    b = api.simulate_batch(model, [{"m": 4.0}, {"tau": 0.3}], t_final=2.0, points=201,
                           initial={"theta": model.sections.simulation.initial[0][1]})
    for x, y in zip(a, b):
        assert np.array_equal(x.states["theta"], y.states["theta"])
    assert a[0].states["theta"][0] == pytest.approx(0.1)        # l/5
    assert "tau" in again.varied_inputs


def test_program_evaluation_errors_name_the_value():
    prog = Program((("a", 1.0, None, ()), ("b", None, ["^", ["v", 0], ["n", 0.5]], ("a",))))
    assert prog()["b"] == 1.0
    with pytest.raises(ModelError) as err:
        prog({"a": -1.0})
    assert "b cannot be evaluated with a = -1" in str(err.value)


def test_program_trees_are_checked():
    for bad in (["v", 3], ["f", "system", ["n", 1.0]], ["call", 1], ["^", ["n", 1.0]]):
        with pytest.raises(ValueError):
            Program((("a", 1.0, None, ()), ("b", None, bad, ("a",))))


@pytest.mark.slow
def test_plan_rejects_unknown_names():
    model = setpoint.load_model(EXAMPLES / "rov.toml")
    op = find_operating_point(model)
    plan = _roundtrip(api.closed_loop_plan(op, ctl.from_model(model)))
    with pytest.raises(ModelError, match="Q: not a parameter or unknown of ROV"):
        plan.run([{"Q": 1.0}], grid(1.0, None, 3), Options())


# ------------------------------------------------------------------ the CLI
_PROBE = ("import sys\n"
          "from setpoint.cli import main\n"
          "code = main(sys.argv[1:])\n"
          "sys.stderr.write('\\nSYMPY_IMPORTED=%s\\n' % ('sympy' in sys.modules))\n"
          "sys.exit(code)\n")


def _sweep(cache, *args, extra_env=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), SETPOINT_CACHE=str(cache))
    env.pop("SETPOINT_NO_CACHE", None)
    env.update(extra_env or {})
    res = subprocess.run([sys.executable, "-c", _PROBE, "sweep", *map(str, args), "--json"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(res.stdout), "SYMPY_IMPORTED=True" in res.stderr


MC = ("--closed-loop", "--samples", "40", "--perturb", "M=0.2", "--perturb", "D=0.2",
      "--points", "301")


@pytest.mark.slow
def test_second_sweep_runs_from_the_stored_plan_without_sympy(tmp_path):
    cache = tmp_path / "cache"
    first, sympy1 = _sweep(cache, EXAMPLES / "rov.toml", *MC)
    second, sympy2 = _sweep(cache, EXAMPLES / "rov.toml", *MC)
    assert sympy1 and not sympy2
    assert len(list((cache / "plans").glob("sweep-*.json"))) == 1
    assert first["runs"] == second["runs"] and second["finished"] == 40
    # the exam's controller on the perturbed ROV: most samples still meet R1
    assert 0 < second["meets"] <= 40


@pytest.mark.slow
def test_an_edited_model_is_a_cache_miss(tmp_path):
    cache = tmp_path / "cache"
    model = tmp_path / "rov.toml"
    text = (EXAMPLES / "rov.toml").read_text()
    model.write_text(text)
    first, _ = _sweep(cache, model, *MC)
    edited = text.replace("\nD = 100", "\nD = 300")
    assert edited != text
    model.write_text(edited)
    second, sympy2 = _sweep(cache, model, *MC)
    assert sympy2                                     # rebuilt from the model
    assert first["runs"][0]["parameters"] != second["runs"][0]["parameters"]
    assert first["runs"][0]["settling_time"] != second["runs"][0]["settling_time"]


@pytest.mark.slow
def test_a_damaged_entry_is_rebuilt_and_no_cache_is_honoured(tmp_path):
    cache = tmp_path / "cache"
    first, _ = _sweep(cache, EXAMPLES / "rov.toml", *MC)
    entry = next((cache / "plans").glob("sweep-*.json"))
    entry.write_text('{"format": 1, "plan": {"slots": ')           # truncated
    second, sympy2 = _sweep(cache, EXAMPLES / "rov.toml", *MC)
    assert sympy2 and first["runs"] == second["runs"]
    doc = json.loads(entry.read_text())
    entry.write_text(json.dumps({**doc, "plan": {**doc["plan"], "slots": ["bogus"]}}))
    third, sympy3 = _sweep(cache, EXAMPLES / "rov.toml", *MC)
    assert sympy3 and first["runs"] == third["runs"]
    other = tmp_path / "other"
    _, sympy4 = _sweep(other, EXAMPLES / "rov.toml", *MC, extra_env={"SETPOINT_NO_CACHE": "1"})
    assert sympy4 and not (other / "plans").exists()


@pytest.mark.slow
def test_a_library_of_another_model_is_refused():
    rov = setpoint.load_model(EXAMPLES / "rov.toml")
    plan = api.closed_loop_plan(find_operating_point(rov), ctl.from_model(rov))
    cart = setpoint.load_model(EXAMPLES / "cartpole.toml")
    other = api.open_loop_plan(cart).load()
    swapped = BatchPlan.from_json({**plan.to_json(), "library": other.library})
    with pytest.raises(ValueError, match="does not match the plan"):
        swapped.load()


def test_a_misspelt_name_fails_before_anything_is_derived_or_compiled(tmp_path):
    cache = tmp_path / "cache"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), SETPOINT_CACHE=str(cache))
    for bad in (["--samples", "5", "--perturb", "MM=0.2"], ["--vary", "DD=1,2"]):
        res = subprocess.run([sys.executable, "-m", "setpoint", "sweep",
                              str(EXAMPLES / "rov.toml"), "--closed-loop", *bad],
                             env=env, capture_output=True, text=True, timeout=300)
        assert res.returncode == 2, res.stderr
        assert "not a parameter of ROV submarine" in res.stderr
        assert "hint:" in res.stderr
    assert not list(cache.glob("sim-*")) and not (cache / "plans").exists()
