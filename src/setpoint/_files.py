"""Atomic file writes that never overwrite a user's file without ``force``."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from .errors import OutputExistsError


def check_writable(path: str | Path, force: bool) -> Path:
    p = Path(path)
    if p.exists() and not force:
        raise OutputExistsError("already exists", file=str(p),
                                hint="pass --force to overwrite it, or choose another name")
    return p


def write_atomic(path: str | Path, data: str | bytes, *, force: bool = False) -> Path:
    """Write to a temporary file beside ``path``, then rename over it."""
    with open_atomic(path, "wb" if isinstance(data, bytes) else "w", force=force) as fh:
        fh.write(data)
    return Path(path)


@contextlib.contextmanager
def open_atomic(path: str | Path, mode: str = "w", *, force: bool = False):
    """A file to write bit by bit (a sweep's 10⁶ runs as they finish): a temporary
    file beside ``path``, renamed over it when the block ends, removed if it raises
    (Ctrl-C included), so ``path`` is never half written."""
    p = check_writable(path, force)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8",
                                                             "newline": ""})) as fh:
            yield fh
        # mkstemp makes the file 0600; a report is an ordinary file (umask applies).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
