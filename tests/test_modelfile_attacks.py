"""The model file's TOML against a hostile file: nesting past Python's recursion
limit is a ModelError naming the file, never a RecursionError traceback."""

import pytest

from setpoint.errors import ModelError
from setpoint.modelfile import MAX_FILE_BYTES, model_from_text

from .conftest import run_cli

PLANT = 'name = "lag"\n[model]\ninputs = ["u"]\nequations = ["x\' = -x + u"]\n'


@pytest.mark.parametrize("value", ["[" * 200_000 + "]" * 200_000,
                                   "{b=" * 50_000 + "1" + "}" * 50_000])
def test_nesting_past_the_recursion_limit_is_a_model_error(value):
    text = PLANT + "[study]\nvary = " + value + "\n"
    assert len(text.encode()) <= MAX_FILE_BYTES           # under the size limit
    with pytest.raises(ModelError) as e:
        model_from_text(text, "deep.toml")
    assert e.value.file == "deep.toml" and "nested too deeply" in str(e.value) and e.value.hint


def test_the_cli_reports_the_nesting_without_a_traceback(tmp_path):
    p = tmp_path / "deep.toml"
    p.write_text(PLANT + "a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    r = run_cli("analyze", p, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr and str(p) in r.stderr
