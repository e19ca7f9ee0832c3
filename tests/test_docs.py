"""The documentation site (docs/): it builds with Sphinx with every warning an error
(a broken internal link, a missing page, a bad directive, a docstring autodoc cannot
read), and every example in it runs and shows what it really prints
(tests/docexamples.py says how each kind of block is checked)."""
import subprocess
import sys

import pytest

from tests import docexamples as dx

pytest.importorskip("sphinx", reason="the docs extra (pip install -e '.[docs]')")
pytest.importorskip("myst_parser", reason="the docs extra (pip install -e '.[docs]')")


@pytest.mark.slow
def test_docs_build_with_warnings_as_errors(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        "-d", str(tmp_path / "doctrees"), str(dx.DOCS), str(tmp_path / "html")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-4000:]
    html = (tmp_path / "html" / "reference" / "cli.html").read_text()
    # the CLI reference is generated from the parser: every command and its options
    from setpoint.cli import COMMANDS
    for name in COMMANDS:
        assert f"setpoint {name}" in html
    assert "--plot FILE" in html and "--samples" in html


def test_every_code_block_is_of_a_checked_kind():
    """A fenced block in a language the runner does not know would go unchecked."""
    shown_only = {"text", "json", "toml", "matlab", "latex", "tex", "console", "pycon",
                  "python", "sh", "bash", "shell", "dockerfile", "", "csv", "markdown", "md", "mermaid"}
    odd = [(b.where, b.language) for p in dx.pages() for b in dx.blocks(p)
           if b.language not in shown_only]
    assert not odd


def test_output_check_needs_every_line_in_order():
    assert dx.check_output(["a", "c"], ["a", "b", "c"]) is not None        # b left out
    assert dx.check_output(["a", "...", "c"], ["a", "b", "c"]) is None
    assert dx.check_output(["took ... s"], ["took 1.5 s"]) is None
    assert dx.check_output(["c", "a"], ["a", "c"]) is not None              # order
    assert dx.check_output(["a", "x"], ["a"]) is not None


def _page_params():
    out = []
    for page in dx.pages():
        marks = [pytest.mark.slow] if dx.is_slow(page) else []
        out.append(pytest.param(page, marks=marks, id=str(page.relative_to(dx.DOCS))))
    return out


@pytest.mark.parametrize("page", _page_params())
@pytest.mark.slow
def test_docs_page_examples_run_as_shown(page, tmp_path):
    dx.run_page(page, tmp_path)
