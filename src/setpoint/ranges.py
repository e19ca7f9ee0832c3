"""The valid range of every number a user hands setpoint, as an API argument or a
command-line option: one definition each.  The library function that takes the
number checks it (so the API refuses what the CLI refuses), and the CLI's
argparse types call the same check before any model is read.

The upper bounds keep a typo from ending in a 60 GB allocation or a hundred
thousand threads: they are far beyond any study setpoint is meant for (a Monte
Carlo runs in chunks, so 10⁸ samples take time, not memory; a grid's runs are
listed up front, so at most 10⁶; ten million output points per run).
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass
from typing import Callable

from .errors import ModelError

MAX_POINTS = 10_000_000
MAX_RUNS = 100_000_000
MAX_LISTED_RUNS = 1_000_000
MAX_THREADS = 1024
# Controller samples in one sampled-data run: each keeps its command, v and state
# (tens of bytes), so 10⁶ (a 1 kHz loop for 1000 s) stays far below a gigabyte.
MAX_SAMPLES = 1_000_000


@dataclass(frozen=True)
class Range:
    """A named number and what values of it are valid."""

    name: str                       # the API argument (the CLI option is --name, - for _)
    rule: str                       # "must be <rule>"
    example: str                    # a valid value, for the hint
    valid: Callable[[float], bool]
    integer: bool = False

    @property
    def option(self) -> str:
        return "--" + self.name.replace("_", "-")

    def problem(self, value) -> str | None:
        """Why ``value`` is not valid ("must be ..."), or None when it is."""
        if isinstance(value, bool):
            return f"must be {'a whole number' if self.integer else 'a number'}"
        if self.integer:
            if not (isinstance(value, numbers.Integral)
                    or isinstance(value, float) and value.is_integer()):
                return "must be a whole number"
            v = int(value)
        else:
            try:
                v = float(value)
            except (TypeError, ValueError, OverflowError):
                return "must be a number"
            if not math.isfinite(v):
                return f"must be {self.rule}"
        return None if self.valid(v) else f"must be {self.rule}"

    def check(self, value, *, what: str | None = None):
        """``value`` as an int or a float, if valid; else a ModelError that names it."""
        problem = self.problem(value)
        if problem is not None:
            raise ModelError(f"{what or self.name} {problem}, got {value!r}",
                             symbol=self.name, hint=f"e.g. {self.name}={self.example}")
        return int(value) if self.integer else float(value)


def _any(v: float) -> bool:
    return True                      # any finite value (finiteness is checked first)


POINTS = Range("points", f"at least 2 (the first and the last time) and at most {MAX_POINTS:,}",
               "1001", lambda v: 2 <= v <= MAX_POINTS, integer=True)
T_FINAL = Range("t_final", "a finite time after 0", "20", lambda v: v > 0)
RTOL = Range("rtol", "between 0 and 1", "1e-6", lambda v: 0 < v < 1)
ATOL = Range("atol", "finite and above 0", "1e-9", lambda v: v > 0)
REFERENCE = Range("reference", "a finite number, in output units", "1", _any)
VALUE = Range("value", "a finite number", "1.5", _any)
SAMPLES = Range("samples", f"at least 1 and at most {MAX_RUNS:,}", "100",
                lambda v: 1 <= v <= MAX_RUNS, integer=True)
SEED = Range("seed", "a whole number from 0 to 2**64 - 1", "1", lambda v: 0 <= v < 2 ** 64,
             integer=True)
THREADS = Range("threads", f"at least 1 and at most {MAX_THREADS}", "2",
                lambda v: 1 <= v <= MAX_THREADS, integer=True)
FRACTION = Range("fraction", "finite and at least 0 (a fraction of the nominal value)", "0.1",
                 lambda v: v >= 0)
SAMPLE_TIME = Range("sample_time", "finite and above 0", "0.01", lambda v: v > 0)
MAX_BANDWIDTH = Range("max_bandwidth", "finite and above 0", "10", lambda v: v > 0)
MAX_CONTROL = Range("max_control", "finite and above 0", "100", lambda v: v > 0)
MAX_STEP = Range("max_step", "finite and above 0", "5", lambda v: v > 0)
DISTURBANCE_STEP = Range("disturbance_step", "a finite step other than 0", "20",
                         lambda v: v != 0)
DASK_TIMEOUT = Range("dask_timeout", "a finite number of seconds above 0", "60",
                     lambda v: v > 0)
SYMBOLIC_BUDGET = Range("symbolic_budget", "finite, above 0 and at most 1000 (a factor on "
                        "every symbolic time limit)", "2", lambda v: 0 < v <= 1000)
SECONDS = Range("seconds", "a finite number of CPU seconds above 0", "4", lambda v: v > 0)


def check_optional(rng: Range, value):
    """``rng.check(value)``, or None for None (an argument not given)."""
    return None if value is None else rng.check(value)


def check_run_count(runs: int) -> int:
    """A study whose runs are listed up front (a grid's every combination, one name at a
    time) of at most MAX_LISTED_RUNS."""
    if runs > MAX_LISTED_RUNS:
        raise ModelError(f"{runs:,} runs are more than the {MAX_LISTED_RUNS:,} a grid or a "
                         "one-at-a-time study makes",
                         hint="vary fewer names or fewer values (a grid makes every "
                              "combination), or use one-at-a-time mode")
    return runs


def _memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):      # not on Linux/macOS
        return None


def check_batch_memory(runs: int, points: int, width: int) -> None:
    """Refuse a batch whose trajectories (runs × points × width doubles, kept twice while
    they are copied out) would not fit in half of this machine's memory: numpy would
    otherwise fail with a raw allocation error after the setup, or the machine swap."""
    need = 2 * 8 * int(runs) * int(points) * max(int(width), 1)
    total = _memory_bytes()
    if total is not None and need > total // 2:
        raise ModelError(f"{runs:,} runs of {points:,} points ({width} values each) need "
                         f"about {need / 2 ** 30:.1f} GiB of memory; this machine has "
                         f"{total / 2 ** 30:.1f} GiB",
                         hint="ask for fewer points (the output grid, not the integrator's "
                              "steps: the accuracy stays the same) or fewer runs")
