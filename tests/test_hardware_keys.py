"""The model file's hardware keys (src/setpoint/hardware_keys.py): [controller]
sample_time / discretization / computation_delay, a controller written in z,
[model] delay, [actuator.NAME], [sensor.NAME]; what each becomes and how each
mistake is refused (file, line, key, symbol and a fix)."""

import math

import pytest
import sympy as sp

from setpoint.errors import ModelError
from setpoint.hardware import Actuator, DeadTime, Sampling, Sensor
from setpoint.modelfile import model_from_text

PLANT = """name = "Cart"
[parameters]
m = 2
c = 1
[model]
inputs = ["F"]
equations = ["m*x'' = F - c*x'"]
outputs = ["y = x"]
"""


def load(extra: str, model_extra: str = ""):
    text = PLANT.replace('outputs = ["y = x"]\n', 'outputs = ["y = x"]\n' + model_extra)
    return model_from_text(text + extra, "cart.toml")


def refused(extra: str, model_extra: str = "") -> ModelError:
    with pytest.raises(ModelError) as e:
        load(extra, model_extra)
    err = e.value
    assert err.file == "cart.toml" and err.line is not None and err.hint, str(err)
    return err


def line_of(extra: str, needle: str, model_extra: str = "") -> int:
    text = PLANT.replace('outputs = ["y = x"]\n', 'outputs = ["y = x"]\n' + model_extra) + extra
    return next(i + 1 for i, ln in enumerate(text.splitlines()) if needle in ln)


def test_no_hardware_keys_is_the_ideal_loop():
    hw = load("").sections.hardware
    assert hw.ideal and hw.sampling is None and hw.actuators == () and hw.delays == ()


def test_sample_time_alone_asks_for_a_discrete_design():
    m = load("[controller]\nsample_time = 0.1\n")
    assert m.sections.controller is None
    assert m.sections.hardware.sampling == Sampling(0.1, "tustin", 0)


@pytest.mark.parametrize("key", ["discretization", "method"])
def test_discretization_and_its_synonym(key):
    m = load(f'[controller]\nsample_time = 0.05\n{key} = "zoh"\ncomputation_delay = 1\n')
    assert m.sections.hardware.sampling == Sampling(0.05, "zoh", 1)


def test_sample_time_auto_is_none():
    s = load('[controller]\nsample_time = "auto"\n').sections.hardware.sampling
    assert s.automatic and s.sample_time is None


def test_continuous_controller_with_sample_time_stays_in_s():
    m = load('[controller]\nsample_time = 0.1\ntransfer_function = "2*(1 + s)/s"\n')
    spec = m.sections.controller
    assert spec.variable == "s" and not spec.discrete and spec.sample_time is None
    assert m.sections.hardware.sampling.sample_time == 0.1


@pytest.mark.slow
def test_controller_in_z_with_its_sample_time():
    m = load('[controller]\nsample_time = 0.1\ntransfer_function = "(0.5*z - 0.4)/(z - 1)"\n')
    spec = m.sections.controller
    z = sp.Symbol("z")
    assert spec.discrete and spec.sample_time == 0.1
    assert sp.simplify(spec.transfer_function - (0.5 * z - 0.4) / (z - 1)) == 0


def test_delay_on_an_input_and_an_output():
    hw = load("", "delay = { F = 0.2, y = 0.05 }\n").sections.hardware
    assert set(hw.delays) == {DeadTime("F", 0.2), DeadTime("y", 0.05)}
    assert hw.delay("F") == 0.2 and hw.delay("x") == 0.0 and not hw.ideal


def test_actuator_and_sensor_tables():
    hw = load("[actuator.F]\nmin = -400\nmax = 400\nrate = 1000\nresolution = 0.5\n"
              "[sensor.y]\nresolution = 0.001\n").sections.hardware
    assert hw.actuator("F") == Actuator("F", -400.0, 400.0, 1000.0, 0.5)
    assert hw.sensor("y") == Sensor("y", 0.001)


def test_actuator_one_sided_limit():
    a = load("[actuator.F]\nmax = 10\n").sections.hardware.actuator("F")
    assert a.max == 10 and a.min == -math.inf and a.saturates


def test_actuator_inline_table():
    hw = load("[actuator]\nF = { min = -1, max = 1 }\n").sections.hardware
    assert hw.actuator("F").max == 1


# ------------------------------------------------------------------ refusals
@pytest.mark.parametrize("extra, model_extra, needle, words", [
    ("[controller]\nsample_time = 0\n", "", "sample_time", "positive"),
    ("[controller]\nsample_time = -0.1\n", "", "sample_time", "positive"),
    ("[controller]\nsample_time = inf\n", "", "sample_time", "finite"),
    ("[controller]\nsample_time = nan\n", "", "sample_time", "finite"),
    ('[controller]\nsample_time = "0.1"\n', "", "sample_time", "number"),
    ('[controller]\nsample_time = "Auto"\n', "", "sample_time", '"auto"'),
    ("[controller]\nsample_time = true\n", "", "sample_time", "number"),
    ('[controller]\nsample_time = 0.1\ndiscretization = "euler"\n', "", "discretization",
     "discretization"),
    ('[controller]\nsample_time = 0.1\nmethod = "tusin"\n', "", "method", "tustin"),
    ('[controller]\nsample_time = 0.1\ndiscretization = "zoh"\nmethod = "zoh"\n', "", "method",
     "both"),
    ('[controller]\ndiscretization = "zoh"\n', "", "discretization", "without sample_time"),
    ("[controller]\nsample_time = 0.1\ncomputation_delay = 2\n", "", "computation_delay", "0 or 1"),
    ("[controller]\nsample_time = 0.1\ncomputation_delay = true\n", "", "computation_delay",
     "0 or 1"),
    ("[controller]\nsample_tme = 0.1\n", "", "sample_tme", "unknown key"),
    ('[controller]\ntransfer_function = "(z - 0.5)/(z - 1)"\n', "", "transfer_function",
     "without a sample time"),
    ('[controller]\nsample_time = "auto"\ntransfer_function = "(z - 0.5)/(z - 1)"\n', "",
     "transfer_function", "without a sample time"),
    ('[controller]\nsample_time = 0.1\ntransfer_function = "(z - 0.5)/(s + 1)"\n', "",
     "transfer_function", "mixes s and z"),
    ('[controller]\nsample_time = 0.1\ntransfer_function = "z^2/(z - 1)"\n', "",
     "transfer_function", "not causal"),
    ("", "delay = { G = 0.2 }\n", "delay", "not one of the model's inputs and outputs"),
    ("", "delay = { F = -0.2 }\n", "delay", "at least 0"),
    ("", 'delay = { F = "0.2 s" }\n', "delay", "number"),
    ("", "delay = { F = inf }\n", "delay", "finite"),
    ("", "delay = 0.2\n", "delay", "table"),
    ("[actuator.G]\nmax = 1\n", "", "[actuator.G]", "not one of the model's inputs"),
    ("[actuator.y]\nmax = 1\n", "", "[actuator.y]", "not one of the model's inputs"),
    ("[actuator.F]\nmin = 1\nmax = -1\n", "", "min = 1", "below max"),
    ("[actuator.F]\nmin = 1\nmax = 1\n", "", "min = 1", "below max"),
    ("[actuator.F]\nrate = 0\n", "", "rate", "positive"),
    ("[actuator.F]\nresolution = -1\n", "", "resolution", "positive"),
    ('[actuator.F]\nmax = "F_max"\n', "", "max", "number"),
    ("[actuator.F]\nmax = nan\n", "", "max", "finite"),
    ("[actuator.F]\nmaximum = 400\n", "", "maximum", "did you mean 'max'"),
    ("[actuator.F]\n", "", "[actuator.F]", "empty"),
    ("[actuator]\nmin = -1\n", "", "[actuator]", "one table per name"),
    ("[sensor.x]\nresolution = 0.1\n", "", "[sensor.x]", "not one of the model's outputs"),
    ("[sensor.y]\nresolution = 0\n", "", "resolution", "positive"),
    ("[sensor.y]\nmax = 1\n", "", "max", "unknown key"),
    ("[actuators.F]\nmax = 1\n", "", "[actuators.F]", "did you mean 'actuator'"),
])
def test_each_mistake_is_refused_where_it_is(extra, model_extra, needle, words):
    err = refused(extra, model_extra)
    assert words in str(err), str(err)
    assert err.line == line_of(extra, needle, model_extra), str(err)


def test_a_hostile_name_in_a_delay_is_refused_not_echoed_raw():
    err = refused("", 'delay = { "F\\u001b[2J" = 0.2 }\n')
    assert "not one of the model's inputs" in str(err)
    assert "\x1b" not in (err.hint or "")


def test_a_min_key_at_the_top_level_is_told_where_it_belongs():
    err = refused("[operating_point]\nrate = 3\n")
    assert "[actuator.NAME]" in err.hint
