"""simulate, simulate_batch, simulate_closed_loop, closed_loop_batch."""

from __future__ import annotations

import math
import time

import numpy as np
import sympy as sp

from .. import ranges
from .._stage import of_model, of_operating_point, stage
from ..errors import ModelError, SolverError
from ..model import Model
from . import core
from .codegen import controller_array
from .plan import BatchPlan, Program
from .plan import grid
from .prepared import as_float, parameter_program, prepare, value_step
from .prepared import prefetch as prefetch_system
from .system import closed_loop, open_loop
from .trajectory import Trajectory

_programs: dict = {}
_linear: dict[int, tuple[object, object]] = {}


def parameter_values(model: Model, fixed: dict[str, float] | None = None) -> Program:
    """The model's parameters as a Program (call it with overrides for floats);
    kept per model, so a design loop builds it once."""
    key = (id(model), tuple(sorted((fixed or {}).items())))
    hit = _programs.get(key)
    if hit is None or hit[0] is not model:
        hit = (model, parameter_program(model, fixed))
        _programs[key] = hit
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


def prefetch(model: Model, controller=None, *, inputs: dict | None = None,
             hardware=None) -> None:
    """Start compiling the closed loop with ``controller`` (its commands within
    ``hardware``'s actuator ranges), or the open loop with ``inputs``, in the
    background, before the operating point is known: the System does not depend on it
    (ū, ȳ and constant inputs are runtime slots)."""
    if controller is not None:
        system = closed_loop(model, controller, limits=continuous_limits(hardware, controller))
    else:
        given = {u.name: 0.0 for u in model.inputs}
        given.update(inputs or {})
        system = open_loop(model, {k: (0.0 if _constant(v) else v) for k, v in given.items()})
    prefetch_system(system)


def _constant(v) -> bool:
    return isinstance(v, (int, float)) or not getattr(v, "free_symbols", True)


_SIMULATION = dict(error=SolverError, hint="check the initial values and inputs for values where the model has none (a "
            "division by zero, a log or sqrt of a negative number)")


@stage("preparing the simulation", subject=of_model, **_SIMULATION)
def open_loop_plan(model: Model, *, initial: dict | None = None, inputs: dict | None = None,
                   op=None) -> BatchPlan:
    """The open-loop batch: every input given (constants are runtime slots, so a
    sweep may vary them), the initial state by name (numbers or expressions of the
    parameters; default x̄ with ``op``, else 0)."""
    opv = op.values if op is not None else {}
    given = dict(inputs or {})
    for u in model.inputs:
        if u.name not in given:
            given[u.name] = opv.get(u.name, 0.0)
    system = open_loop(model, given)
    prep = prepare(system)
    _check_names(model, initial or {}, set(model.state_names), "a state")
    # a disturbance given as a number holds its parameter slot there (a sweep may
    # still vary it); open_loop compiles in only expressions
    held = {d.name: as_float(given[d.name], {}, f"disturbance {d.name}")
            for d in model.disturbances if d.name in given and _constant(given[d.name])}
    if op is not None:
        # the plant starts at x̄: it is the plant x̄ is an equilibrium of (the
        # parameters and disturbances the operating point fixes), as in closed loop
        held = {**_op_overrides(op), **held}
    params = parameter_values(model, held)
    unknown = _unknown_values(model, op)
    fixed = list(unknown.items())
    varied, by_expression = [], []
    for u in model.inputs:
        key = f"u:{u.name}"
        if key in prep.index:
            varied.append(u.name)
            fixed.append((key, as_float(given[u.name], {}, f"input {u.name}")))
        else:
            by_expression.append(u.name)
    known = params.names | set(unknown) | {f"u:{u}" for u in varied}
    steps = []
    for name in model.state_names:
        step = value_step(name, (initial or {}).get(name, opv.get(name, 0.0)))
        missing = set(step[3]) - known
        if missing:
            raise ModelError(f"initial {name} uses {', '.join(sorted(missing))}, "
                             "which has no value")
        steps.append(step)
    return BatchPlan(model.name, system.layout(), tuple(sl.name for sl in system.slots),
                     params, tuple(fixed), tuple(unknown), tuple(varied), tuple(by_expression),
                     0, Program(tuple(steps)), None, (),
                     Program(tuple(value_step(f"t{i}", e)
                                   for i, e in enumerate(system.breakpoints))),
                     prep.library).with_engine(prep)


@stage("the simulation", subject=of_model, **_SIMULATION)
def simulate_batch(model: Model, parameter_sets: list[dict] | None = None, *, t_final: float,
                   initial: dict | None = None, inputs: dict | None = None, op=None,
                   t_eval=None, points: int = 1001, rtol: float = 1e-6, atol: float = 1e-9,
                   t0: float = 0.0, threads: int | None = None, progress=None,
                   options: core.Options | None = None, stats: dict | None = None
                   ) -> list[Trajectory]:
    """Open-loop runs, one per parameter set (a dict of parameter, unknown or constant
    input values overriding the nominal ones), all with one compiled right-hand side."""
    sets = [dict(s or {}) for s in (parameter_sets or [{}])]
    t_prep = time.perf_counter()
    plan = open_loop_plan(model, initial=initial, inputs=inputs, op=op)
    t_start = time.perf_counter()
    t = grid(t_final, t_eval, points, t0)
    opts = options or core.Options(rtol=rtol, atol=atol)
    out = plan.run(sets, t, opts, threads=threads, progress=progress, stats=stats)
    _stats(stats, plan, t_start - t_prep)
    return out


def _stats(stats, plan: BatchPlan, prepare_s: float) -> None:
    """Timings for benchmarks and the sweep's elapsed_s: batch_s is the batch alone,
    without code generation and compilation (prepare_s)."""
    if stats is not None:
        engine = plan._engine
        stats.update(prepare_s=prepare_s + getattr(engine, "seconds", 0.0),
                     compiled=getattr(engine, "compiled", False))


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


def _op_overrides(op) -> dict[str, float]:
    """The parameters and disturbances the operating point fixes: they make the
    nominal plant, the others derive as usual.  Found in file order, so a parameter
    derived from an override is no override itself, and up to a rounding error (the
    op's values come from SymPy, plan.evaluate's do not): a derived parameter taken
    for an override would be frozen, and not follow a sweep of the one it derives from."""
    base = parameter_values(op.model)
    fixed: dict[str, float] = {}

    def differs(name, v):
        return not math.isclose(base(fixed)[name], v, rel_tol=1e-13, abs_tol=1e-300)
    for p, v in op.parameter_values.items():
        if p.name in base.names and differs(p.name, v):
            fixed[p.name] = v
    for w in op.model.disturbance_names:      # op.parameter_values holds their nominal
        if differs(w, op.values[w]):
            fixed[w] = op.values[w]
    return fixed


def continuous_limits(hardware, controller) -> dict[str, tuple[float, float]] | None:
    """The actuator ranges a continuous closed loop saturates its commands to
    ({input: (min, max)}), from a Hardware; what only a sampled loop can run (a
    rate limit, a quantization, a sensor's resolution, a dead time, a sample time)
    is refused with the way to run it."""
    if hardware is None:
        return None
    sampled = [what for what, given in (
        ("a sample time", hardware.sampling is not None and not hardware.sampling.automatic),
        ("a rate limit", any(a.rate for a in hardware.actuators)),
        ("a command resolution", any(a.resolution for a in hardware.actuators)),
        ("a sensor resolution", bool(hardware.sensors)),
        ("a dead time", any(d.seconds for d in hardware.delays))) if given]
    if sampled:
        raise ModelError(f"the continuous closed loop saturates commands only; {sampled[0]} "
                         "needs the sampled-data loop",
                         hint="setpoint simulate (and setpoint.sim.sampled.simulate_sampled) "
                              "run it; a sweep runs the continuous loop: leave those keys out "
                              "to sweep the ideal one")
    limits = {a.input: (a.min, a.max) for a in hardware.actuators
              if a.saturates and a.input in controller.outputs}
    return limits or None


@stage("preparing the closed-loop simulation", subject=of_operating_point, **_SIMULATION)
def closed_loop_plan(op, controller, *, linear=False, hardware=None) -> BatchPlan:
    """The closed-loop batch around ``op``: the nominal controller (ū, ȳ and its
    matrices) on the plant (nonlinear, or its linearization with ``linear``), from
    x̄ with the controller state at 0; each command saturated to ``hardware``'s
    actuator range, if given."""
    model = op.model
    if getattr(controller, "sample_time", None):
        raise ModelError(f"a discrete controller (every {controller.sample_time:g}) runs in "
                         "the sampled-data loop, not the continuous one",
                         hint="setpoint simulate runs it (setpoint.sim.sampled.simulate_sampled)")
    lin = _linear_model(op, linear)
    system = closed_loop(model, controller, linear=lin,
                         limits=continuous_limits(hardware, controller))
    prep = prepare(system)
    opv = op.values
    params = parameter_values(model, _op_overrides(op))
    unknown = {u.name: opv[u.name] for u in model.unknowns}
    ybar = y_bar(op, lin)
    slots = list(unknown.items())
    for u in model.inputs:
        slots += [(f"ubar:{u.name}", opv[u.name]), (f"u:{u.name}", opv[u.name])]
    slots += [(f"ybar:{y}", ybar[y]) for y in model.output_names]
    nref = sum(1 for kind, _, _ in system.controller.sources if kind == "r")
    x0 = tuple(float(opv[nm]) for nm in model.state_names) + (0.0,) * controller.order
    return BatchPlan(model.name, system.layout(), tuple(sl.name for sl in system.slots),
                     params, tuple(slots), tuple(unknown), (), (), nref, None, x0,
                     tuple(map(float, controller_array(controller))), Program(()),
                     prep.library).with_engine(prep)


@stage("the closed-loop simulation", subject=of_operating_point, **_SIMULATION)
def closed_loop_batch(op, controller, *, references: list[float] | None = None,
                      parameter_sets: list[dict] | None = None, reference: float | None = None,
                      t_final: float, disturbance: dict | None = None, points: int = 1001,
                      t_eval=None, rtol: float = 1e-6, atol: float = 1e-9, linear=False,
                      threads: int | None = None, progress=None,
                      options: core.Options | None = None, stats: dict | None = None,
                      hardware=None) -> list[Trajectory]:
    """Closed-loop step responses from the operating point, one per reference and/or
    parameter set.  The controller (ū, ȳ and its matrices) is the nominal one; the
    plant takes each set's parameter values (unknowns stay at the operating point's)
    and starts at x̄ with the controller state at 0; the reference steps at t = 0.
    ``hardware``: its actuators' ranges saturate the commands (continuous_limits)."""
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
    for r in refs:
        ranges.REFERENCE.check(r)
    sets = [dict(s or {}) for s in (parameter_sets or [{}] * n_runs)]
    _check_names(model, disturbance or {}, set(model.disturbance_names), "a disturbance")
    t_prep = time.perf_counter()
    plan = closed_loop_plan(op, controller, linear=lin if lin is not None else False,
                            hardware=hardware)
    t_start = time.perf_counter()
    t = grid(t_final, t_eval, points)
    opts = options or core.Options(rtol=rtol, atol=atol)
    out = plan.run(sets, t, opts, references=refs, disturbance=disturbance, threads=threads,
                   progress=progress, stats=stats)
    _stats(stats, plan, t_start - t_prep)
    return out


def simulate_closed_loop(op, controller, *, reference: float, t_final: float,
                         parameters: dict | None = None, disturbance: dict | None = None,
                         points: int = 1001, t_eval=None, rtol: float = 1e-6,
                         atol: float = 1e-9, linear=False, hardware=None) -> Trajectory:
    """One closed-loop step response: nonlinear plant from x̄ (op.values), u = ū + δu,
    δy = y − ȳ, controller state from 0, reference step of ``reference`` at t = 0.
    ``linear=True`` uses the op's linearization (A, B, C, D) with the same controller."""
    return closed_loop_batch(op, controller, references=[reference],
                             parameter_sets=[parameters or {}], t_final=t_final,
                             disturbance=disturbance, points=points, t_eval=t_eval, rtol=rtol,
                             atol=atol, linear=linear, threads=1, hardware=hardware)[0]


def closed_loop_evaluator(op, controller, reference: float, output: str, ybar: float,
                          input_: str, *, disturbance: dict | None = None, **options):
    """δy, δu of a closed-loop run at any times inside it: the same run read there (the
    integrator's dense output), for refining step figures between samples
    (setpoint.response.step_figures' ``evaluate``).  NaN where the run fails."""
    ubar = op.values[input_]

    def evaluate(times):
        te = np.concatenate([[0.0], np.asarray(times, float)])
        tr = simulate_closed_loop(op, controller, reference=reference, t_final=float(te[-1]),
                                  t_eval=te, disturbance=disturbance, **options)
        if not tr.ok or tr.t.size != te.size:
            nan = np.full(te.size - 1, math.nan)
            return nan, nan
        return tr.outputs[output][1:] - ybar, tr.inputs[input_][1:] - ubar
    return evaluate
