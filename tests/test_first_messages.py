"""The mistakes a new user makes first, through the CLI: each message names the real
problem (issue 14), not a look-alike name or a section that is not there."""
import json
import math
import re

import pytest

from tests.conftest import EXAMPLES

ROV = (EXAMPLES / "rov.toml").read_text()


def _without_section(text: str, header: str) -> str:
    start = text.index(header)
    end = text.index("\n[", start + len(header))
    return text[:start] + text[end + 1:]


def test_rov_without_its_theta_equation_says_theta_has_no_equation(cli, write_model):
    lines = [ln for ln in ROV.splitlines() if not ln.lstrip().startswith('"J*theta\'\'')]
    r = cli("analyze", write_model("\n".join(lines) + "\n"))
    assert r.returncode == 2
    assert "'theta' has no equation of motion (no equation has theta' or theta'')" in r.stderr
    assert "[operating_point] fixed and [units] treat theta as a coordinate" in r.stderr
    assert "k_theta" not in r.stderr


def test_output_naming_a_state_without_equation_says_so(cli, write_model):
    # theta only in the output (and fixed): the output's error names the missing equation
    text = ROV.replace('"J*theta\'\' = -k_r*theta\' - k_theta*sin(theta) - F*b - D*theta\' - W*d*cos(alpha)",',
                       "").replace("F*cos(theta)", "F").replace("*z'*cos(theta)", "*z'") \
              .replace("F_L*sin(theta)^2", "F_L")
    r = cli("analyze", write_model(text))
    assert r.returncode == 2
    assert "'theta' has no equation of motion" in r.stderr and "output 'y'" in r.stderr


ALGEBRAIC = """\
name = "pendulum written at rest"
[parameters]
m = 1
g = 9.81
l = 0.5
[model]
inputs = ["tau"]
equations = ["0 = tau - m*g*l*sin(theta)"]
outputs = ["y = theta"]
[operating_point]
fixed = { theta = 0.1 }
"""


def test_only_algebraic_equation_says_no_derivative(cli, write_model):
    r = cli("analyze", write_model(ALGEBRAIC))
    assert r.returncode == 2
    assert "no equation has a time derivative (x' or x'')" in r.stderr
    assert "'0 = tau - m*g*l*sin(theta)' is algebraic and 'theta' would be its coordinate" in r.stderr
    assert "theta''" in r.stderr           # the hint shows how to write the derivative
    assert "did you mean" not in r.stderr
    assert re.search(r"model\.toml:8\b", r.stderr)          # the equations' line


def test_rov_without_operating_point_says_nothing_is_fixed(cli, write_model):
    r = cli("analyze", write_model(_without_section(ROV, "[operating_point]")))
    assert r.returncode == 2
    err = r.stderr
    assert "with nothing fixed in [operating_point]: setpoint took F = 0 and solved for theta, F_L" in err
    assert 'add [operating_point] with fixed = { theta = ... }' in err
    assert 'solve = ["F", "F_L"]' in err
    assert "check the fixed values" not in err
    # the complex solutions by their numbers, not SymPy's closed forms
    assert "**" not in err and "asin" not in err
    assert "theta = 4.71239-2.43884j" in err   # π + asin(W d cos α / k_θ) = π + asin(5.7735)


def test_fixed_values_are_still_blamed_when_there_are_some(cli, write_model):
    # an unreachable fixed posture: the old hint is the right one there
    text = ROV.replace('fixed = { theta = "pi/4", B = 1500 }', 'fixed = { theta = "pi/4", F = 0 }') \
              .replace('solve = ["F", "F_L"]', 'solve = ["F_L"]')
    r = cli("analyze", write_model(text))
    assert r.returncode == 2
    assert "nothing fixed" not in r.stderr


def test_bare_45_for_an_angle_in_rad_is_refused(cli, write_model):
    r = cli("analyze", write_model(ROV.replace('theta = "pi/4"', "theta = 45")))
    assert r.returncode == 2
    assert "fixed value of theta is 45 rad, more than a full turn: degrees without their unit?" in r.stderr
    assert 'write theta = "45 deg"' in r.stderr and "0.785398" in r.stderr


@pytest.mark.parametrize("value", ['"45 deg"', '"45deg"', '"(pi/4) deg"'])
def test_deg_suffix_converts_to_radians(cli, write_model, value):
    text = ROV.replace('theta = "pi/4"', f"theta = {value}")
    # (pi/4) deg is π/4 degrees, not 45: the suffix scales the whole expression
    expected = math.pi / 4 * (math.pi / 180 if "pi" in value else 1)
    r = cli("analyze", write_model(text), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["equilibrium"]["theta"] == pytest.approx(expected, rel=1e-12)


def test_deg_in_parameters_and_initial_values(cli, write_model):
    text = ROV.replace('alpha = "pi/6"', 'alpha = "30 deg"') + '\ninitial = { theta = "50 deg" }\n'
    r = cli("simulate", write_model(text), "--json", "--t-final", "1")
    assert r.returncode == 0, r.stderr
    theta0 = json.loads(r.stdout)["states"]["theta"][0]
    assert theta0 == pytest.approx(math.radians(50), rel=1e-9)


def test_deg_on_a_length_is_refused(cli, write_model):
    r = cli("analyze", write_model(ROV.replace('theta = "pi/4"', 'theta = "pi/4", z = "3 deg"')))
    assert r.returncode == 2
    assert "fixed value of z is in degrees ('3 deg'), but [units] gives z in 'm'" in r.stderr
