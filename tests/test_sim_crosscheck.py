"""simulate and sweep on plants nobody had tried, against an independent reference.

Reference values are computed here, in the test: every plant of
tests/plants/sim/ is written again by hand as a NumPy right-hand side (its
derived parameters computed with math, its inputs as Python functions of t)
and integrated with SciPy's DOP853 at rtol 1e-10, atol 1e-12, split at the
input steps so the reference never steps across a jump.  setpoint runs at
--rtol 1e-10 --atol 1e-12 through the real entry point (python -m setpoint);
both must agree within 1e-6 of each state's size over the run.

Each sweep runs twice with the same SETPOINT_CACHE: the second run starts
from the stored plan (commands/_plancache.py), must not import SymPy, and
must give the same runs.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

pytestmark = pytest.mark.slow      # compiled simulations and sweeps through the CLI

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ROOT / "tests" / "plants" / "sim"
TOL = ["--rtol", "1e-10", "--atol", "1e-12"]
REL = 1e-6


def H(x):
    """step(): 1 from 0 on (docs/reference/model-format.md: simulation inputs)."""
    return 1.0 if x >= 0 else 0.0


# ------------------------------------------------------------------ reference
def reference(rhs, x0, t, breaks=(), rtol=1e-10, atol=1e-12):
    """DOP853 on the grid t, one segment between consecutive input steps; inside a
    segment the right-hand side sees times below its right end (the left limit)."""
    t = np.asarray(t, float)
    edges = [t[0], *sorted(b for b in breaks if t[0] < b < t[-1]), t[-1]]
    out = np.empty((t.size, len(x0)))
    x = np.asarray(x0, float)
    for a, b in zip(edges[:-1], edges[1:]):
        bl = np.nextafter(b, a)
        sol = solve_ivp(lambda tt, xx: rhs(min(tt, bl), xx), (a, b), x, method="DOP853",
                        rtol=rtol, atol=atol, dense_output=True)
        assert sol.status == 0, sol.message
        sel = (t >= a) & (t <= b)
        out[sel] = sol.sol(t[sel]).T
        x = sol.y[:, -1]
    return out


def assert_close(actual, expected, what):
    a, e = np.asarray(actual, float), np.asarray(expected, float)
    assert a.shape == e.shape, f"{what}: shape {a.shape} != {e.shape}"
    scale = max(float(np.max(np.abs(e))), 1e-3)
    err = float(np.max(np.abs(a - e))) / scale
    assert err < REL, f"{what}: relative error {err:.2e}"


# ------------------------------------------------------------------ the CLI
@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("simcross-cache")


# python -m setpoint's main, reporting whether SymPy was imported (as test_plan_cache.py)
PROBE = ("import sys\nfrom setpoint.cli import main\ncode = main(sys.argv[1:])\n"
         "sys.stderr.write('\\nSYMPY_IMPORTED=%s\\n' % ('sympy' in sys.modules))\n"
         "sys.exit(code)\n")


def cli(cache, *args, code=0, probe=False, env_extra=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), SETPOINT_CACHE=str(cache))
    env.pop("SETPOINT_NO_CACHE", None)
    env.update(env_extra or {})
    entry = ["-c", PROBE] if probe else ["-m", "setpoint"]
    res = subprocess.run([sys.executable, *entry, *map(str, args)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == code, \
        f"exit {res.returncode}\n{res.stdout[-1500:]}\n{res.stderr[-1500:]}"
    return json.loads(res.stdout), res.stderr


def simulate(cache, plant, *extra, code=0):
    return cli(cache, "simulate", PLANTS / f"{plant}.toml", *TOL, "--json", *extra, code=code)[0]


def stored_plans(cache) -> dict:
    # inode and bytes: a hit marks its entry used (the modification time moves, so the
    # cache's pruning keeps it), but never rewrites it
    return {p: (p.stat().st_ino, p.read_bytes())
            for p in (Path(cache) / "plans").glob("sweep-*.json")}


def sweep_twice(cache, plant, *extra):
    """The sweep (cold, unless an earlier sweep of the model stored its plan: the
    plan does not depend on --vary or --samples), then again from the stored plan:
    without SymPy, leaving the stored entries untouched, with the same runs."""
    args = ("sweep", PLANTS / f"{plant}.toml", *TOL, "--json", *extra)
    before = stored_plans(cache) if (Path(cache) / "plans").exists() else {}
    first, err1 = cli(cache, *args, probe=True)
    stored = stored_plans(cache)
    assert ("SYMPY_IMPORTED=True" in err1) == (len(stored) == len(before) + 1)
    second, err2 = cli(cache, *args, probe=True)
    assert "SYMPY_IMPORTED=False" in err2 and stored_plans(cache) == stored
    assert second["runs"] == first["runs"] and second["failed"] == first["failed"]
    return first


def trajectory(doc):
    return np.array(doc["t"]), np.column_stack([doc["states"][k] for k in doc["states"]])


def check_final(run, traj: np.ndarray, names, what):
    """A sweep run's final values and max |x| against the reference trajectory."""
    assert run["ok"], f"{what}: {run.get('message')}"
    for i, name in enumerate(names):
        scale = max(float(np.max(np.abs(traj[:, i]))), 1e-3)
        for key, ref in (("final", traj[-1, i]), ("max_abs", np.max(np.abs(traj[:, i])))):
            err = abs(run[key][name] - ref) / scale
            assert err < REL, f"{what}: {key} {name} = {run[key][name]!r}, reference {ref!r}"


# ------------------------------------------------------------------ plants
def derived_p(m=2.0, k=8.0, c=0.4):
    return dict(m=m, k=k, c=c, wn=math.sqrt(k / m), zeta=c / (2 * math.sqrt(k * m)),
                phi=math.atan2(c, k - 10), decay=math.exp(-c), kabs=abs(c - k),
                big=max(k, 3 * m), small=min(k, 3 * m), soft=math.log(1 + k) + math.tanh(c))


def derived_rhs(p, F):
    def f(t, x):
        return [x[1], F * p["decay"] / p["m"] - 2 * p["zeta"] * p["wn"] * x[1]
                - p["wn"] ** 2 * x[0] - p["small"] / p["big"] * math.sin(x[0])
                + p["phi"] * math.cos(x[0]) / p["soft"] - p["kabs"] / 100 * x[0] ** 3]
    return f


def test_derived_parameters_follow_the_varied_one(cache):
    doc = simulate(cache, "derived")
    t, X = trajectory(doc)
    assert list(doc["states"]) == ["x", "x'"] and doc["ok"]
    assert_close(X, reference(derived_rhs(derived_p(), 1.5), [0.3, 0.0], t), "simulate")
    # k = 5 and 12 move max/min to the other argument and phi across a quadrant; k = -1
    # leaves wn = sqrt(k/m) without a value: that run fails, the others go on;
    # F is a constant input, varied in open loop
    sw = sweep_twice(cache, "derived", "--vary", "k=5,-1,12", "--vary", "m=1.5",
                     "--vary", "F=-2")
    assert sw["failed"] == 1 and len(sw["runs"]) == 5
    bad = sw["runs"][1]
    assert bad["parameters"] == {"k": -1} and not bad["ok"] and bad["failed_at"] == 0
    assert "wn cannot be evaluated" in bad["message"]
    for (name, v), run in ((next(iter(r["parameters"].items())), r) for r in sw["runs"]
                           if r is not bad):
        p = derived_p(**{name: v}) if name != "F" else derived_p()
        F = v if name == "F" else 1.5
        ref = reference(derived_rhs(p, F), [0.3, 0.0], t)
        check_final(run, ref, ["x", "x'"], f"sweep {name}={v}")
    # the same on the SciPy core (no compiler): the failed run does not stop the other
    sp_doc, _ = cli(cache, "sweep", PLANTS / "derived.toml", *TOL, "--json", "--vary", "k=-1,5",
                    env_extra={"SETPOINT_SIM_BACKEND": "scipy"})
    assert sp_doc["backend"] == "scipy" and sp_doc["failed"] == 1
    assert sp_doc["runs"][0]["message"] == bad["message"]
    check_final(sp_doc["runs"][1], reference(derived_rhs(derived_p(k=5.0), 1.5), [0.3, 0.0], t),
                ["x", "x'"], "SciPy core, k=5")


def builtin_p(e=0.5, abs_k=1.5, max_v=2.0, E=3.0, gamma=0.1):
    I = e * E
    return dict(e=e, pi_2=math.pi / 2, abs_k=abs_k, max_v=max_v, E=E, I=I, N=0.25,
                S=math.sqrt(abs_k * I), gamma=gamma, sum=max_v + gamma)


def builtin_rhs(p):
    def f(t, x):
        u = p["max_v"] * math.cos(p["pi_2"] * t)
        return [-p["abs_k"] * x[0] + p["e"] * math.sin(p["pi_2"] * x[0]) + p["N"] * u
                - p["gamma"] * x[0] ** 3 + p["S"] / p["sum"] - p["I"] / 10]
    return f


def test_one_state_with_builtin_names(cache):
    doc = simulate(cache, "builtin_names")
    t, X = trajectory(doc)
    p = builtin_p()
    assert_close(X, reference(builtin_rhs(p), [p["max_v"]], t), "simulate")
    u = [p["max_v"] * math.cos(p["pi_2"] * s) for s in t]
    assert_close(doc["inputs"]["u"], u, "input u")
    assert_close(doc["outputs"]["y"], p["E"] * X[:, 0], "output y")
    # e and E feed I and S; max_v is the initial state, in sum and in the input
    sw = sweep_twice(cache, "builtin_names", "--vary", "e=0.2", "--vary", "E=1",
                     "--vary", "max_v=0.5")
    assert sw["failed"] == 0
    for run in sw["runs"]:
        p = builtin_p(**run["parameters"])
        check_final(run, reference(builtin_rhs(p), [p["max_v"]], t), ["x"],
                    f"sweep {run['parameters']}")
    mc = sweep_twice(cache, "builtin_names", "--samples", "3", "--perturb", "abs_k=0.3",
                     "--perturb", "E=0.2", "--seed", "5")
    assert mc["failed"] == 0 and len(mc["runs"]) == 3
    for run in mc["runs"]:
        p = builtin_p(**run["parameters"])
        check_final(run, reference(builtin_rhs(p), [p["max_v"]], t), ["x"],
                    f"Monte Carlo {run['parameters']}")


def steps_p(a=1.2, b=0.7, A=2.0, t0=0.5, t1=2.25, w=3.0, u3=0.25):
    return dict(a=a, b=b, A=A, t0=t0, t1=t1, w=w, u3=u3)


def steps_rhs(p):
    def f(t, x):
        u1 = p["A"] * H(t - p["t0"]) - p["A"] / 2 * H(t - p["t1"])
        u2 = p["b"] * math.sin(p["w"] * t) * H(t - 1)
        return [-p["a"] * x[0] + x[1] + u1, -p["b"] * x[1] - x[0] * x[1] + u2 + p["u3"]]
    return f


def steps_ref(p, t):
    return reference(steps_rhs(p), [p["A"] / 4, 0.0], t, breaks=(p["t0"], p["t1"], 1.0))


def test_inputs_as_expressions_of_t_and_parameters(cache):
    doc = simulate(cache, "step_inputs")
    t, X = trajectory(doc)
    p = steps_p()
    assert_close(X, steps_ref(p, t), "simulate")
    u1 = [p["A"] * H(s - p["t0"]) - p["A"] / 2 * H(s - p["t1"]) for s in t]
    assert doc["inputs"]["u1"] == pytest.approx(u1, abs=1e-15)
    # A is in an input and in the initial state; t0 moves a step; u3 is a constant input
    sw = sweep_twice(cache, "step_inputs", "--vary", "A=1,3", "--vary", "t0=1.3",
                     "--vary", "u3=-0.5", "--vary", "w=5")
    assert sw["failed"] == 0 and len(sw["runs"]) == 5
    for run in sw["runs"]:
        check_final(run, steps_ref(steps_p(**run["parameters"]), t), ["x1", "x2"],
                    f"sweep {run['parameters']}")


def tank_p(leak=0.05, area=0.5, rho=1.1):
    g, a_out = 9.81, 0.2
    # the operating point by hand: h = 1, q = 0.3, so v = 0 and q_base balances the flows
    q_base = a_out * math.sqrt(2 * g) + 0.05 * rho - 0.3
    return dict(area=area, a_out=a_out, g=g, leak=leak, rho=rho, q_base=q_base, q=0.3)


def tank_rhs(p, leak_of_t):
    def f(t, x):
        h, v = x
        return [(p["q"] + p["q_base"] - p["a_out"] * math.sqrt(2 * p["g"] * h)
                 - leak_of_t(t) * p["rho"] - v) / p["area"], -2 * v + h - 1]
    return f


def test_disturbance_and_unknown(cache):
    doc = simulate(cache, "disturbed")
    t, X = trajectory(doc)
    p = tank_p()

    def stepped(p):
        return lambda s: p["leak"] + 0.1 * H(s - 2)
    assert_close(X, reference(tank_rhs(p, stepped(p)), [1.4, 0.0], t, (2.0,)), "simulate")
    # a disturbance given as a number holds for the whole run
    held = simulate(cache, "disturbed", "--input", "leak=0.3")
    assert_close(trajectory(held)[1], reference(tank_rhs(p, lambda s: 0.3), [1.4, 0.0], t),
                 "--input leak=0.3")
    # an expression of the parameters (no t) too: leak = rho/4 = 0.275
    held = simulate(cache, "disturbed", "--input", "leak=rho/4")
    assert_close(trajectory(held)[1], reference(tank_rhs(p, lambda s: 0.275), [1.4, 0.0], t),
                 "--input leak=rho/4")
    # a number is the nominal value a Monte Carlo perturbs
    mc = sweep_twice(cache, "disturbed", "--input", "leak=0.3", "--samples", "2",
                     "--perturb", "leak=0.5", "--seed", "2")
    for run in mc["runs"]:
        leak = run["parameters"]["leak"]
        assert 0.15 <= leak <= 0.45
        check_final(run, reference(tank_rhs(p, lambda s: leak), [1.4, 0.0], t), ["h", "v"],
                    f"Monte Carlo leak={leak}")
    # leak is in the input expression; q_base is the unknown, q the pump held at ū
    sw = sweep_twice(cache, "disturbed", "--vary", "leak=0,0.1", "--vary", "q_base=0.7",
                     "--vary", "q=0.5", "--vary", "area=0.8")
    assert sw["failed"] == 0 and len(sw["runs"]) == 5
    for run in sw["runs"]:
        (name, v), = run["parameters"].items()
        p = tank_p(**{name: v}) if name in ("leak", "area") else {**tank_p(), name: v}
        ref = reference(tank_rhs(p, stepped(p)), [1.4, 0.0], t, (2.0,))
        check_final(run, ref, ["h", "v"], f"sweep {name}={v}")


def chain_rhs(m1=1.0, m2=0.5, m3=2.0, k1=4.0, k2=2.5, k3=1.0, c=0.3, eps=0.5):
    def f(t, x):
        p1, p2, p3, v1, v2, v3 = x
        F1, F3 = 1.0, -0.5 * H(t - 3)
        s12 = k2 * (p1 - p2) + eps * (p1 - p2) ** 3
        s23 = k3 * math.sin(p2 - p3) + c * (v2 - v3)
        return [v1, v2, v3, (-k1 * p1 - s12 - c * v1 + F1) / m1, (s12 - s23) / m2,
                (s23 - c * v3 * abs(v3) + F3) / m3]
    return f


def test_six_states(cache):
    doc = simulate(cache, "chain6")
    assert list(doc["states"]) == ["p1", "p2", "p3", "p1'", "p2'", "p3'"]
    t, X = trajectory(doc)
    x0 = [0.5, 0, 0, 0, -0.2, 0]
    assert_close(X, reference(chain_rhs(), x0, t, (3.0,)), "simulate")
    mc = sweep_twice(cache, "chain6", "--samples", "3", "--perturb", "k2=0.3",
                     "--perturb", "m3=0.2", "--seed", "7")
    assert mc["failed"] == 0
    for run in mc["runs"]:
        check_final(run, reference(chain_rhs(**run["parameters"]), x0, t, (3.0,)),
                    list(doc["states"]), f"Monte Carlo {run['parameters']}")


def test_finite_time_blow_up(cache):
    doc = simulate(cache, "blowup", code=1)
    # x' = x^2 from x0 = 1: x = 1/(1 - t), infinite at t = 1
    assert doc["ok"] is False and doc["message"] and doc["failed_at"] == pytest.approx(1, abs=1e-6)
    t = np.array(doc["t"])
    assert t[-1] < 1 and np.all(np.isfinite(doc["states"]["x"]))
    assert_close(doc["states"]["x"], 1 / (1 - t), "before the blow-up")
    sw = sweep_twice(cache, "blowup", "--vary", "x0=-1,0.25,0.5,2")
    by = {r["parameters"]["x0"]: r for r in sw["runs"]}
    assert sw["failed"] == 2 and len(by) == 4
    for x0 in (0.5, 2):
        assert by[x0]["ok"] is False and by[x0]["failed_at"] == pytest.approx(1 / x0, abs=1e-6)
        assert "blow-up" in by[x0]["message"] or "step size" in by[x0]["message"]
    for x0 in (-1, 0.25):        # 1/(1/x0 - t) stays finite up to t = 3
        assert by[x0]["ok"] and by[x0]["final"]["x"] == pytest.approx(1 / (1 / x0 - 3), rel=REL)


def test_square_root_of_a_negative(cache):
    doc = simulate(cache, "sqrt_negative", code=1)
    # s = s0 - c t reaches 0 at t = s0/c = 2; z = 2/(3c) (s0^1.5 - s^1.5) up to there
    assert doc["ok"] is False and "NaN" in doc["message"]
    assert doc["failed_at"] == pytest.approx(2, abs=1e-6)
    t = np.array(doc["t"])
    assert t[-1] <= 2 and all(v is not None for v in doc["states"]["z"])
    assert_close(doc["states"]["z"], 2 / 3 * (2 ** 1.5 - (2 - t) ** 1.5), "before the failure")
    sw = sweep_twice(cache, "sqrt_negative", "--vary", "c=0.4,1,2.5")
    by = {r["parameters"]["c"]: r for r in sw["runs"]}
    assert sw["failed"] == 2
    for c in (1, 2.5):
        assert by[c]["ok"] is False and by[c]["failed_at"] == pytest.approx(2 / c, abs=1e-6)
    run = by[0.4]
    assert run["ok"]
    assert run["final"]["z"] == pytest.approx(2 / 1.2 * (2 ** 1.5 - (2 - 1.6) ** 1.5), rel=REL)


def loop_p(m=1.0, k=2.0, b=0.6, load=None):
    wn = math.sqrt(k / m)
    p = dict(m=m, k=k, b=b, wn=wn, damp=2 * b * wn, load=(m + k + b) / 10)
    if load is not None:
        p["load"] = load
    return p


def loop_rhs(p, nominal, r):
    """Plant with PI u = ū + Kp (e + ∫e/Ti), e = r − (x − x̄), from the [controller]
    1.5*(1 + 1/(0.8 s)); x̄, ū and the unknown F0 are the nominal operating point's."""
    xbar, ubar = 0.4, 0.5
    F0 = nominal["k"] * math.sin(xbar) + nominal["load"] * xbar ** 3 - ubar
    Kp, Ti = 1.5, 0.8

    def f(t, z):
        x, v, integral = z
        e = r - (x - xbar)
        u = ubar + Kp * (e + integral / Ti)
        return [v, (u + F0 - p["damp"] * v - p["k"] * math.sin(x) - p["load"] * x ** 3)
                / p["m"], e]
    return f


def test_closed_loop_from_the_controller_section(cache):
    # [operating_point] fixes b = 0.6 (the file says 0.5): the nominal plant has b = 0.6
    nominal = loop_p()
    doc = simulate(cache, "pi_loop", "--closed-loop")
    t, X = trajectory(doc)
    assert doc["ok"] and doc["reference"] == 0.2
    assert_close(X, reference(loop_rhs(nominal, nominal, 0.2), [0.4, 0, 0], t)[:, :2],
                 "closed loop")
    # k: wn, damp and load derive from it; load is varied itself
    sw = sweep_twice(cache, "pi_loop", "--closed-loop", "--vary", "k=1.5,3",
                     "--vary", "load=0.1")
    assert sw["failed"] == 0 and len(sw["runs"]) == 3
    for run in sw["runs"]:
        p = loop_p(**run["parameters"])
        ref = reference(loop_rhs(p, nominal, 0.2), [0.4, 0, 0], t)
        check_final(run, ref[:, :2], ["x", "x'"], f"sweep {run['parameters']}")


def test_closed_loop_plan_keeps_derived_parameters_derived(tmp_path):
    """Without any override in [operating_point], load = (m + k + b)/10 must still
    follow k: plan.evaluate and SymPy round it differently (0.35000000000000003
    against 0.35), which once made it a frozen "override" of the closed-loop plan."""
    import setpoint
    from setpoint.controller import from_model
    from setpoint.equilibrium import find_operating_point
    from setpoint.sim import api
    text = (PLANTS / "pi_loop.toml").read_text().replace(", b = 0.6 }", " }")
    (tmp_path / "loop.toml").write_text(text)
    model = setpoint.load_model(tmp_path / "loop.toml")
    plan = api.closed_loop_plan(find_operating_point(model), from_model(model))
    vals = plan.values({"k": 3.0})
    p = loop_p(k=3.0, b=0.5)
    for name in ("wn", "damp", "load"):
        assert vals[name] == pytest.approx(p[name], rel=1e-14), name


def test_parameters_of_derived_parameters_in_the_operating_point(tmp_path):
    """A fixed value and a guess may name a parameter derived from a derived one
    (damp from wn from k, m): docs/reference/model-format.md, [operating_point]."""
    import setpoint
    from setpoint.equilibrium import find_operating_point
    text = (PLANTS / "pi_loop.toml").read_text().replace(
        "b = 0.6 }", 'b = "wn/2" }\nguess = { F0 = "damp" }')
    (tmp_path / "loop.toml").write_text(text)
    op = find_operating_point(setpoint.load_model(tmp_path / "loop.toml"))
    values = {p.name: v for p, v in op.parameter_values.items()}
    b = math.sqrt(2) / 2
    assert values["b"] == pytest.approx(b, rel=1e-14)
    assert values["damp"] == pytest.approx(2 * b * math.sqrt(2), rel=1e-14)
    # the equilibrium by hand: F0 = k sin(0.4) + load 0.4^3 - 0.5
    assert op.values["F0"] == pytest.approx(2 * math.sin(0.4) + (3 + b) / 10 * 0.064 - 0.5,
                                            rel=1e-12)


def test_closed_loop_holds_a_disturbance_the_operating_point_fixes(cache, tmp_path):
    """[operating_point] fixes w = 0.5 (nominal 0): the loop starts at that equilibrium
    (x = 1, F = x − w = 0.5 by hand) and, with a zero reference, must stay there."""
    model = tmp_path / "held.toml"
    model.write_text('name = "held"\n[parameters]\nw = 0\n[model]\ninputs = ["F"]\n'
                     'disturbances = ["w"]\nequations = ["x\'\' = F - x - x\' + w"]\n'
                     'outputs = ["y = x"]\n[operating_point]\nfixed = { x = 1, w = 0.5 }\n'
                     'solve = ["F"]\n[controller]\ntransfer_function = "1 + 1/s"\n')
    doc, _ = cli(cache, "simulate", model, "--closed-loop", "--reference", "0", "--t-final",
                 "5", "--points", "6", "--json")
    assert doc["states"]["x"] == pytest.approx([1.0] * 6, abs=1e-12)
    assert doc["inputs"]["F"] == pytest.approx([0.5] * 6, abs=1e-12)
    # ... and is the nominal value a closed-loop Monte Carlo perturbs
    mc, _ = cli(cache, "sweep", model, "--closed-loop", "--reference", "0", "--t-final", "5",
                "--samples", "2", "--perturb", "w=0.1", "--json")
    assert all(0.45 <= r["parameters"]["w"] <= 0.55 for r in mc["runs"]) and mc["failed"] == 0


def test_open_loop_from_the_operating_point_uses_its_parameter_overrides(tmp_path):
    # [operating_point] fixes the orifice a = 0.2 (the file says 0.1): q̄ = a sqrt(2 g h̄)
    # is an equilibrium of that plant only, so the open-loop run from (h̄, q̄) must
    # stay at h̄ = 1 (with the file's a it would rise towards 4 m: q̄ = 0.1 sqrt(2 g h)).
    text = (PLANTS.parent / "tank.toml").read_text().replace(
        "fixed = { h = 1 }", "fixed = { h = 1, a = 0.2 }")
    model = tmp_path / "tank.toml"
    model.write_text(text)
    doc, _ = cli(tmp_path / "cache", "simulate", model, "--t-final", "20", "--points", "5",
                 "--json")
    assert doc["ok"]
    assert doc["inputs"]["q"][0] == pytest.approx(0.2 * math.sqrt(2 * 9.81), rel=1e-12)
    assert max(abs(h - 1.0) for h in doc["states"]["h"]) < 1e-9
