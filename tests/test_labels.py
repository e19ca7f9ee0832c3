"""A model's time_unit labels every time and frequency the commands print (a
plant in minutes reads τ = 4 min and rad/min, never seconds).

Margins that are not a plain number read as what they mean: a loop whose phase
never reaches −180° has an infinite gain margin (never "— dB" or "inf dB"), and a
gain margin below 1 (an unstable plant held by the loop) says it is a gain reduction."""

import dataclasses

import pytest

import setpoint
from setpoint.controller import from_model
from setpoint.design.designer import analysis_for_design, design
from setpoint.design import render


TANK_MIN = """
name = "tank in minutes"
time_unit = "min"

[parameters]
A = 2
k = 0.5

[model]
inputs = ["q"]
equations = ["h' = (q - k*h)/A"]
outputs = ["y = h"]

[operating_point]
fixed = { h = 2 }

[requirements]
settling_time = 20
overshoot = 0.1
reference = 0.5

[controller]
transfer_function = "0.8*(1 + 4*s)/s"
"""


def test_analyze_gives_time_constants_in_the_model_unit(cli, write_model):
    res = cli("analyze", write_model(TANK_MIN))
    assert res.returncode == 0, res.stderr
    # G(s) = 1/(A s + k): one pole at -k/A = -0.25 per minute, τ = A/k = 4 min
    assert "τ = 4 min" in res.stdout


def test_design_and_its_check_speak_the_model_unit(cli, write_model):
    path = write_model(TANK_MIN)
    for extra in ([], ["--design"]):         # check the model's C(s), then design one
        res = cli("design", path, *extra)
        assert res.returncode == 0, res.stderr
        # (the controller's Bode form writes "(1 + 4 s)": s is the Laplace variable there)
        prose = "\n".join(ln for ln in res.stdout.splitlines() if "(time constants)" not in ln)
        assert "rad/s" not in prose and " s)" not in prose
        assert "rad/min" in res.stdout
        assert "settling time [min]" in res.stdout
        # the settling-time bound: ω_c ≥ ln(1/0.02)/20 = 0.1956 rad/min
        assert "0.1956 rad/min" in res.stdout


def test_sweep_summary_gives_settling_times_in_the_model_unit(cli, write_model):
    res = cli("sweep", write_model(TANK_MIN), "--closed-loop", "--samples", "3",
              "--perturb", "A=0.1")
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stdout.splitlines() if "settling" in ln]
    assert len(lines) == 3 and all(" min, overshoot" in ln for ln in lines)

def _checked_tank():
    # the tank's PI loop: L = 0.8(1 + 4s)/s · 1/(2s + 0.5), phase between −90° and −180°
    # but never reaching it (hand computation), so no phase crossover exists
    model = setpoint.model_from_text(TANK_MIN)
    a = analysis_for_design(model)
    return design(a, controller=from_model(model, a.op.parameter_values), verify_nonlinear=False)


def test_infinite_gain_margin_reads_as_infinity(cli, write_model):
    res = cli("design", write_model(TANK_MIN))
    assert res.returncode == 0, res.stderr
    line = next(ln for ln in res.stdout.splitlines() if "gain margin" in ln)
    assert "∞" in line and "never crosses −180°" in line
    assert "dB" not in line and "inf" not in line
    d = _checked_tank()
    assert d.margins.gain_margin == float("inf")
    tex = render.latex(d)
    assert r"Gain margin $\infty$" in tex and "inf dB" not in tex


@pytest.mark.slow
def test_gain_margin_below_one_is_called_a_gain_reduction():
    d = _checked_tank()
    m = dataclasses.replace(d.margins, gain_margin=0.5, gain_margin_db=-6.0206,
                            phase_crossover=3.0)
    out = render.text(dataclasses.replace(d, margins=m))
    line = next(ln for ln in out.splitlines() if "gain margin" in ln)
    assert "0.5 (-6.021 dB)" in line and "how far the gain may fall" in line
    ok = render.text(dataclasses.replace(d, margins=dataclasses.replace(m, gain_margin=2.0)))
    assert "how far the gain may fall" not in ok


def test_every_json_document_says_its_time_unit(cli, write_model, tmp_path):
    """The spec's keys end in _s and _rad_s; a model in minutes gives minutes there, so
    each document says which unit its times are in."""
    import json
    path = write_model(TANK_MIN)
    # a second state for the phase plane: the tank with an inflow lag
    lagged = write_model(TANK_MIN.replace('equations = ["h\' = (q - k*h)/A"]',
                                          'equations = ["h\' = (f - k*h)/A", "f\' = q - f"]'),
                         "lagged.toml")
    runs = {
        "analyze": cli("analyze", path, "--json"),
        "design": cli("design", path, "--json"),
        "simulate": cli("simulate", path, "--json", "--t-final", "5"),
        "sweep": cli("sweep", path, "--closed-loop", "--samples", "2", "--perturb", "A=0.1",
                     "--json"),
        "phase": cli("phase", lagged, "--json", "--plot", tmp_path / "p.svg"),
    }
    for name, res in runs.items():
        assert res.returncode == 0, (name, res.stderr)
        assert json.loads(res.stdout)["time_unit"] == "min", name
    # the default is the second
    plain = write_model(TANK_MIN.replace('time_unit = "min"\n', ""), "plain.toml")
    assert json.loads(cli("analyze", plain, "--json").stdout)["time_unit"] == "s"
