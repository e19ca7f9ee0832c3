"""A batch of runs as plain numbers: what one compiled System needs, run after run.

Building a plan takes SymPy (the model, its operating point, the generated C);
running one takes only NumPy and the compiled library.  So a plan written to
disk (``to_json``) lets a second ``setpoint sweep`` of the same model skip the
parsing and the analysis altogether, and every batch, cached or not, goes
through ``BatchPlan.run``.

Per run, the runtime vector ``p`` (one value per System slot) is filled as:
the model's parameters (a ``Program``: numbers, and expressions of earlier
parameters, recomputed when a run overrides one), then the fixed slots
(unknowns, ū, ȳ, constant inputs), then the run's overrides of those, then
references.  Open loop, the initial state is a second Program over those
values; closed loop, it is x̄ with the controller state at zero.

This module never imports SymPy.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .. import _stored as stored
from .. import ranges
from .._stage import stage
from ..errors import ModelError, SolverError
from . import core
from .build import ENTRY
from .trajectory import Trajectory, from_raw

def _sign(v: float) -> float:
    return float((v > 0) - (v < 0))


# The functions a model file may use (setpoint.expr.FUNCTIONS), by SymPy class name.
FUNCTIONS = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin,
             "acos": math.acos, "atan": math.atan, "atan2": math.atan2, "sinh": math.sinh,
             "cosh": math.cosh, "tanh": math.tanh, "exp": math.exp, "log": math.log,
             "Abs": abs, "sign": _sign, "Min": min, "Max": max}


def evaluate(node, args) -> float:
    """An expression tree: ["n", number], ["v", i] (the i-th argument), ["+", ...],
    ["*", ...], ["^", base, exponent] or ["f", name, ...] with a name in FUNCTIONS.

    Written by hand, and deliberately small: a stored plan is read back from disk,
    and evaluating its expressions must not be able to run code (no eval, no
    lambdify on stored text); the tree can only do arithmetic and call FUNCTIONS."""
    op = node[0]
    if op == "n":
        return float(node[1])
    if op == "v":
        return args[node[1]]
    if op == "+":
        return math.fsum(evaluate(a, args) for a in node[1:])
    if op == "*":
        out = 1.0
        for a in node[1:]:
            out *= evaluate(a, args)
        return out
    if op == "^":
        return math.pow(evaluate(node[1], args), evaluate(node[2], args))
    if op == "f":
        return float(FUNCTIONS[node[1]](*(evaluate(a, args) for a in node[2:])))
    raise ValueError(f"not an expression node: {op!r}")


def check_tree(node, nargs: int, depth: int = 0) -> None:
    """A stored tree is well formed (node kinds, argument indices, depth)."""
    if depth > 200 or not isinstance(node, (list, tuple)) or not node:
        raise ValueError("malformed expression tree")
    op = node[0]
    if op == "n":
        if (len(node) != 2 or isinstance(node[1], bool) or not isinstance(node[1], (int, float))
                or not math.isfinite(node[1])):
            raise ValueError("malformed number")
    elif op == "v":
        if len(node) != 2 or type(node[1]) is not int or not 0 <= node[1] < nargs:
            raise ValueError("malformed argument index")
    elif op in ("+", "*", "^", "f"):
        rest = node[2:] if op == "f" else node[1:]
        if op == "f" and (len(node) < 2 or not isinstance(node[1], str)
                          or node[1] not in FUNCTIONS):
            raise ValueError(f"unknown function {node[1]!r}")
        if op == "^" and len(rest) != 2:
            raise ValueError("malformed power")
        for a in rest:
            check_tree(a, nargs, depth + 1)
    else:
        raise ValueError(f"not an expression node: {op!r}")


def grid(t_final: float, t_eval=None, points: int = 1001, t0: float = 0.0) -> np.ndarray:
    if t_eval is not None:
        t = np.asarray(t_eval, dtype=float).ravel()
        if t.size < 2 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ModelError("t_eval must be at least two increasing finite times")
        return t
    if not (t_final is not None and math.isfinite(t_final) and t_final > t0):
        raise ModelError(f"t_final must be a finite time after {t0:g}, got {t_final}")
    return np.linspace(t0, float(t_final), ranges.POINTS.check(points))


Step = tuple[str, "float | None", "list | None", tuple[str, ...]]


def _frozen(node):
    return tuple(_frozen(a) if isinstance(a, list) else a for a in node)


@dataclass(frozen=True)
class Program:
    """Named values in order: a number, or an expression tree (``evaluate``) of
    earlier names (``args``).  An override replaces a value and feeds the later
    ones, as a derived parameter follows the one it derives from."""
    steps: tuple[Step, ...]

    def __post_init__(self) -> None:
        steps = []
        for name, const, tree, args in self.steps:
            if tree is None:
                if not isinstance(const, float):
                    raise ValueError(f"{name}: neither a number nor an expression")
            else:
                check_tree(tree, len(args))
                tree = _frozen(tree)
            steps.append((str(name), const, tree, tuple(args)))
        object.__setattr__(self, "steps", tuple(steps))

    @property
    def names(self) -> set[str]:
        return {s[0] for s in self.steps}

    def __call__(self, overrides: dict | None = None, values: dict | None = None
                 ) -> dict[str, float]:
        """``values`` plus every step's value, overrides first."""
        over = overrides or {}
        vals: dict[str, float] = dict(values or {})
        for name, const, tree, args in self.steps:
            if name in over:
                vals[name] = float(over[name])
            elif tree is None:
                vals[name] = const
            else:
                try:
                    vals[name] = evaluate(tree, [vals[a] for a in args])
                except (ValueError, ZeroDivisionError, OverflowError, TypeError) as exc:
                    used = {a: vals[a] for a in args}
                    raise ModelError(f"{name} cannot be evaluated with "
                                     + ", ".join(f"{k} = {v:g}" for k, v in used.items())
                                     + f": {exc}", symbol=name, values=used,
                                     hint="check the values given for " + ", ".join(args)
                                     ) from None
        return vals

    def to_json(self) -> list:
        return [[n, c, s, list(a)] for n, c, s, a in self.steps]   # tuples dump as lists

    @classmethod
    def from_json(cls, doc, what: str = "program") -> "Program":
        """A stored program, every step checked (CacheError if one is wrong)."""
        steps = []
        for step in stored.items(doc, None, what):
            n, c, tree, a = stored.items(step, 4, f"a step of {what}")
            if tree is not None and not isinstance(tree, list):
                raise stored.bad(f"{what}: the expression of {n!r} is not a tree")
            steps.append((stored.text(n, what), stored.optional(stored.number, c, what), tree,
                          stored.texts(a, what)))
        try:
            return cls(tuple(steps))
        except (ValueError, TypeError) as exc:   # check_tree and the step checks
            raise stored.bad(f"{what}: {exc}") from None


@dataclass(frozen=True)
class Layout:
    """What a Trajectory needs of its System: names and the plant's size."""
    label: str
    state_names: tuple[str, ...]        # plant states, then xk1, xk2, ...
    n_plant: int
    outputs: tuple[str, ...]
    input_names: tuple[str, ...]

    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def n_record(self) -> int:
        return len(self.outputs) + len(self.input_names)


@dataclass(frozen=True)
class BatchPlan:
    model_name: str
    layout: Layout
    slots: tuple[str, ...]
    parameters: Program
    fixed: tuple[tuple[str, float], ...]       # unknowns, ū, ȳ, u (constant inputs)
    unknowns: tuple[str, ...]
    varied_inputs: tuple[str, ...]             # inputs a run may set (constant slots)
    fixed_inputs: tuple[str, ...]              # inputs given as expressions: no override
    references: int                             # r slots (closed loop)
    initial: Program | None                     # open loop: x0 by state name
    x0: tuple[float, ...] | None                # closed loop: x̄ and zeros
    controller: tuple[float, ...]               # Ak, Bk, Ck, Dk (empty open loop)
    # the time of each step(t − t0) of an input, per run (it may move with a parameter)
    breakpoints: Program = field(default_factory=lambda: Program(()))
    library: str = ""                           # its cache entry (build.ENTRY); "" for SciPy
    _engine: object = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        known = (self.parameters.names | {k for k, _ in self.fixed} | set(self.unknowns)
                 | {f"r:{i}" for i in range(self.references)})
        missing = [s for s in self.slots if s not in known]
        if missing:
            raise ValueError(f"plan slots without a value: {', '.join(missing)}")
        if (self.x0 is None) == (self.initial is None):
            raise ValueError("a plan has either an initial-state program or x0")
        if self.x0 is not None and len(self.x0) != self.layout.n:
            raise ValueError("x0 does not match the states")
        if self.initial is not None and [s[0] for s in self.initial.steps] != list(
                self.layout.state_names):
            raise ValueError("the initial-state program does not match the states")

    @property
    def closed_loop(self) -> bool:
        return self.x0 is not None

    def with_engine(self, engine) -> "BatchPlan":
        object.__setattr__(self, "_engine", engine)
        return self

    # ----------------------------------------------------------------- runs
    def _check(self, s: dict) -> None:
        allowed = self.parameters.names | set(self.unknowns) | set(self.varied_inputs)
        bad = [k for k in s if k not in allowed]
        if not bad:
            return
        fixed = [k for k in bad if k in self.fixed_inputs]
        if fixed:
            raise ModelError(f"input {fixed[0]} is an expression of t; it cannot be varied "
                             "as a constant", hint=f"give {fixed[0]} as a constant")
        what = ("a parameter or unknown" if self.closed_loop
                else "a parameter, unknown or input")
        raise ModelError(f"{', '.join(bad)}: not {what} of {self.model_name}",
                         hint="known: " + ", ".join(sorted(allowed)))

    def values(self, s: dict | None = None) -> dict[str, float]:
        """Every slot's value (and the parameters') for one run's overrides."""
        s = s or {}
        self._check(s)
        return self._values(s)

    def _values(self, s: dict) -> dict[str, float]:
        names = self.parameters.names
        vals = self.parameters({k: v for k, v in s.items() if k in names})
        vals.update(self.fixed)
        for k, v in s.items():
            if k in names:
                continue
            vals[k if k in self.unknowns else f"u:{k}"] = float(v)
        return vals

    def arrays(self, sets: list[dict], references=None, disturbance: dict | None = None,
               failed: dict | None = None):
        """P (runs × slots), K (1 × controller size), X0 (runs or 1 × n) and the
        breakpoints B (runs × most breakpoints of a run, ascending, inf-padded).

        A run whose values cannot be evaluated (sqrt of a negative in a derived
        parameter or an initial state) raises, unless ``failed`` is given: then it
        gets a NaN initial state (the integrator's "initial state is not finite")
        and ``failed`` its message, so the other runs of a sweep go on."""
        n_runs = len(sets)
        P = np.empty((n_runs, len(self.slots)))
        X0 = np.empty((n_runs, self.layout.n))
        B = np.full((n_runs, len(self.breakpoints.steps)), np.inf)
        for k in disturbance or {}:
            if k not in self.parameters.names:
                raise ModelError(f"{k}: not a disturbance of {self.model_name}")
        shared = self._shared_row(sets, references, disturbance)
        if shared is not None:
            P[:] = shared[0]
            X0[:] = shared[1]
            B[:, :len(shared[2])] = shared[2]
            for k, col in shared[3].items():
                P[:, col] = [float(s[k]) for s in sets]
            if self.references:
                P[:, shared[4]] = self._reference_columns(sets, references)
            sets = ()                   # every row is filled
        for r, s in enumerate(sets):
            self._check(s)              # a name the plan lacks is no run's failure
            try:
                P[r], X0[r], bp = self._row(s, r, references, disturbance)
                B[r, :len(bp)] = bp
            except ModelError as exc:
                if failed is None:
                    raise
                failed[r] = exc.message
                P[r] = X0[r] = np.nan
        if self.closed_loop and not failed:
            X0 = np.asarray(self.x0, float)[None, :]      # shared by every run
        K = (np.asarray(self.controller, float)[None, :] if self.controller
             else np.zeros((1, 1)))
        return P, K, X0, B

    def _shared_row(self, sets: list[dict], references, disturbance):
        """When every run overrides the same names with plain numbers and nothing is
        computed from them (no derived parameter, initial state or step time uses
        one), every row is the first run's with those columns changed: (row, x0,
        breakpoints, {name: column}, reference columns), else None.  A Monte Carlo
        of 10⁶ runs then fills P with NumPy instead of a Program call per run (76 µs
        a run on the ROV, a seventh of its integration)."""
        if len(sets) < 2 or disturbance:
            return None
        keys = set(sets[0])
        if any(set(s) != keys for s in sets):
            return None
        affected = set(keys)
        for program in (self.parameters, self.breakpoints, self.initial or Program(())):
            for name, _, tree, args in program.steps:
                if tree is not None and affected & set(args):
                    if program is not self.parameters or name not in keys:
                        return None
        self._check(sets[0])
        try:
            row, x0, breaks = self._row(sets[0], 0, references, None)
        except ModelError:
            return None                 # the slow path reports the run that fails
        index = {name: i for i, name in enumerate(self.slots)}
        slot = {k: k if k in self.parameters.names or k in self.unknowns else f"u:{k}"
                for k in keys}
        # a parameter no slot holds changes nothing (as in _row)
        columns = {k: index[v] for k, v in slot.items() if v in index}
        refs = [index[f"r:{i}"] for i in range(self.references)]
        return row, x0, breaks, columns, refs

    def _reference_columns(self, sets, references) -> np.ndarray:
        """Each run's reference slots, as _row fills them."""
        out = np.empty((len(sets), self.references))
        if references is None:
            out[:] = 1.0
            return out
        try:
            # one number per run (the sweep's case), or a row per run
            arr = np.asarray(references, float)
            out[:] = arr[:, None] if arr.ndim == 1 else arr
            return out
        except ValueError:
            pass                        # ragged: run by run, as _row broadcasts
        for r in range(len(sets)):
            ref = 1.0 if references is None else references[r]
            out[r] = np.broadcast_to(np.asarray(ref, float).ravel(), (self.references,))
        return out

    def _row(self, s: dict, r: int, references, disturbance) -> tuple[list, np.ndarray]:
        vals = self._values(s)                  # names checked by arrays()
        for k, dv in (disturbance or {}).items():
            vals[k] = vals[k] + float(dv)
        if self.references:
            ref = 1.0 if references is None else references[r]
            rr = np.broadcast_to(np.asarray(ref, float).ravel(), (self.references,))
            for i in range(self.references):
                vals[f"r:{i}"] = float(rr[i])
        row = [vals[name] for name in self.slots]
        breaks = self._breaks(vals)
        if self.closed_loop:
            return row, np.asarray(self.x0, float), breaks
        x0 = self.initial({}, vals)
        for name in self.layout.state_names:
            if not math.isfinite(x0[name]):
                raise ModelError(f"initial {name} is not finite ({x0[name]})")
        return row, np.array([x0[name] for name in self.layout.state_names]), breaks

    def _breaks(self, vals: dict[str, float]) -> list[float]:
        """This run's step times, ascending; one that cannot be evaluated with its
        values (step(k·t − 1) with k = 0: no step at all) is left out."""
        out = []
        for _, const, tree, args in self.breakpoints.steps:
            try:
                v = const if tree is None else evaluate(tree, [vals[a] for a in args])
            except (ValueError, ZeroDivisionError, OverflowError, TypeError):
                continue
            if math.isfinite(v):
                out.append(v)
        return sorted(out)

    @stage("the simulation", SolverError,
           subject=lambda self, *a, **k: (None, None, f"the model {self.model_name}"),
           hint="check the parameter values of the runs for values where the model has "
                "none (a division by zero, a log or sqrt of a negative number)")
    def run(self, sets: list[dict], t: np.ndarray, options: core.Options, *,
            references=None, disturbance: dict | None = None, threads: int | None = None,
            progress=None, stats: dict | None = None) -> list[Trajectory]:
        """One trajectory per override set (references: one per set, closed loop)."""
        sets = [dict(s or {}) for s in sets]
        ranges.check_batch_memory(len(sets), np.size(t), self.layout.n + self.layout.n_record)
        failed: dict[int, str] | None = {} if len(sets) > 1 else None   # one run: raise
        start = time.perf_counter()
        raw = self.run_raw(sets, t, options, references=references, disturbance=disturbance,
                           threads=threads, progress=progress, failed=failed)
        out = [from_raw(self.layout, t, raw.X[r], raw.Y[r], raw.status[r], raw.tfail[r],
                        raw.nout[r], options, parameters=sets[r],
                        reference=(float(np.ravel(references[r])[0])
                                   if references is not None else None))
               for r in range(len(sets))]
        for r, message in (failed or {}).items():
            out[r] = replace(out[r], message=message)
        if stats is not None:
            stats.update(batch_s=time.perf_counter() - start, interrupted=raw.interrupted,
                         runs=int(raw.status.size), not_run=int(np.sum(raw.status == -1)),
                         backend="c" if self.library else "scipy")
        return out

    def run_raw(self, sets: list[dict], t: np.ndarray, options: core.Options, *,
                references=None, disturbance: dict | None = None, threads: int | None = None,
                progress=None, failed: dict | None = None, stop=None, done=None
                ) -> core.RawBatch:
        """The integrator's arrays for ``sets`` (a study's chunk keeps only what it
        reports of them).  ``stop`` and ``done``: core.run_batch's flag and counter,
        shared by the threads of a chunked study."""
        P, K, X0, B = self.arrays(sets, references, disturbance, failed)
        runner = self._runner()
        if hasattr(runner, "wait"):
            runner.wait()                 # a compiler still running is no part of the batch
        return runner.run(P, K, X0, B, t, options, threads=threads, progress=progress,
                          stop=stop, done=done)

    def c_source(self) -> str:
        """The model's generated C, for a machine that compiles its own library
        (sim.distributed); only a plan built in this process has it."""
        source = getattr(self._runner(), "source", "")
        if not source:
            raise ModelError("this plan holds no C source to send to other machines",
                             hint="build the plan from the model (not from a stored plan)")
        return source

    def load(self) -> "BatchPlan":
        """Load and check the compiled library now (ValueError if it does not match,
        CacheError if it is missing or damaged), compiling it first if it is still pending."""
        runner = self._runner()
        if hasattr(runner, "wait"):
            runner.wait()
        return self

    def _runner(self):
        if self._engine is None:
            if not self.library:
                raise ModelError("this plan has no compiled library to run on")
            from .build import load_library
            self.with_engine(_Compiled(load_library(self.library), self))
        return self._engine

    # ------------------------------------------------------------ storage
    def to_json(self) -> dict:
        if not self.library:
            raise ModelError("only a plan on the compiled core can be stored")
        if hasattr(self._engine, "wait"):
            self._engine.wait()           # a stored plan names a library that exists
        lay = self.layout
        return {"model_name": self.model_name,
                "layout": [lay.label, list(lay.state_names), lay.n_plant, list(lay.outputs),
                           list(lay.input_names)],
                "slots": list(self.slots), "parameters": self.parameters.to_json(),
                "fixed": [[k, v] for k, v in self.fixed], "unknowns": list(self.unknowns),
                "varied_inputs": list(self.varied_inputs),
                "fixed_inputs": list(self.fixed_inputs), "references": self.references,
                "initial": None if self.initial is None else self.initial.to_json(),
                "x0": None if self.x0 is None else list(self.x0),
                "controller": list(self.controller), "breakpoints": self.breakpoints.to_json(),
                "library": self.library}

    @classmethod
    def from_json(cls, d) -> "BatchPlan":
        """A stored plan, every field checked (CacheError if one is wrong): it names
        its library by cache entry only, never by path."""
        st = stored
        d = st.fields(d, _STORED_FIELDS, "the plan")
        label, states, n_plant, outputs, inputs = st.items(d["layout"], 5, "layout")
        layout = Layout(st.text(label, "label"), st.texts(states, "states"),
                        st.count(n_plant, "n_plant"), st.texts(outputs, "outputs"),
                        st.texts(inputs, "inputs"))
        library = st.text(d["library"], "library")
        if not ENTRY.fullmatch(library):
            raise st.bad(f"library {library[:80]!r} is not the name of a cache entry")
        fixed = tuple((st.text(k, "fixed"), st.number(v, "fixed"))
                      for k, v in (st.items(e, 2, "fixed") for e in st.items(d["fixed"], None,
                                                                             "fixed")))
        try:
            return cls(st.text(d["model_name"], "model_name"), layout,
                       st.texts(d["slots"], "slots"),
                       Program.from_json(d["parameters"], "parameters"), fixed,
                       st.texts(d["unknowns"], "unknowns"),
                       st.texts(d["varied_inputs"], "varied_inputs"),
                       st.texts(d["fixed_inputs"], "fixed_inputs"),
                       st.count(d["references"], "references"),
                       st.optional(Program.from_json, d["initial"], "initial"),
                       st.optional(st.numbers, d["x0"], "x0"),
                       st.numbers(d["controller"], "controller"),
                       Program.from_json(d["breakpoints"], "breakpoints"), library)
        except ValueError as exc:           # the plan's own consistency checks
            raise st.bad(str(exc)) from None


_STORED_FIELDS = ("model_name", "layout", "slots", "parameters", "fixed", "unknowns",
                  "varied_inputs", "fixed_inputs", "references", "initial", "x0",
                  "controller", "breakpoints", "library")


class _Compiled:
    """The compiled core behind a plan (the SciPy core has the same ``run``)."""

    def __init__(self, lib, plan: BatchPlan):
        lay = plan.layout
        sizes = lib.sizes
        if sizes != (lay.n, lay.n_record, len(plan.slots), len(plan.controller)):
            # a library that does not belong to the plan would read past its arrays
            raise ValueError(f"the library {plan.library} does not match the plan "
                             f"(states, records, slots, controller: {sizes})")
        self.lib, self.plan = lib, plan

    def run(self, P, K, X0, B, t, options, *, threads=None, progress=None, stop=None,
            done=None) -> core.RawBatch:
        lay = self.plan.layout
        return core.run_batch(self.lib, lay.n, lay.n_record, P, K, X0, t, B, options,
                              threads=threads, progress=progress, stop=stop, done=done)
