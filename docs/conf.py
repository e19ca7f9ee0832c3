"""Sphinx configuration of setpoint's documentation (docs/README.md says why Sphinx).

Built in the test suite (tests/test_docs.py) with warnings as errors:
    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))      # this checkout's setpoint, installed or not
sys.path.insert(0, str(HERE / "_ext"))

project = "setpoint"
author = "the setpoint authors"
release = version = "0.1.0"

extensions = [
    "myst_parser",           # Markdown pages (the README and the specs are Markdown)
    "sphinx.ext.autodoc",    # the Python API from the docstrings
    "sphinx.ext.napoleon",
    "setpoint_cli",          # the CLI reference from setpoint.cli.build_parser()
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "README.md", "figures"]
myst_enable_extensions = ["dollarmath", "deflist", "colon_fence"]
myst_heading_anchors = 3          # [text](page.md#a-heading) is checked like a page link
autodoc_member_order = "bysource"
autodoc_typehints = "description"
html_theme = "alabaster"
html_static_path: list[str] = []


STEP_FIGURES = HERE / "step-figures.md"


def _link_step_figures(app, docname, source):
    """how-setpoint-decides.md links the step-figure definitions, a page written
    separately (docs/step-figures.md): a toctree entry once it exists, so that the
    site builds, with -W, before and after it does."""
    if docname == "explanation/how-setpoint-decides":
        link = ("```{toctree}\n:maxdepth: 1\n\n/step-figures\n```" if STEP_FIGURES.exists()
                else "(not in this checkout yet)")
        source[0] = source[0].replace("<!-- step-figures -->", link)


def setup(app):
    app.connect("source-read", _link_step_figures)
