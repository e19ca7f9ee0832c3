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


def _key(source: str, cc: str) -> str:
    return hashlib.sha256(("\0".join([source, os.path.basename(cc)] + CFLAGS)).encode()
                          ).hexdigest()[:24]


def _folder() -> Path:
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        return folder
    except OSError:
        probe = Path(tempfile.gettempdir()) / f"setpoint-{os.getuid()}"
        probe.mkdir(exist_ok=True)
        return probe


def library_path(source: str) -> str:
    """Where the library for ``source`` is (or will be once compiled)."""
    cc = compiler()
    if cc is None:
        raise SolverError("no C compiler found", hint="install gcc (or set CC)")
    return str(_folder() / f"sim-{_key(source, cc)}.so")


class _Compile:
    """One compiler process writing a library to a temporary name."""

    def __init__(self, cc: str, source: str, key: str, folder: Path):
        self.lib_path = folder / f"sim-{key}.so"
        self.src_path = folder / f"sim-{key}.c"
        fd, self.tmp = tempfile.mkstemp(prefix=f".sim-{key}.", suffix=".so", dir=folder)
        os.close(fd)
        self.src_path.write_text(source, encoding="utf-8")
        self.proc = subprocess.Popen([cc, *CFLAGS, "-o", self.tmp, str(self.src_path), "-lm"],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def finish(self) -> None:
        try:
            _, err = self.proc.communicate()
            if self.proc.returncode != 0:
                raise SolverError("compiling the generated simulation code failed:\n"
                                  + err[-2000:], values={"source": str(self.src_path)},
                                  hint="report this with the model file")
            os.replace(self.tmp, self.lib_path)   # atomic: concurrent runs never load half a file
        finally:
            if os.path.exists(self.tmp):
                os.unlink(self.tmp)


_pending: dict[str, _Compile] = {}


def start(source: str) -> None:
    """Start compiling ``source`` in the background (if it is not cached yet), so the
    caller can go on with other work; ``load`` then waits for it."""
    cc = compiler()
    if cc is None:
        return
    key = _key(source, cc)
    if key in _by_key or key in _pending:
        return
    folder = _folder()
    if not (folder / f"sim-{key}.so").exists():
        _pending[key] = _Compile(cc, source, key, folder)


def load(source: str) -> tuple[ctypes.CDLL, bool, str]:
    """The library for ``source``, whether this call compiled it, and its path."""
    cc = compiler()
    if cc is None:
        raise SolverError("no C compiler found", hint="install gcc (or set CC)")
    key = _key(source, cc)
    if key in _by_key:
        lib, path = _by_key[key]
        return lib, False, path
    job = _pending.pop(key, None)
    folder = _folder()
    lib_path = folder / f"sim-{key}.so"
    compiled = False
    if job is None and not lib_path.exists():
        job = _Compile(cc, source, key, folder)
    if job is not None:
        job.finish()
        lib_path, compiled = job.lib_path, True
    lib = load_library(str(lib_path))
    _by_key[key] = (lib, str(lib_path))
    return lib, compiled, str(lib_path)
