"""What a controller meets on real hardware: the actuator's limits, the sensor's
resolution, the sampling, and dead times.

These are the typed values a model file's ``[actuator.NAME]``, ``[sensor.NAME]``,
``[controller] sample_time`` and ``[model] delay`` keys become (the loader builds
them; docs/reference/model-format.md documents the keys).  They are data: the
design, the sampled-data simulation and the generated C controller all read the
same objects, so a limit cannot mean one thing in the verification and another
in the code that runs on the target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ModelError

DISCRETIZATIONS = ("tustin", "zoh", "matched")


def _finite(name: str, value: float, *, positive: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ModelError(f"{name} must be a finite number, got {value!r}", symbol=name)
    if positive and v <= 0:
        raise ModelError(f"{name} must be positive, got {value!r}", symbol=name,
                         hint="leave the key out for no limit")
    return v


@dataclass(frozen=True)
class Actuator:
    """Limits of one manipulated input, in the input's own (absolute) units.

    ``rate`` is the largest |du/dt| per time unit of the model; ``resolution``
    the quantization step of the command (u is rounded to a multiple of it).
    ``None``/infinite means "no such limit"."""

    input: str
    min: float = -math.inf
    max: float = math.inf
    rate: float | None = None
    resolution: float | None = None

    def __post_init__(self) -> None:
        lo, hi = float(self.min), float(self.max)
        if math.isnan(lo) or math.isnan(hi):
            raise ModelError(f"actuator {self.input}: min and max must be numbers",
                             symbol=self.input)
        if not lo < hi:
            raise ModelError(f"actuator {self.input}: min ({lo:g}) must be below max ({hi:g})",
                             symbol=self.input, hint="min = -400, max = 400")
        object.__setattr__(self, "min", lo)
        object.__setattr__(self, "max", hi)
        for key in ("rate", "resolution"):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, _finite(f"{self.input} {key}", value,
                                                      positive=True))

    @property
    def saturates(self) -> bool:
        return math.isfinite(self.min) or math.isfinite(self.max)

    @property
    def limited(self) -> bool:
        """Does this actuator change a command at all?"""
        return self.saturates or self.rate is not None or self.resolution is not None


@dataclass(frozen=True)
class Sensor:
    """A measured output's quantization step (its resolution), absolute units."""

    output: str
    resolution: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "resolution",
                           _finite(f"{self.output} resolution", self.resolution, positive=True))


@dataclass(frozen=True)
class Sampling:
    """How a discrete controller runs: every ``sample_time`` (model time units),
    discretized by ``method``, with ``computation_delay`` samples (0 or 1) between
    reading y[k] and applying u[k].  ``sample_time is None`` means "propose one"
    (the model file's ``sample_time = "auto"``)."""

    sample_time: float | None
    method: str = "tustin"
    computation_delay: int = 0

    def __post_init__(self) -> None:
        if self.sample_time is not None:
            object.__setattr__(self, "sample_time",
                               _finite("sample_time", self.sample_time, positive=True))
        if self.method not in DISCRETIZATIONS:
            raise ModelError(f"unknown discretization {self.method!r}", symbol="method",
                             hint=f"one of: {', '.join(DISCRETIZATIONS)}")
        if self.computation_delay not in (0, 1):
            raise ModelError("computation_delay is 0 or 1 sample, got "
                             f"{self.computation_delay!r}", symbol="computation_delay")

    @property
    def automatic(self) -> bool:
        return self.sample_time is None


@dataclass(frozen=True)
class DeadTime:
    """A pure delay of ``seconds`` (model time units) on one input or output."""

    signal: str
    seconds: float

    def __post_init__(self) -> None:
        v = float(self.seconds)
        if not math.isfinite(v) or v < 0:
            raise ModelError(f"the delay of {self.signal} must be a finite number ≥ 0, "
                             f"got {self.seconds!r}", symbol=self.signal,
                             hint="delay = { F = 0.2 }")
        object.__setattr__(self, "seconds", v)


@dataclass(frozen=True)
class Hardware:
    """Everything above for one model; empty means the ideal continuous loop of
    setpoint 0.1 (no limits, no sampling, no delay)."""

    actuators: tuple[Actuator, ...] = ()
    sensors: tuple[Sensor, ...] = ()
    sampling: Sampling | None = None
    delays: tuple[DeadTime, ...] = ()

    def __post_init__(self) -> None:
        for kind, items, key in (("actuator", self.actuators, "input"),
                                 ("sensor", self.sensors, "output"),
                                 ("delay", self.delays, "signal")):
            names = [getattr(i, key) for i in items]
            dup = {n for n in names if names.count(n) > 1}
            if dup:
                raise ModelError(f"two {kind} entries for {', '.join(sorted(dup))}",
                                 symbol=sorted(dup)[0])

    @property
    def ideal(self) -> bool:
        return not (any(a.limited for a in self.actuators) or self.sensors
                    or self.sampling is not None or any(d.seconds for d in self.delays))

    def actuator(self, name: str) -> Actuator | None:
        return next((a for a in self.actuators if a.input == name), None)

    def sensor(self, name: str) -> Sensor | None:
        return next((s for s in self.sensors if s.output == name), None)

    def delay(self, name: str) -> float:
        return next((d.seconds for d in self.delays if d.signal == name), 0.0)
