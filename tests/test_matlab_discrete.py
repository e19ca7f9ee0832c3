"""The MATLAB/Octave script of a discrete design (report.matlab_discrete): Octave's
c2d of the continuous controller by the design's method (Tustin prewarped at the
same frequency) gives setpoint's discrete controller, and Octave reproduces the
discrete margins, closed-loop poles and step figures (plant sampled by c2d 'zoh',
the dead time in whole samples)."""

import subprocess
from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint.design.designer import analysis_for_design
from setpoint.report import matlab

from .test_report_outputs import need

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.octave, pytest.mark.slow]


def rov_sampled_text() -> str:
    text = (ROOT / "examples" / "rov.toml").read_text().split("[controller]")[0]
    return text + ("[controller]\nsample_time = 0.1\n[actuator.F]\nmin = -400\nmax = 400\n"
                   "[simulation]\nt_final = 30\n")


def dead_time_sampled_text() -> str:
    text = (ROOT / "tests" / "plants" / "hardware" / "dead_time.toml").read_text()
    return text.replace("[simulation]", "[controller]\nsample_time = 0.05\n[simulation]")


def run_script(text: str, tmp_path):
    octave = need("octave")
    model = setpoint.model_from_text(text, "sampled.toml")
    a = analysis_for_design(model)
    d = setpoint.design_controller(a, design=True)
    req = model.sections.requirements
    script = matlab.generate(a, d.controller, reference=req.reference,
                             band=req.settling_band, t_final=float(d.linear.t[-1]),
                             hardware=d.hardware)
    (tmp_path / "s.m").write_text(script)
    r = subprocess.run([octave, "--no-gui", "--quiet", "--no-window-system", "s.m"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    return d, matlab.parse_results(r.stdout)


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.mark.parametrize("text", [rov_sampled_text, dead_time_sampled_text],
                         ids=["rov-Ts0.1", "dead-time-Ts0.05"])
def test_octave_reproduces_the_discrete_design(text, tmp_path):
    d, res = run_script(text(), tmp_path)
    assert d.controller.discrete
    assert res["c2d_error"][0][0] < 1e-9           # Octave's c2d is setpoint's controller
    m = d.margins
    assert rel(res["gain_margin"][0][0], m.gain_margin) < 1e-6
    assert rel(res["gain_crossover"][0][0], m.phase_crossover) < 1e-6
    assert rel(res["phase_margin"][0][0], m.phase_margin) < 1e-6
    assert rel(res["phase_crossover"][0][0], m.crossover) < 1e-6
    got = sorted((complex(*v) for v in res["closed_pole"]), key=lambda z: (z.real, z.imag))
    want = sorted(d.poles, key=lambda z: (z.real, z.imag))
    assert np.allclose(got, want, atol=1e-8)
    assert abs(res["overshoot"][0][0] - d.linear.figures["overshoot"]) < 1e-6
    # setpoint reads a sampled output as held between samples, the script interpolates
    # the last exit linearly: within one sample
    assert abs(res["settling_time"][0][0] - d.linear.figures["settling_time"]) \
        <= d.controller.sample_time
    assert res["step_toolbox_error"][0][0] < 1e-9
