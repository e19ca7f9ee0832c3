"""The typed hardware description (src/setpoint/hardware.py): what a file's
[actuator.*], [sensor.*], sample_time and delay keys become, and what it refuses."""

import math

import pytest

from setpoint.errors import ModelError
from setpoint.hardware import Actuator, DeadTime, Hardware, Sampling, Sensor


def test_actuator_defaults_to_no_limit():
    a = Actuator("F")
    assert a.min == -math.inf and a.max == math.inf
    assert not a.saturates and not a.limited


def test_actuator_with_limits_saturates():
    a = Actuator("F", min=-400, max=400, rate=1000)
    assert a.saturates and a.limited and a.rate == 1000.0


@pytest.mark.parametrize("kw", [dict(min=1, max=1), dict(min=2, max=1), dict(min=math.nan),
                                dict(rate=0), dict(rate=-1), dict(resolution=math.inf),
                                dict(resolution=math.nan)])
def test_actuator_refuses_impossible_limits(kw):
    with pytest.raises(ModelError) as e:
        Actuator("F", **kw)
    assert e.value.symbol.startswith("F")


def test_sensor_resolution_positive():
    assert Sensor("y", 0.01).resolution == 0.01
    with pytest.raises(ModelError):
        Sensor("y", 0)


@pytest.mark.parametrize("kw", [dict(sample_time=0), dict(sample_time=-0.1),
                                dict(sample_time=math.inf), dict(sample_time=0.1, method="euler"),
                                dict(sample_time=0.1, computation_delay=2)])
def test_sampling_refuses(kw):
    with pytest.raises(ModelError):
        Sampling(**kw)


def test_sampling_auto_is_none():
    assert Sampling(None).automatic and not Sampling(0.1).automatic


def test_dead_time_refuses_negative():
    assert DeadTime("F", 0.2).seconds == 0.2
    with pytest.raises(ModelError):
        DeadTime("F", -0.1)


def test_hardware_lookup_and_ideal():
    assert Hardware().ideal
    hw = Hardware(actuators=(Actuator("F", -1, 1),), delays=(DeadTime("F", 0.2),))
    assert not hw.ideal
    assert hw.actuator("F").max == 1 and hw.actuator("G") is None
    assert hw.delay("F") == 0.2 and hw.delay("y") == 0.0


def test_hardware_refuses_two_entries_for_one_signal():
    with pytest.raises(ModelError, match="two actuator entries for F"):
        Hardware(actuators=(Actuator("F"), Actuator("F", max=1)))
