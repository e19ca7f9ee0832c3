"""The Python API (setpoint.workflow, exported by ``import setpoint``): the names it
exports, its documentation, the command line's defaults and checks, and how results
present themselves (issue 11, "Python users")."""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import setpoint

from .conftest import run_cli
from .test_error_hints import BASE

ROOT = Path(__file__).resolve().parents[1]

SPRING = BASE        # the spring of the error cases: [controller], [study], [phase]

EXPORTED = [
    "Analysis", "Controller", "Design", "DesignError", "EquilibriumError", "ExpressionError",
    "LinearModel", "MissingDependencyError", "Model", "ModelError",
    "OperatingPoint", "OutputExistsError", "PhasePlane", "PhasePortrait", "SetpointError",
    "Simulation", "SolverError", "Sweep", "SymbolicTimeout", "Trajectory", "TransferFunction",
    "analyze", "as_controller", "design_controller", "export_c", "load_model",
    "model_from_text",
    "phase_portrait", "simulate", "sweep", "write_report",
]
WORKFLOW = ["load_model", "analyze", "design_controller", "simulate", "sweep",
            "phase_portrait", "write_report", "export_c"]


@pytest.fixture(scope="module")
def spring_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("spring") / "spring.toml"
    path.write_text(SPRING)
    return path


@pytest.fixture(scope="module")
def spring(spring_file):
    return setpoint.load_model(spring_file)


@pytest.fixture(scope="module")
def analysis(spring):
    return setpoint.analyze(spring)


@pytest.fixture(scope="module")
def checked(analysis):
    return setpoint.design_controller(analysis)


# ------------------------------------------------------------------ the names
def test_exported_names_are_pinned():
    assert sorted(setpoint.__all__) == EXPORTED


def test_every_exported_name_is_listed_by_dir_and_resolves():
    listed = dir(setpoint)
    for name in EXPORTED:
        assert name in listed, name
        assert getattr(setpoint, name) is not None


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'desing'"):
        setpoint.desing          # noqa: B018


@pytest.mark.parametrize("name", WORKFLOW)
def test_workflow_functions_document_parameters_returns_raises_and_an_example(name):
    fn = getattr(setpoint, name)
    doc = inspect.getdoc(fn)
    for part in ("Parameters", "Returns", "Raises", "Example"):
        assert part in doc, f"{name}: no {part}"
    hints = inspect.get_annotations(fn)
    assert "return" in hints, name
    missing = [p for p in inspect.signature(fn).parameters if p not in hints]
    assert not missing, f"{name}: no type hint for {missing}"


def test_import_setpoint_loads_no_numerics():
    code = ("import sys, setpoint; heavy = [m for m in ('sympy', 'numpy', 'scipy', 'control', "
            "'matplotlib', 'pandas') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": str(ROOT / "src")}, check=True).stdout
    assert out.strip() == "[]"


def test_the_package_ships_py_typed():
    assert (ROOT / "src" / "setpoint" / "py.typed").is_file()
    import tomllib
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in meta["tool"]["setuptools"]["package-data"]["setpoint"]


def test_python_control_is_an_extra_not_a_dependency():
    import tomllib
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert not any(d.startswith("control") for d in meta["dependencies"])
    assert any(d.startswith("control") for d in meta["optional-dependencies"]["control"])
    assert any(d.startswith("control") for d in meta["optional-dependencies"]["test"])


@pytest.mark.slow
def test_nothing_in_src_imports_python_control_at_module_level():
    import ast
    for path in (ROOT / "src" / "setpoint").rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in tree.body:           # module level only
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n == "control" or n.startswith("control.") for n in names), path


# ------------------------------------------------------------------ the CLI's checks
def test_analyze_names_the_misspelt_fixed_value_and_the_right_one(spring):
    with pytest.raises(setpoint.ModelError) as info:
        setpoint.analyze(spring, fixed={"xx": 0.5})
    assert info.value.symbol == "xx"
    assert "did you mean 'x'" in info.value.hint


@pytest.mark.slow
def test_the_rov_fixed_value_thetaa_is_refused_naming_theta():
    model = setpoint.load_model(ROOT / "examples" / "rov.toml")
    with pytest.raises(setpoint.ModelError) as info:
        setpoint.analyze(model, fixed={"thetaa": 0.5})
    assert "thetaa" in info.value.message and "'theta'" in info.value.hint


def test_the_cli_fix_names_its_option_with_the_same_check(spring_file):
    res = run_cli("analyze", spring_file, "--fix", "xx=1")
    assert res.returncode == 2
    assert "--fix xx: not a coordinate" in res.stderr and "did you mean 'x'" in res.stderr


def test_simulate_refuses_an_unknown_parameter(spring):
    with pytest.raises(setpoint.ModelError, match="parameter kk") as info:
        setpoint.simulate(spring, parameters={"kk": 1.0})
    assert "'k'" in info.value.hint


def test_simulate_refuses_closed_loop_options_for_an_open_loop(spring):
    with pytest.raises(setpoint.ModelError, match="closed loop only"):
        setpoint.simulate(spring, reference=2.0)


# ------------------------------------------------------------------ the CLI's defaults
def test_design_checks_the_models_controller_by_default(checked):
    assert checked.checked_only
    assert checked.structure == "unity"
    assert checked.controller.transfer_function is not None


def test_design_with_a_controller_and_design_true_is_refused(analysis, checked):
    with pytest.raises(setpoint.ModelError, match="exclude each other"):
        setpoint.design_controller(analysis, controller=checked.controller, design=True)


@pytest.mark.slow
def test_design_true_designs_even_with_a_controller_section(analysis):
    d = setpoint.design_controller(analysis, design=True)
    assert not d.checked_only


def test_design_document_equals_the_cli_one(checked, spring_file):
    res = run_cli("design", spring_file, "--json")
    cli = json.loads(res.stdout)
    api = checked.to_json()
    for key in ("schema", "structure", "designed", "controller", "margins", "meets",
                "closed_loop_poles", "verdict"):
        assert api[key] == cli[key], key


def test_closed_loop_simulation_equals_the_cli_run(checked, spring_file):
    sim = setpoint.simulate(checked)
    res = run_cli("simulate", spring_file, "--closed-loop", "--json")
    cli = json.loads(res.stdout)
    doc = sim.to_json()
    assert doc["schema"] == cli["schema"] == "setpoint.simulation/1"
    assert doc["step"] == pytest.approx(cli["step"])
    assert doc["t"] == pytest.approx(cli["t"])
    assert doc["outputs"]["y"] == pytest.approx(cli["outputs"]["y"], rel=1e-9, abs=1e-12)


# ------------------------------------------------------------------ results present themselves
def test_reprs_are_one_short_line(spring, analysis, checked):
    for obj, needle in ((spring, "<Model spring: 2 states"), (analysis, "<Analysis spring:"),
                        (checked, "<Design spring: u → y, unity feedback C(s) (checked), ")):
        text = repr(obj)
        assert text.startswith(needle) and "\n" not in text and len(text) < 160, text
    assert repr(checked).endswith(("MEETS>", "DOES NOT MEET>"))
    assert ("DOES NOT MEET" in repr(checked)) == (not checked.meets)


@pytest.mark.slow
def test_design_html_shows_the_reports_design_sections(checked):
    html = checked._repr_html_()
    assert "<!DOCTYPE" not in html and "<style>" not in html      # a fragment for a page
    assert "Nonlinear verification" in html and "<svg" in html
    assert "<math" in html                                         # the derivation's MathML
    md = checked._repr_markdown_()
    assert "Nonlinear verification" in md and "data:image/svg+xml;base64," in md
    tex = checked._repr_latex_()
    assert "\\documentclass" not in tex and "\\subsection{Nonlinear verification" in tex
    assert checked._document is checked._document                 # built once per result


@pytest.mark.slow
def test_analysis_presents_its_derivation_and_its_json(analysis):
    assert "Transfer function, poles, zeros and Bode form" in analysis._repr_html_()
    doc = analysis.to_json()
    assert doc["schema"] == "setpoint.analysis/1" and doc["model"] == "spring"


@pytest.mark.slow
def test_simulation_arrays_and_dataframe(checked):
    sim = setpoint.simulate(checked)
    names, data = sim.to_numpy()
    assert names[0] == "t" and data.shape == (len(sim.t), len(names))
    assert np.array_equal(data[:, names.index("y")], sim["y"])
    df = sim.to_pandas()
    assert df.index.name == "t" and list(df.columns) == names[1:]
    assert "<Simulation spring: nonlinear closed loop" in repr(sim)
    assert repr(sim.trajectory) == (f"<Trajectory spring (nonlinear closed loop): "
                                    f"{len(sim.t)} points to t = 10, ok>")
    assert "<svg" in sim._repr_html_()


def test_to_pandas_without_pandas_says_what_to_install(checked, monkeypatch):
    sim = setpoint.simulate(checked)
    monkeypatch.setitem(sys.modules, "pandas", None)       # import pandas fails
    with pytest.raises(setpoint.MissingDependencyError, match="needs pandas") as info:
        sim.to_pandas()
    assert isinstance(info.value, ImportError) and "pip install" in info.value.hint


@pytest.mark.slow
def test_sweep_of_the_models_study_as_arrays_and_document(checked):
    sw = setpoint.sweep(checked)
    assert [r.parameters for r in sw.runs] == [{"k": 1.0}, {"k": 2.0}, {"k": 3.0}]
    Y = sw.array("y")
    assert Y.shape == (3, len(sw.t)) and np.all(np.isfinite(Y))
    cols, table = sw.table()
    assert cols[0] == "k" and table[:, 0].tolist() == [1.0, 2.0, 3.0]
    doc = sw.to_json()
    assert doc["schema"] == "setpoint.sweep/1" and doc["finished"] == 3
    assert doc["runs"][0]["settling_time"] == pytest.approx(table[0, cols.index("settling_time")])
    assert sw.to_pandas().index.tolist() == ["k = 1", "k = 2", "k = 3"]
    assert repr(sw).startswith("<Sweep spring: one-at-a-time, 3 runs, 0 failed")


def test_sweep_names_an_unknown_varied_name(checked):
    with pytest.raises(setpoint.ModelError, match="vary kk") as info:
        setpoint.sweep(checked, {"kk": [1.0]})
    assert "'k'" in info.value.hint


def test_phase_portrait_finds_the_equilibrium(spring):
    p = setpoint.phase_portrait(spring, [("x", "x'")], starts=[{"x": 0.0}], family=False)
    assert p.to_json()["planes"][0]["equilibria"] == [pytest.approx([1.0, 0.0])]
    assert repr(p) == "<PhasePortrait spring: 1 plane (x, x'), 1 runs, 1 equilibrium>"
    with pytest.raises(setpoint.ModelError, match="'q' is not a state"):
        setpoint.phase_portrait(spring, [("x", "q")])


def test_write_report_refuses_an_existing_report_before_computing(spring, tmp_path):
    (tmp_path / "report.html").write_text("mine")
    with pytest.raises(setpoint.OutputExistsError):
        setpoint.write_report(spring, tmp_path)
    assert (tmp_path / "report.html").read_text() == "mine"


@pytest.mark.slow
def test_write_report_of_a_design_writes_it_up_as_it_is(checked, tmp_path):
    paths = setpoint.write_report(checked, tmp_path)
    names = {p.name for p in paths}
    assert {"report.html", "report.tex", "report.md"} <= names
    assert "checked, not designed" in (tmp_path / "report.md").read_text()
