"""C source → loaded shared library, compiled once and cached on disk.

Two libraries run a simulation: the integrator (dopri5.c, the same for every
model) and the model's own (codegen), which the integrator calls through
function pointers.  The cache key is a hash of the source and the compiler
command, so a second run (or another process) with the same model and inputs
loads the library without compiling.  Location: $SETPOINT_CACHE, else
$XDG_CACHE_HOME/setpoint, else ~/.cache/setpoint.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from importlib import resources
from pathlib import Path

from ..errors import SolverError

# -O1, not -O2: measured on the ROV closed loop and the cart-pole, -O2 doubles the
# compile time (0.17 / 0.19 s against 0.11 / 0.10 s) for no faster runs (within 5 %),
# and a first run pays the compile.
CFLAGS = ["-O1", "-fno-math-errno", "-shared", "-fPIC", "-std=c99"]
_loaded: dict[str, "Library"] = {}            # by library path
_by_key: dict[str, tuple["Library", str]] = {}   # by source hash
_runtime: list[ctypes.CDLL] = []              # the integrator, once loaded
# Model libraries kept on disk (and as many stored plans, commands/_plancache): the
# least recently used go first, so a cache serving years of models stays ~10 MB.
CACHE_ENTRIES = 400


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


class _Model(ctypes.Structure):
    """dopri5.c's sp_model: a model library's sizes and functions."""
    _fields_ = [("n", ctypes.c_int), ("ny", ctypes.c_int), ("np", ctypes.c_int),
                ("nq", ctypes.c_int), ("setup", ctypes.c_void_p), ("rhs", ctypes.c_void_p),
                ("record", ctypes.c_void_p)]


RUNTIME_ABI = 2                                   # dopri5.c's sp_abi()


class Library:
    """A model's compiled library, bound to the integrator's."""

    def __init__(self, lib: ctypes.CDLL, runtime: ctypes.CDLL, path: str):
        for name in ("sp_nstates", "sp_nrecord", "sp_nslots", "sp_nconstants",
                     "sp_ncontroller"):
            getattr(lib, name).restype = ctypes.c_int
        self.path, self._lib = path, lib          # _lib keeps the functions mapped
        self.n, self.ny = lib.sp_nstates(), lib.sp_nrecord()
        self.n_slots, self.n_controller = lib.sp_nslots(), lib.sp_ncontroller()

        def address(name):
            return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
        self._model = _Model(self.n, self.ny, self.n_slots, lib.sp_nconstants(),
                             address("sp_setup"), address("sp_rhs"), address("sp_record"))
        self._batch = runtime.sp_batch

    @property
    def sizes(self) -> tuple[int, int, int, int]:
        """States, recorded values, runtime slots, controller entries."""
        return self.n, self.ny, self.n_slots, self.n_controller

    def batch(self, *args) -> int:
        """dopri5.c's sp_batch for this model (its arguments after the model)."""
        return self._batch(ctypes.byref(self._model), *args)


def load_library(path: str) -> Library:
    """A model library compiled earlier (a stored BatchPlan names it)."""
    lib = _loaded.get(path)
    if lib is None:
        lib = Library(ctypes.CDLL(path), runtime(), path)
        _loaded[path] = lib
        touch(Path(path))
    return lib


def touch(path: Path) -> None:
    """Mark a cache entry used (prune removes the least recently used first)."""
    try:
        os.utime(path)
    except OSError:
        pass


def prune(folder: Path, pattern: str, keep: int | None = None) -> None:
    """Best effort: remove the least recently used entries matching ``pattern``
    (and their C sources) beyond ``keep`` (CACHE_ENTRIES)."""
    keep = CACHE_ENTRIES if keep is None else keep
    try:
        entries = sorted(((p.stat().st_mtime_ns, p) for p in folder.glob(pattern)),
                         key=lambda e: e[0])
    except OSError:                     # an entry removed meanwhile: prune next time
        return
    for _, p in entries[:max(0, len(entries) - keep)]:
        for q in (p, p.with_suffix(".c")):
            try:
                q.unlink()
            except OSError:
                pass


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

    def __init__(self, cc: str, source: str, name: str, folder: Path):
        self.lib_path = folder / f"{name}.so"
        self.src_path = folder / f"{name}.c"
        fd, self.tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".so", dir=folder)
        os.close(fd)
        _write(self.src_path, source)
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


def _write(path: Path, text: str) -> None:
    """Atomically, so a concurrent compiler never reads half a source."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


_pending: dict[str, _Compile] = {}


def _start(source: str, prefix: str) -> None:
    cc = compiler()
    if cc is None:
        return
    name = f"{prefix}-{_key(source, cc)}"
    if name in _pending:
        return
    folder = _folder()
    if not (folder / f"{name}.so").exists():
        _pending[name] = _Compile(cc, source, name, folder)


def _finish_pending() -> None:
    """At exit (a command that failed before it needed the library, say), let the
    compilers started ahead finish into the cache instead of leaving temporary
    files behind."""
    while _pending:
        try:
            _pending.popitem()[1].finish()
        except (SolverError, OSError):
            pass


atexit.register(_finish_pending)


def _library(source: str, prefix: str) -> tuple[Path, bool]:
    """The compiled library of ``source`` (waiting for or running the compiler), and
    whether this call compiled it."""
    cc = compiler()
    if cc is None:
        raise SolverError("no C compiler found", hint="install gcc (or set CC)")
    name = f"{prefix}-{_key(source, cc)}"
    job = _pending.pop(name, None)
    folder = _folder()
    if job is None and not (folder / f"{name}.so").exists():
        job = _Compile(cc, source, name, folder)
    if job is None:
        return folder / f"{name}.so", False
    job.finish()
    if prefix == "sim":
        prune(folder, "sim-*.so")
    return job.lib_path, True


def _runtime_source() -> str:
    return resources.files("setpoint.sim").joinpath("dopri5.c").read_text(encoding="utf-8")


def start_runtime() -> None:
    """Start compiling the integrator in the background if it is not cached: it is
    the same for every model, so a first run can compile it while Python starts
    and SymPy derives the model."""
    if not _runtime and backend_is_compiled():
        _start(_runtime_source(), "dopri5")


def runtime() -> ctypes.CDLL:
    """The integrator's library (compiled once per setpoint release and compiler)."""
    if not _runtime:
        path, _ = _library(_runtime_source(), "dopri5")
        lib = ctypes.CDLL(str(path))
        lib.sp_abi.restype = ctypes.c_int
        if lib.sp_abi() != RUNTIME_ABI:
            raise SolverError(f"{path} is not the integrator this setpoint expects",
                              hint="delete it; it is rebuilt on the next run")
        d, i = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        lib.sp_batch.argtypes = [ctypes.POINTER(_Model), ctypes.c_int, d, ctypes.c_int, d,
                                 ctypes.c_int, d, ctypes.c_int, ctypes.c_int, d, d,
                                 ctypes.c_int, ctypes.c_int, d, d, d, i, d, i, i, i]
        lib.sp_batch.restype = ctypes.c_int
        _runtime.append(lib)
    return _runtime[0]


def start(source: str) -> None:
    """Start compiling a model's ``source`` (and the integrator) in the background,
    if not cached yet, so the caller can go on with other work; ``load`` then waits
    for it."""
    start_runtime()
    cc = compiler()
    if cc is not None and _key(source, cc) not in _by_key:
        _start(source, "sim")


def load(source: str) -> tuple[Library, bool, str]:
    """The library for a model's ``source``, whether this call compiled it, and its
    path."""
    cc = compiler()
    if cc is None:
        raise SolverError("no C compiler found", hint="install gcc (or set CC)")
    key = _key(source, cc)
    if key in _by_key:
        lib, path = _by_key[key]
        return lib, False, path
    start_runtime()                     # both compilers at once on a first run
    path, compiled = _library(source, "sim")
    lib = load_library(str(path))
    _by_key[key] = (lib, str(path))
    return lib, compiled, str(path)
