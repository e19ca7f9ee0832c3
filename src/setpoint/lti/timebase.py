"""The time base of a linear system: continuous, or discrete with a sample time."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import LinearSystemError, TimeBaseError


@dataclass(frozen=True)
class TimeBase:
    """``dt is None``: continuous time (variable s); otherwise discrete with sample time
    ``dt`` seconds (variable z = e^{s·dt})."""

    dt: float | None = None

    def __post_init__(self):
        if self.dt is None:
            return
        try:
            dt = float(self.dt)
        except (TypeError, ValueError):
            raise LinearSystemError(f"sample time {self.dt!r} is not a number",
                                    hint="give dt in seconds, e.g. 0.01") from None
        if not (math.isfinite(dt) and dt > 0):
            raise LinearSystemError(f"sample time {self.dt!r} must be finite and > 0",
                                    values={"dt": self.dt},
                                    hint="give dt in seconds, e.g. 0.01; continuous time is "
                                         "TimeBase() (CONTINUOUS)")
        object.__setattr__(self, "dt", dt)

    @property
    def is_discrete(self) -> bool:
        return self.dt is not None

    @property
    def variable(self) -> str:
        """The transform variable: 's' (Laplace) or 'z'."""
        return "z" if self.is_discrete else "s"

    def point(self, w):
        """The point of the complex plane at which a frequency response is evaluated:
        jω, or e^{jω·dt} for a discrete system (ω in rad/s, either way)."""
        import numpy as np
        jw = 1j * np.asarray(w, dtype=float)
        return np.exp(jw * self.dt) if self.is_discrete else jw

    def require_same(self, other: "TimeBase", what: str = "connect") -> None:
        """TimeBaseError unless ``other`` is this time base."""
        if other != self:
            raise TimeBaseError(f"cannot {what} a {self} system with a {other} one",
                                values={"timebases": (self.dt, other.dt)},
                                hint="discretize the continuous system first (or use the "
                                     "same sample time on both)")

    def to_control_dt(self):
        """python-control's ``dt``: 0 for continuous time, else the sample time."""
        return 0 if self.dt is None else self.dt

    def __str__(self) -> str:
        return "continuous-time" if self.dt is None else f"discrete-time (dt = {self.dt:g} s)"


CONTINUOUS = TimeBase()


def timebase_of(dt) -> TimeBase:
    """TimeBase from python-control's or SciPy's ``dt`` (0, None, False, True: continuous
    or unspecified; a positive number: the sample time)."""
    if dt is None or dt is False or dt == 0:
        return CONTINUOUS
    if dt is True:
        raise TimeBaseError("a discrete-time system without a sample time (dt = True)",
                            hint="give the sample time in seconds")
    return TimeBase(dt)
