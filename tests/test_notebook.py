"""examples/rov.ipynb runs in a real Jupyter kernel (nbclient + ipykernel) against
this checkout, and its outputs say what the notebook promises: a readable design
summary, the derivation as HTML, and python-control's margins equal to setpoint's
(issue 11, "Python users")."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

import setpoint

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("control")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "rov.ipynb"


def _source_has(cell, text: str) -> bool:
    return cell.cell_type == "code" and text in cell.source


@pytest.fixture(scope="module")
def executed():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    env = dict(os.environ)
    # the kernel imports this checkout's setpoint, whatever is installed
    os.environ["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    try:
        nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                resources={"metadata": {"path": str(NOTEBOOK.parent)}}).execute()
    finally:
        os.environ.clear()
        os.environ.update(env)
    return nb


def _cell(nb, text: str):
    return next(c for c in nb.cells if _source_has(c, text))


def _result(cell) -> dict:
    return next(o for o in cell.outputs if o.output_type == "execute_result").data


def _printed(cell) -> str:
    return "".join(o.text for o in cell.outputs if o.output_type == "stream")


@pytest.mark.slow
def test_notebook_runs_without_errors(executed):
    errors = [o for c in executed.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors, errors[0] if errors else None


@pytest.mark.slow
def test_the_design_shows_a_readable_summary_and_its_derivation(executed):
    data = _result(_cell(executed, "design = setpoint.design_controller(analysis)"))
    assert data["text/plain"] == "<Design ROV submarine: F → y, unity feedback C(s) (checked), MEETS>"
    html = data["text/html"]
    assert "Nonlinear verification" in html and "<svg" in html and "<math" in html
    assert "text/markdown" in data and "text/latex" in data


@pytest.mark.slow
def test_the_simulation_summary_matches_the_api(executed):
    out = _printed(_cell(executed, "run = setpoint.simulate(design)"))
    assert out.startswith("<Simulation ROV submarine: nonlinear closed loop, reference")
    assert "MEETS" in out


@pytest.mark.slow
def test_python_control_margins_equal_setpoints_in_the_notebook(executed):
    out = _printed(_cell(executed, "control.stability_margins(L)"))
    numbers = {who: tuple(map(float, re.findall(r"[-+0-9.e]+(?= deg| rad)", line)))
               for who, line in (ln.split(" ", 1) for ln in out.strip().splitlines())}
    pm_pc, wgc_pc = numbers["python-control"]
    pm_sp, wgc_sp = numbers["setpoint"]
    assert pm_pc == pytest.approx(pm_sp, rel=1e-6)
    assert wgc_pc == pytest.approx(wgc_sp, rel=1e-6)
    # and the notebook's setpoint numbers are the API's own
    a = setpoint.analyze(setpoint.load_model(NOTEBOOK.parent / "rov.toml"))
    m = setpoint.design_controller(a).margins
    assert pm_sp == pytest.approx(m.phase_margin, rel=1e-8)
