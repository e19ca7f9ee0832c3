"""A System compiled once, and the arrays that feed it run after run.

``prepare`` turns a System into C, compiles (or loads from the disk cache)
and keeps the result in memory keyed by the System, so a design loop calling
``simulate_closed_loop`` hundreds of times generates code once.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from ..expr import as_sympy

from ..errors import ModelError
from ..model import Model, sym
from . import build, core
from .codegen import c_source
from .system import System

_prepared: dict = {}


@dataclass
class Prepared:
    system: System
    lib: object               # ctypes library, or a fallback.PythonCore
    compiled: bool            # this process compiled it (not from cache)
    seconds: float            # code generation + compilation (or loading)
    backend: str              # "c" or "scipy"
    index: dict[str, int] = field(default_factory=dict)

    def run(self, P, K, X0, t, options, *, threads=None, progress=None) -> core.RawBatch:
        if self.backend == "c":
            return core.run_batch(self.lib, self.system.n, len(self.system.record_names), P, K,
                                  X0, t, self.system.breakpoints, options, threads=threads,
                                  progress=progress)
        return self.lib.run(P, K, X0, t, options, progress=progress)


def backend() -> str:
    """"c" (compiled) or "scipy" (no compiler, or SETPOINT_SIM_BACKEND=scipy)."""
    if os.environ.get("SETPOINT_SIM_BACKEND", "c") == "scipy" or build.compiler() is None:
        return "scipy"
    return "c"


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
        lib, compiled = build.load(c_source(system))
        prep = Prepared(system, lib, compiled, time.perf_counter() - start, "c")
    prep.index = system.slot_index()
    _prepared[key] = prep
    return prep


class ParameterValues:
    """Model parameters as floats for any overrides, fast enough to call per run:
    numbers are read once, expressions of earlier parameters are lambdified
    (from SymPy objects) and evaluated in file order."""

    def __init__(self, model: Model):
        self.model = model
        self.steps: list[tuple[str, float | None, object, tuple[str, ...]]] = []
        for p, e in model.parameters:
            e = as_sympy(e)
            if not e.free_symbols:
                self.steps.append((p.name, float(sp.N(e)), None, ()))
            else:
                args = tuple(sorted(s.name for s in e.free_symbols))
                fn = sp.lambdify([sym(a) for a in args], e, modules="math")
                self.steps.append((p.name, None, fn, args))
        self.names = {p.name for p, _ in model.parameters}

    def __call__(self, overrides: dict[str, float] | None = None) -> dict[str, float]:
        over = overrides or {}
        vals: dict[str, float] = {}
        for name, const, fn, args in self.steps:
            if name in over:
                vals[name] = float(over[name])
            elif fn is None:
                vals[name] = const
            else:
                vals[name] = float(fn(*(vals[a] for a in args)))
        return vals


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


def grid(t_final: float, t_eval=None, points: int = 1001, t0: float = 0.0) -> np.ndarray:
    if t_eval is not None:
        t = np.asarray(t_eval, dtype=float).ravel()
        if t.size < 2 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ModelError("t_eval must be at least two increasing finite times")
        return t
    if not (t_final is not None and math.isfinite(t_final) and t_final > t0):
        raise ModelError(f"t_final must be a finite time after {t0:g}, got {t_final}")
    if int(points) < 2:
        raise ModelError("points must be at least 2")
    return np.linspace(t0, float(t_final), int(points))
