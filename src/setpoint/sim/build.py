"""C source → loaded shared library, compiled once and cached on disk.

Two libraries run a simulation: the integrator (dopri5.c, the same for every
model) and the model's own (codegen), which the integrator calls through
function pointers.  An entry's name is a hash of the source and the compiler
command (``sim-<key>``, ``dopri5-<key>``), so a second run (or another process)
with the same model and inputs loads the library without compiling.  Where the
cache is, and when its folder is trusted: setpoint.sim.cache.

Loading a library runs its code, so nothing is loaded unchecked: beside each
library ``<name>.so`` the build records ``<name>.sha256`` (its SHA-256, size and
name, written after the compiler finished); before ``dlopen`` the file must
belong to the user, match that record, and start with the ELF header of a
shared object for this machine, and after it the library's own sizes must be
the ones the caller expects.  Any mismatch removes the entry and compiles it
again.  The bytes checked are the bytes loaded: a sealed in-memory copy.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
from importlib import resources
from pathlib import Path

from ..errors import CacheError, CompileError, SolverError
from . import cache

# -O1, not -O2: measured on the ROV closed loop and the cart-pole, -O2 doubles the
# compile time (0.17 / 0.19 s against 0.11 / 0.10 s) for no faster runs (within 5 %),
# and a first run pays the compile.
CFLAGS = ["-O1", "-fno-math-errno", "-shared", "-fPIC", "-std=c99"]
_loaded: dict[str, "Library"] = {}            # by entry name
_runtime: list[ctypes.CDLL] = []              # the integrator, once loaded
_kept: list[int] = []                         # in-memory files libraries run from
# Model libraries kept on disk (and as many stored plans, commands/_plancache): the
# least recently used go first, so a cache serving years of models stays ~10 MB.
CACHE_ENTRIES = 400
ENTRY = re.compile(r"sim-[0-9a-f]{24}")       # what a stored plan may name


def compiler() -> str | None:
    """The C compiler to use ($CC, else gcc or cc on the PATH), or None."""
    for cand in (os.environ.get("CC"), "gcc", "cc"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


def _need_compiler() -> str:
    cc = compiler()
    if cc is None:
        raise SolverError("no C compiler found", hint="install gcc (or set CC)")
    return cc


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
_SIZES = ("sp_nstates", "sp_nrecord", "sp_nslots", "sp_ncontroller")


def _sizes_of(lib: ctypes.CDLL) -> tuple[int, ...]:
    """A model library's states, recorded values, runtime slots, controller entries."""
    for name in (*_SIZES, "sp_nconstants"):
        getattr(lib, name).restype = ctypes.c_int
    return tuple(getattr(lib, name)() for name in _SIZES)


class Library:
    """A model's compiled library, bound to the integrator's."""

    def __init__(self, lib: ctypes.CDLL, runtime: ctypes.CDLL, path: str):
        self.path, self._lib = path, lib          # _lib keeps the functions mapped
        self.n, self.ny, self.n_slots, self.n_controller = _sizes_of(lib)

        def address(name):
            return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
        self._model = _Model(self.n, self.ny, self.n_slots, lib.sp_nconstants(),
                             address("sp_setup"), address("sp_rhs"), address("sp_record"))
        self._batch = runtime.sp_batch
        self._sampled = runtime.sp_sampled

    @property
    def sizes(self) -> tuple[int, int, int, int]:
        """States, recorded values, runtime slots, controller entries."""
        return self.n, self.ny, self.n_slots, self.n_controller

    def batch(self, *args) -> int:
        """dopri5.c's sp_batch for this model (its arguments after the model)."""
        return self._batch(ctypes.byref(self._model), *args)

    def sampled(self, *args) -> int:
        """sampled.c's sp_sampled for this model (its arguments after the model)."""
        return self._sampled(ctypes.byref(self._model), *args)


def _expecting(expect: tuple | None):
    """The check of a model library after dlopen: its sizes are ``expect`` (any
    sizes if None; the symbols must exist)."""
    def check(lib: ctypes.CDLL) -> str | None:
        got = _sizes_of(lib)
        if expect is not None and got != tuple(expect):
            return (f"its sizes (states, records, slots, controller) are {got}, "
                    f"not {tuple(expect)}")
        return None
    return check


def load_library(name: str) -> Library:
    """A model library compiled earlier, by its entry name (a stored BatchPlan names
    it); CacheError if the name is no entry's or the entry is missing or damaged."""
    if not ENTRY.fullmatch(name):
        raise CacheError(f"{name!r} does not name a library in the cache")
    lib = _loaded.get(name)
    if lib is None:
        folder = cache.folder()
        cdll = _dlopen(folder, name, _expecting(None))
        if cdll is None:
            raise CacheError(f"the library {name} is not in the cache")
        lib = _loaded[name] = Library(cdll, runtime(), str(folder / f"{name}.so"))
    return lib


def touch(path: Path) -> None:
    """Mark a cache entry used (prune removes the least recently used first)."""
    try:
        os.utime(path)
    except OSError:
        pass


def _remove(folder: Path, name: str) -> None:
    """Best effort: an entry's files (a damaged one is compiled again)."""
    for suffix in (".so", ".sha256", ".c"):
        try:
            (folder / f"{name}{suffix}").unlink()
        except OSError:
            pass


def prune(folder: Path, pattern: str, keep: int | None = None) -> None:
    """Best effort: remove the least recently used entries matching ``pattern``
    (and their C sources and records) beyond ``keep`` (CACHE_ENTRIES)."""
    keep = CACHE_ENTRIES if keep is None else keep
    try:
        entries = sorted(((p.stat().st_mtime_ns, p) for p in folder.glob(pattern)),
                         key=lambda e: e[0])
    except OSError:                     # an entry removed meanwhile: prune next time
        return
    for _, p in entries[:max(0, len(entries) - keep)]:
        for q in (p, p.with_suffix(".c"), p.with_suffix(".sha256")):
            try:
                q.unlink()
            except OSError:
                pass


# ------------------------------------------------------------ checked loading
_ELF_CLASS = b"\x02" if sys.maxsize > 2**32 else b"\x01"
_ELF_DATA = b"\x01" if sys.byteorder == "little" else b"\x02"
_ET_DYN = (3).to_bytes(2, sys.byteorder)


def _record(data: bytes, name: str) -> bytes:
    """What ``<name>.sha256`` holds for a library of these bytes."""
    return f"{hashlib.sha256(data).hexdigest()} {len(data)} {name}.so\n".encode()


def _intact(folder: Path, name: str) -> bytes | None:
    """Entry ``name``'s library bytes if it is intact; None if there is no entry;
    CacheError (the entry removed) if it is damaged or not the user's."""
    so, record = folder / f"{name}.so", folder / f"{name}.sha256"
    if not (so.exists() or record.exists()):
        return None
    try:
        want = cache.read(record, 256)
        fields = want.split()
        if len(fields) != 3 or not fields[1].isdigit():
            raise CacheError(f"{record} is not a record setpoint wrote")
        data = cache.read(so, int(fields[1]))
        why = _elf_problem(data)
        if why is None and _record(data, name) != want:
            why = "its size or SHA-256 is not the one recorded when it was built"
        if why is not None:
            raise CacheError(f"{so}: {why}")
        return data
    except OSError as exc:              # CacheError too: missing, damaged, not ours
        _remove(folder, name)
        raise CacheError(str(exc)) from None


def _elf_problem(data: bytes) -> str | None:
    if len(data) < 64 or data[:4] != b"\x7fELF":
        return "not an ELF file (empty, truncated or overwritten)"
    if data[4:5] != _ELF_CLASS or data[5:6] != _ELF_DATA or data[16:18] != _ET_DYN:
        return "not a shared library for this machine"
    return None


def _in_memory(data: bytes) -> str | None:
    """A sealed in-memory file holding ``data`` (its /proc/self/fd path), or None
    where there is none (not Linux).  The loader maps it, not the cache file: the
    bytes checked are the bytes that run, and nothing done to the cache file later
    (a rebuild, a truncation) can touch a loaded library.  The descriptor is never
    closed: the loader knows a library by the name it was opened under, so the
    number must never name another file."""
    if not hasattr(os, "memfd_create"):
        return None
    import fcntl
    fd = os.memfd_create("setpoint-library", os.MFD_CLOEXEC | os.MFD_ALLOW_SEALING)
    _kept.append(fd)
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]
    fcntl.fcntl(fd, fcntl.F_ADD_SEALS, fcntl.F_SEAL_SHRINK | fcntl.F_SEAL_GROW
                | fcntl.F_SEAL_WRITE | fcntl.F_SEAL_SEAL)
    return f"/proc/self/fd/{fd}"


def _dlopen(folder: Path, name: str, check) -> ctypes.CDLL | None:
    """Entry ``name`` loaded, once ``_intact`` and then ``check(lib)`` (None, or what
    is wrong) pass; None if there is no entry; CacheError (the entry removed)
    otherwise."""
    data = _intact(folder, name)
    if data is None:
        return None
    try:
        lib = ctypes.CDLL(_in_memory(data) or str(folder / f"{name}.so"))
    except OSError as exc:
        _remove(folder, name)
        raise CacheError(f"{folder / name}.so cannot be loaded: {exc}") from None
    try:
        why = check(lib)
    except AttributeError as exc:       # a function the library should have
        why = str(exc)
    if why is not None:
        _unload(lib)
        _remove(folder, name)
        raise CacheError(f"{folder / name}.so: {why}")
    touch(folder / f"{name}.so")
    return lib


def _unload(lib: ctypes.CDLL) -> None:
    """dlclose a library that failed its check, so loading the rebuilt one under the
    same name does not get the old one back."""
    import _ctypes
    close = getattr(_ctypes, "dlclose", None)
    if close is not None:
        close(lib._handle)


# ------------------------------------------------------------------ compiling
class _Compile:
    """One compiler process writing a library to a temporary name."""

    def __init__(self, cc: str, source: str, name: str, folder: Path):
        self.folder, self.name = folder, name
        self.lib_path = folder / f"{name}.so"
        self.src_path = folder / f"{name}.c"
        cache.write(self.src_path, source.encode("utf-8"))
        fd, self.tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".so", dir=folder)
        os.close(fd)
        try:
            self.proc = subprocess.Popen([cc, *CFLAGS, "-o", self.tmp, str(self.src_path),
                                          "-lm"], stdout=subprocess.PIPE,
                                         stderr=subprocess.PIPE, text=True)
        except OSError:
            os.unlink(self.tmp)
            raise

    def finish(self) -> None:
        """Wait for the compiler; record the library's hash, then move it in place."""
        try:
            _, err = self.proc.communicate()
            if self.proc.returncode != 0:
                raise CompileError("compiling the generated simulation code failed:\n"
                                  + err[-2000:], values={"source": str(self.src_path)},
                                  hint="report this with the model file")
            os.chmod(self.tmp, 0o700)
            with open(self.tmp, "rb") as fh:
                data = fh.read()
            cache.write(self.folder / f"{self.name}.sha256", _record(data, self.name))
            os.replace(self.tmp, self.lib_path)   # atomic: concurrent runs never load half a file
        finally:
            if os.path.exists(self.tmp):
                os.unlink(self.tmp)


def _unwritable(folder: Path) -> str | None:
    """Why the compiler could not write into ``folder``, if that is why it failed."""
    if not os.access(folder, os.W_OK):
        return "it cannot be written"
    try:
        free = shutil.disk_usage(folder).free
    except OSError as exc:
        return exc.strerror
    return "the disk is full" if free < (1 << 20) else None


def _compile(cc: str, source: str, name: str, job: _Compile | None = None) -> None:
    """Compile ``source`` as entry ``name`` (finishing ``job`` if it is running); a
    cache folder that cannot be written (read-only, full) → the private one."""
    folder = job.folder if job is not None else cache.folder()
    try:
        (job or _Compile(cc, source, name, folder)).finish()
        return
    except OSError as exc:
        why = exc.strerror or str(exc)
    except SolverError:
        why = _unwritable(folder)
        if why is None:
            raise                       # the compiler refused the code itself
    if cache.is_private(folder):
        raise CacheError(f"cannot write compiled libraries to {folder}: {why}",
                         hint="free disk space, or set TMPDIR or SETPOINT_CACHE to a "
                              "writable folder") from None
    cache.use_private(f"cannot write the cache folder {folder} ({why})")
    _compile(cc, source, name)


_pending: dict[str, _Compile] = {}


def _start(source: str, prefix: str) -> None:
    cc = compiler()
    if cc is None:
        return
    name = f"{prefix}-{_key(source, cc)}"
    if name in _pending:
        return
    try:
        folder = cache.folder()
        if not (folder / f"{name}.so").exists():
            _pending[name] = _Compile(cc, source, name, folder)
    except OSError:                     # the load says what is wrong, or falls back
        pass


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


def _key(source: str, cc: str) -> str:
    return hashlib.sha256(("\0".join([source, os.path.basename(cc)] + CFLAGS)).encode()
                          ).hexdigest()[:24]


def library_name(source: str) -> str:
    """The cache entry that holds (or will hold) the library of a model's ``source``."""
    return f"sim-{_key(source, _need_compiler())}"


def _library(source: str, prefix: str, check) -> tuple[ctypes.CDLL, bool]:
    """The compiled library of ``source``, checked (``_dlopen``), waiting for or
    running the compiler; and whether this call compiled it."""
    cc = _need_compiler()
    name = f"{prefix}-{_key(source, cc)}"
    job = _pending.pop(name, None)
    if job is None:
        try:
            lib = _dlopen(cache.folder(), name, check)
            if lib is not None:
                return lib, False
        except CacheError:
            pass                        # damaged, removed: compiled again below
    _compile(cc, source, name, job)
    folder = cache.folder()
    lib = _dlopen(folder, name, check)
    if lib is None:
        raise CacheError(f"{folder / name}.so vanished as it was compiled",
                         hint="is another program cleaning the cache folder?")
    if prefix == "sim":
        prune(folder, "sim-*.so")
    return lib, True


def _runtime_source() -> str:
    """The integrator and the sampled-data loop that calls it (one library)."""
    here = resources.files("setpoint.sim")
    return "\n".join(here.joinpath(name).read_text(encoding="utf-8")
                     for name in ("dopri5.c", "sampled.c"))


def start_runtime() -> None:
    """Start compiling the integrator in the background if it is not cached: it is
    the same for every model, so a first run can compile it while Python starts
    and SymPy derives the model."""
    if not _runtime and backend_is_compiled():
        _start(_runtime_source(), "dopri5")


def _abi(lib: ctypes.CDLL) -> str | None:
    lib.sp_abi.restype = ctypes.c_int
    got = lib.sp_abi()
    return (None if got == RUNTIME_ABI else
            f"not the integrator this setpoint expects (ABI {got}, not {RUNTIME_ABI})")


def runtime() -> ctypes.CDLL:
    """The integrator's library (compiled once per setpoint release and compiler)."""
    if not _runtime:
        lib, _ = _library(_runtime_source(), "dopri5", _abi)
        d, i = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        lib.sp_batch.argtypes = [ctypes.POINTER(_Model), ctypes.c_int, d, ctypes.c_int, d,
                                 ctypes.c_int, d, ctypes.c_int, ctypes.c_int, d, d,
                                 ctypes.c_int, ctypes.c_int, d, d, d, i, d, i, i, i]
        lib.sp_batch.restype = ctypes.c_int
        lib.sp_sampled.restype = ctypes.c_int
        _runtime.append(lib)
    return _runtime[0]


def start(source: str) -> None:
    """Start compiling a model's ``source`` (and the integrator) in the background,
    if not cached yet, so the caller can go on with other work; ``load`` then waits
    for it."""
    start_runtime()
    cc = compiler()
    if cc is not None and f"sim-{_key(source, cc)}" not in _loaded:
        _start(source, "sim")


def load(source: str, expect: tuple | None = None) -> tuple[Library, bool, str]:
    """The library for a model's ``source`` (its sizes checked against ``expect``:
    states, records, slots, controller entries), whether this call compiled it,
    and its path."""
    name = library_name(source)
    lib = _loaded.get(name)
    if lib is not None and (expect is None or lib.sizes == tuple(expect)):
        return lib, False, lib.path
    start_runtime()                     # both compilers at once on a first run
    cdll, compiled = _library(source, "sim", _expecting(expect))
    lib = _loaded[name] = Library(cdll, runtime(), str(cache.folder() / f"{name}.so"))
    return lib, compiled, lib.path
