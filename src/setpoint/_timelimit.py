"""Time limits for symbolic steps that can blow up (solve, simplify, factor)."""

from __future__ import annotations

import contextlib
import signal
import threading

from .errors import SymbolicTimeout


@contextlib.contextmanager
def time_limit(seconds: float, what: str):
    """Raise SymbolicTimeout if the block runs longer than ``seconds``.

    Uses SIGALRM, so it only limits code on the main thread of a POSIX
    process; elsewhere the block runs unlimited (SymPy cannot be interrupted
    from another thread).
    """
    usable = (hasattr(signal, "setitimer")
              and threading.current_thread() is threading.main_thread())
    if not usable or seconds <= 0:
        yield
        return

    def _expired(signum, frame):
        raise SymbolicTimeout(
            f"{what} took longer than {seconds:g} s",
            hint="the symbolic form is too large; numeric results are still given")

    previous = signal.signal(signal.SIGALRM, _expired)
    old_delay, _ = signal.getitimer(signal.ITIMER_REAL)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if old_delay:
            signal.setitimer(signal.ITIMER_REAL, old_delay)
