"""The one JSON encoder (setpoint.jsonencode) and its policy for numbers that are not
finite, as docs/reference/json-output.md states it: a NaN or ±∞ is null in every
document kind, and the text is strict JSON (no NaN/Infinity tokens)."""

from __future__ import annotations

import dataclasses
import io
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from setpoint.jsonencode import dumps, finite
from setpoint.jsonstream import StreamedDocument


def _strict(text: str):
    """json.loads that refuses NaN, Infinity and -Infinity (as JSON.parse and jq do)."""
    def refuse(token):
        raise AssertionError(f"{token} in a JSON document")
    return json.loads(text, parse_constant=refuse)


_NUMBERS = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10**6, 10**6)
_VALUES = st.recursive(_NUMBERS | st.booleans() | st.none() | st.text(max_size=5),
                       lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(st.text(max_size=4), inner, max_size=4), max_leaves=20)


def _same_but_finite(a, b) -> bool:
    """b is a with every non-finite float as None (and tuples as lists)."""
    if isinstance(a, float):
        return b is None if not math.isfinite(a) else b == a
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same_but_finite(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same_but_finite(x, y) for x, y in zip(a, b))
    return a == b


@given(_VALUES)
@pytest.mark.slow
def test_every_value_is_written_as_strict_json_with_non_finite_numbers_null(value):
    back = _strict(dumps(value))
    assert _same_but_finite(value, back)
    assert _same_but_finite(value, finite(value))


def test_numpy_values_become_python_numbers():
    doc = finite({"a": np.float64("nan"), "b": np.array([1.0, np.inf]), "c": np.int64(3),
                  "d": np.bool_(True), "e": (np.float32(0.5), -np.inf)})
    assert doc == {"a": None, "b": [1.0, None], "c": 3, "d": True, "e": [0.5, None]}
    assert type(doc["c"]) is int and type(doc["d"]) is bool


def test_a_streamed_sweep_document_writes_nan_and_inf_as_null():
    out = io.StringIO()
    doc = StreamedDocument(out, {"schema": "setpoint.sweep/1", "t": float("inf")}, "runs")
    doc.entries([{"settling_time": float("nan"), "final": {"x": np.inf}}, {"ok": True}])
    doc.close({"elapsed_s": float("-inf")})
    assert _strict(out.getvalue()) == {
        "schema": "setpoint.sweep/1", "t": None,
        "runs": [{"settling_time": None, "final": {"x": None}}, {"ok": True}],
        "elapsed_s": None}


@pytest.mark.slow
def test_the_analysis_document_writes_a_non_finite_number_as_null():
    import setpoint
    from setpoint.jsonout import analysis_document
    a = setpoint.analyze(setpoint.load_model("tests/plants/tank.toml"))
    g = dataclasses.replace(a.transfer[0], gain=float("nan"), bode_gain=float("inf"))
    a = dataclasses.replace(a, transfer=(g,) + tuple(a.transfer[1:]))
    doc = _strict(dumps(analysis_document(a), indent=2))
    tf = doc["transfer_functions"][0]
    assert tf["gain"] is None and tf["bode_gain"] is None and tf["bode_form"]["gain"] is None
    assert doc["A"] == [[float(v) for v in row] for row in a.linear.A]


def _model():
    return SimpleNamespace(name="m", time_unit="s")


def test_the_simulation_document_writes_undefined_figures_and_samples_as_null():
    from setpoint.jsonout import simulation_document
    run = SimpleNamespace(ok=False, message="blew up", failed_at=0.2, t=np.array([0.0, 0.1]),
                          states={"x": np.array([1.0, np.inf])}, inputs={"u": np.array([0.0, np.nan])},
                          outputs={"y": np.array([1.0, -np.inf])}, parameters={},
                          controller_states=[np.array([0.0, np.nan])])
    sim = SimpleNamespace(trajectory=run, model=_model(), closed_loop=True, backend="c",
                          reference=1.0, figures={"settling_time": float("nan"), "overshoot": 0.1,
                                                  "meets": False})
    doc = _strict(dumps(simulation_document(sim)))
    assert doc["states"]["x"] == [1.0, None] and doc["inputs"]["u"] == [0.0, None]
    assert doc["outputs"]["y"] == [1.0, None] and doc["controller_states"] == [[0.0, None]]
    assert doc["step"] == {"settling_time": None, "overshoot": 0.1, "meets": False}


def test_the_phase_document_writes_a_blown_up_range_as_null():
    from setpoint.jsonout import phase_document
    plane = SimpleNamespace(axes=("x", "v"), equilibria=[np.array([0.0, 0.0])], isolated=True)
    run = SimpleNamespace(ok=False, failed_at=1.5, t=np.array([0.0, 1.5]),
                          states={"x": np.array([0.0, np.inf]), "v": np.array([0.0, 1.0])})
    portrait = SimpleNamespace(model=_model(), inputs={}, t_final=2.0, planes=[plane],
                               starts=[{"x": 0.0, "v": 0.0}], runs=[run])
    doc = _strict(dumps(phase_document(portrait)))
    assert doc["runs"][0]["range"] == {"x": [0.0, None], "v": [0.0, 1.0]}


@pytest.mark.slow
def test_design_json_writes_an_infinite_gain_margin_as_null(tmp_path):
    """The tanks' PI loop: the phase of L never reaches −180°, the gain margin is ∞."""
    from .conftest import run_cli
    r = run_cli("design", "examples/tanks.toml", "--json")
    assert r.returncode == 0, r.stderr
    doc = _strict(r.stdout)
    assert doc["margins"]["gain_margin"] is None
    assert doc["margins"]["gain_margin_db"] is None
    assert isinstance(doc["margins"]["phase_margin_deg"], float)
