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

Location: ``plans/`` under the simulation cache ($SETPOINT_CACHE, else
$XDG_CACHE_HOME/setpoint, else ~/.cache/setpoint).  SETPOINT_NO_CACHE=1
turns the lookup off.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import tempfile
from pathlib import Path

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


def _folder() -> Path:
    from ..sim.build import cache_dir
    return cache_dir() / "plans"


def load(name: str | None) -> dict | None:
    if name is None:
        return None
    try:
        doc = json.loads((_folder() / f"{name}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        return None
    from ..sim.build import touch
    touch(_folder() / f"{name}.json")
    return doc


def save(name: str | None, doc: dict) -> None:
    """Best effort: a cache that cannot be written costs the next run time, nothing else."""
    if name is None:
        return
    folder = _folder()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=folder)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump({**doc, "format": FORMAT}, fh, allow_nan=False)
        os.replace(tmp, folder / f"{name}.json")    # atomic: readers never see half
        from ..sim.build import prune
        prune(folder, "*.json")
    except (OSError, ValueError):
        try:
            os.unlink(tmp)
        except (OSError, UnboundLocalError):
            pass
