"""Every test plant's report.tex compiles with pdflatex -halt-on-error (issue 11: a
report whose symbols put a Greek letter inside \\mathrm{} stopped pdflatex), and no
\\mathrm{} holds a character pdflatex's math fonts lack.  The whole catalogue
(tests/plants/*.toml, a report each: ~20 s of CPU apiece) is marked ``long`` and runs
with ``-m long``; a few plants and a model with Greek names inside subscripts run with
the ``latex`` tests.  (pdflatex skips locally when absent and fails in CI, as in
test_report_outputs.)"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from .conftest import run_cli
from .test_report_outputs import need

ROOT = Path(__file__).resolve().parents[1]
PLANTS = sorted((ROOT / "tests" / "plants").glob("*.toml"))
# complex pairs and RHP zeros (the ROV-like Bode forms), Lagrangian equations, a
# disturbance, a model in minutes
FEW = ("furuta", "lagrange3", "tanks", "reactor_minutes")

# Names whose words are Greek letters inside a subscript (N_lambda1, omega_n1) or
# around one (x_theta2, K_phidot, sigma_max): each goes through names.nice.
GREEK_NAMES = """
name = "Greek names in subscripts"
[parameters]
N_lambda1 = 2
omega_n1 = 3
x_theta2 = 0.5
K_phidot = 1.5
sigma_max = 4
[model]
inputs = ["u_alpha1"]
equations = ["eta_1'' = -omega_n1^2*eta_1 - N_lambda1*eta_1' + x_theta2*u_alpha1 - K_phidot*sin(eta_1)/sigma_max"]
outputs = ["y_beta2 = eta_1"]
[requirements]
settling_time = 5
overshoot = 0.2
tracking = "step"
reference = 0.1
"""

_NON_ASCII_MATHRM = re.compile(r"\\mathrm\{[^}]*[^\x00-\x7f][^}]*\}")


def _compiles(model: Path, out: Path) -> None:
    pdflatex = need("pdflatex")
    r = run_cli("report", model, "-o", out, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    tex = (out / "report.tex").read_text(encoding="utf-8")
    assert not _NON_ASCII_MATHRM.search(tex), _NON_ASCII_MATHRM.search(tex).group()
    r = subprocess.run([pdflatex, "-interaction=nonstopmode", "-halt-on-error", "report.tex"],
                       cwd=out, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:]
    log = (out / "report.log").read_text(errors="replace")
    assert "Missing character" not in log
    assert (out / "report.pdf").stat().st_size > 10_000


@pytest.mark.latex
@pytest.mark.slow
@pytest.mark.long
@pytest.mark.parametrize("plant", PLANTS, ids=[p.stem for p in PLANTS])
def test_pdflatex_compiles_every_test_plant_s_report(plant, tmp_path):
    _compiles(plant, tmp_path / "report")


@pytest.mark.latex
@pytest.mark.slow
@pytest.mark.parametrize("plant", [p for p in PLANTS if p.stem in FEW],
                         ids=[p.stem for p in PLANTS if p.stem in FEW])
def test_pdflatex_compiles_a_few_plants_reports(plant, tmp_path):
    _compiles(plant, tmp_path / "report")


@pytest.mark.latex
@pytest.mark.slow
def test_pdflatex_compiles_a_report_with_greek_words_in_subscripts(tmp_path):
    model = tmp_path / "greek.toml"
    model.write_text(GREEK_NAMES, encoding="utf-8")
    _compiles(model, tmp_path / "report")
    tex = (tmp_path / "report" / "report.tex").read_text(encoding="utf-8")
    # the Greek words are letters, also with digits inside a subscript
    assert r"\omega" in tex and r"\eta" in tex and r"N_{{\lambda}1}" in tex
    assert r"\mathrm{lambda1}" not in tex
