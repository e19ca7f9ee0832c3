"""Derived results kept on disk between runs of a command, keyed by everything
they are derived from.

A sweep's plan (the compiled library, the operating point, the controller and
the parameter program, see setpoint.sim.plan) depends only on the model
file's bytes, the controller document's, a few options, and setpoint's own
code; a second ``setpoint sweep`` of the same model finds it here and skips
SymPy altogether (~0.5 s of a 1 s command).  The key covers setpoint's
source files (path, size, modification time) and SymPy's release, so an
upgrade or an edit is a miss, never a stale hit.  A damaged or unreadable
entry is a miss too: the command rebuilds it.

Location: ``plans/`` in the simulation cache's folder, checked as it is
(setpoint.sim.cache): an entry is read only if it belongs to the user and
nobody else can write it, and every field is checked before use (the plan's
library is named by its cache entry, never by a path).  SETPOINT_NO_CACHE=1
turns the lookup off.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
from pathlib import Path

from ..errors import CacheError

FORMAT = 1
_PACKAGE = Path(__file__).resolve().parents[1]


def _code_fingerprint() -> list:
    files = []
    for root, dirs, names in os.walk(_PACKAGE):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for n in sorted(names):
            if n.endswith((".py", ".c")):
                st = os.stat(os.path.join(root, n))
                files.append([os.path.relpath(os.path.join(root, n), _PACKAGE), st.st_size,
                              st.st_mtime_ns])
    spec = importlib.util.find_spec("sympy")
    if spec is not None and spec.origin:
        release = Path(spec.origin).with_name("release.py")
        if release.exists():
            files.append(["sympy", release.read_text(encoding="utf-8", errors="replace")])
    return files


def key(kind: str, files: list[str | None], options: dict) -> str | None:
    """The entry's name for these inputs, or None when it must not be cached (the
    cache turned off, or an input file that cannot be read: the full path then
    reports the error)."""
    if os.environ.get("SETPOINT_NO_CACHE"):
        return None
    h = hashlib.sha256()
    try:
        for f in files:
            h.update(b"\0file\0")
            if f is not None:
                h.update(Path(f).read_bytes())
    except OSError:
        return None
    h.update(json.dumps([FORMAT, kind, options, _code_fingerprint(),
                         {k: os.environ.get(k) for k in ("CC", "SETPOINT_SIM_BACKEND")}],
                        sort_keys=True, default=str).encode())
    return f"{kind}-{h.hexdigest()[:32]}"


def _folder(create: bool) -> Path:
    """plans/ in the cache folder (setpoint.sim.cache), checked; made 0700 if
    ``create``."""
    from ..sim import cache
    folder = cache.folder() / "plans"
    if create:
        cache.make(folder)
    why = cache.problem(folder)
    if why is not None:
        raise CacheError(why)
    return folder


def load(name: str | None) -> dict | None:
    """The stored document, or None: a miss, or an entry that is unreadable, not the
    user's, damaged or nested too deep to read (it is rebuilt)."""
    if name is None:
        return None
    from ..sim import cache
    try:
        path = _folder(False) / f"{name}.json"
        doc = json.loads(cache.read(path).decode("utf-8"))
    except (OSError, ValueError, RecursionError):   # CacheError is an OSError
        return None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        return None
    from ..sim.build import touch
    touch(path)
    return doc


def save(name: str | None, doc: dict) -> None:
    """Best effort: a cache that cannot be written costs the next run time, nothing
    else (the write leaves no temporary file behind)."""
    if name is None:
        return
    from ..sim import cache
    from ..sim.build import prune
    try:
        folder = _folder(True)
        cache.write(folder / f"{name}.json",
                    json.dumps({**doc, "format": FORMAT}, allow_nan=False).encode("utf-8"))
        prune(folder, "*.json")
    except (OSError, ValueError):
        pass
