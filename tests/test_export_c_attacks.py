"""`setpoint export MODEL --c DIR` against a hostile model file: its free text (name,
description, units, time unit, the file's own name) adds no C token to either file,
by the C tokenizer of tests/test_quoting.py (trigraphs, line splices, comments)."""

from pathlib import Path

import pytest

from setpoint.export import HEADER, SOURCE
from setpoint.modelfile import MAX_TEXT

from .conftest import run_cli
from .test_quoting import HOSTILE, c_tokens, loadable, toml_str

PLANT = """name = NAME
description = DESCRIPTION
time_unit = TIME_UNIT
[parameters]
k = 2
[units]
x = UNIT
u = UNIT
[model]
inputs = ["u"]
equations = ["x' = -k*x + u"]
outputs = ["y = x"]
[operating_point]
fixed = { x = 1 }
solve = ["u"]
[controller]
transfer_function = "3*(1 + 1/(0.5*s))"
sample_time = 0.05
[actuator.u]
min = -10
max = 10
"""


def exported(tmp_path, text: str, stem: str) -> dict[str, list[str]]:
    one = loadable(text)
    prose = "".join(ch if ch.isprintable() or ch == "\n" else " " for ch in text)
    model = tmp_path / f"{stem}.toml"
    model.write_text(PLANT.replace("NAME", toml_str(one[:MAX_TEXT["name"]]))
                     .replace("DESCRIPTION", toml_str(prose[:MAX_TEXT["description"]]))
                     .replace("TIME_UNIT", toml_str(one[:MAX_TEXT["time_unit"]]))
                     .replace("UNIT", toml_str(one[:MAX_TEXT["unit"]])))
    out = tmp_path / f"out-{stem[:2]}"
    r = run_cli("export", model, "--c", out, timeout=120)
    assert r.returncode == 0, r.stderr
    return {name: c_tokens((out / name).read_text()) for name in (HEADER, SOURCE)}


# a comment closer, a backslash-newline splice, the trigraph ??/, CR LF and //, each
# where the loader lets it through (one-line texts: spaces for the line breaks)
ATTACK = " ".join(HOSTILE[1:4]) + " " + HOSTILE[0]


def test_hostile_model_text_adds_no_c_token_to_the_exported_controller(tmp_path):
    benign = exported(tmp_path, "plant", "b-plant")
    assert "setpoint_step" in benign[SOURCE] and "SETPOINT_SAMPLE_TIME" in benign[HEADER]
    # the file's own name carries what the loader refuses inside it
    stem = "h-" + "*\\\n int z; ??= %".replace("/", "|") + HOSTILE[0][:30].replace("/", "|")
    assert exported(tmp_path, ATTACK, stem) == benign


def test_the_tokenizer_sees_the_attack_when_it_is_not_quoted():
    # the test above can fail: the same text in a comment written without c_comment
    assert c_tokens(f"/* controller for {ATTACK} */\nint x;") != ["int", "x", ";"]


def test_export_leaves_a_dangling_symlink_in_dir_alone_without_force(tmp_path):
    from setpoint.errors import OutputExistsError
    from setpoint.export import write_c
    out = tmp_path / "ctl"
    out.mkdir()
    (out / HEADER).symlink_to(tmp_path / "elsewhere.h")        # points at nothing
    with pytest.raises(OutputExistsError):
        write_c(None, out)                                      # refused before any work
    assert (out / HEADER).is_symlink() and not (out / SOURCE).exists()


def test_a_deeply_nested_controller_file_is_a_model_error_not_a_traceback(tmp_path):
    deep = tmp_path / "K.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    plant = Path(__file__).parent / "plants" / "hardware" / "pi_tank.toml"
    r = run_cli("export", plant, "--c", tmp_path / "out", "--sample-time", "0.1",
                "--controller", deep, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "nested too deeply" in r.stderr and str(deep) in r.stderr
    assert not (tmp_path / "out").exists()
