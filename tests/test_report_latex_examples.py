"""Every example's report.tex compiles with pdflatex -halt-on-error: a name, a unit or a
formula that LaTeX cannot typeset stops the run here, not on a user's machine.
(pdflatex skips locally when absent and fails in CI, as in test_report_outputs.)"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from .conftest import run_cli
from .test_report_outputs import need

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))


@pytest.mark.latex
@pytest.mark.slow
@pytest.mark.parametrize("example", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_pdflatex_compiles_every_example_s_report(example, tmp_path):
    pdflatex = need("pdflatex")
    out = tmp_path / "report"
    r = run_cli("report", example, "-o", out, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    # once is enough to stop on an error (the table of contents needs a second run)
    r = subprocess.run([pdflatex, "-interaction=nonstopmode", "-halt-on-error", "report.tex"],
                       cwd=out, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:]
    log = (out / "report.log").read_text(errors="replace")
    assert "Missing character" not in log
    assert "LaTeX Warning: File" not in log          # a missing figure
    assert (out / "report.pdf").stat().st_size > 10_000
