"""C source → loaded shared library, compiled once and cached on disk.

The cache key is a hash of the source and the compiler command, so a second
run (or another process) with the same model and inputs loads the library
without compiling.  Location: $SETPOINT_CACHE, else $XDG_CACHE_HOME/setpoint,
else ~/.cache/setpoint.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from ..errors import SolverError

# -O1, not -O2: measured on the ROV closed loop and the cart-pole, -O2 doubles the
# compile time (0.17 / 0.19 s against 0.11 / 0.10 s) for no faster runs (within 5 %),
# and a first run pays the compile.
CFLAGS = ["-O1", "-fno-math-errno", "-shared", "-fPIC", "-std=c99"]
_loaded: dict[str, ctypes.CDLL] = {}          # by library path
_by_key: dict[str, tuple[ctypes.CDLL, str]] = {}   # by source hash


def cache_dir() -> Path:
    env = os.environ.get("SETPOINT_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "setpoint"


def compiler() -> str | None:
    """The C compiler to use ($CC, else gcc or cc on the PATH), or None."""
    for cand in (os.environ.get("CC"), "gcc", "cc"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


def backend_is_compiled() -> bool:
    """Whether simulations run on compiled C (not SETPOINT_SIM_BACKEND=scipy, and a
    compiler exists)."""
    return os.environ.get("SETPOINT_SIM_BACKEND", "c") != "scipy" and compiler() is not None


def _signature(lib: ctypes.CDLL) -> ctypes.CDLL:
    d, i = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
    lib.sp_batch.argtypes = [ctypes.c_int, d, ctypes.c_int, d, ctypes.c_int, d, ctypes.c_int,
                             ctypes.c_int, d, d, ctypes.c_int, d, d, d, i, d, i, i, i]
    lib.sp_batch.restype = ctypes.c_int
    lib.sp_nstates.restype = ctypes.c_int
    lib.sp_nrecord.restype = ctypes.c_int
    lib.sp_nslots.restype = ctypes.c_int
    lib.sp_ncontroller.restype = ctypes.c_int
    return lib


def load_library(path: str) -> ctypes.CDLL:
    """A library compiled earlier (a stored BatchPlan names it)."""
    lib = _loaded.get(path)
    if lib is None:
        lib = _signature(ctypes.CDLL(path))
        _loaded[path] = lib
    return lib


def load(source: str) -> tuple[ctypes.CDLL, bool, str]:
    """The library for ``source``, whether this call compiled it, and its path."""
    cc = compiler()
    if cc is None:
        raise SolverError("no C compiler found", hint="install gcc (or set CC)")
    key = hashlib.sha256(("\0".join([source, os.path.basename(cc)] + CFLAGS)).encode()).hexdigest()[:24]
    if key in _by_key:
        lib, path = _by_key[key]
        return lib, False, path
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder
    except OSError:
        probe = Path(tempfile.gettempdir()) / f"setpoint-{os.getuid()}"
        probe.mkdir(exist_ok=True)
    lib_path = probe / f"sim-{key}.so"
    compiled = False
    if not lib_path.exists():
        src_path = probe / f"sim-{key}.c"
        fd, tmp = tempfile.mkstemp(prefix=f".sim-{key}.", suffix=".so", dir=probe)
        os.close(fd)
        try:
            src_path.write_text(source, encoding="utf-8")
            res = subprocess.run([cc, *CFLAGS, "-o", tmp, str(src_path), "-lm"],
                                 capture_output=True, text=True)
            if res.returncode != 0:
                raise SolverError("compiling the generated simulation code failed:\n"
                                  + res.stderr[-2000:], values={"source": str(src_path)},
                                  hint="report this with the model file")
            os.replace(tmp, lib_path)       # atomic: concurrent runs never load half a file
            compiled = True
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    lib = load_library(str(lib_path))
    _by_key[key] = (lib, str(lib_path))
    return lib, compiled, str(lib_path)
