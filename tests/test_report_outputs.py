"""`setpoint report`: the files, the Octave cross-check, pdflatex, headless Chromium.

Tests needing octave, pdflatex or chromium skip when the tool is absent
locally, and FAIL when it is absent in CI (CI=true), so CI cannot pass
without running them.  The reference numbers are setpoint's own (computed
here through the library), and also the independent ones of
tests/seed-reference.md (ROV) for the margins and settling time.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from .conftest import on_terminal

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def need(tool: str) -> str:
    path = shutil.which(tool)
    if path:
        return path
    if os.environ.get("CI") == "true":
        pytest.fail(f"{tool} is required in CI (install it with .ci/report-checks.sh)")
    pytest.skip(f"{tool} is not installed")


def setpoint(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "setpoint", *args], env=ENV, cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def rov(tmp_path_factory):
    out = tmp_path_factory.mktemp("rov")
    r = setpoint("report", "examples/rov.toml", "-o", str(out))
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def rov_numbers():
    """setpoint's own numbers for the ROV, through the library (analysis and design)."""
    sys.path.insert(0, str(SRC))
    from setpoint import load_model
    from setpoint.analysis import analyze
    from setpoint.reportinputs import report_design as run_design
    m = load_model(ROOT / "examples/rov.toml")
    a = analyze(m)
    d, why = run_design(a)
    assert d is not None, why
    return {"poles": a.tf().poles, "zeros": a.tf().zeros, "design": d}


# ---------------------------------------------------------------- files and CLI
def test_report_files(rov):
    for name in ("report.html", "report.tex", "report.md", "setpoint_rov.m"):
        assert (rov / name).stat().st_size > 1000, name
    svgs = sorted(p.stem for p in (rov / "figures").glob("*.svg"))
    pdfs = sorted(p.stem for p in (rov / "figures").glob("*.pdf"))
    assert svgs == pdfs
    for must in ("bode_G_y_F", "pzmap_G_y_F", "root_locus", "nyquist", "bode_loop", "step_linear",
                 "step_linear_nonlinear", "effort"):
        assert must in svgs
    md = (rov / "report.md").read_text()
    for stem in svgs:
        assert f"figures/{stem}.svg" in md
    tex = (rov / "report.tex").read_text()
    for stem in pdfs:
        assert f"figures/{stem}.pdf" in tex


def test_refuses_to_overwrite_without_force(tmp_path):
    (tmp_path / "report.html").write_text("mine")
    r = setpoint("report", "examples/rov.toml", "-o", str(tmp_path))
    assert r.returncode == 2
    assert "already exists" in r.stderr and "--force" in r.stderr
    assert (tmp_path / "report.html").read_text() == "mine"


def test_report_sections_cover_the_exam(rov):
    html = (rov / "report.html").read_text()
    for title in ("Model and parameters", "Equations of motion", "Equilibrium", "Linearization",
                  "Free evolution and modes", "Stability", "Transfer function",
                  "Requirements", "controller design", "Linear verification",
                  "Nonlinear verification"):
        assert title in html, title
    for item in ("1a", "1b", "1c", "1d", "1e", "2a", "2b–2d", "2e", "2f"):
        assert f"item {item}" in html, item


# ---------------------------------------------------------------- Octave
def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def _match(got: list[complex], want, rtol: float, atol: float):
    got = sorted(got, key=lambda z: (round(z.real, 6), z.imag))
    want = sorted((complex(w) for w in want), key=lambda z: (round(z.real, 6), z.imag))
    assert len(got) == len(want), (got, want)
    for g, w in zip(got, want):
        assert abs(g - w) <= rtol * abs(w) + atol, (g, w)


def test_octave_script_reproduces_setpoint(rov, rov_numbers):
    octave = need("octave")
    from setpoint.report.matlab import parse_results
    work = Path(tempfile.mkdtemp())
    shutil.copy(rov / "setpoint_rov.m", work)
    r = subprocess.run([octave, "--no-gui", "--quiet", "--no-window-system", "setpoint_rov.m"],
                       cwd=work, capture_output=True, text=True, timeout=240)
    res = parse_results(r.stdout)      # raises if the block is missing (script failed)
    assert res["jacobian_error"][0][0] < 1e-6      # f written for Octave is the model's f
    poles = [complex(*v) for v in res["pole"]]
    zeros = [complex(*v) for v in res["zero"]]
    n = rov_numbers
    # 1e-6 relative; the pole at the origin is exactly 0 in setpoint, ~1e-17 in Octave.
    _match(poles, n["poles"], 1e-6, 1e-12)
    _match(zeros, n["zeros"], 1e-6, 1e-12)
    d = n["design"]
    m = d.margins
    # Octave's margin(): gain margin at the phase crossover, phase margin at the gain crossover.
    assert _rel(res["gain_margin"][0][0], m.gain_margin) < 1e-6
    assert _rel(res["gain_crossover"][0][0], m.phase_crossover) < 1e-6
    assert _rel(res["phase_margin"][0][0], m.phase_margin) < 1e-6
    assert _rel(res["phase_crossover"][0][0], m.crossover) < 1e-6
    _match([complex(*v) for v in res["closed_pole"]], d.poles, 1e-6, 1e-12)
    assert _rel(res["settling_time"][0][0], d.linear.figures["settling_time"]) < 0.01
    assert abs(res["overshoot"][0][0] - d.linear.figures["overshoot"]) < 1e-3
    # The toolbox's own step() agrees with the script's exact samples.
    assert res["step_toolbox_error"][0][0] < 1e-6
    # tests/seed-reference.md, ROV: GM 2.835 at 2.531 rad/s, PM 63.46° at 0.5033 rad/s,
    # 5 % settling in 3.83 s; nonlinear at 1 m meets R1 (settles well within 7 s).
    assert abs(res["gain_margin"][0][0] - 2.835) < 1e-3
    assert abs(res["phase_margin"][0][0] - 63.46) < 1e-2
    assert abs(res["settling_time"][0][0] - 3.83) < 0.02
    assert res["nonlinear_settling_time"][0][0] < 7
    assert abs(res["nonlinear_final"][0][0] - 1.0) < 0.01


# ---------------------------------------------------------------- LaTeX
@pytest.mark.latex
def test_pdflatex_compiles_the_rov_report(rov):
    pdflatex = need("pdflatex")
    work = Path(tempfile.mkdtemp())
    shutil.copytree(rov, work, dirs_exist_ok=True)
    for _ in range(2):     # twice: the table of contents
        r = subprocess.run([pdflatex, "-interaction=nonstopmode", "-halt-on-error", "report.tex"],
                           cwd=work, capture_output=True, text=True, timeout=180)
        assert r.returncode == 0, r.stdout[-3000:]
    log = (work / "report.log").read_text(errors="replace")
    assert "LaTeX Warning: File" not in log          # a missing figure
    assert "Missing character" not in log
    overfull = [float(x) for x in re.findall(r"Overfull \\hbox \((\d+\.\d+)pt too wide", log)]
    assert all(x < 30 for x in overfull), overfull
    assert (work / "report.pdf").stat().st_size > 50_000


# ---------------------------------------------------------------- Chromium
CHECK_JS = r"""
<script>
(function () {
  var errors = [];
  window.addEventListener('error', function (e) { errors.push(String(e.message)); });
  function run() {
    var out = {errors: errors, figures: 0, empty_figures: [], math: 0, bad_fractions: 0,
               leftover: []};
    document.querySelectorAll('figure').forEach(function (f) {
      out.figures++;
      var s = f.querySelector('svg');
      var r = s ? s.getBoundingClientRect() : null;
      if (!r || r.width < 100 || r.height < 50) out.empty_figures.push(f.id);
    });
    document.querySelectorAll('math').forEach(function (m) {
      out.math++;
      if (m.getBoundingClientRect().width <= 0) out.bad_fractions++;
    });
    // MathML laid out: a fraction's numerator sits above its denominator.
    document.querySelectorAll('mfrac').forEach(function (f) {
      var a = f.children[0].getBoundingClientRect(), b = f.children[1].getBoundingClientRect();
      if (!(a.bottom <= b.top + 2)) out.bad_fractions++;
    });
    var walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
    var node;
    while ((node = walker.nextNode())) {
      if (node.parentElement.closest('math, pre, code, script, svg')) continue;
      if (/\$|\\frac|\\begin|\\left|\\mathrm|\\theta/.test(node.nodeValue))
        out.leftover.push(node.nodeValue.slice(0, 80));
    }
    var pre = document.createElement('pre');
    pre.id = 'setpoint-check';
    pre.textContent = JSON.stringify(out);
    document.body.appendChild(pre);
  }
  run();
})();
</script>
"""


class _Pre(HTMLParser):
    def __init__(self):
        super().__init__()
        self.inside, self.text = False, ""

    def handle_starttag(self, tag, attrs):
        self.inside = self.inside or (tag == "pre" and ("id", "setpoint-check") in attrs)

    def handle_data(self, data):
        if self.inside:
            self.text += data

    def handle_endtag(self, tag):
        if tag == "pre":
            self.inside = False


def browser_check(html_path: Path) -> dict:
    chromium = need("chromium")
    work = Path(tempfile.mkdtemp())
    page = work / "check.html"
    page.write_text(html_path.read_text().replace("</body>", CHECK_JS + "</body>"))
    profile = tempfile.mkdtemp()
    r = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                        "--no-first-run", "--disable-background-networking",
                        "--disable-component-update", "--disable-sync",
                        f"--user-data-dir={profile}", "--window-size=1000,1400", "--dump-dom",
                        page.as_uri()], capture_output=True, text=True, timeout=120)
    p = _Pre()
    p.feed(r.stdout)
    assert p.text, "the page did not run its check (Chromium failed to load it): " + r.stderr[-2000:]
    return json.loads(p.text)


def test_chromium_renders_the_rov_report(rov):
    res = browser_check(rov / "report.html")
    n_fig = len(list((rov / "figures").glob("*.svg")))
    assert res["errors"] == []
    assert res["figures"] == n_fig and res["empty_figures"] == []
    assert res["math"] > 100 and res["bad_fractions"] == 0
    assert res["leftover"] == []


@pytest.fixture(scope="module")
def cartpole(tmp_path_factory):
    out = tmp_path_factory.mktemp("cartpole")
    r = setpoint("report", "examples/cartpole.toml", "-o", str(out))
    assert r.returncode == 0, r.stderr
    return out


def test_cartpole_octave_script_checks_the_state_feedback(cartpole):
    """The upright cart–pole is regulated by state feedback on two outputs (θ and the
    cart position) and verified on a step of the disturbance force: the script must
    rebuild that loop and, with its own ode45, find the nonlinear plant recovering
    within the settling time the example asks for."""
    octave = need("octave")
    from setpoint.report.matlab import parse_results
    work = Path(tempfile.mkdtemp())
    shutil.copy(cartpole / "setpoint_cartpole.m", work)
    r = subprocess.run([octave, "--no-gui", "--quiet", "--no-window-system", "setpoint_cartpole.m"],
                       cwd=work, capture_output=True, text=True, timeout=240)
    res = parse_results(r.stdout)
    assert res["jacobian_error"][0][0] < 1e-6
    # Physics on paper: upright poles ±sqrt(g (M + m) / (M l)), two at the origin.
    assert sorted(round(v[0], 6) for v in res["pole"])[-1] > 0
    assert all(v[0] < 0 for v in res["closed_pole"]) and len(res["closed_pole"]) > 4
    assert res["step_toolbox_error"][0][0] < 1e-8
    assert res["gain_margin"][0][0] > 1 and res["phase_margin"][0][0] > 30
    # examples/cartpole.toml [requirements]: settling_time = 3 (2 % band).
    assert res["settling_time"][0][0] <= 3.0
    assert res["nonlinear_settling_time"][0][0] <= 3.0
    assert abs(res["nonlinear_final"][0][0]) < 1e-6
    lin_peak, nl_peak = res["peak_deviation"][0][0], res["nonlinear_peak_deviation"][0][0]
    assert lin_peak > 0 and abs(nl_peak - lin_peak) <= 0.01 * lin_peak
    md = (cartpole / "report.md").read_text()
    # The script's margins are the report's (loop broken at the plant input).
    assert f"{res['phase_margin'][0][0]:.4g}" in md.replace("°", "")


def test_cartpole_report_has_the_lagrangian_derivation(cartpole):
    tmp_path = cartpole
    html = (tmp_path / "report.html").read_text()
    assert "Euler–Lagrange" in html and "Lagrangian" in html
    for title in ("Parametric study", "Phase portraits", "Nonlinear simulation"):
        assert title in html, title
    figs = {p.stem for p in (tmp_path / "figures").glob("*.svg")}
    assert {"time_plots", "study_m", "study_l", "study_M", "study_F"} <= figs
    assert sum(1 for f in figs if f.startswith("phase_")) == 5
    md = (tmp_path / "report.md").read_text()
    assert r"\frac{\partial L}{\partial \dot{\theta}}" in md
    if shutil.which("chromium") or os.environ.get("CI") == "true":
        res = browser_check(tmp_path / "report.html")
        assert res["errors"] == [] and res["leftover"] == [] and res["bad_fractions"] == 0


def test_tanks_report_two_inputs_and_a_loop_without_phase_crossover(tmp_path):
    """Two tanks: two inputs, two outputs, a disturbance, and a designed loop whose
    phase never reaches −180° (no gain margin, no phase crossover): the Bode figure
    and the script must cope with the missing crossover."""
    # Run on a terminal, as a user does: the report's stages show on one line as they go.
    code, out = on_terminal("report", "examples/tanks.toml", "-o", str(tmp_path))
    assert code == 0, out
    stages = re.findall(r"setpoint report: ([a-zA-Z/ ]+) \((\d)/6\)", out)
    assert [k for _, k in stages] == sorted(k for _, k in stages) and ("writing the files", "6") in stages
    # the progress line is blanked before the summary, which stands alone on its line
    assert re.search(r"\r *\rsetpoint report: wrote \d+ files to ", out)
    md = (tmp_path / "report.md").read_text()
    assert "| gain margin | ∞ |" in md
    assert (tmp_path / "figures" / "bode_loop.svg").exists()
    if not (shutil.which("octave") or os.environ.get("CI") == "true"):
        return
    from setpoint.report.matlab import parse_results
    r = subprocess.run([need("octave"), "--no-gui", "--quiet", "--no-window-system",
                        "setpoint_tanks.m"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=240)
    res = parse_results(r.stdout)
    assert res["jacobian_error"][0][0] < 1e-6
    assert all(v[0] < 0 for v in res["closed_pole"])
    assert res["gain_margin"][0][0] == float("inf")
    assert f"{res['phase_margin'][0][0]:.2f}°" in md
    # The script's own ode45 closed loop ends at the reference step (tracking, type 1).
    assert abs(res["nonlinear_final"][0][0] - 0.05) < 1e-4
