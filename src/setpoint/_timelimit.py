"""Time limits for symbolic steps that can blow up (solve, simplify, factor)."""

from __future__ import annotations

import contextlib
import signal
import threading
import time

from .errors import SymbolicTimeout


@contextlib.contextmanager
def time_limit(seconds: float, what: str):
    """Raise SymbolicTimeout if the block uses more than ``seconds`` of CPU time.

    CPU time, not wall-clock time: on a loaded machine a wall-clock limit cut
    SymPy's closed-form equilibrium of the PVTOL short (it needs ~3.5 s of its 4),
    so the same model gave two equilibria on an idle machine and one on a busy
    one.  Uses ITIMER_VIRTUAL/SIGVTALRM, so it only limits code on the main
    thread of a POSIX process; elsewhere the block runs unlimited (SymPy cannot
    be interrupted from another thread).  Nested limits keep the outer one's
    remaining budget.
    """
    usable = (hasattr(signal, "setitimer") and hasattr(signal, "SIGVTALRM")
              and threading.current_thread() is threading.main_thread())
    if not usable or seconds <= 0:
        yield
        return

    def _expired(signum, frame):
        raise SymbolicTimeout(
            f"{what} took longer than {seconds:g} s",
            hint="the symbolic form is too large; numeric results are still given")

    previous = signal.signal(signal.SIGVTALRM, _expired)
    outer, _ = signal.getitimer(signal.ITIMER_VIRTUAL)
    start = time.process_time()
    # An inner limit never outlives the outer one.
    signal.setitimer(signal.ITIMER_VIRTUAL, min(seconds, outer) if outer else seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_VIRTUAL, 0)
        signal.signal(signal.SIGVTALRM, previous)
        if outer:
            left = outer - (time.process_time() - start)
            # Expired meanwhile: let the outer limit fire at once.
            signal.setitimer(signal.ITIMER_VIRTUAL, max(left, 1e-6))
