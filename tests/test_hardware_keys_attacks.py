"""Absurd values of the model file's hardware keys ([controller] sample_time, [model]
delay, [actuator.NAME], [sensor.NAME]): each is refused with the file, the key and a
fix, never a hang, a raw allocation error or a run that reports "ok" for a loop it
never ran."""

import json

import pytest

from setpoint.errors import ModelError
from setpoint.ranges import MAX_SAMPLES
from setpoint.sim.sampled import sample_count

from .conftest import run_cli

TANK = """name = "Draining tank"
[parameters]
A = 1
a = 0.1
g = 9.81
[model]
inputs = ["q"]
equations = ["A*h' = q - a*sqrt(2*g*h)"]
outputs = ["y = h"]
[operating_point]
fixed = { h = 1 }
solve = ["q"]
[controller]
transfer_function = "0.8*(1 + 1/(1.5*s))"
sample_time = SAMPLE_TIME
[simulation]
t_final = 30
"""


def tank(tmp_path, sample_time: str):
    p = tmp_path / "tank.toml"
    p.write_text(TANK.replace("SAMPLE_TIME", sample_time))
    return p


def test_a_sample_time_past_the_run_is_not_an_ok_run_that_never_moved(tmp_path):
    # Ts = 1e16 made the C loop's time tolerance (64 eps * Ts = 142 s) cover the whole
    # 30 s run: it reported "ok" with h = 1 throughout under a command of 3.2e15.  The
    # one sample's command drives h past any bound at once, as open loop does.
    p = tank(tmp_path, "1e16")
    r = run_cli("simulate", p, "--closed-loop", "--reference", "1.2", "--json", timeout=120)
    doc = json.loads(r.stdout)
    assert r.returncode == 1 and doc["ok"] is False, r.stderr
    assert doc["inputs"]["q"][0] > 1e15 and doc["failed_at"] is not None


def test_a_sample_time_far_below_the_run_is_refused_before_it_allocates(tmp_path):
    # Ts = 1e-7 over 30 s: 3e8 samples ran past 120 s and 5 GB; 1e-300 was NumPy's
    # "Maximum allowed dimension exceeded" as an internal error.
    p = tank(tmp_path, "1e-300")
    r = run_cli("simulate", p, "--closed-loop", "--reference", "1.2", timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "3e+301 samples" in r.stderr and f"at most {MAX_SAMPLES:,}" in r.stderr
    assert "ValueError" not in r.stderr and "report this" not in r.stderr


@pytest.mark.parametrize("dt, span, samples", [(0.1, 30.0, 301), (30.0, 30.0, 2),
                                               (1e-3, 1.0, 1001), (1e300, 30.0, 1)])
def test_sample_count_counts_the_first_and_the_last_sample(dt, span, samples):
    assert sample_count(dt, span) == samples


@pytest.mark.parametrize("dt", [5e-324, 1e-300, 30 / MAX_SAMPLES / 2])
def test_sample_count_refuses_a_sample_time_far_below_the_run(dt):
    with pytest.raises(ModelError) as e:
        sample_count(dt, 30.0, "tank.toml")
    assert e.value.file == "tank.toml" and e.value.symbol == "sample_time" and e.value.hint


def test_the_smallest_sample_time_the_hint_gives_is_accepted():
    with pytest.raises(ModelError) as e:
        sample_count(1e-7, 30.0)
    hinted = float(e.value.hint.split("at least ")[1].split(",")[0])
    assert sample_count(hinted, 30.0) <= MAX_SAMPLES


def test_a_rate_limit_too_small_to_move_holds_the_command_through_the_run(tmp_path):
    # the step figures' evaluator runs pieces shorter than Ts: they are runs too
    p = tmp_path / "tank.toml"
    p.write_text(TANK.replace("SAMPLE_TIME", "0.1") + "[actuator.q]\nrate = 1e-300\n")
    r = run_cli("simulate", p, "--closed-loop", "--reference", "1.2", "--json", timeout=120)
    assert r.returncode == 0, r.stderr
    q = json.loads(r.stdout)["inputs"]["q"]
    assert max(q) - min(q) < 1e-12


def test_an_absurd_dead_time_is_an_error_not_an_overflow_traceback(tmp_path):
    # delay = { y = 1e308 }: the Padé approximant's T**k was Python's OverflowError
    p = tmp_path / "tank.toml"
    p.write_text(TANK.replace("SAMPLE_TIME", "0.1")
                 .replace('outputs = ["y = h"]\n', 'outputs = ["y = h"]\ndelay = { y = 1e308 }\n'))
    r = run_cli("simulate", p, "--closed-loop", "--reference", "1.2", timeout=120)
    assert r.returncode != 0 and "Traceback" not in r.stderr and "OverflowError" not in r.stderr
    assert "dead time of 1e+308 is too long" in r.stderr and "hint:" in r.stderr


@pytest.mark.parametrize("T", [1e80, 1e100, 1e308])
def test_pade_refuses_a_delay_whose_coefficients_leave_the_doubles(T):
    from setpoint.errors import LinearSystemError
    from setpoint.lti.discrete import pade
    with pytest.raises(LinearSystemError):
        pade(T, 4)


@pytest.mark.parametrize("T", [0.2, 1e9, 1e60])
def test_pade_of_a_long_but_representable_delay_has_every_coefficient(T):
    from setpoint.lti.discrete import pade
    num, den = pade(T, 4)
    assert len(den) == 5 and all(den) and num[-1] / den[-1] == 1.0     # e^0 = 1


def test_a_continuous_loop_that_fails_only_saturated_says_so(tmp_path):
    # [actuator.q] min = 0.44, max = 0.45 around q̄ = 0.443: the report's "fails once
    # sampled every {Ts}" was formatted for a continuous loop (Ts None): a TypeError
    # as "the design failed ... please report this"
    p = tmp_path / "tank.toml"
    p.write_text(TANK.replace("sample_time = SAMPLE_TIME\n", "")
                 + "[actuator.q]\nmin = 0.44\nmax = 0.45\n"
                 + "[requirements]\nsettling_time = 20\novershoot = 0.2\n")
    r = run_cli("design", p, timeout=180)
    assert r.returncode == 1 and "TypeError" not in r.stderr, r.stderr
    assert "meets in continuous time" in r.stdout and "fails once saturated" in r.stdout
