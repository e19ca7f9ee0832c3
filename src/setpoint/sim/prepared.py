"""A System compiled once, and the arrays that feed it run after run.

``prepare`` turns a System into C, compiles (or loads from the disk cache)
and keeps the result in memory keyed by the System, so a design loop calling
``simulate_closed_loop`` hundreds of times generates code once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from ..expr import as_sympy

from ..errors import ModelError
from ..model import Model, sym
from . import build, core
from .codegen import c_source
from .plan import FUNCTIONS, Program, Step, grid  # noqa: F401 - grid's old home
from .system import System

_prepared: dict = {}


@dataclass
class Prepared:
    system: System
    lib: object               # ctypes library, or a fallback.PythonCore
    compiled: bool            # this process compiled it (not from cache)
    seconds: float            # code generation + compilation (or loading)
    backend: str              # "c" or "scipy"
    path: str = ""            # the compiled library ("" for the SciPy core)
    index: dict[str, int] = field(default_factory=dict)

    def run(self, P, K, X0, t, options, *, threads=None, progress=None) -> core.RawBatch:
        if self.backend == "c":
            return core.run_batch(self.lib, self.system.n, len(self.system.record_names), P, K,
                                  X0, t, self.system.breakpoints, options, threads=threads,
                                  progress=progress)
        return self.lib.run(P, K, X0, t, options, progress=progress)


def backend() -> str:
    """"c" (compiled) or "scipy" (no compiler, or SETPOINT_SIM_BACKEND=scipy)."""
    return "c" if build.backend_is_compiled() else "scipy"


def prepare(system: System) -> Prepared:
    backend_name = backend()
    key = (system, backend_name)
    hit = _prepared.get(key)
    if hit is not None:
        return hit
    start = time.perf_counter()
    if backend_name == "scipy":
        from .fallback import PythonCore
        prep = Prepared(system, PythonCore(system), False, time.perf_counter() - start, "scipy")
    else:
        lib, compiled, path = build.load(c_source(system))
        prep = Prepared(system, lib, compiled, time.perf_counter() - start, "c", path)
    prep.index = system.slot_index()
    _prepared[key] = prep
    return prep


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
        if isinstance(x, sp.Function) and name in FUNCTIONS:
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
