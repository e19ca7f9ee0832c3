"""simulate, simulate_batch, simulate_closed_loop, closed_loop_batch."""

from __future__ import annotations

import time

import numpy as np
import sympy as sp

from ..errors import ModelError
from ..model import Model
from . import core
from .codegen import controller_array
from .prepared import ParameterValues, as_float, grid, prepare
from .system import closed_loop, open_loop
from .trajectory import Trajectory, from_raw

_pvals: dict[int, tuple[Model, ParameterValues]] = {}
_linear: dict[int, tuple[object, object]] = {}


def parameter_values(model: Model) -> ParameterValues:
    hit = _pvals.get(id(model))
    if hit is None or hit[0] is not model:
        hit = (model, ParameterValues(model))
        _pvals[id(model)] = hit
    return hit[1]


def _check_names(model: Model, names, allowed: set[str], what: str) -> None:
    bad = [n for n in names if n not in allowed]
    if bad:
        raise ModelError(f"{', '.join(bad)}: not {what} of {model.name}",
                         hint="known: " + ", ".join(sorted(allowed)))


def _unknown_values(model: Model, op) -> dict[str, float]:
    if not model.unknowns:
        return {}
    if op is None:
        from ..equilibrium import find_operating_point
        op = find_operating_point(model)
    return {u.name: op.values[u.name] for u in model.unknowns}


def simulate_batch(model: Model, parameter_sets: list[dict] | None = None, *, t_final: float,
                   initial: dict | None = None, inputs: dict | None = None, op=None,
                   t_eval=None, points: int = 1001, rtol: float = 1e-6, atol: float = 1e-9,
                   t0: float = 0.0, threads: int | None = None, progress=None,
                   options: core.Options | None = None, stats: dict | None = None
                   ) -> list[Trajectory]:
    """Open-loop runs, one per parameter set (a dict of parameter, unknown or constant
    input values overriding the nominal ones), all with one compiled right-hand side."""
    sets = [dict(s or {}) for s in (parameter_sets or [{}])]
    opv = op.values if op is not None else {}
    given = dict(inputs or {})
    for u in model.inputs:
        if u.name not in given:
            given[u.name] = opv.get(u.name, 0.0)
    system = open_loop(model, given)
    t_prep = time.perf_counter()
    prep = prepare(system)
    t_start = time.perf_counter()
    pv = parameter_values(model)
    unknown = _unknown_values(model, op)
    allowed = set(pv.names) | set(unknown) | set(model.input_names)
    t = grid(t_final, t_eval, points, t0)
    state_names = model.state_names
    _check_names(model, initial or {}, set(state_names), "a state")
    P = np.empty((len(sets), len(system.slots)))
    X0 = np.empty((len(sets), system.n))
    for r, s in enumerate(sets):
        _check_names(model, s, allowed, "a parameter, unknown or input")
        vals = pv({k: v for k, v in s.items() if k in pv.names})
        vals.update(unknown)
        vals.update({k: float(v) for k, v in s.items() if k in unknown})
        for k, v in s.items():
            if k in model.input_names:
                if f"u:{k}" not in prep.index:
                    raise ModelError(f"input {k} is an expression of t; it cannot be varied "
                                     "as a constant", hint=f"give {k} as a constant")
                vals[f"u:{k}"] = float(v)
        for u in model.inputs:
            key = f"u:{u.name}"
            if key not in vals and key in prep.index:
                vals[key] = as_float(given[u.name], vals, f"input {u.name}")
        P[r] = [vals[sl.name] for sl in system.slots]
        for i, name in enumerate(state_names):
            v = (initial or {}).get(name, opv.get(name, 0.0))
            X0[r, i] = as_float(v, vals, f"initial {name}")
    opts = options or core.Options(rtol=rtol, atol=atol)
    raw = prep.run(P, np.zeros((1, 1)), X0, t, opts, threads=threads, progress=progress)
    out = [from_raw(system, t, raw.X[r], raw.Y[r], raw.status[r], raw.tfail[r], raw.nout[r],
                    opts, parameters=sets[r]) for r in range(len(sets))]
    _stats(stats, prep, t_prep, t_start, raw)
    return out


def _stats(stats, prep, t_prep, t_start, raw) -> None:
    """Timings for benchmarks and the sweep's elapsed_s: the batch alone, without
    code generation and compilation."""
    if stats is None:
        return
    stats.update(batch_s=time.perf_counter() - t_start, prepare_s=t_start - t_prep,
                 compiled=prep.compiled, backend=prep.backend, interrupted=raw.interrupted,
                 runs=int(raw.status.size), not_run=int(np.sum(raw.status == -1)))


def simulate(model: Model, *, t_final: float, initial: dict | None = None,
             inputs: dict | None = None, parameters: dict | None = None, op=None,
             t_eval=None, points: int = 1001, rtol: float = 1e-6, atol: float = 1e-9,
             t0: float = 0.0) -> Trajectory:
    """One open-loop run of the nonlinear model.  States not in ``initial`` start at
    the operating point's values if ``op`` is given, else 0; inputs not given are
    ū (with ``op``) or 0.  An input may be a SymPy expression of setpoint.expr.TIME."""
    return simulate_batch(model, [parameters or {}], t_final=t_final, initial=initial,
                          inputs=inputs, op=op, t_eval=t_eval, points=points, rtol=rtol,
                          atol=atol, t0=t0, threads=1)[0]


# ------------------------------------------------------------- closed loop
def _linear_model(op, linear):
    if linear is True:
        hit = _linear.get(id(op))
        if hit is None or hit[0] is not op:
            from ..linearize import linearize
            hit = (op, linearize(op))
            _linear[id(op)] = hit
        return hit[1]
    return linear or None


def y_bar(op, lin=None) -> dict[str, float]:
    """Output values at the operating point, by name."""
    model = op.model
    if lin is not None:
        return dict(zip(model.output_names, map(float, lin.y_bar)))
    subs = {sp.Symbol(k, real=True): v for k, v in op.values.items()}
    subs.update(op.parameter_values)
    return {name: float(e.xreplace(subs)) for name, e in zip(model.output_names, model.h)}


def closed_loop_batch(op, controller, *, references: list[float] | None = None,
                      parameter_sets: list[dict] | None = None, reference: float | None = None,
                      t_final: float, disturbance: dict | None = None, points: int = 1001,
                      t_eval=None, rtol: float = 1e-6, atol: float = 1e-9, linear=False,
                      threads: int | None = None, progress=None,
                      options: core.Options | None = None, stats: dict | None = None
                      ) -> list[Trajectory]:
    """Closed-loop step responses from the operating point, one per reference and/or
    parameter set.  The controller (ū, ȳ and its matrices) is the nominal one; the
    plant takes each set's parameter values (unknowns stay at the operating point's)
    and starts at x̄ with the controller state at 0; the reference steps at t = 0."""
    model = op.model
    lin = _linear_model(op, linear)
    if lin is not None and parameter_sets and any(parameter_sets):
        raise ModelError("linear=True simulates the linearization at the operating point; "
                         "it has no parameters to vary",
                         hint="vary the parameters on the nonlinear plant (linear=False)")
    if references is None and parameter_sets is None:
        references = [1.0 if reference is None else reference]
    n_runs = len(references) if references is not None else len(parameter_sets)
    if references is not None and parameter_sets is not None and len(references) != len(parameter_sets):
        raise ModelError("references and parameter_sets must have the same length")
    refs = list(references) if references is not None else [
        1.0 if reference is None else reference] * n_runs
    sets = [dict(s or {}) for s in (parameter_sets or [{}] * n_runs)]
    system = closed_loop(model, controller, linear=lin)
    t_prep = time.perf_counter()
    prep = prepare(system)
    t_start = time.perf_counter()
    pv = parameter_values(model)
    opv = op.values
    unknown = {u.name: opv[u.name] for u in model.unknowns}
    ybar = y_bar(op, lin)
    # the op's fixed parameter overrides make the nominal plant; others derive as usual
    default = pv()
    fixed = {p.name: v for p, v in op.parameter_values.items()
             if p.name in default and default[p.name] != v}
    _check_names(model, disturbance or {}, set(model.disturbance_names), "a disturbance")
    t = grid(t_final, t_eval, points)
    P = np.empty((n_runs, len(system.slots)))
    for r, (ref, s) in enumerate(zip(refs, sets)):
        _check_names(model, s, set(pv.names) | set(unknown), "a parameter or unknown")
        vals = pv({**fixed, **{k: v for k, v in s.items() if k in pv.names}})
        vals.update(unknown)
        vals.update({k: float(v) for k, v in s.items() if k in unknown})
        for k, dv in (disturbance or {}).items():
            vals[k] = vals[k] + float(dv)
        for u in model.inputs:
            vals[f"ubar:{u.name}"] = opv[u.name]
            vals[f"u:{u.name}"] = opv[u.name]
        for y in model.output_names:
            vals[f"ybar:{y}"] = ybar[y]
        nref = sum(1 for kind, _, _ in system.controller.sources if kind == "r")
        rr = np.broadcast_to(np.asarray(ref, float).ravel(), (nref,)) if nref else []
        for i in range(nref):
            vals[f"r:{i}"] = float(rr[i])
        P[r] = [vals[sl.name] for sl in system.slots]
    x0 = np.concatenate([[opv[nm] for nm in model.state_names], np.zeros(controller.order)])
    K = controller_array(controller)[None, :]
    opts = options or core.Options(rtol=rtol, atol=atol)
    raw = prep.run(P, K, x0[None, :], t, opts, threads=threads, progress=progress)
    out = [from_raw(system, t, raw.X[r], raw.Y[r], raw.status[r], raw.tfail[r], raw.nout[r],
                    opts, parameters=sets[r], reference=float(np.ravel(refs[r])[0]))
           for r in range(n_runs)]
    _stats(stats, prep, t_prep, t_start, raw)
    return out


def simulate_closed_loop(op, controller, *, reference: float, t_final: float,
                         parameters: dict | None = None, disturbance: dict | None = None,
                         points: int = 1001, t_eval=None, rtol: float = 1e-6,
                         atol: float = 1e-9, linear=False) -> Trajectory:
    """One closed-loop step response: nonlinear plant from x̄ (op.values), u = ū + δu,
    δy = y − ȳ, controller state from 0, reference step of ``reference`` at t = 0.
    ``linear=True`` uses the op's linearization (A, B, C, D) with the same controller."""
    return closed_loop_batch(op, controller, references=[reference],
                             parameter_sets=[parameters or {}], t_final=t_final,
                             disturbance=disturbance, points=points, t_eval=t_eval, rtol=rtol,
                             atol=atol, linear=linear, threads=1)[0]
