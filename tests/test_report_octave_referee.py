"""`setpoint report` on plants it was not written for, its MATLAB/Octave script run in
GNU Octave as the independent referee.

Each plant's report is built and written (setpoint.report.build, what `setpoint report`
runs), its script run in Octave, and the script's printed numbers compared with the
numbers setpoint computed for that same report (Built.numbers: the analysis' poles and
zeros, the design's margins, closed-loop poles, linear settling time and overshoot, and
the figures of its nonlinear check).  Two plants exposed bugs of the script:

* quad_altitude: a type-2 loop with two phase crossovers.  Octave's margin() prefers
  the gain margin above 1 (11.5 at 41.2 rad/s); setpoint (and MATLAB's margin) report
  the one nearest instability, 0.2112 at 1.215 rad/s.  The script now finds every
  crossover and applies setpoint's rule.
* thermal_tanh: the nonlinear check runs 1000 s, the linear one 500 s; the script
  ran ode45 over the linear horizon, so its nonlinear final value (5.0086 against
  5.0007) and settling time (58.2 s against 57.5 s) were not setpoint's.

Plus a time unit other than seconds with the model's own [controller]
(reactor_minutes), a declared disturbance under state feedback with abs() in f
(antenna_azimuth), and a plant with neither [requirements] nor [controller]
(tunnel_diode), whose symbolic eigenvalues were 537 pt wider than the page
in report.tex.

Octave and pdflatex skip when absent locally and FAIL when absent in CI (CI=true).
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from .test_report_outputs import need   # skip locally, fail in CI without the tool

pytestmark = pytest.mark.slow      # five reports, each run in Octave

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PLANTS = ROOT / "tests" / "plants"
CASES = {
    "quad": PLANTS / "quad_altitude.toml",
    "thermal": PLANTS / "thermal_tanh.toml",
    "reactor": PLANTS / "reactor_minutes.toml",
    "antenna": PLANTS / "antenna_azimuth.toml",
    "diode": PLANTS / "tunnel_diode.toml",
}



def _report(args):
    """In a worker process: build and write the report; setpoint's numbers back."""
    model_path, outdir = args
    from setpoint import analyze, load_model
    from setpoint.report import build
    from setpoint.reportinputs import prepare
    built = build.build(prepare(analyze(load_model(model_path))))
    build.write(built, outdir)
    return built.script_name, built.numbers


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """key -> (directory, script name, setpoint's numbers); two reports at a time."""
    sys.path.insert(0, str(SRC))
    import setpoint
    assert Path(setpoint.__file__).resolve().is_relative_to(SRC.resolve()), (
        f"setpoint is imported from {setpoint.__file__}, not this checkout: run with "
        f"PYTHONPATH={SRC}")
    base = tmp_path_factory.mktemp("octave_referee")
    jobs = [(str(p), str(base / key)) for key, p in CASES.items()]
    with ProcessPoolExecutor(max_workers=2) as pool:
        return {key: (base / key, *r) for key, r in zip(CASES, pool.map(_report, jobs))}


@pytest.fixture(scope="module")
def reports(built):
    octave = need("octave")
    out = {}
    from setpoint.report.matlab import parse_results
    for key, (d, name, numbers) in built.items():
        r = subprocess.run([octave, "--no-gui", "--quiet", "--no-window-system", name + ".m"],
                           cwd=d, capture_output=True, text=True, timeout=240)
        assert "error:" not in r.stderr.replace(
            "error: ignoring const execution_exception& while preparing to exit", ""), r.stderr
        out[key] = (d, numbers, parse_results(r.stdout))   # raises if the block is missing
    return out


def _sorted(zs):
    return sorted((complex(z) for z in zs), key=lambda z: (round(z.real, 6), z.imag))


def _match(got, want, rtol=1e-6, atol=1e-9):
    got, want = _sorted(got), _sorted(want)
    assert len(got) == len(want), (got, want)
    for g, w in zip(got, want):
        assert abs(g - w) <= rtol * abs(w) + atol, (g, w)


def _same(got: float, want: float, rtol: float) -> bool:
    if math.isinf(want) or math.isnan(want):
        return math.isinf(got) if math.isinf(want) else math.isnan(got)
    return abs(got - want) <= rtol * abs(want)


@pytest.mark.parametrize("key", list(CASES))
def test_script_reproduces_the_analysis(reports, key):
    d, n, res = reports[key]
    # central differences (h = 1e-6) of f: exact for smooth f up to rounding; for
    # abs() terms c*x*|x| at x = 0 the difference is c*h (quad: 0.5e-6)
    assert res["jacobian_error"][0][0] < 1e-6
    _match([complex(*v) for v in res["pole"]], n["poles"])
    _match([complex(*v) for v in res.get("zero", [])], n["zeros"])


@pytest.mark.parametrize("key", ["quad", "thermal", "reactor", "antenna"])
def test_script_reproduces_the_loop(reports, key):
    d, n, res = reports[key]
    m = n["margins"]
    # the script's names follow Octave's margin(): gain margin at the phase crossover
    # (printed as gain_crossover), phase margin at the gain crossover (phase_crossover)
    assert _same(res["gain_margin"][0][0], m.gain_margin, 1e-6), (
        res["gain_margin"], res.get("phase_crossing"), res.get("gain_margin_toolbox"), m)
    assert _same(res["gain_crossover"][0][0], m.phase_crossover, 1e-6)
    assert _same(res["phase_margin"][0][0], m.phase_margin, 1e-6)
    assert _same(res["phase_crossover"][0][0], m.crossover, 1e-6)
    _match([complex(*v) for v in res["closed_pole"]], n["closed_poles"], 1e-6, 1e-9)
    assert res["step_toolbox_error"][0][0] < 1e-8
    assert _same(res["settling_time"][0][0], n["settling_time"], 1e-3)
    assert abs(res["overshoot"][0][0] - n["overshoot"]) < 1e-3
    # the script's nonlinear closed loop (ode45, its own f) is setpoint's nonlinear check
    nl = n["nonlinear"]
    assert n["nonlinear_kind"] == "nonlinear"
    assert _same(res["nonlinear_settling_time"][0][0], nl["settling_time"], 1e-3), (
        res["nonlinear_settling_time"], nl)
    assert abs(res["nonlinear_final"][0][0] - nl["final_value"]) <= 1e-4 * abs(nl["final_value"])
    # and the report prints the margins the script finds
    md = (d / "report.md").read_text()
    gm = res["gain_margin"][0][0]
    assert (f"| gain margin | {gm:.6g} (" in md) if math.isfinite(gm) else ("| gain margin | ∞ |" in md)
    assert f"{res['phase_margin'][0][0]:.2f}°" in md


def test_type_two_loop_margin_is_the_one_nearest_instability(reports):
    """quad_altitude: conditionally stable (two phase crossovers).  Octave's own
    margin() keeps the gain margin above 1; the script reports setpoint's."""
    d, n, res = reports["quad"]
    assert res["gain_margin"][0][0] < 1 < res["gain_margin_toolbox"][0][0]
    assert abs(res["gain_margin"][0][0] - n["margins"].gain_margin) < 1e-6


def test_time_unit_minutes(reports):
    d, n, res = reports["reactor"]
    md = (d / "report.md").read_text()
    assert "rad/min" in md
    # reactor_minutes.toml: a settling time of 40 min is required; the hand PI's
    # zero cancels the 8-minute pole, leaving (s + 0.125) among the closed-loop poles
    assert res["settling_time"][0][0] <= 40
    assert any(abs(complex(*v) + 0.125) < 1e-6 for v in res["closed_pole"])


def test_wide_symbolic_results_fit_the_page(built):
    pdflatex = need("pdflatex")
    d = built["diode"][0]
    for _ in range(2):     # twice: the table of contents
        r = subprocess.run([pdflatex, "-interaction=nonstopmode", "-halt-on-error", "report.tex"],
                           cwd=d, capture_output=True, text=True, timeout=180)
        assert r.returncode == 0, r.stdout[-3000:]
    log = (d / "report.log").read_text(errors="replace")
    overfull = [float(x) for x in re.findall(r"Overfull \\hbox \((\d+\.\d+)pt too wide", log)]
    assert all(x < 30 for x in overfull), overfull
    assert "Missing character" not in log and "LaTeX Warning: File" not in log
