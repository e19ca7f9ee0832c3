"""`setpoint design` through the real entry point."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.run([sys.executable, "-m", "setpoint", "design", *args],
                          capture_output=True, text=True, env=env, timeout=300)


def test_json_document_checks_the_exam_controller(tmp_path):
    r = _run(str(ROOT / "examples" / "rov.toml"), "--json", "--plots", str(tmp_path / "fig"),
             "--latex", str(tmp_path / "d.tex"))
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["schema"] == "setpoint.design/1"
    for key in ("structure", "controller", "transfer_function", "margins", "linear", "nonlinear"):
        assert key in doc
    assert doc["controller"]["inputs"] == ["r", "y"] and doc["controller"]["outputs"] == ["F"]
    # seed-reference.md, ROV
    assert abs(doc["margins"]["gain_margin_db"] - 9.05) < 0.01
    assert abs(doc["margins"]["phase_margin_deg"] - 63.46) < 0.02
    assert abs(doc["linear"]["settling_time"] - 3.83) < 0.02
    assert doc["nonlinear"]["meets"] and 1.9 <= doc["nonlinear"]["max_amplitude_meeting"] < 5
    figs = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert figs == ["bode_closed_loop.svg", "bode_loop.svg", "control_effort.svg",
                    "root_locus.svg", "step_linear_vs_nonlinear.svg"]
    assert "\\section*" in (tmp_path / "d.tex").read_text()
    # the JSON controller can be checked again with --controller
    f = tmp_path / "k.json"
    f.write_text(r.stdout)
    r2 = _run(str(ROOT / "examples" / "rov.toml"), "--controller", str(f))
    assert r2.returncode == 0, r2.stderr
    assert "Verdict: MEETS" in r2.stdout


def test_on_a_terminal_the_stages_show_then_clear(tmp_path):
    """A design with figures takes seconds: on a terminal, the running stage shows on one
    line (after the first second), which is blanked before the result is printed."""
    import re
    from .conftest import on_terminal
    code, out = on_terminal("design", ROOT / "examples" / "rov.toml", "--plots", tmp_path / "f")
    assert code == 0, out
    shown = re.findall(r"setpoint design: ([a-z ]+) \((\d)/5\)", out)
    assert ("figures", "5") in shown, out[:500]
    # checking the model's controller: model and analysis, specifications, verification,
    # largest step, figures; no controller search
    assert all(name != "controller search" for name, _ in shown)
    assert re.search(r"\r *\rsetpoint design — ROV submarine", out)
    assert "Verdict: MEETS" in out
