"""Every evaluation of model text runs under a bound, and its outcome does not
depend on the machine's speed (issue 10, "unbounded time")."""

from __future__ import annotations

import time

import pytest
import sympy as sp

from setpoint import equilibrium
from setpoint.analysis import analyze
from setpoint.budget import Budget
from setpoint.errors import EquilibriumError, ExpressionError, ModelError
from setpoint.expr import approximate
from setpoint.modelfile import model_from_text

from .conftest import run_cli

PLANT = """
name = "Bounded"
[parameters]
k = {k}
[model]
inputs = ["u"]
equations = ["x' = -k*x + u"]
outputs = ["y = x"]
"""


def test_a_value_that_overflows_on_the_way_is_refused_not_evaluated_forever():
    # SymPy's evalf of sin(exp(exp(20))) never returns: exp(exp(20)) has 2e8 digits
    with pytest.raises(ModelError, match=r"exp\(\) at column 5 overflows a double"):
        model_from_text(PLANT.format(k='"sin(exp(exp(20)))"'))


def test_a_parameter_of_parameters_that_overflows_is_refused():
    text = PLANT.replace("k = {k}", 'a = "exp(20)"\nb = "exp(a)"\nk = "sin(b)"')
    with pytest.raises(ModelError, match="parameter 'b'.*not a finite real number"):
        model_from_text(text)


def test_large_but_finite_values_still_load():
    # (in doubles sin(exp(700)) is noise: exp(700) has an ulp of 1e288; evalf is exact)
    model = model_from_text(PLANT.format(k='"sin(exp(700))"'))
    assert float(model.parameters[0][1].evalf()) == pytest.approx(-0.5104318747914820)


@pytest.mark.parametrize("option", ["--input", "--initial"])
def test_command_line_values_are_bounded_too(tmp_path, option):
    model = tmp_path / "plant.toml"
    model.write_text(PLANT.format(k=1))
    name = "u" if option == "--input" else "x"
    r = run_cli("simulate", model, option, f"{name}=sin(exp(exp(20)))", timeout=120)
    assert r.returncode == 2, r.stderr
    assert "overflows a double" in r.stderr and "Traceback" not in r.stderr


def test_approximate_says_overflow_and_evaluates_what_is_finite():
    x = sp.Symbol("x")
    with pytest.raises(OverflowError):
        approximate(sp.exp(x) * sp.exp(x), {x: 400.0})
    assert approximate(sp.sqrt(2) * x + sp.pi, {x: 2.0}).real == pytest.approx(
        2 * 2 ** 0.5 + 3.141592653589793)
    assert approximate(sp.asin(sp.Integer(9))).imag != 0      # complex, not an error


POWER_64 = """
name = "Power 64"
[parameters]
k = 1
[model]
inputs = ["u"]
equations = ["x' = -(x + u + k + 1)^64"]
outputs = ["y = x"]
"""


def _outcome(budget: Budget) -> str:
    try:
        return analyze(model_from_text(POWER_64), budget=budget).op.method
    except EquilibriumError as exc:
        return f"EquilibriumError: {exc.message}"


@pytest.mark.slow
def test_the_equilibrium_does_not_depend_on_how_fast_the_machine_is():
    # -(x + u + k + 1)^64 = 0 expands to 47,905 terms: SymPy finishing within its time
    # budget or not decided the outcome (2 runs in 6 succeeded).  With the budget
    # from almost none to far more than it needs, the outcome is the same.
    outcomes = set()
    for seconds in (1e-3, 1000.0):
        outcomes.add(_outcome(Budget(equilibrium=seconds)))
    assert len(outcomes) == 1, outcomes
    assert equilibrium.expanded_terms(sp.expand_mul(
        (sp.Symbol("x") + sp.Symbol("u") + sp.Symbol("k") + 1) ** 64)) == 47905


def _parameters(n: int) -> str:
    rows = [f'p{i} = "p{i - 1}*2 + 1"' if i % 3 == 0 and i else f"p{i} = {i + 1}"
            for i in range(n)]
    return PLANT.replace("k = {k}", "\n".join(rows)).replace("-k*x", "-p1*x")


def _load_seconds(n: int) -> float:
    text = _parameters(n)
    best = float("inf")
    for _ in range(2):
        t = time.process_time()
        model_from_text(text)
        best = min(best, time.process_time() - t)
    return best


@pytest.mark.slow
def test_loading_is_linear_in_the_number_of_parameters():
    # substituting every earlier parameter into each was quadratic: 1,000 took 9 s,
    # 5,000 over 120 s.  Ten times the parameters must cost far less than 100 times.
    _load_seconds(50)                                    # imports and caches
    small, large = _load_seconds(200), _load_seconds(2000)
    assert large < 30 * small, (small, large)


def test_a_model_text_past_the_size_limit_is_refused():
    with pytest.raises(ModelError, match="larger than 1000000 bytes"):
        model_from_text(PLANT.format(k=1) + "#" * 1_000_001)


def test_an_expression_past_the_node_limit_is_refused():
    big = "+".join(f"k*{i}" for i in range(1000))
    with pytest.raises(ExpressionError, match="too large|longer than"):
        model_from_text(PLANT.format(k=f'"{big}"'))
