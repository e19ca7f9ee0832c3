"""The symbolic stages' time limits: one Budget, sized for the model, passed to every
stage (setpoint.budget; issue 15, "cost that grows gently")."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

from setpoint.analysis import analyze
from setpoint.budget import MAX_GROWTH, REFERENCE, Budget, Size
from setpoint.errors import ModelError, SymbolicTimeout
from setpoint.modelfile import load_model, model_from_text

from .conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from chain import chain_model  # noqa: E402


@pytest.mark.parametrize("path", sorted((ROOT / "examples").glob("*.toml")))
@pytest.mark.slow
def test_the_examples_get_the_calibrated_limits(path):
    # the limits were measured on these models: sizing must leave them as they were
    model = load_model(path)
    size = Size.of_model(model)
    assert size.states <= REFERENCE.states and size.growth == 1.0
    assert Budget().for_model(model).seconds("equilibrium") == Budget().equilibrium


@pytest.mark.slow
def test_a_larger_model_gets_longer_limits_up_to_the_cap():
    ten = model_from_text(chain_model(5))           # 10 states
    budget = Budget().for_model(ten)
    assert budget.size == Size.of_model(ten)
    assert budget.seconds("transfer") == pytest.approx(6.0 * 10 / REFERENCE.states)
    assert budget.for_model(ten) is budget          # sizing twice does not grow twice
    huge = Budget().for_size(Size(states=10_000, parameters=1, operations=1))
    assert huge.seconds("transfer") == 6.0 * MAX_GROWTH
    assert Budget(scale=0.5).for_size(huge.size).seconds("transfer") == 3.0 * MAX_GROWTH


@pytest.mark.slow
def test_the_stages_use_the_budget_they_are_given():
    # structure limits of 0 operations: no closed form is attempted, and the notes say
    # which limit stopped it (the ROV's closed forms are found with the default)
    model = load_model(ROOT / "examples" / "rov.toml")
    a = analyze(model, budget=Budget(closed_form_ops=0))
    assert all(g.num_sym is None and "(limit 0)" in g.symbolic_note for g in a.transfer)
    assert a.free.characteristic_polynomial is None
    assert all(g.num_sym is not None for g in analyze(model).transfer)


@pytest.mark.slow
def test_a_budget_limit_stops_a_spinning_attempt_in_its_scaled_time():
    budget = Budget(eigenvalues=0.2, scale=0.5)
    start = time.process_time()
    with pytest.raises(SymbolicTimeout, match="spinning took longer than 0.1 s"):
        with budget.limit("eigenvalues", "spinning"):
            while True:
                pass
    assert time.process_time() - start < 2.0
    with pytest.raises(KeyError, match="no symbolic attempt 'bezout'"):
        budget.seconds("bezout")


@pytest.mark.parametrize("kwargs", [{"scale": 0}, {"scale": float("nan")},
                                    {"equilibrium": -1.0}, {"transfer": float("inf")}])
def test_a_budget_refuses_limits_that_would_mean_no_limit(kwargs):
    # time_limit(0) runs unlimited: 0, negative, NaN or infinite limits are errors
    with pytest.raises(ModelError, match="symbolic budget"):
        Budget(**kwargs)


def test_the_cli_takes_a_symbolic_budget_factor():
    ok = run_cli("analyze", "--symbolic-budget", "2", str(ROOT / "examples" / "maglev.toml"))
    assert ok.returncode == 0 and "Transfer functions" in ok.stdout
    bad = run_cli("analyze", "--symbolic-budget", "0", str(ROOT / "examples" / "maglev.toml"))
    assert bad.returncode == 2 and "must be finite, above 0" in bad.stderr
