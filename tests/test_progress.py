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
