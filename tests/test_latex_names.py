"""Names with Greek characters inside a word (λ1) reach LaTeX as commands, never
inside \\mathrm{} (pdflatex stops on the character: no glyph in its math fonts)."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from setpoint.render.names import nice


@pytest.mark.parametrize("name, tex", [("N_λ1", r"N_{{\lambda}1}"), ("λ1", r"{\lambda}1"),
                                       ("x_λab", r"x_{{\lambda}\mathrm{ab}}"),
                                       # a Greek word and digits in a subscript: N_lambda1
                                       # reads N_λ1, not the word "lambda1"
                                       ("N_lambda1", r"N_{{\lambda}1}"),
                                       ("x_theta2", r"x_{{\theta}2}")])
def test_greek_characters_inside_a_word_become_commands(name, tex):
    assert nice(name).latex() == tex


def test_pdflatex_compiles_them(tmp_path):
    pdflatex = shutil.which("pdflatex")
    if pdflatex is None:
        pytest.skip("pdflatex not installed")
    body = " ".join(f"${nice(n).latex()}$" for n in ("N_λ1", "λ1", "x_λab", "theta_dot"))
    (tmp_path / "n.tex").write_text("\\documentclass{article}\\begin{document}" + body
                                    + "\\end{document}\n", encoding="utf-8")
    r = subprocess.run([pdflatex, "-interaction=nonstopmode", "-halt-on-error", "n.tex"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:]
