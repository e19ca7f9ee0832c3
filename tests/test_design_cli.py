"""`setpoint design` through the real entry point."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.run([sys.executable, "-m", "setpoint", "design", *args],
                          capture_output=True, text=True, env=env, timeout=300)


def test_json_document_checks_the_exam_controller(tmp_path):
    (tmp_path / "fig").mkdir()          # --plot FILE, like every FILE option: its directory exists
    r = _run(str(ROOT / "examples" / "rov.toml"), "--json", "--plot", str(tmp_path / "fig" / "rov.svg"),
             "--latex", str(tmp_path / "d.tex"))
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["schema"] == "setpoint.design/1"
    for key in ("structure", "controller", "transfer_function", "margins", "linear", "nonlinear"):
        assert key in doc
    assert doc["controller"]["inputs"] == ["r", "y"] and doc["controller"]["outputs"] == ["F"]
    # docs/reference/json-output.md (issue 12): a continuous controller has sample_time null, and a model
    # without hardware keys gets no sampling, actuator or delay block
    assert doc["controller"]["sample_time"] is None
    assert not {"sampling", "actuator", "delay", "discrete_transfer_function"} & set(doc)
    # tests/seed-reference.md, ROV
    assert abs(doc["margins"]["gain_margin_db"] - 9.05) < 0.01
    assert abs(doc["margins"]["phase_margin_deg"] - 63.46) < 0.02
    assert abs(doc["linear"]["settling_time"] - 3.83) < 0.02
    assert doc["nonlinear"]["meets"] and 1.9 <= doc["nonlinear"]["max_amplitude_meeting"] < 5
    figs = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert figs == ["rov-bode_closed_loop.svg", "rov-bode_loop.svg", "rov-control_effort.svg",
                    "rov-root_locus.svg", "rov-step_linear_vs_nonlinear.svg"]
    assert "\\section*" in (tmp_path / "d.tex").read_text()
    # the JSON controller can be checked again with --controller
    f = tmp_path / "k.json"
    f.write_text(r.stdout)
    r2 = _run(str(ROOT / "examples" / "rov.toml"), "--controller", str(f))
    assert r2.returncode == 0, r2.stderr
    assert "Verdict: MEETS" in r2.stdout


@pytest.mark.slow
def test_the_stages_show_on_one_line_then_clear(tmp_path, monkeypatch, capsys):
    """On a terminal, the running stage shows on one line (after the first second), and
    the line is blanked before the result is printed.  In-process, with the delay at 0
    and the terminal forced: how long each stage takes depends on the machine."""
    import re
    from setpoint import progress
    from setpoint.cli import main

    class Shown(progress.Stages):
        def __init__(self, label, total, **kw):
            super().__init__(label, total, delay=0.0, force=True)
    monkeypatch.setattr(progress, "Stages", Shown)
    code = main(["design", str(ROOT / "examples" / "rov.toml"), "--plots", str(tmp_path / "f")])
    out, err = capsys.readouterr()
    assert code == 0
    shown = re.findall(r"\rsetpoint design: ([a-z ]+) \((\d)/(\d)\)", err)
    # checking the model's controller: no controller search
    assert [name for name, _, _ in shown] == [
        "model and analysis", "specifications",
        "verification on the linear and the nonlinear model",
        "largest step on the nonlinear model", "figures"]
    assert [int(k) for _, k, _ in shown] == [1, 2, 3, 4, 5]
    # the count is known once the model says whether it brings a controller; the first
    # stage starts at once, so with the real one-second delay it is never the one shown
    assert {n for _, _, n in shown[1:]} == {"5"}
    assert re.search(r"\r *\r$", err)                       # blanked at the end
    # the old spelling still works, with a warning naming the new one
    assert "warning: --plots DIR is deprecated; use --plot FILE" in err
    assert sorted(p.name for p in (tmp_path / "f").iterdir())[0] == "bode_closed_loop.svg"
    assert out.startswith("setpoint design — ROV submarine") and "Verdict: MEETS" in out


def test_open_loop_unstable_plant_with_max_control_designs(tmp_path):
    """The maglev (open-loop unstable: an inner loop is tried) with --max-control used to
    end in AttributeError: the inner loop's specifications read a faked transfer function."""
    r = _run(str(ROOT / "examples" / "maglev.toml"), "--design", "--max-control", "1000",
             "--json")
    assert r.returncode in (0, 1) and "Traceback" not in r.stderr, r.stderr[-2000:]
    doc = json.loads(r.stdout)
    assert doc["linear"]["peak_control"] <= 1000
    assert doc["linear"]["definition"] == "setpoint"


def test_step_figures_option_says_which_definition(tmp_path):
    r = _run(str(ROOT / "examples" / "rov.toml"), "--step-figures", "matlab")
    assert r.returncode == 0, r.stderr
    assert "step figures by the matlab definition" in r.stdout


def test_disturbance_column_names_its_figures_and_its_step():
    """The disturbance step's peak deviation and residual have rows of their own (they
    were printed as "overshoot" and "steady-state error"), and the text says where the
    step's size comes from (the tanks' leak is 0 at the operating point)."""
    r = _run(str(ROOT / "examples" / "tanks.toml"))
    assert r.returncode in (0, 1), r.stderr
    rows = {line.split("  ")[1].strip(): line for line in r.stdout.splitlines()
            if line.startswith("  ") and "  " in line[2:]}
    assert "disturbance (" in r.stdout
    assert rows["overshoot"].rstrip().endswith("—")          # no overshoot for a disturbance
    assert rows["peak |δy|"].rstrip()[-1].isdigit()
    assert "(disturbance step " in r.stdout and "q_leak is 0 at the operating point" in r.stdout


def test_a_figure_of_rounding_noise_prints_as_zero_percent():
    """antenna_azimuth's overshoot is 4.5e-13 of the final value (the exact linear
    step's rounding): the table says 0 %, not 4.51e-11 %; a real 0.1 % stays."""
    from setpoint.design.render import _fmt
    assert _fmt(4.51e-13, pct=True) == "0 %"
    assert _fmt(-3e-12, pct=True) == "0 %"
    assert _fmt(0.001, pct=True) == "0.1 %"
    assert _fmt(4.51e-13) == "4.51e-13"
