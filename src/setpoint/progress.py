"""A progress bar on stderr, shown only on a terminal and only after a second.

tqdm is used when it is installed; otherwise a one-line bar of our own.  Call
the object with (done, total); close() ends the line.
"""

from __future__ import annotations

import sys
import time


def _own(stream):
    """The stream for setpoint's own progress line, whose \\r the CLI's filter of
    model text (cli._TerminalText) would remove."""
    stream = stream or sys.stderr
    return getattr(stream, "unfiltered", stream)


def _clock(seconds: float) -> str:
    """12.3 → "0:12", 3725 → "1:02:05"."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


class Progress:
    def __init__(self, label: str, *, delay: float = 1.0, stream=None, force: bool = False):
        self.label = label
        self.stream = _own(stream)
        self.enabled = force or bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.monotonic()
        self.delay = delay
        self.last = 0.0
        self.shown = False
        self._tqdm = None
        self.width = 0            # of the last line written, to blank its tail

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.start < self.delay or (now - self.last < 0.1 and done < total):
            return
        self.last = now
        if self._tqdm is None and not self.shown:
            try:
                from tqdm import tqdm
                self._tqdm = tqdm(total=total, desc=self.label, file=self.stream, unit="run")
            except ImportError:
                self._tqdm = False
        self.shown = True
        if self._tqdm:
            self._tqdm.update(done - self._tqdm.n)
            return
        width = 30
        frac = done / total if total else 1.0
        bar = "#" * int(width * frac) + "-" * (width - int(width * frac))
        elapsed = max(now - self.start, 1e-9)
        rate = done / elapsed
        # the time left at the rate so far (runs cost about the same each), or the
        # time it took once done
        when = (f"ETA {_clock((total - done) / rate)}" if 0 < done < total else
                f"{_clock(elapsed)} elapsed" if done >= total else "ETA --:--")
        line = f"{self.label} [{bar}] {done}/{total} ({rate:.3g}/s, {when})"
        self.stream.write("\r" + line + " " * max(0, self.width - len(line)))
        self.width = len(line)
        self.stream.flush()

    def close(self) -> None:
        if self._tqdm:
            self._tqdm.close()
        elif self.shown:
            self.stream.write("\n")
            self.stream.flush()


class Stages:
    """Which stage of a long command is running, on one terminal line of stderr
    (shown once the command has run for ``delay`` seconds): ``label: design (3/6)``."""

    def __init__(self, label: str, total: int, *, delay: float = 1.0, stream=None,
                 force: bool = False):
        self.label, self.total = label, total
        self.stream = _own(stream)
        self.enabled = force or bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.monotonic()
        self.delay = delay
        self.done = 0
        self.width = 0            # of the last line written, to blank its tail

    def __call__(self, name: str) -> None:
        """Stage ``name`` begins."""
        self.done += 1
        if self.enabled and time.monotonic() - self.start >= self.delay:
            self._show(f"{self.label}: {name} ({self.done}/{self.total})")

    def _show(self, line: str) -> None:
        self.stream.write("\r" + line + " " * max(0, self.width - len(line)))
        self.stream.flush()
        self.width = len(line)

    def close(self) -> None:
        if self.width:
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()
            self.width = 0
