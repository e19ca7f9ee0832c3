"""The symbolic time limit counts CPU time, so machine load does not change results."""

import time

import pytest

from setpoint._timelimit import time_limit
from setpoint.errors import SymbolicTimeout


def _spin(seconds):
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


@pytest.mark.slow
def test_cpu_bound_work_is_cut():
    with pytest.raises(SymbolicTimeout, match="spinning took longer than 0.2 s"):
        with time_limit(0.2, "spinning"):
            _spin(5)


def test_waiting_is_not_counted():
    # Wall-clock time without CPU use (what a loaded machine looks like to the
    # process) does not consume the budget.
    with time_limit(0.2, "sleeping"):
        time.sleep(0.4)


@pytest.mark.slow
def test_nested_limits_keep_the_outer_budget():
    with pytest.raises(SymbolicTimeout, match="outer"):
        with time_limit(0.5, "outer"):
            with time_limit(0.3, "inner"):
                _spin(0.2)
            _spin(5)       # the outer budget is what is left: 0.3 s, not 0.5 s again
    start = time.process_time()
    with pytest.raises(SymbolicTimeout):
        with time_limit(0.3, "outer"):
            try:
                with time_limit(5, "inner"):   # cannot outlive the outer limit
                    _spin(5)
            except SymbolicTimeout:
                pass
            _spin(5)
    assert time.process_time() - start < 1.0
