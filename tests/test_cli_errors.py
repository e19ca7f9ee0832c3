"""Every bad-input case of issue 2 through the real CLI: exit 2, file:line, symbol, hint."""

import pytest

BASE = """name = "test"
[parameters]
k = 2
c = 0.5
[model]
inputs = ["u"]
equations = [
  "x'' = -k*x - c*x' + u",
]
outputs = ["y = x"]
"""


def _check(cli, write_model, text, *needles, line=None):
    path = write_model(text)
    res = cli("analyze", path)
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    err = res.stderr
    assert "Traceback" not in err
    assert str(path) in err
    if line is not None:
        assert f"{path}:{line}" in err, err
    for n in needles:
        assert n in err, f"{n!r} not in {err!r}"
    return err


def test_unknown_name_suggests(cli, write_model):
    text = BASE.replace("-k*x - c*x'", "-k*x - cc*x'")
    _check(cli, write_model, text, "unknown name 'cc'", "equation 1", "did you mean 'c'", line=8)


def test_duplicated_name(cli, write_model):
    text = BASE.replace('inputs = ["u"]', 'inputs = ["u", "k"]')
    _check(cli, write_model, text, "'k' is used twice", "parameter", "input", line=6)


def test_missing_equals(cli, write_model):
    text = BASE.replace("x'' = -k*x", "x'' -k*x")
    _check(cli, write_model, text, "exactly one '='", "found 0", line=8)


def test_extra_equals(cli, write_model):
    text = BASE.replace("x'' = -k*x", "x'' = = -k*x")
    _check(cli, write_model, text, "exactly one '='", "found 2")


def test_unbalanced_parentheses(cli, write_model):
    text = BASE.replace("-k*x - c*x'", "-k*(x - c*x'")
    _check(cli, write_model, text, "unbalanced parentheses", "never closed", line=8)


def test_equation_without_derivative(cli, write_model):
    text = BASE.replace('"x\'\' = -k*x - c*x\' + u",', '"x\'\' = -k*x - c*x\' + u",\n  "0 = u - k",')
    text = text.replace('inputs = ["u"]', 'inputs = ["u"]\nunknowns = []')
    err = _check(cli, write_model, text)
    assert "too many equations" in err or "no derivative" in err


def test_algebraic_equation_named(cli, write_model):
    text = """name = "t"
[parameters]
k = 1
[model]
inputs = ["u"]
equations = ["x' = -k*x + u", "y2 = 0*x + k"]
outputs = ["y = x"]
"""
    text = text.replace('"y2 = 0*x + k"', '"x*k = u"')
    _check(cli, write_model, text, "equation 2", "algebraic equation", "hint", line=6)


def test_highest_derivative_not_linear(cli, write_model):
    text = BASE.replace("x'' = -k*x", "x''^2 = -k*x")
    _check(cli, write_model, text, "does not appear linearly", "x''", line=8)


def test_highest_derivative_inside_function(cli, write_model):
    text = BASE.replace("x'' = -k*x", "sin(x'') = -k*x")
    _check(cli, write_model, text, "does not appear linearly")


def test_singular_mass_matrix(cli, write_model):
    text = """name = "t"
[parameters]
k = 1
[model]
inputs = ["u"]
equations = ["x'' + y'' = u", "2*x'' + 2*y'' = -k*x"]
outputs = ["out = x"]
"""
    _check(cli, write_model, text, "singular mass matrix", "hint")


def test_too_few_equations(cli, write_model):
    text = BASE.replace("-k*x - c*x' + u", "-k*x - c*x' + u + q'")
    _check(cli, write_model, text, "too few equations", "q'")


def test_fixed_values_no_equilibrium(cli, write_model):
    text = BASE + '[operating_point]\nfixed = { x = 1, u = 0 }\n'
    _check(cli, write_model, text, "no equilibrium", "equation 1")


def test_no_solution(cli, write_model):
    text = """name = "t"
[parameters]
k = 1
[model]
inputs = ["u"]
equations = ["x'' = -k*exp(x) - x'"]
outputs = ["y = x"]
[operating_point]
fixed = { u = 0 }
"""
    _check(cli, write_model, text, "no equilibrium")


def test_infinitely_many_solutions(cli, write_model):
    text = """name = "t"
[parameters]
k = 1
[model]
inputs = ["u", "v"]
equations = ["x'' = -k*x - x' + u + v"]
outputs = ["y = x"]
[operating_point]
fixed = { x = 1 }
solve = ["u", "v"]
"""
    _check(cli, write_model, text, "infinitely many")


def test_bad_toml(cli, write_model):
    text = BASE.replace('inputs = ["u"]', 'inputs = ["u"')
    err = _check(cli, write_model, text, "bad TOML", "Unclosed array")
    assert ":7:1:" in err  # tomllib reports where it noticed


def test_parameter_not_a_number(cli, write_model):
    text = BASE.replace("k = 2", "k = [2]")
    _check(cli, write_model, text, "parameter 'k' must be a number", line=3)


def test_parameter_string_not_a_number(cli, write_model):
    text = BASE.replace("k = 2", 'k = "two"')
    _check(cli, write_model, text, "unknown name 'two'", "parameter 'k'", line=3)


def test_code_injection_is_data(cli, write_model, tmp_path):
    marker = tmp_path / "pwned"
    text = BASE.replace("-k*x - c*x'", f"__import__('os').system('touch {marker}')")
    err = _check(cli, write_model, text)
    assert not marker.exists()
    assert "not allowed" in err or "cannot parse" in err or "unknown" in err


def test_attribute_access_rejected(cli, write_model):
    text = BASE.replace("-k*x - c*x'", "x.__class__")
    _check(cli, write_model, text, "attribute access is not allowed")


def test_unknown_function(cli, write_model):
    text = BASE.replace("-k*x", "-k*sine(x)")
    _check(cli, write_model, text, "unknown function 'sine'", "did you mean 'sin'")


def test_missing_file(cli, tmp_path):
    res = cli("analyze", tmp_path / "nope.toml")
    assert res.returncode == 2
    assert "not found" in res.stderr and "Traceback" not in res.stderr


def test_debug_shows_traceback(cli, write_model):
    path = write_model(BASE.replace("c*x'", "cc*x'"))
    res = cli("analyze", path, "--debug")
    assert res.returncode != 0 and "Traceback" in res.stderr
