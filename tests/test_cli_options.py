"""Every command-line option outside its valid range: one `error:` line with a hint and
exit 2, never a traceback; and the library function behind it refuses the same value."""

import math
import time

import pytest

from setpoint import ranges
from setpoint.errors import ModelError

from .conftest import ROOT, run_cli

TANK = ROOT / "tests" / "plants" / "tank.toml"         # one state, q solved at h = 1

SPRING = ROOT / "tests" / "plants" / "spring.toml"     # two states, no requirements

# (command, options, what the message must say); the three first
CASES = [
    ("sweep", ["--samples", "3", "--perturb", "A=0.1", "--seed", "-1"], "from 0 to 2**64 - 1"),
    ("sweep", ["--vary", "A=1", "--points", "2000000000"], "at most 10,000,000"),
    ("sweep", ["--vary", "A=1", "--dask", "not-an-address"], "needs a host and a port"),
    ("sweep", ["--vary", "A=1", "--dask", ""], "not a Dask scheduler address"),
    ("sweep", ["--vary", "A=1", "--dask", "foo://h:1"], "unknown scheme 'foo'"),
    ("sweep", ["--vary", "A=1", "--dask-timeout", "0"], "above 0"),
    ("sweep", ["--vary", "A=1", "--dask-timeout", "nan"], "above 0"),
    ("sweep", ["--samples", "2000000000", "--perturb", "A=0.1"], "at most 100,000,000"),
    ("sweep", ["--samples", "3", "--perturb", "A=0.1", "--seed", str(2 ** 64)], "2**64 - 1"),
    ("sweep", ["--vary", "A=1", "--threads", "100000"], "at most 1024"),
    ("sweep", ["--samples", "3", "--perturb", "A=inf"], "finite"),
    ("sweep", ["--vary", "A=1e999"], "not a finite number"),
    ("sweep", ["--vary", "A=1,2", "--plot", ""], "an empty name"),
    # a grid past a million runs, and one that fits the count but not the memory
    ("sweep", ["--mode", "grid"] + [a for n in ("A", "a", "g", "q") for a in
                                    ("--vary", f"{n}=" + ",".join(map(str, range(1, 33))))],
     "more than the 1,000,000"),
    ("simulate", ["--t-final", "inf"], "a finite time after 0"),
    ("simulate", ["--rtol", "1"], "between 0 and 1"),
    ("simulate", ["--atol=-1e-9"], "above 0"),
    ("simulate", ["--points"], "expected one argument"),          # argparse's own, with a hint
    ("simulate", ["--csv", ""], "an empty name"),
    ("simulate", ["--parameter", "A"], "not NAME=VALUE"),
    ("simulate", ["--input", "q=1/0"], "division by zero"),
    ("simulate", ["--initial", "h=1e400"], "too large for a double"),
    ("phase", ["--start", ""], "gives no initial state"),
    ("phase", ["--plot", ""], "an empty name"),
    ("design", ["--max-bandwidth", "inf"], "finite and above 0"),
    ("design", ["--disturbance-step", "0"], "other than 0"),
    ("design", ["--latex", ""], "an empty name"),
    ("analyze", ["--fix", "h=nan"], "not a finite number"),
    ("analyze", ["--fix", "h=inf"], "not a finite number"),
    ("analyze", ["--fix", "=1"], "no name before '='"),
    ("report", ["-o", ""], "an empty name"),
]


@pytest.mark.parametrize("command,options,needle", CASES,
                         ids=[f"{c}{'_'.join(o)[:40]}" for c, o, _ in CASES])
def test_option_out_of_range_is_one_error_line_and_exit_2(command, options, needle,
                                                            tmp_path):
    model = SPRING if command == "phase" else TANK
    res = run_cli(command, model, *options, cwd=tmp_path, timeout=120)
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode == 2, (res.returncode, res.stderr)
    errors = [line for line in res.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and errors[0].startswith(f"setpoint {command}: error:"), res.stderr
    assert needle in res.stderr
    assert "hint:" in res.stderr, res.stderr


def test_unreachable_dask_scheduler_is_an_error_within_seconds(tmp_path):
    t0 = time.monotonic()
    # port 1 on the loopback: nothing listens there, the connection is refused until
    # the connect timeout
    res = run_cli("sweep", TANK, "--vary", "A=1,2", "--dask", "127.0.0.1:1",
                  cwd=tmp_path, timeout=60)
    assert time.monotonic() - t0 < 30
    assert "Traceback" not in res.stderr
    assert res.returncode == 1 and "cannot reach the Dask scheduler at 127.0.0.1:1" in res.stderr


# ---- the library refuses what the CLI refuses (one definition: setpoint.ranges)

def test_monte_carlo_refuses_a_negative_seed_and_too_many_samples():
    from setpoint.sim import study
    with pytest.raises(ModelError, match="seed must be a whole number from 0"):
        study.monte_carlo({"A": 1.0}, {"A": 0.1}, 3, -1)
    with pytest.raises(ModelError, match="samples must be at least 1 and at most"):
        study.monte_carlo({"A": 1.0}, {"A": 0.1}, ranges.MAX_RUNS + 1, 0)
    with pytest.raises(ModelError, match="perturbation of A must be finite"):
        study.monte_carlo({"A": 1.0}, {"A": math.inf}, 3, 0)
    assert len(study.monte_carlo({"A": 1.0}, {"A": 0.1}, 3, 2 ** 64 - 1)) == 3


def test_grid_and_one_at_a_time_refuse_non_finite_values_and_huge_grids():
    from setpoint.sim import study
    with pytest.raises(ModelError, match="a value of A must be a finite number"):
        study.one_at_a_time({"A": [1.0, math.nan]})
    huge = {n: list(range(40)) for n in "abcd"}            # 40**4 = 2.56 million runs
    with pytest.raises(ModelError, match="more than the 1,000,000"):
        study.grid(huge)


def test_a_batch_that_does_not_fit_in_memory_is_refused_before_allocating():
    with pytest.raises(ModelError, match="GiB of memory"):
        ranges.check_batch_memory(1_000_000, 10_000_000, 7)
    ranges.check_batch_memory(1000, 1001, 7)                 # 112 MB: fine


def test_a_local_stream_refuses_the_thread_counts_the_cli_refuses():
    from setpoint.sim.pipeline import LocalStream
    with pytest.raises(ModelError, match="threads must be at least 1 and at most 1024"):
        LocalStream(None, [], {}, None, None, None, threads=100_000)


def test_time_grid_and_options_refuse_what_the_cli_refuses():
    from setpoint.sim.core import Options
    from setpoint.sim.plan import grid
    with pytest.raises(ModelError, match="points must be at least 2"):
        grid(1.0, None, 2_000_000_000)
    with pytest.raises(ModelError, match="points must be a whole number"):
        grid(1.0, None, 10.5)
    with pytest.raises(ModelError, match="rtol must be between 0 and 1"):
        Options(rtol=0.0)
    with pytest.raises(ModelError, match="atol must be finite and above 0"):
        Options(atol=math.nan)
    assert len(grid(1.0, None, 11)) == 11


def test_design_limits_and_fixed_values_are_checked_by_the_library():
    import setpoint
    from setpoint.design.specs import Limits
    from setpoint.equilibrium import find_operating_point
    with pytest.raises(ModelError, match="max_bandwidth must be finite and above 0"):
        Limits(max_bandwidth=-1.0)
    with pytest.raises(ModelError, match="max_step must be finite and above 0"):
        Limits(max_step=math.inf)
    model = setpoint.load_model(TANK)
    with pytest.raises(ModelError, match="the fixed value of h must be a finite number"):
        find_operating_point(model, fixed={"h": math.inf})


def test_dask_address_and_timeout_are_checked_before_connecting():
    from setpoint.sim.distributed import DaskStream, check_address
    for bad in ("not-an-address", "", "tcp://:8786", "host:0", "host:99999", "foo://h:1"):
        with pytest.raises(ModelError, match="not a Dask scheduler address"):
            check_address(bad)
    for good in ("tcp://127.0.0.1:8786", "10.0.0.1:8786", "tls://[::1]:8786", "inproc://x/1"):
        assert check_address(good) == good
    t0 = time.monotonic()
    with pytest.raises(ModelError, match="dask_timeout must be"):
        DaskStream("127.0.0.1:8786", None, [], {}, None, None, None, timeout=-1)
    assert time.monotonic() - t0 < 1            # refused before any connection attempt
