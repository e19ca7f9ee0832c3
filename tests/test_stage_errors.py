"""Issue 10's fuzzer finds, through the real entry point: a model the library's
mathematics chokes on ends in one `error:` line naming the file and what failed,
a hint, and exit 2 — never a traceback — or in the correct result."""

from __future__ import annotations

import json

import pytest

from setpoint._stage import stage
from setpoint.errors import AnalysisError, SetpointError

from .conftest import ROOT, run_cli

FUZZED = ROOT / "tests" / "plants" / "fuzzed"


def _one_line_error(r, *needles: str) -> str:
    assert "Traceback" not in r.stderr, r.stderr
    assert r.returncode == 2, (r.returncode, r.stderr)
    errors = [line for line in r.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1, r.stderr
    assert any(line.startswith("  hint: ") for line in r.stderr.splitlines()), r.stderr
    for needle in needles:
        assert needle in errors[0], errors[0]
    return errors[0]


@pytest.mark.parametrize("name, needles", [
    ("solve_twice", ["solve_twice.toml:", "'x' is listed twice in solve"]),
    ("int_4301_digits", ["int_4301_digits.toml", "a number is too long"]),
    ("atan2_solved", ["atan2_solved.toml", "no equilibrium"]),
    ("sign_solved", ["sign_solved.toml", "no equilibrium"]),
    ("output_cube_root", ["output_cube_root.toml", "output y", "not a finite real number"]),
    ("output_asin9", ["output_asin9.toml", "D[y, u] = asin(9) is complex"]),
    ("output_sign_rate", ["output_sign_rate.toml", "C[y, x'] = 2*DiracDelta(0)"]),
    ("cartpole_g_minus_1e308", ["cartpole_g_minus_1e308.toml", "linearization",
                                "A[theta', theta]"]),
    ("dissipation_1e300", ["dissipation_1e300.toml", "free evolution (modes) failed",
                           "NumPy raised LinAlgError", "a'' = "]),
])
def test_analyze_names_the_file_and_the_failing_stage(name, needles):
    _one_line_error(run_cli("analyze", FUZZED / f"{name}.toml"), *needles)


def test_an_integer_past_the_largest_double_is_no_finite_number():
    r = run_cli("simulate", FUZZED / "integer_past_double.toml")
    _one_line_error(r, "integer_past_double.toml:", "t_final must be finite")


def test_a_guess_of_minus_1e308_picks_the_nearest_equilibrium():
    r = run_cli("analyze", "--json", FUZZED / "guess_minus_1e308.toml")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["equilibrium"]["x"] == pytest.approx(-1.0)


@pytest.mark.parametrize("name", ["max_at_equilibrium", "tanh_cosh"])
def test_corners_and_hyperbolic_functions_analyze(name):
    r = run_cli("analyze", FUZZED / f"{name}.toml")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr


def test_the_cubic_chain_falls_back_to_the_numeric_search_when_sympy_fails():
    # SymPy's Gröbner basis raises ZeroDivisionError on this system: no closed form,
    # so the numeric search gives the equilibrium at rest, x1 = x2 = 0
    r = run_cli("analyze", "--json", FUZZED / "cubic_chain.toml")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["equilibrium_method"] == "numeric"
    assert doc["equilibrium"]["x1"] == pytest.approx(0, abs=1e-9)
    assert doc["equilibrium"]["x2"] == pytest.approx(0, abs=1e-9)
    s = run_cli("sweep", "--json", FUZZED / "cubic_chain.toml", "--t-final", "1")
    assert s.returncode == 0, s.stderr
    assert json.loads(s.stdout)["failed"] == 0


# ------------------------------------------------------------- the boundary
@stage("the test stage", AnalysisError, hint="do something else",
       subject=lambda e: ("plant.toml", 3, f"x' = {e}"))
def _fails_with(exc: BaseException):
    raise exc


def test_a_library_exception_becomes_the_stages_error_with_the_expression():
    with pytest.raises(AnalysisError) as info:
        _fails_with(ZeroDivisionError("polynomial division"))
    err = info.value
    assert str(err).splitlines()[0] == ("plant.toml:3: the test stage failed: setpoint raised "
                                        "ZeroDivisionError (polynomial division) on "
                                        "x' = polynomial division")
    assert err.hint.startswith("do something else")
    assert isinstance(err.__cause__, ZeroDivisionError)      # --debug shows it


def test_the_boundary_lets_our_errors_file_errors_and_interrupts_through():
    for exc in (SetpointError("ours"), FileNotFoundError("gone"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            _fails_with(exc)


def test_the_boundary_names_the_library_that_raised():
    import numpy as np

    @stage("inverting", AnalysisError, hint="h")
    def invert():
        return np.linalg.inv(np.zeros((2, 2)))
    with pytest.raises(AnalysisError, match="inverting failed: NumPy raised LinAlgError"):
        invert()
