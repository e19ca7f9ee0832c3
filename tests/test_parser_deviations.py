"""Where the expression parser read what docs/reference/model-format.md does not define (issue 10,
"parser deviations"): numbers are decimal and within the doubles' range, nesting is
nesting, not the length of a sum."""

from __future__ import annotations

import pytest
import sympy as sp

from setpoint import expr as ex
from setpoint.errors import ExpressionError, ModelError
from setpoint.modelfile import model_from_text


def _parse(text: str) -> sp.Expr:
    return ex.parse(text, lambda name, order, col: sp.Symbol(name))


@pytest.mark.parametrize("text, column", [("0x10", 1), ("2*0b1", 3), ("1_0 + x", 1),
                                          ("x + 0o7", 5), ("1.2.3", 1)])
def test_numbers_other_than_decimal_are_refused(text, column):
    with pytest.raises(ExpressionError, match="not a number of the model format") as info:
        _parse(text)
    assert info.value.column == column


@pytest.mark.parametrize("text", ["1e-400", "x*1e-320", "-2.5e-309"])
def test_a_nonzero_number_below_the_smallest_double_is_refused(text):
    with pytest.raises(ExpressionError, match="below the smallest normal double"):
        _parse(text)


@pytest.mark.parametrize("text", ["1e309", "x + 2e308"])
def test_a_number_past_the_largest_double_is_refused(text):
    with pytest.raises(ExpressionError, match="too large for a double"):
        _parse(text)


@pytest.mark.parametrize("text, value", [("0e-999", 0), ("0.0", 0), ("2.5e-3", sp.Rational(1, 400)),
                                         (".5", sp.Rational(1, 2)), ("5.", 5), ("1e308", 10**308)])
def test_decimal_numbers_in_range_are_read_exactly(text, value):
    assert _parse(text) == value


def test_a_missing_star_keeps_its_hint():
    with pytest.raises(ExpressionError, match="missing operator"):
        _parse("2x")


def test_toml_floats_out_of_range_are_refused_with_their_line():
    text = 'name = "p"\n[parameters]\na = 1\nk = 1e-400\n[model]\ninputs = ["u"]\n' \
           'equations = ["x\' = -k*x + u"]\noutputs = ["y = x"]\n'
    with pytest.raises(ModelError, match="below the smallest normal double") as info:
        model_from_text(text, "p.toml")
    assert (info.value.file, info.value.line) == ("p.toml", 4)


@pytest.mark.slow
def test_a_flat_sum_is_one_level_deep():
    # 58 terms were refused as "nested deeper than 60 levels"; 900 terms of a flat
    # difference are no recursion either
    terms = [f"x{i}" for i in range(58)]
    assert len(_parse(" + ".join(terms)).args) == 58
    assert _parse(" - ".join(["x"] * 900)) == -898 * sp.Symbol("x")
    assert _parse("*".join(terms[:200])).is_Mul


def test_real_nesting_is_still_bounded():
    deep = "sin(" * (ex.MAX_DEPTH + 1) + "x" + ")" * (ex.MAX_DEPTH + 1)
    with pytest.raises(ExpressionError, match="nested deeper"):
        _parse(deep)
    fine = "sin(" * 20 + "x" + ")" * 20
    assert _parse(fine).has(sp.sin)


@pytest.mark.parametrize("text", ["ｋ*x", "𝐱 + 1", "x\u200b"])
def test_look_alike_letters_are_refused_not_folded(text):
    with pytest.raises(ExpressionError) as info:
        _parse(text)
    assert info.value.column == text.index(next(c for c in text if not c.isascii())) + 1
