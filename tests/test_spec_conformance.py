"""Conformance of the CLI with docs/reference/model-format.md and docs/reference/json-output.md, found by a sweep
through the real entry point."""

import json
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_phase_with_an_unknown_and_inputs_at_the_operating_point(cli, tmp_path):
    # docs/reference/model-format.md: unknowns are fixed by the operating point; the ROV's F_L is one.
    # The phase field must use F_L-bar and hold F at F-bar (as the simulation does),
    # so the operating point (theta = pi/4, theta' = 0) is an equilibrium of the plane.
    # The runs leave theta at rest (only z is perturbed): the plane still gets an area.
    r = cli("phase", EXAMPLES / "rov.toml", "--plane", "theta,theta'", "--points", "51",
                "--t-final", "2", "--no-family", "--plot", tmp_path / "p.svg", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    eq = doc["planes"][0]["equilibria"]
    assert len(eq) == 1 and abs(eq[0][0] - 0.7853981634) < 1e-8 and abs(eq[0][1]) < 1e-8


PENDULUM = """name = "pendulum"
[parameters]
g = 9.81
[model]
inputs = ["u"]
equations = ["theta'' = -g*sin(theta) + u"]
outputs = ["y = theta", "y = theta'"]
[requirements]
output = "y"
"""


def test_duplicate_output_is_located_on_the_outputs_line(cli, write_model):
    # docs/reference/model-format.md: "a name used twice ... names the file, the line and the symbol";
    # the bare "y" of [requirements] output = "y" (line 9) must not be taken for it
    path = write_model(PENDULUM)
    r = cli("analyze", path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{path}:7:" in r.stderr and "'y' is used twice" in r.stderr
    assert "as an output" in r.stderr and "hint:" in r.stderr


def test_unit_of_a_misspelt_name_is_an_error(cli, write_model):
    text = PENDULUM.replace('"y = theta\'"', '"w = theta\'"') + '[units]\ntheta = "rad"\nthta = "rad"\n'
    path = write_model(text)
    r = cli("analyze", path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{path}:12:" in r.stderr and "'thta'" in r.stderr and "did you mean 'theta'" in r.stderr
    ok = write_model(text.replace('thta = "rad"\n', "y = \"rad\"\n\"theta'\" = \"rad/s\"\n"), "ok.toml")
    assert cli("analyze", ok).returncode == 0


def test_structural_errors_without_an_equation_name_the_line(cli, write_model):
    # docs/reference/model-format.md: too few equations is an error naming the file and the line
    few = write_model('name = "few"\n[model]\ninputs = ["u"]\n'
                      'equations = ["x\' = -x + u + v\'"]\noutputs = ["o = x"]\n')
    r = cli("analyze", few)
    assert r.returncode == 2 and f"{few}:4:" in r.stderr + ":" and "too few" in r.stderr
    lag = write_model('name = "lag"\n[model]\ninputs = ["F"]\noutputs = ["y = x"]\n'
                      '[model.lagrangian]\ncoordinates = ["x", "phi"]\n'
                      'kinetic = "1/2*x\'^2"\nforces = { x = "F" }\n', "lag.toml")
    r = cli("analyze", lag)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{lag}:6" in r.stderr and "'phi'" in r.stderr and "hint:" in r.stderr


def test_design_without_requirements_is_a_model_error(cli, write_model):
    # a model file without the section a command needs: exit 2 with file and hint
    path = write_model('name = "p"\n[model]\ninputs = ["u"]\nequations = ["x\' = -x + u"]\n'
                       'outputs = ["y = x"]\n')
    r = cli("design", path, "--json")
    assert r.returncode == 2 and r.stdout == "" and "Traceback" not in r.stderr
    assert str(path) in r.stderr and "[requirements]" in r.stderr and "hint:" in r.stderr


def test_a_fixed_free_coordinate_is_still_reported_free(write_model, cli):
    """docs/reference/model-format.md, The operating point: a coordinate that does not appear at rest
    "is free: it is reported as arbitrary and set to its fixed value or 0"."""
    import json

    text = (Path(__file__).resolve().parents[1] / "examples" / "rov.toml").read_text()
    text = text.replace('fixed = { theta = "pi/4", B = 1500 }',
                        'fixed = { theta = "pi/4", B = 1500, z = 3 }')
    r = cli("analyze", write_model(text), "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["free"] == ["z"] and doc["equilibrium"]["z"] == 3.0


def test_a_misspelt_coordinate_in_the_lagrangian_gets_a_suggestion(write_model, cli):
    text = '''name = "pendulum"
[parameters]
m = 1
l = 1
g = 9.81
[model]
inputs = ["F"]
outputs = ["y = theta"]
[model.lagrangian]
coordinates = ["theta"]
kinetic = "1/2*m*l^2*thet'^2"
potential = "-m*g*l*cos(theta)"
forces = { theta = "F" }
'''
    r = cli("analyze", write_model(text))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert ":11:" in r.stderr and "unknown name 'thet'" in r.stderr
    assert "did you mean theta'?" in r.stderr
