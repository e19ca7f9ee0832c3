"""`setpoint export MODEL --c DIR`: the generated C99 controller, compiled with the
system compiler and run sample by sample in closed loop with the compiled plant
(the model's generated C and setpoint's Dormand–Prince, in a harness written
here): its command sequence equals the sampled-data simulation's to 1e-9."""

import shutil
import subprocess
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint import controller as ctl
from setpoint.equilibrium import find_operating_point
from setpoint.errors import ModelError, OutputExistsError
from setpoint.export import HEADER, SOURCE, c_controller, export_c, write_c
from setpoint.hardware import Actuator, Hardware, Sampling, Sensor
from setpoint.render.quote import c_double
from setpoint.sim.api import open_loop_plan
from setpoint.sim.sampled import AntiWindup, as_law, simulate_sampled

from .conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
HW_PLANTS = ROOT / "tests" / "plants" / "hardware"
CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")

HARNESS = r"""
#include <stdio.h>
#include "dopri5.c"
#include "setpoint_controller.h"
void sp_setup(double *p);
void sp_rhs(double t, const double *x, const double *p, const double *k, double *dx);
void sp_record(double t, const double *x, const double *p, const double *k, double *y);
int sp_nconstants(void);

int main(void) {
    enum { N = %(n)d, NY = %(ny)d, NP = %(np)d, NS = %(ns)d, SLOT = %(slot)d, YI = %(yi)d };
    double p[NP + 64] = {%(p)s}, x[N] = {%(x0)s}, rec[NY], lx[2 * N], grid[2];
    const double Ts = %(ts)s, yres = %(yres)s, ref = %(ref)s, opt[5] = {%(opt)s};
    double dummy = 0.0, h = 0.0, held = %(ubar)s, tfail;
    int got, delay = %(delay)d;
    sp_model m = {N, NY, NP, sp_nconstants(), sp_setup, sp_rhs, sp_record};
    setpoint_controller c;
    setpoint_init(&c);
    p[SLOT] = held;
    sp_setup(p);
    for (int k = 0; k < NS; k++) {
        double t = k * Ts, y, u;
        sp_record(t, x, p, &dummy, rec);
        y = yres > 0 ? yres * round(rec[YI] / yres) : rec[YI];
        setpoint_step(&c, &ref, &y, &u);
        printf("%%.17g\n", u);
        if (delay) { p[SLOT] = held; held = u; } else p[SLOT] = u;
        sp_setup(p);
        if (k == NS - 1) break;
        grid[0] = t; grid[1] = (k + 1) * Ts;
        if (sp_integrate(&m, p, &dummy, x, 2, grid, 0, 0, opt, lx, &got, &tfail, 0, &h))
            return 1;
        for (int i = 0; i < N; i++) x[i] = lx[N + i];
    }
    return 0;
}
"""


def _list(values) -> str:
    return ", ".join(c_double(float(v)) for v in values)


def harness_commands(tmp_path, op, controller, hw, *, reference, t_final, anti_windup=None,
                     rtol=1e-10, atol=1e-12):
    """The exported controller in closed loop with the compiled plant: u[k]."""
    model = op.model
    code = c_controller(op, controller, hw, anti_windup=anti_windup)
    write_c(code, tmp_path)
    plan = open_loop_plan(model, op=op)
    P, _, X0, _ = plan.arrays([{}])
    law = code.law
    u, y = law.outputs[0], code.measured[0]
    sensor = hw.sensor(y)
    (tmp_path / "plant.c").write_text(plan._engine.source)
    (tmp_path / "dopri5.c").write_text(
        resources.files("setpoint.sim").joinpath("dopri5.c").read_text())
    ns = int(np.floor(t_final / law.dt * (1 + 1e-12) + 1e-9)) + 1
    (tmp_path / "harness.c").write_text(HARNESS % dict(
        n=X0.shape[1], ny=plan.layout.n_record, np=P.shape[1], ns=ns,
        slot=plan.slots.index(f"u:{u}"), yi=model.output_names.index(y), p=_list(P[0]),
        x0=_list(X0[0]), ts=c_double(law.dt), yres=c_double(sensor.resolution if sensor else 0.0),
        ref=c_double(code.y_bar[code.references[0]] + reference),
        opt=_list([rtol, atol, 0.0, 1e12, 5e6]), ubar=c_double(op.values[u]),
        delay=hw.sampling.computation_delay))
    exe = tmp_path / "loop"
    subprocess.run([CC, "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-Wno-unused-function",
                    "-Wno-unused-parameter", "-o", str(exe), str(tmp_path / "harness.c"),
                    str(tmp_path / SOURCE), str(tmp_path / "plant.c"), "-I", str(tmp_path),
                    "-lm"], check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return np.array([float(v) for v in out.split()])


def check_equal(tmp_path, path, hw, *, reference, t_final, anti_windup=None, controller=None):
    model = setpoint.load_model(path)
    op = find_operating_point(model)
    K = controller or ctl.from_model(model)
    run = simulate_sampled(op, K, hw, reference=reference, t_final=t_final,
                           points=int(round(t_final / hw.sampling.sample_time)) + 1,
                           anti_windup=anti_windup, rtol=1e-10, atol=1e-12)
    assert run.ok
    got = harness_commands(tmp_path, op, K, hw, reference=reference, t_final=t_final,
                           anti_windup=anti_windup)
    want = run.commands[:, 0]
    assert got.shape == want.shape
    assert np.max(np.abs(got - want)) <= 1e-9 * max(1.0, np.max(np.abs(want)))
    return run, got


@needs_cc
@pytest.mark.slow
def test_rov_c_controller_equals_the_sampled_simulation(tmp_path):
    hw = Hardware(sampling=Sampling(0.05))
    check_equal(tmp_path, ROOT / "examples" / "rov.toml", hw, reference=1.0, t_final=30)


@needs_cc
@pytest.mark.slow
def test_maglev_c_controller_equals_the_sampled_simulation(tmp_path):
    hw = Hardware(actuators=(Actuator("V", min=0.0, max=40.0),), sensors=(Sensor("y", 1e-6),),
                  sampling=Sampling(0.001))
    check_equal(tmp_path, HW_PLANTS / "maglev_lead.toml", hw, reference=0.001, t_final=0.3)


@needs_cc
@pytest.mark.parametrize("aw", [None, "conditional", "back-calculation"])
@pytest.mark.slow
def test_saturating_pi_c_controller_equals_the_sampled_simulation(tmp_path, aw):
    hw = Hardware(actuators=(Actuator("q", min=0.0, max=0.6, rate=0.5, resolution=0.001),),
                  sampling=Sampling(0.05, computation_delay=1))
    windup = {"conditional": AntiWindup("conditional"),
              "back-calculation": AntiWindup("back-calculation", np.full((1, 1), 0.5))}.get(aw)
    run, got = check_equal(tmp_path, HW_PLANTS / "pi_tank.toml", hw, reference=0.5, t_final=30,
                           anti_windup=windup)
    assert run.saturated and got.max() == 0.6


HOSTILE = "evil */ int x; /* \\\n#include <stdlib.h>\u0007\u001b[31m\r\n??/\n*/ #define X 1"


def assert_quoted(files: dict[str, str]) -> None:
    for src in files.values():
        for line in src.splitlines():
            if "/*" in line:
                assert line.count("/*") == 1 and line.count("*/") == 1
                assert line.rstrip().endswith("*/") and "\\" not in line and "??" not in line
        assert "#include <stdlib.h>" not in src and "#define X" not in src
        assert all(ch == "\n" or 32 <= ord(ch) < 127 for ch in src)


def test_hostile_model_text_stays_in_comments(tmp_path, write_model):
    # what the loader lets through (a comment closer and a backslash in the name, line
    # breaks in the description), from a model file ...
    text = (HW_PLANTS / "pi_tank.toml").read_text()
    text = text.replace('name = "PI tank with a saturating pump"',
                        'name = "evil */ int x; /* \\\\ #include <stdlib.h>"\n'
                        'description = "one\\n*/ system(1); /*\\\\\\nmore ??/"\n'
                        '[units]\nh = "m */ #define X 1"')
    model = setpoint.load_model(write_model(text))
    assert "*/" in model.name and "\n" in model.description
    paths = export_c(model, tmp_path / "out", sample_time=0.1)
    assert_quoted({p.name: p.read_text() for p in paths})
    # ... and what a library caller may build: control characters, CR, ESC, BEL
    op = find_operating_point(model)
    code = c_controller(op, ctl.from_model(model), Hardware(sampling=Sampling(0.1)))
    from dataclasses import replace
    evil = replace(code, model_name=HOSTILE, description=HOSTILE,
                   units={k: HOSTILE for k in code.units})
    files = evil.files()
    assert_quoted(files)
    if CC:
        write_c(evil, tmp_path / "evil")
        subprocess.run([CC, "-std=c99", "-Wall", "-Werror", "-c", str(tmp_path / "evil" / SOURCE),
                        "-o", str(tmp_path / "k.o")], check=True, capture_output=True)


def test_numpy_numbers_become_c_doubles():
    assert c_double(np.float64(-0.1)) == "(-0.1)"


def test_export_refuses_to_overwrite_without_force(tmp_path):
    out = tmp_path / "ctl"
    rc = run_cli("export", str(ROOT / "examples" / "rov.toml"), "--c", str(out),
                 "--sample-time", "0.01")
    assert rc.returncode == 0, rc.stderr
    header = (out / HEADER).read_text()
    assert "#define SETPOINT_SAMPLE_TIME 0.01" in header
    for macro in ("SETPOINT_NR 1", "SETPOINT_NY 1", "SETPOINT_NU 1"):
        assert f"#define {macro}" in header
    (out / SOURCE).write_text("mine")
    rc = run_cli("export", str(ROOT / "examples" / "rov.toml"), "--c", str(out),
                 "--sample-time", "0.02")
    assert rc.returncode != 0 and "--force" in rc.stderr
    assert (out / SOURCE).read_text() == "mine"
    assert "SAMPLE_TIME 0.01" in (out / HEADER).read_text()
    rc = run_cli("export", str(ROOT / "examples" / "rov.toml"), "--c", str(out),
                 "--sample-time", "0.02", "--force")
    assert rc.returncode == 0
    assert "SAMPLE_TIME 0.02" in (out / HEADER).read_text()


def test_export_without_a_sample_time_asks_for_one(tmp_path):
    rc = run_cli("export", str(ROOT / "examples" / "rov.toml"), "--c", str(tmp_path / "k"))
    assert rc.returncode != 0 and "--sample-time" in rc.stderr
    assert not (tmp_path / "k" / HEADER).exists()
    model = setpoint.load_model(ROOT / "examples" / "rov.toml")
    with pytest.raises(ModelError, match="sample time"):
        export_c(model, tmp_path / "k")


@pytest.mark.slow
def test_export_library_refuses_existing_files(tmp_path):
    model = setpoint.load_model(ROOT / "examples" / "rov.toml")
    export_c(model, tmp_path, sample_time=0.1)
    with pytest.raises(OutputExistsError):
        export_c(model, tmp_path, sample_time=0.1)


def test_an_operating_point_outside_the_actuator_range_is_refused():
    model = setpoint.load_model(HW_PLANTS / "pi_tank.toml")
    op = find_operating_point(model)
    hw = Hardware(actuators=(Actuator("q", min=0.0, max=0.3),), sampling=Sampling(0.1))
    with pytest.raises(ModelError, match="outside the actuator"):
        c_controller(op, ctl.from_model(model), hw)
    assert as_law(ctl.from_model(model), hw).dt == 0.1


def test_export_designs_a_discrete_controller_with_the_actuator_built_in(tmp_path, write_model):
    # no [controller]: the design runs at the sample time asked for, with the pump's range
    text = (ROOT / "tests" / "plants" / "tank.toml").read_text() + \
        "\n[actuator.q]\nmin = 0\nmax = 0.6\n"
    rc = run_cli("export", write_model(text), "--c", tmp_path / "k", "--sample-time", "0.1")
    assert rc.returncode == 0, rc.stderr
    src = (tmp_path / "k" / SOURCE).read_text()
    assert "if (s > 0.6) s = 0.6;" in src and "if (s < 0.0) s = 0.0;" in src
    assert "#define SETPOINT_SAMPLE_TIME 0.1" in (tmp_path / "k" / HEADER).read_text()


@pytest.mark.slow
def test_a_discrete_design_gives_its_c_files_with_its_anti_windup(write_model):
    # the PI tank designed at Ts = 0.1 with a pump that saturates in the verification:
    # the design's anti-windup is in the C code it hands a report
    from setpoint.export import design_files
    text = (HW_PLANTS / "pi_tank.toml").read_text().replace(
        '[controller]\ntransfer_function = "0.8*(1 + 1/(1.5*s))"',
        "[actuator.q]\nmin = 0\nmax = 0.6\n[requirements]\nsettling_time = 10\n"
        "settling_band = 0.02\novershoot = 0.05\ntracking = \"step\"\nreference = 0.5\n"
        "[controller]\nsample_time = 0.1")
    model = setpoint.load_model(write_model(text))
    design = setpoint.design_controller(setpoint.analyze(model))
    files = design_files(design)
    assert "#define SETPOINT_SAMPLE_TIME 0.1" in files[HEADER]
    assert "if (s > 0.6) s = 0.6;" in files[SOURCE]
    method = design.hardware.anti_windup
    assert method is not None
    assert ("SP_L" in files[SOURCE]) == (method == "back-calculation")
    assert ("freeze = 1" in files[SOURCE]) == (method == "conditional")


def test_a_continuous_design_has_no_c_files():
    from setpoint.export import design_files
    model = setpoint.load_model(HW_PLANTS / "pi_tank.toml")

    class Continuous:
        controller = ctl.from_model(model)
    with pytest.raises(ModelError, match="continuous"):
        design_files(Continuous())


def test_a_saturating_integrator_gets_anti_windup_by_default(tmp_path, write_model):
    # the PI tank's pump saturates: by default the export builds in the anti-windup the
    # design would choose (back-calculation: the PI's zero is inside the unit circle);
    # "none" leaves it out, conditional holds the state
    text = (HW_PLANTS / "pi_tank.toml").read_text().replace(
        "[controller]", "[actuator.q]\nmin = 0\nmax = 0.6\n\n[controller]")
    path = write_model(text)
    model = setpoint.load_model(path)
    for option, marker in (("auto", "SP_L"), ("none", None),
                           (AntiWindup("conditional"), "freeze = 1")):
        out = tmp_path / str(marker)
        export_c(model, out, sample_time=0.05, anti_windup=option)
        src = (out / SOURCE).read_text()
        assert ("SP_L" in src) == (marker == "SP_L")
        assert ("freeze = 1" in src) == (marker == "freeze = 1")
    # the command line's choice reaches it
    rc = run_cli("export", path, "--c", tmp_path / "cli", "--sample-time", "0.05",
                 "--anti-windup", "conditional")
    assert rc.returncode == 0, rc.stderr
    assert "freeze = 1" in (tmp_path / "cli" / SOURCE).read_text()
    # without a limit there is nothing to wind up
    plain = setpoint.load_model(HW_PLANTS / "pi_tank.toml")
    export_c(plain, tmp_path / "plain", sample_time=0.05)
    assert "SP_L" not in (tmp_path / "plain" / SOURCE).read_text()
    with pytest.raises(ModelError, match="anti_windup"):
        export_c(plain, tmp_path / "bad", sample_time=0.05, anti_windup="sometimes")


@needs_cc
@pytest.mark.slow
def test_the_examples_maglev_designed_controller_in_c_equals_the_sampled_simulation(tmp_path):
    # examples/maglev.toml as it is: the controller setpoint designs for it (a fast
    # observer-based state feedback), sampled every 0.1 ms, with a voltage range
    model = setpoint.load_model(ROOT / "examples" / "maglev.toml")
    design = setpoint.design_controller(setpoint.analyze(model))
    hw = Hardware(actuators=(Actuator("V", min=0.0, max=60.0),), sampling=Sampling(1e-4))
    run, got = check_equal(tmp_path, ROOT / "examples" / "maglev.toml", hw, reference=0.001,
                           t_final=0.2, controller=design.controller)
    assert abs(run.trajectory.outputs["y"][-1] - 0.011) < 1e-4       # it tracks the step


def test_matched_export_maps_the_controllers_poles(tmp_path):
    # the ROV's C(s) has poles at -1/0.72, -1/0.095, -1/0.091: matched puts them at e^{pTs}
    import re
    model = setpoint.load_model(ROOT / "examples" / "rov.toml")
    export_c(model, tmp_path, sample_time=0.1, method="matched")
    line = next(ln for ln in (tmp_path / SOURCE).read_text().splitlines() if "SP_A[" in ln)
    A = np.array([float(v) for v in re.findall(r"-?\d[\d.e+-]*", line.split("=", 1)[1])])
    z = np.sort(np.linalg.eigvals(A.reshape(3, 3)).real)
    want = np.sort(np.exp(-0.1 / np.array([0.72, 0.095, 0.091])))
    assert z == pytest.approx(want, rel=1e-9)


@pytest.mark.slow
def test_export_runs_the_discrete_controller_the_design_verifies(tmp_path):
    # the model's continuous C(s) at Ts = 0.1: the exported matrices are those of
    # design.hardware_loop.delivered_controller (Tustin prewarped at the crossover)
    import re
    from setpoint.design.hardware_loop import delivered_controller
    model = setpoint.load_model(ROOT / "examples" / "rov.toml")
    export_c(model, tmp_path, sample_time=0.1)
    hw = Hardware(sampling=Sampling(0.1))
    Kd = delivered_controller(setpoint.analyze(model), ctl.from_model(model), hw)
    src = (tmp_path / SOURCE).read_text()
    for name, M in (("SP_A", Kd.system.A), ("SP_C", Kd.system.C), ("SP_D", Kd.system.D)):
        line = next(ln for ln in src.splitlines() if f"{name}[" in ln)
        got = [float(v) for v in re.findall(r"-?\d[\d.e+-]*", line.split("=", 1)[1])]
        assert got == list(np.ravel(M))
