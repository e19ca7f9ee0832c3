"""The report takes what the caller computed (setpoint.reportinputs: the analysis, the
design, the [simulation]/[study]/[phase] runs) and computes nothing itself: with the
designer and the simulator made to fail, the report is still built from the inputs."""

from __future__ import annotations

import pytest

import setpoint
from setpoint import reportinputs
from setpoint.report import build

pytestmark = pytest.mark.slow      # a design and a report in every test (10-35 s)


def _forbid(monkeypatch):
    """Any design or simulation from now on fails the test."""
    def refuse(*args, **kwargs):
        raise AssertionError("the report computed something itself")
    import setpoint.design.designer as designer
    import setpoint.report.loop as loop
    import setpoint.sim.api as api
    import setpoint.workflow as workflow
    for mod, name in ((designer, "design"), (api, "simulate"), (api, "simulate_batch"),
                      (workflow, "design_controller"), (workflow, "phase_portrait"),
                      (workflow, "simulate"), (loop, "close"), (loop, "step"),
                      (loop, "closed_loop_ss"), (loop, "linear_step")):
        monkeypatch.setattr(mod, name, refuse)


# The damped spring (tests/plants/spring.toml) with every section a report computes for.
SPRING = """
name = "Damped spring"
[parameters]
k = 1
c = 0.5
[model]
inputs = ["u"]
equations = ["x'' = -k*x - c*x' + u"]
outputs = ["y = x"]
[requirements]
settling_time = 8
overshoot = 0.2
tracking = "step"
reference = 0.1
[simulation]
t_final = 5
input = { u = "0.5" }
points = 101
[study]
vary = { c = [0.3, 0.8] }
mode = "one-at-a-time"
[phase]
planes = [["x", "x'"]]
initial = [{ x = "0.2" }]
t_final = 5
"""


@pytest.fixture(scope="module")
def spring(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "spring.toml"
    path.write_text(SPRING)
    return reportinputs.prepare(setpoint.analyze(setpoint.load_model(path)))


def test_prepare_designs_and_runs_what_the_model_asks_for(spring):
    assert spring.design is not None and spring.no_design == ""
    assert spring.time_run is not None and len(spring.time_run.t) == 101     # [simulation]
    assert [r.parameters for r in spring.study.runs] == [{"c": 0.3}, {"c": 0.8}]
    assert len(spring.study.trajectories) == 2
    assert [pl.axes for pl in spring.phase.planes] == [("x", "x'")]


def test_the_report_is_built_from_its_inputs_alone(spring, monkeypatch):
    _forbid(monkeypatch)
    built = build.build(spring)
    titles = [s.title for s in built.document.sections]
    assert {"Nonlinear simulation", "Nonlinear verification", "Parametric study",
            "Phase portraits"} <= set(titles)
    assert built.numbers["margins"] is spring.design.margins


def test_write_report_writes_the_caller_s_design_up_without_redesigning(spring, monkeypatch,
                                                                        tmp_path):
    import setpoint.design.designer as designer
    import setpoint.workflow as workflow

    def refuse(*args, **kwargs):
        raise AssertionError("designed again")
    monkeypatch.setattr(designer, "design", refuse)
    monkeypatch.setattr(workflow, "design_controller", refuse)
    paths = setpoint.write_report(spring.design, tmp_path / "r")
    assert any(p.name == "report.md" for p in paths)
    assert spring.design.verdict in (tmp_path / "r" / "report.md").read_text()


def test_a_model_without_requirements_says_why_there_is_no_design():
    a = setpoint.analyze(setpoint.load_model("tests/plants/spring.toml"))
    inputs = reportinputs.prepare(a)
    assert inputs.design is None and "no [requirements]" in inputs.no_design


def test_a_model_s_own_controller_without_a_design_comes_with_its_loop_and_step(
        monkeypatch, tmp_path):
    """No [requirements], a [controller]: the report shows that controller's loop and
    linear step, computed by prepare, not by the report."""
    path = tmp_path / "spring_k.toml"
    path.write_text(SPRING.split("[requirements]")[0]
                    + '[controller]\ntransfer_function = "2*(1 + 0.5*s)/s"\n')
    inputs = reportinputs.prepare(setpoint.analyze(setpoint.load_model(path)))
    assert inputs.design is None and inputs.loop is not None
    assert inputs.linear_step["settling_time"] > 0
    _forbid(monkeypatch)
    titles = [s.title for s in build.build(inputs).document.sections]
    assert "Controller and loop" in titles and "Linear verification" in titles
