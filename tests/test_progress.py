"""The progress line of long commands: nothing on a pipe or before the delay, one
terminal line rewritten in place, blanked at the end so the summary stands alone."""

import io

from setpoint.progress import Progress, Stages


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_stages_show_only_after_the_delay_and_on_a_terminal():
    pipe = io.StringIO()
    s = Stages("job", 2, delay=0.0, stream=pipe)
    s("one"), s("two"), s.close()
    assert pipe.getvalue() == ""                       # not a terminal

    tty = Tty()
    s = Stages("job", 2, delay=3600.0, stream=tty)
    s("one"), s.close()
    assert tty.getvalue() == ""                        # finished before the delay

    tty = Tty()
    s = Stages("job", 2, delay=0.0, stream=tty)
    s("a longer stage")
    s("two")
    s.close()
    first, second, blank = tty.getvalue().split("\r")[1:4]
    assert first == "job: a longer stage (1/2)"
    assert second.rstrip() == "job: two (2/2)" and len(second) == len(first)   # tail blanked
    assert blank.strip() == "" and tty.getvalue().endswith("\r")


def test_progress_bar_counts_runs():
    tty = Tty()
    p = Progress("runs", delay=0.0, stream=tty)
    p._tqdm = False                                    # our own bar, tqdm or not
    p.shown = True
    p(5, 10)
    p.last = 0.0
    p(10, 10)
    p.close()
    out = tty.getvalue()
    assert "[###############---------------] 5/10" in out and "10/10" in out
    assert out.endswith("\n")


def test_progress_bar_shows_the_time_left_then_the_time_taken(monkeypatch):
    """ETA = runs left / rate so far: 10 of 40 runs in 5 s → 30 runs at 2/s → 0:15."""
    from setpoint import progress
    now = [100.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    tty = Tty()
    p = Progress("runs", delay=0.0, stream=tty)
    p._tqdm = False
    now[0] = 105.0
    p(10, 40)
    now[0] = 180.0                  # a slower stretch: the ETA follows the mean rate
    p(20, 40)
    now[0] = 200.0
    p(40, 40)
    p.close()
    first, second, last = tty.getvalue().split("\r")[1:4]
    assert first == "runs [#######-----------------------] 10/40 (2/s, ETA 0:15)"
    assert second.startswith("runs [###############---------------] 20/40 (0.25/s, ETA 1:20)")
    assert last.rstrip() == "runs [##############################] 40/40 (0.4/s, 1:40 elapsed)"


def test_clock_formats_hours():
    from setpoint.progress import _clock
    assert (_clock(0.4), _clock(59.6), _clock(3725)) == ("0:00", "1:00", "1:02:05")
