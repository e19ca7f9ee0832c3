"""A model's time_unit labels every time and frequency the commands print (a
plant in minutes reads τ = 4 min and rad/min, never seconds)."""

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
        assert "rad/s" not in res.stdout and " s)" not in res.stdout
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
