"""A System compiled once, and the arrays that feed it run after run.

``prepare`` turns a System into C, compiles (or loads from the disk cache)
and keeps the result in memory keyed by the System, so a design loop calling
``simulate_closed_loop`` hundreds of times generates code once.
"""

from __future__ import annotations

import math
import time

import numpy as np
import sympy as sp
from ..expr import as_sympy

from ..errors import CompileError, ModelError
from ..model import Model, sym
from . import build, core
from .codegen import c_source
from .plan import FUNCTIONS, Program, Step
from .system import System

_prepared: dict = {}


class Prepared:
    """A System's runnable form.  On the C backend the library is loaded (and, if
    need be, compiled: perhaps already running since ``prefetch``) on first use,
    so a caller can build its plan while the compiler works."""

    def __init__(self, system: System, backend: str, *, core_=None, source: str = ""):
        self.system, self.backend, self.index = system, backend, system.slot_index()
        self._lib = core_                 # a fallback.PythonCore, or the library once loaded
        self._source = source
        self.compiled = False             # this process compiled it (not from the cache)
        self.seconds = 0.0                # waiting for the compiler (or loading)
        # the cache entry a stored plan names (by name, never by path)
        self.library = build.library_name(source) if backend == "c" else ""

    @property
    def lib(self):
        if self._lib is None:
            start = time.perf_counter()
            sys_ = self.system
            expect = (sys_.n, len(sys_.record_names), len(sys_.slots),
                      sys_.controller.size if sys_.controller else 0)
            try:
                self._lib, self.compiled, _ = build.load(self._source, expect)
            except CompileError:
                # a toolchain that cannot build the code: the same System with SciPy
                from .fallback import PythonCore
                self._lib, self.backend, self.path = PythonCore(self.system), "scipy", ""
            self.seconds = time.perf_counter() - start
        return self._lib

    @property
    def source(self) -> str:
        """The generated C (what a Dask worker compiles for itself); "" on SciPy."""
        return self._source

    def wait(self) -> None:
        """Have the library ready (compile or load it now)."""
        self.lib

    def run(self, P, K, X0, B, t, options, *, threads=None, progress=None, stop=None,
            done=None) -> core.RawBatch:
        """B: each run's step times (BatchPlan.arrays); stop, done: core.run_batch's."""
        lib = self.lib          # first: a failed compile switches the backend to SciPy
        if self.backend == "c":
            return core.run_batch(lib, self.system.n, len(self.system.record_names), P, K,
                                  X0, t, B, options, threads=threads, progress=progress,
                                  stop=stop, done=done)
        return self.lib.run(P, K, X0, B, t, options, progress=progress, stop=stop, done=done)


def backend() -> str:
    """"c" (compiled) or "scipy" (no compiler, or SETPOINT_SIM_BACKEND=scipy)."""
    return "c" if build.backend_is_compiled() else "scipy"


_sources: dict[System, str] = {}


def _source(system: System) -> str:
    src = _sources.get(system)
    if src is None:
        src = _sources[system] = c_source(system)
    return src


def prefetch(system: System) -> None:
    """Start compiling ``system`` in the background; a later ``prepare`` waits for it.
    A sweep overlaps the compiler with the operating point's computation this way."""
    if backend() == "c" and (system, "c") not in _prepared:
        build.start(_source(system))


def prepare(system: System) -> Prepared:
    """The System's Prepared form, kept per System (code generated once)."""
    backend_name = backend()
    key = (system, backend_name)
    hit = _prepared.get(key)
    if hit is None:
        if backend_name == "scipy":
            from .fallback import PythonCore
            hit = Prepared(system, "scipy", core_=PythonCore(system))
        else:
            hit = Prepared(system, "c", source=_source(system))
        _prepared[key] = hit
    return hit


def expression_tree(e: sp.Expr) -> tuple[list, tuple[str, ...]]:
    """``e`` as a plan.evaluate tree over its free symbols (by name, in ``args``
    order): plain data, so a stored plan can hold it and never needs eval."""
    args = tuple(sorted(s.name for s in e.free_symbols))
    index = {a: i for i, a in enumerate(args)}

    def walk(x):
        if x.is_Symbol:
            return ["v", index[x.name]]
        if x.is_number and not x.free_symbols:
            v = complex(sp.N(x))
            if v.imag:
                raise ModelError(f"{x} is not a real number")
            return ["n", v.real]
        if x.is_Add:
            return ["+", *map(walk, x.args)]
        if x.is_Mul:
            return ["*", *map(walk, x.args)]
        if x.is_Pow:
            return ["^", walk(x.base), walk(x.exp)]
        name = type(x).__name__
        # Min and Max are SymPy Applications but no sp.Function
        if isinstance(x, (sp.Function, sp.Min, sp.Max)) and name in FUNCTIONS:
            return ["f", name, *map(walk, x.args)]
        raise ModelError(f"{e}: setpoint cannot evaluate {name} numerically here",
                         hint="write the value with " + ", ".join(sorted(FUNCTIONS)))
    return walk(e), args


def value_step(name: str, e) -> Step:
    """A Program step: a number, or the tree of an expression of other names."""
    if isinstance(e, (int, float, np.floating, np.integer)):
        return (name, float(e), None, ())
    e = as_sympy(e)
    if not e.free_symbols:
        return (name, float(sp.N(e)), None, ())
    tree, args = expression_tree(e)
    return (name, None, tree, args)


def parameter_program(model: Model, fixed: dict[str, float] | None = None) -> Program:
    """The model's parameters in file order (``fixed`` ones as numbers): one call
    gives every value as a float for any overrides, fast enough to call per run."""
    fixed = fixed or {}
    return Program(tuple((p.name, float(fixed[p.name]), None, ()) if p.name in fixed
                         else value_step(p.name, e) for p, e in model.parameters))


def as_float(value, values: dict[str, float], what: str) -> float:
    """A number or a SymPy constant expression of the parameters, as a float."""
    if isinstance(value, (int, float, np.floating, np.integer)):
        return float(value)
    e = as_sympy(value)
    free = {s.name for s in e.free_symbols}
    if free - set(values):
        raise ModelError(f"{what} = {e} uses {', '.join(sorted(free - set(values)))}, "
                         "which has no value")
    v = float(e.subs({sym(k): values[k] for k in free}))
    if not math.isfinite(v):
        raise ModelError(f"{what} is not finite ({v})")
    return v
