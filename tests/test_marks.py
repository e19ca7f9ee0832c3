"""The rule of tests/marks.py: which tests conftest.py marks cli, octave, latex, browser."""

import subprocess
import sys

import pytest

from .conftest import run_cli
from .marks import PROGRAMS, marks_of


def _writes_the_command_line():
    return subprocess.run([sys.executable, "-m", "setpoint", "--version"])


def _helper_calling_run_cli(path):
    return run_cli("analyze", path)


def _calls_a_helper(path):
    return _helper_calling_run_cli(path)


def _in_a_lambda(paths):
    return list(map(lambda p: run_cli("analyze", p), paths))


def _names_octave_and_pdflatex(need):
    return need("octave"), need("pdflatex")


def _library_only():
    import setpoint
    return setpoint.model_from_text


def _another_module_entry_point():
    return subprocess.run([sys.executable, "-m", "sphinx", "--version"])


@pytest.mark.parametrize("func, marks", [
    (_writes_the_command_line, {"cli"}),
    (_helper_calling_run_cli, {"cli"}),
    (_calls_a_helper, {"cli"}),                 # transitively, through a global name
    (_in_a_lambda, {"cli"}),                    # nested code
    (_names_octave_and_pdflatex, {"octave", "latex"}),
    (_library_only, set()),
    (_another_module_entry_point, set()),       # "-m" without "setpoint"
])
def test_marks_of_reads_the_rule_from_the_code(func, marks):
    assert marks_of(func) == marks


def test_the_rule_never_follows_into_setpoint():
    # setpoint's own functions are not walked (only the test package's): a test that
    # calls the library is not a CLI test whatever the library does inside
    import setpoint
    assert marks_of(lambda: setpoint.load_model("x.toml")) == set()


def test_the_hook_marks_a_test_using_the_cli_fixture(request, cli):
    assert request.node.get_closest_marker("cli") is not None


def test_the_hook_marks_a_test_calling_run_cli(request):
    assert callable(run_cli)                    # naming run_cli is what the rule reads
    assert request.node.get_closest_marker("cli") is not None


def test_the_hook_leaves_a_library_test_unmarked(request):
    # (the mark names come from PROGRAMS: a literal program name here would earn its mark)
    node = request.node
    assert [m for m in ("cli", *PROGRAMS.values()) if node.get_closest_marker(m)] == []


def test_a_test_starting_a_program_is_slow_too(request):
    assert callable(run_cli)
    node = request.node
    assert node.get_closest_marker("cli") is not None and node.get_closest_marker("slow") is not None


@pytest.mark.browser
def test_a_hand_written_program_mark_makes_the_test_slow(request):
    assert request.node.get_closest_marker("slow") is not None


def test_a_library_test_is_not_slow_by_the_hook(request):
    assert request.node.get_closest_marker("slow") is None
