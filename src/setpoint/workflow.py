"""The workflow as Python functions, with the command line's defaults and checks.

    import setpoint
    model = setpoint.load_model("examples/rov.toml")
    a = setpoint.analyze(model)
    d = setpoint.design_controller(a)          # checks the model's [controller]
    run = setpoint.simulate(d)                 # the closed loop with that controller
    run.to_pandas()

Each ``setpoint`` command is a thin layer over one of these functions: what the
command validates (a misspelt name, a controller for another model) the function
validates, and a default the command takes from the model file the function takes
too.  Nothing here is imported by ``import setpoint`` until it is used.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

if TYPE_CHECKING:                      # for the annotations only: keep the import light
    from .analysis import Analysis
    from .budget import Budget
    from .controller import Controller
    from .design.designer import Design
    from .model import Model
    from .results import PhasePortrait, Simulation, Sweep



def load_model(path: str | Path, *, budget: "Budget | None" = None) -> "Model":
    """Read, validate and derive a model file (TOML, ``docs`` model-format).

    Parameters
    ----------
    path : the model file.
    budget : CPU-time limits of the symbolic steps (setpoint.budget.Budget; default
        sized for the model).

    Returns
    -------
    Model : ẋ = f(x, u, w), y = h(x, u, w) with the file's sections.

    Raises
    ------
    ModelError : the file is missing, not TOML, or wrong (file:line, symbol, hint).

    Example
    -------
    >>> model = setpoint.load_model("examples/rov.toml")
    >>> model.state_names
    ['theta', "theta'", 'z']
    """
    from .modelfile import load_model as load
    return load(str(path), budget=budget)


def analyze(model: "Model", *, fixed: Mapping[str, float] | None = None,
            guess: Mapping[str, float] | None = None,
            budget: "Budget | None" = None) -> "Analysis":
    """Equilibrium, linearization, free evolution, stability and transfer functions,
    each stage with its derivation steps (``setpoint analyze``).

    Parameters
    ----------
    model : from load_model.
    fixed : operating-point values overriding the file's, by name (``--fix``).
    guess : starting values for a numeric equilibrium search.
    budget : CPU-time limits of the closed forms, ``Budget(scale=2)`` doubles them all
        (setpoint.budget; default: its limits sized for the model).

    Returns
    -------
    Analysis : ``.op``, ``.linear``, ``.free``, ``.transfer``; ``.tf(input, output)``.

    Raises
    ------
    ModelError : a name in ``fixed`` the model does not have (with did-you-mean).
    EquilibriumError, SolverError, SymbolicTimeout : the stage that failed, and why.

    Example
    -------
    >>> a = setpoint.analyze(model, fixed={"theta": 0.5})
    >>> a.tf("F", "y").poles
    """
    from .analysis import analyze as run
    return run(model, fixed=dict(fixed) if fixed else None,
               guess=dict(guess) if guess else None, budget=budget)


def design_controller(analysis: "Analysis", *, controller: Any = None, design: bool = False,
                      max_bandwidth: float | None = None, max_control: float | None = None,
                      max_step: float | None = None, disturbance_step: float | None = None,
                      stage: Callable[[str], None] | None = None,
                      step_definition: str = "setpoint",
                      sample_time: float | str | None = None,
                      structure: str | None = None) -> "Design":
    """Requirements → specifications → controller → verification on the linear and the
    nonlinear model (``setpoint design``).  As the command does, a model with a
    ``[controller]`` section has that controller checked; designing is asked for.

    Parameters
    ----------
    analysis : from analyze (of a model with ``[requirements]``).
    controller : a controller to check instead: a Controller, a python-control
        or SciPy LTI object, a transfer function in s as text ("12*(s+0.5)/(s*(s+5))"),
        or a ``setpoint design --json`` document (see setpoint.controller.as_controller).
    design : design a new controller even when the model has a ``[controller]``.
    sample_time : a discrete controller every this many time units, or "auto" (propose
        one from the loop's bandwidth); overrides ``[controller] sample_time``.
    structure : "pid" restricts the designer to PIDs with a derivative filter.
    max_bandwidth, max_control, max_step : bounds overriding ``[requirements]``.
    disturbance_step : the disturbance step amplitude (default: 10 % of its nominal value).
    stage : called with each stage's name as it begins (a progress display).
    step_definition : how step figures are read, "setpoint" or "matlab" (stepinfo's);
        docs/step-figures.md.

    Returns
    -------
    Design : ``.meets``, ``.verdict``, ``.controller``, ``.margins``, ``.linear``,
    ``.nonlinear``; ``.to_json()`` is the setpoint.design/1 document.

    Raises
    ------
    ModelError : no ``[requirements]``; a controller for other signals; controller
        together with design=True.
    DesignError : no controller structure applies.

    Example
    -------
    >>> d = setpoint.design_controller(a, design=True)
    >>> d.meets, d.margins.phase_margin
    """
    from .controller import as_controller, check_fits, from_model
    from .design.designer import design as run
    from .design.specs import Limits
    from .errors import ModelError

    model = analysis.model
    K = None
    if controller is not None:
        if design:
            raise ModelError("a controller to check and design=True exclude each other",
                             hint="drop controller= to design one, or design=True to check it")
        K = as_controller(controller, model, analysis.op.parameter_values)
        check_fits(model, K)
    elif model.sections.controller is not None and not design:
        K = from_model(model, analysis.op.parameter_values)
    req = model.sections.requirements

    def bound(given, name):
        return given if given is not None else (getattr(req, name) if req else None)
    limits = Limits(bound(max_bandwidth, "max_bandwidth"), bound(max_control, "max_control"),
                    bound(max_step, "max_step"))
    return run(analysis, limits=limits, controller=K, disturbance_step=disturbance_step,
               stage=stage, step_definition=step_definition,
               hardware=with_sample_time(model.sections.hardware, sample_time),
               structure=structure)


def with_sample_time(hardware, sample_time: float | str | None):
    """The model's hardware with the sample time asked for (a number, or "auto"); the
    discretization and computation delay stay the file's."""
    from dataclasses import replace

    from .errors import ModelError
    from .hardware import Sampling
    if sample_time is None:
        return hardware
    if sample_time == "auto":
        ts = None
    elif isinstance(sample_time, (int, float)) and not isinstance(sample_time, bool):
        ts = float(sample_time)
    else:
        raise ModelError(f"sample_time must be a number or \"auto\", got {sample_time!r}",
                         symbol="sample_time", hint="--sample-time 0.1, or --sample-time auto")
    s = hardware.sampling
    return replace(hardware, sampling=Sampling(ts, s.method if s else "tustin",
                                               s.computation_delay if s else 0))


# ------------------------------------------------------------------ simulation
def _parts(subject) -> tuple["Model", Any, Any]:
    """(model, analysis or None, design or None) of what the caller gave."""
    from .analysis import Analysis
    from .model import Model
    if isinstance(subject, Model):
        return subject, None, None
    if isinstance(subject, Analysis):
        return subject.model, subject, None
    a = getattr(subject, "analysis", None)
    if isinstance(a, Analysis) and hasattr(subject, "controller"):
        return a.model, a, subject
    raise TypeError(f"expected a Model, an Analysis or a Design, got {type(subject).__name__}")


def operating_point(model: "Model", *, required: bool, analysis=None):
    """The operating point the runs start from: the analysis's; else found, for the
    closed loop always, for the open loop only if the model asks for one."""
    if analysis is not None:
        return analysis.op
    from .equilibrium import find_operating_point
    spec = model.sections.operating
    if not required and not (spec.fixed or spec.solve or model.unknowns):
        return None
    return find_operating_point(model)


def closed_loop_horizon(model: "Model") -> float:
    """The model's t_final, else five settling times (docs/reference/json-output.md), else 10."""
    req = model.sections.requirements
    if model.sections.simulation.t_final:
        return model.sections.simulation.t_final
    if req and req.settling_time:
        return 5 * req.settling_time
    return 10.0


def step_signals(model: "Model", op, controller) -> tuple[str, float, str, float]:
    """What a closed-loop step response is read on: the controlled output and ȳ (the
    requirements' output, else the first), the plant input the controller drives
    and ū (its first output): "settled" needs both at rest (setpoint.response)."""
    from .sim import api
    req = model.sections.requirements
    out = req.output if req and req.output else model.output_names[0]
    u = controller.outputs[0]
    return out, api.y_bar(op)[out], u, op.values[u]


def tolerances(model: "Model", rtol: float | None, atol: float | None) -> tuple[float, float]:
    """The given tolerances, else the model's [simulation] ones, else 1e-6 and 1e-9."""
    from .errors import ModelError
    sim = model.sections.simulation
    rtol = rtol if rtol is not None else (sim.rtol or 1e-6)
    atol = atol if atol is not None else (sim.atol or 1e-9)
    if not (0 < rtol < 1 and atol > 0):
        raise ModelError(f"tolerances must be 0 < rtol < 1 and atol > 0 (got {rtol}, {atol})",
                         hint="e.g. rtol=1e-6, atol=1e-9 (--rtol 1e-6 --atol 1e-9), or fix "
                              "[simulation] rtol/atol")
    return rtol, atol


def parameter_names(model: "Model") -> list[str]:
    """What a run may override: the parameters and the unknowns."""
    return [p.name for p, _ in model.parameters] + [u.name for u in model.unknowns]


def loop_controller(model: "Model", analysis, design, controller):
    """The controller a closed loop runs: the one given, the design's, or the model's
    [controller]."""
    from .controller import as_controller, check_fits, from_model
    values = analysis.op.parameter_values if analysis is not None else None
    if controller is not None:
        K = as_controller(controller, model, values)
        check_fits(model, K)
        return K
    if design is not None:
        return design.controller
    return from_model(model, values)


def simulate(subject: "Model | Analysis | Design", *, controller: Any = None,
             closed_loop: bool | None = None,
             reference: float | None = None, linear: bool = False,
             t_final: float | None = None, initial: Mapping | None = None,
             inputs: Mapping | None = None, parameters: Mapping[str, float] | None = None,
             points: int | None = None, rtol: float | None = None,
             atol: float | None = None, step_definition: str = "setpoint") -> "Simulation":
    """One run of the nonlinear model (``setpoint simulate``).

    Closed loop when ``subject`` is a Design, a ``controller`` is given or
    ``closed_loop=True`` (then the model's ``[controller]``): from the operating point,
    a step of ``reference`` (default requirements.reference) at t = 0.  Open loop
    otherwise: ``initial`` states and ``inputs`` (numbers, or SymPy expressions of
    ``setpoint.expr.TIME``) over the model's ``[simulation]`` values.

    Parameters
    ----------
    subject : a Model, an Analysis (its operating point) or a Design (its controller).
    controller : as for design_controller (a Controller, python-control or SciPy
        LTI, a transfer function in s, a design document).
    linear : the linearized plant instead of the nonlinear one (closed loop).
    t_final, points, rtol, atol : default the model's [simulation] (closed loop: five
        settling times), 1001 points, 1e-6 and 1e-9.
    parameters : parameter (or unknown) values overriding the nominal ones.
    step_definition : how the closed loop's step figures are read, "setpoint" (refined
        by the integrator's dense output) or "matlab" (stepinfo's); docs/step-figures.md.

    Returns
    -------
    Simulation : ``.t``, ``sim["theta"]``, ``.figures`` (closed loop), ``.to_numpy()``,
    ``.to_pandas()``, ``.to_json()`` (setpoint.simulation/1).

    Raises
    ------
    ModelError : an unknown parameter, state or input name; closed-loop options
        (reference, linear) for an open loop; no controller to close the loop with.
    SolverError : the operating point cannot be found.

    Example
    -------
    >>> run = setpoint.simulate(design, reference=0.5)
    >>> run.figures["settling_time"], run.figures["meets"]
    """
    from . import expr as ex
    from .errors import ModelError
    from .results import Simulation
    from .sim import api as sim
    from .sim import sampled as sampled_loop
    from .response import check_definition, meets, step_figures
    from .sim.prepared import backend

    model, analysis, design = _parts(subject)
    check_definition(step_definition)
    closed = bool(closed_loop) if closed_loop is not None else (
        controller is not None or design is not None)
    if not closed and (controller is not None or reference is not None or linear):
        raise ModelError("controller, reference and linear apply to the closed loop only",
                         hint="pass closed_loop=True (or drop them for an open-loop run)")
    ex.check_names(model.name, parameters or {}, parameter_names(model), option="parameter",
                what="a parameter", plural="parameters")
    spec = model.sections.simulation
    rtol, atol = tolerances(model, rtol, atol)
    parameters = dict(parameters or {})
    points = points or spec.points or 1001
    values = dict(sim.parameter_values(model)(parameters))
    if closed:
        if initial or inputs:
            raise ModelError("initial and inputs apply to the open loop only: a closed-loop run "
                             "starts at the operating point",
                             hint="change the plant with parameters= instead")
        op = operating_point(model, required=True, analysis=analysis)
        K = loop_controller(model, analysis, design, controller)
        req = model.sections.requirements
        reference = reference if reference is not None else (req.reference if req else 1.0)
        out, ybar, u, ubar = step_signals(model, op, K)
        # the model's hardware: a sampled controller runs in the sampled-data loop, an
        # actuator range saturates a continuous one (the linearized loop stays ideal)
        hardware = None if linear else model.sections.hardware
        sampled = hardware is not None and sampled_loop.runs_sampled(K, hardware)
        horizon = t_final or closed_loop_horizon(model)
        options = dict(parameters=parameters, rtol=rtol, atol=atol)
        if sampled and not K.discrete:
            # the discrete controller the design verifies for this C(s) (its c2d,
            # prewarped at the crossover), not a second discretization
            from .design.hardware_loop import delivered_controller
            K = delivered_controller(analysis or analyze(model), K, hardware)
        if sampled:
            run = sampled_loop.simulate_sampled(op, K, hardware, reference=reference,
                                                t_final=horizon, points=points,
                                                **options).trajectory
            evaluate = sampled_loop.sampled_evaluator(op, K, hardware, reference, out, ybar,
                                                      u, **options)
        else:
            run = sim.simulate_closed_loop(op, K, reference=reference, t_final=horizon,
                                           points=points, linear=linear, hardware=hardware,
                                           **options)
            evaluate = sim.closed_loop_evaluator(op, K, reference, out, ybar, u, linear=linear,
                                                 hardware=hardware, **options)
        band = req.settling_band if req else 0.02
        figures = {}
        if run.ok:
            f = step_figures(run.t, run.outputs[out] - ybar, run.inputs[u] - ubar,
                             amplitude=reference, band=band, definition=step_definition,
                             evaluate=evaluate)
            figures = {**f.as_dict(), "meets": meets(f, req)}
        kind = "linearized" if linear else ("sampled-data" if sampled else "nonlinear")
        return Simulation(model, run, True, f"{model.name}: {kind} closed loop, reference step "
                          f"{reference:g}", linear, reference, out, ybar, band, figures,
                          backend(), values)
    ex.check_names(model.name, initial or {}, model.state_names, option="initial", what="a state",
                plural="states")
    ex.check_names(model.name, inputs or {}, model.input_names + model.disturbance_names,
                option="input", what="an input", plural="inputs")
    op = operating_point(model, required=False, analysis=analysis)
    given_inputs = {**dict(spec.input), **dict(inputs or {})}
    run = sim.simulate(model, t_final=t_final or spec.t_final or 10.0,
                       initial={**dict(spec.initial), **dict(initial or {})},
                       inputs=given_inputs, parameters=parameters, op=op, points=points,
                       rtol=rtol, atol=atol)
    title = f"{model.name}: open loop, " + ", ".join(
        f"{k} = {ex.to_text(ex.as_sympy(v))}" for k, v in given_inputs.items())
    return Simulation(model, run, False, title, backend=backend(), values=values)


# ------------------------------------------------------------------ studies
def sweep_plan(model: "Model", *, closed_loop: bool, controller=None, analysis=None,
               parameters: Mapping[str, float] | None = None, inputs: Mapping | None = None,
               initial: Mapping | None = None):
    """The batch a sweep runs (setpoint.sim.plan.BatchPlan), and what it varies around:
    (plan, nominal values by name, the operating point).  ``controller``: the loop's
    (closed loop); inputs and initial states: over the model's [simulation] (open)."""
    from .sim import api
    spec = model.sections.simulation
    hardware = model.sections.hardware     # an actuator's range saturates the loop
    if closed_loop:
        # the compiler runs while the equilibrium is found
        api.prefetch(model, controller, hardware=hardware)
    else:
        inputs = {**dict(spec.input), **dict(inputs or {})}
        api.prefetch(model, inputs=inputs)
    op = operating_point(model, required=closed_loop, analysis=analysis)
    if closed_loop:
        plan = api.closed_loop_plan(op, controller, hardware=hardware)
    else:
        plan = api.open_loop_plan(model, initial={**dict(spec.initial), **dict(initial or {})},
                                  inputs=inputs, op=op)
    # what a sweep varies and a Monte Carlo perturbs around: the plan's own values (the
    # parameters with the operating point's overrides and held disturbances, the
    # unknowns, the constant inputs), the given parameter values first
    values = plan.values(dict(parameters or {}))
    nominal = {k: values[k] for k in plan.parameters.names | set(plan.unknowns)}
    nominal.update({u: values[f"u:{u}"] for u in plan.varied_inputs})
    return plan, nominal, op


def study_runs(nominal: Mapping[str, float], model_name: str, *, vary=None, mode=None,
               samples=None, perturb=None, seed: int = 0, distribution: str = "uniform",
               option: str = "vary"):
    """(runs, mode): one at a time or a grid over ``vary``, or a Monte Carlo of
    ``samples`` perturbing ``perturb`` (name: fraction); names checked against the
    values a run can set."""
    from . import expr as ex
    from .errors import ModelError
    from .sim import study
    known = sorted(nominal)
    if samples is not None or perturb:
        if not samples or not perturb:
            raise ModelError("Monte Carlo needs both samples and perturb",
                             hint="e.g. samples=100, perturb={'M': 0.1} "
                                  "(--samples 100 --perturb M=0.1: ±10 % of M)")
        ex.check_names(model_name, perturb, known, option="perturb", what="a parameter",
                    plural="names you can vary")
        return study.monte_carlo(dict(nominal), dict(perturb), samples, seed,
                                 distribution), "monte-carlo"
    if not vary:
        raise ModelError(f"{model_name} has no [study] section",
                         hint="give vary={'NAME': [v1, v2]} (--vary NAME=v1,v2,...) or "
                              "samples=N with perturb={'NAME': fraction}")
    ex.check_names(model_name, vary, known, option=option, what="a name a run can set",
                plural="names you can vary")
    mode = mode or "one-at-a-time"
    if mode not in ("one-at-a-time", "grid"):
        raise ModelError(f"unknown sweep mode {mode!r}", hint="one-at-a-time or grid")
    return (study.one_at_a_time(vary) if mode == "one-at-a-time" else study.grid(vary)), mode


def sweep(subject: "Model | Analysis | Design",
          vary: Mapping[str, Sequence[float]] | None = None, *,
          mode: str | None = None, samples: int | None = None,
          perturb: Mapping[str, float] | None = None, seed: int = 0,
          distribution: str = "uniform", controller: Any = None,
          closed_loop: bool | None = None, reference: float | None = None,
          parameters: Mapping[str, float] | None = None, inputs: Mapping | None = None,
          initial: Mapping | None = None, t_final: float | None = None,
          points: int | None = None, rtol: float | None = None, atol: float | None = None,
          threads: int | None = None) -> "Sweep":
    """A parametric study or a Monte Carlo on one compiled right-hand side
    (``setpoint sweep``).

    Parameters
    ----------
    subject : a Model, an Analysis or a Design (closed loop with its controller).
    vary : values per name ({"M": [800, 1000, 1200]}); default the model's [study].
    mode : "one-at-a-time" (default: each name alone, the others nominal) or "grid".
    samples, perturb, seed, distribution : Monte Carlo instead: each name of
        ``perturb`` times (1 + δ), δ uniform in ±fraction (or normal, σ = fraction).
    controller, closed_loop, reference : as for simulate.
    parameters, inputs, initial, t_final, points, rtol, atol : as for simulate.

    Returns
    -------
    Sweep : ``.runs``, ``.table()``, ``.to_pandas()``, ``.to_json()`` (setpoint.sweep/1)
    of every run; ``.trajectories`` and ``.array("theta")`` (drawn runs × t) of the
    runs a figure draws (all of a study of up to 300).  Like ``setpoint sweep``, it
    runs in chunks and keeps a few numbers a run, not every trajectory.

    Raises
    ------
    ModelError : an unknown name; no [study] and no vary; half a Monte Carlo.

    Example
    -------
    >>> s = setpoint.sweep(design, samples=50, perturb={"m": 0.1})
    >>> s.to_pandas()["settling_time"].max()
    """
    import time

    from . import expr as ex
    from .errors import ModelError
    from .results import Sweep
    from .sim import api, collect, study
    from .sim.core import Options
    from .sim.plan import grid

    t_start = time.perf_counter()
    model, analysis, design = _parts(subject)
    closed = bool(closed_loop) if closed_loop is not None else (
        controller is not None or design is not None)
    if not closed and (controller is not None or reference is not None):
        raise ModelError("controller and reference apply to the closed loop only",
                         hint="pass closed_loop=True (or drop them for an open-loop study)")
    ex.check_names(model.name, parameters or {}, parameter_names(model), option="parameter",
                what="a parameter", plural="parameters")
    K = loop_controller(model, analysis, design, controller) if closed else None
    plan, nominal, op = sweep_plan(model, closed_loop=closed, controller=K, analysis=analysis,
                                   parameters=parameters, inputs=inputs, initial=initial)
    spec = model.sections.study
    if vary is None and samples is None and not perturb and spec and spec.vary:
        vary, mode = {k: list(v) for k, v in spec.vary}, mode or spec.mode
    runs, mode = study_runs(nominal, model.name, vary=vary, mode=mode, samples=samples,
                            perturb=perturb, seed=seed, distribution=distribution)
    rtol, atol = tolerances(model, rtol, atol)
    req = model.sections.requirements
    out, ybar, u, ubar = None, 0.0, None, 0.0
    if closed:
        reference = reference if reference is not None else (req.reference if req else 1.0)
        out, ybar, u, ubar = step_signals(model, op, K)
    horizon = closed_loop_horizon(model) if closed else (model.sections.simulation.t_final
                                                          or 10.0)
    t = grid(t_final or horizon, None, points or model.sections.simulation.points or 1001)
    t_ready = time.perf_counter()
    report = study.Report(closed, out, ybar, reference, req, u, ubar)
    keep = collect.figure_keep(plan.layout, out, closed, mode, len(runs))
    stream = collect.open_stream(plan, runs, dict(parameters or {}), t,
                                 Options(rtol=rtol, atol=atol), report, keep, threads=threads)
    names = list(runs.names) if mode == "monte-carlo" else list(vary)
    columns = study.Columns(names, tuple(plan.layout.state_names[:plan.layout.n_plant]), closed)
    got = collect.collect(stream, study.Collector(keep, t), [columns.add])
    head = {"schema": "setpoint.sweep/1", "model": plan.model_name,
            "time_unit": model.time_unit or "s", "mode": mode, "closed_loop": closed}
    tail = collect.tail(stream, got, len(runs), t_start, t_ready, closed, reference)
    pv = api.parameter_values(model)
    values = tuple(pv({k: v for k, v in r.parameters.items() if k in pv.names})
                   for r, _ in got.kept)
    return Sweep(model, mode, closed, runs, columns, tuple(got.drawn),
                 tuple(tr for _, tr in got.kept), head, tail, t, reference, out, ybar,
                 req.settling_band if req else 0.02, dict(vary or {}), dict(perturb or {}),
                 values, got.bands.summary() if got.bands is not None else None)


def phase_planes(model: "Model", planes=None, option: str = "plane") -> list[tuple[str, ...]]:
    """The planes asked for, else the model's [phase] ones, else the whole state space
    of a 2- or 3-state model; each two or three states of the model (``option``: how
    the caller names them, for the errors)."""
    from . import expr as ex
    from .errors import ModelError
    spec = model.sections.phase
    states = model.state_names
    out = [tuple(p) for p in (planes or (spec.planes if spec else ()))]
    if not out and len(states) in (2, 3):
        out = [tuple(states)]           # the whole state space is the one portrait
    if not out:
        raise ModelError(f"{model.name} has {len(states)} states and no [phase] planes",
                         hint=f"give {option} \"{','.join(states[:2])}\" (two or three of "
                              + ", ".join(states) + "), or add [phase] planes to the model")
    for pl in out:
        if len(pl) not in (2, 3):
            raise ModelError(f"{option} {','.join(pl)}: {len(pl)} name"
                             f"{'' if len(pl) == 1 else 's'}; a plane needs two states "
                             "(three for a phase space)",
                             hint=f"e.g. {option} \"{','.join(states[:2])}\"; states: "
                                  + ", ".join(states))
        bad = next((a for a in pl if a not in states), None)
        if bad is not None:
            guess = ex.suggest(bad, states)
            raise ModelError(f"{option} {','.join(pl)}: {bad!r} is not a state of "
                             f"{model.name}", symbol=bad,
                             hint=(f"did you mean {guess!r}? " if guess else "")
                             + "states: " + ", ".join(states))
    return out


def _phase_starts(model, starts, initial, values, reference, family: bool) -> list[dict]:
    """The initial states as numbers: the given ones (else the model's [phase] or
    [simulation] ones), each with ``initial`` applied, and with ``family`` also 0.5× and
    1.5× their deviation from the reference point."""
    from . import expr as ex
    from .sim.prepared import as_float
    spec, sim = model.sections.phase, model.sections.simulation
    given = [dict(s) for s in (starts or (spec.initial if spec else ()))]
    for s in list(given) + [dict(initial or {})]:
        ex.check_names(model.name, s, model.state_names, option="start", what="a state",
                       plural="states")
    if not given:
        given = [dict(sim.initial)] if sim.initial else [{model.state_names[0]: 0.1}]
    numeric = [{k: float(as_float(v, values, k)) for k, v in {**s, **dict(initial or {})}.items()}
               for s in given]
    if family:
        fam = [{k: reference.get(k, 0.0) + scale * (v - reference.get(k, 0.0))
                for k, v in s.items()} for s in numeric for scale in (0.5, 1.5)]
        numeric += [f for f in fam if f not in numeric]
    return numeric


def phase_portrait(subject: "Model | Analysis", planes: Sequence[Sequence[str]] | None = None, *,
                   starts: Sequence[Mapping] | None = None, initial: Mapping | None = None,
                   family: bool = True, inputs: Mapping | None = None,
                   parameters: Mapping[str, float] | None = None,
                   t_final: float | None = None, points: int | None = None,
                   rtol: float | None = None, atol: float | None = None) -> "PhasePortrait":
    """Trajectories of the nonlinear model on phase planes, with the vector field and
    the equilibria of each plane (``setpoint phase``).

    Parameters
    ----------
    subject : a Model or an Analysis.
    planes : two (or three) states each, e.g. [("theta", "theta'")]; default the
        model's [phase] planes.
    starts : initial states, one dict each; default the model's [phase] initial states.
    initial : values applied to every start.
    family : also start from 0.5× and 1.5× each start's deviation from the operating point.
    inputs, parameters, t_final, points, rtol, atol : as for simulate (points 4001).

    Returns
    -------
    PhasePortrait : ``.planes`` (axes, equilibria, isolated), ``.runs``, ``.figures()``,
    ``.to_json()`` (setpoint.phase/1).

    Raises
    ------
    ModelError : a plane of other than two or three states, or a name not a state.

    Example
    -------
    >>> p = setpoint.phase_portrait(model, [("theta", "theta'")])
    >>> p.planes[0].equilibria
    """
    from . import expr as ex
    from .sim import api
    from .sim.phase import box, equilibria, field_function
    from .results import PhasePlane, PhasePortrait

    model, analysis, _ = _parts(subject)
    chosen = phase_planes(model, planes)
    ex.check_names(model.name, parameters or {}, parameter_names(model), option="parameter",
                   what="a parameter", plural="parameters")
    ex.check_names(model.name, inputs or {}, model.input_names + model.disturbance_names,
                   option="input", what="an input", plural="inputs")
    spec, sim = model.sections.phase, model.sections.simulation
    rtol, atol = tolerances(model, rtol, atol)
    parameters = dict(parameters or {})
    values = api.parameter_values(model)(parameters)
    op = operating_point(model, required=False, analysis=analysis)
    reference = dict(op.values) if op is not None else {}
    # the vector field needs the unknowns too (F_L of the ROV): the operating point's
    # values, as the simulation uses, unless a parameter overrides one
    values = {**{u.name: reference[u.name] for u in model.unknowns}, **values,
              **{k: v for k, v in parameters.items() if k not in values}}
    given_inputs = {**dict(spec.input if spec and spec.input else sim.input), **dict(inputs or {})}
    numeric = _phase_starts(model, starts, initial, values, reference, family)
    t_final = t_final or (spec.t_final if spec and spec.t_final else None) or sim.t_final or 10.0
    runs = []
    for s in numeric:
        runs += api.simulate_batch(model, [parameters], t_final=t_final, initial=s,
                                   inputs=given_inputs, op=op, points=points or 4001,
                                   rtol=rtol, atol=atol, threads=1)
    labels = [", ".join(f"{k}₀ = {v:.4g}" for k, v in s.items()) for s in numeric]
    drawn = [r for r in runs if len(r.t) > 1]
    # an input not given holds its operating-point value (ū), as the runs and the field do
    in_text = ", ".join([f"{k} = {ex.to_text(ex.as_sympy(v))}" for k, v in given_inputs.items()]
                        + [f"{u.name} = {reference.get(u.name, 0.0):.4g}"
                           + (" (ū)" if u.name in reference else "")
                           for u in model.inputs if u.name not in given_inputs])
    out = []
    for pl in chosen:
        F = field_function(model, pl, reference, given_inputs, values)
        eq, singular = (equilibria(model, pl, F, [(lo - 1e-9, hi + 1e-9)   # the drawn area
                                                  for lo, hi in box(drawn, pl)])
                        if drawn else ([], False))
        title = (f"{model.name}: phase {'plane' if len(pl) == 2 else 'space'} ({', '.join(pl)}), "
                 + (f"{in_text}, " if in_text else "") + f"{t_final:g} {model.time_unit}")
        others = [s for s in model.state_names if s not in pl]
        if len(pl) == 2 and others:
            title += "\nfield with " + ", ".join(f"{s} = {reference.get(s, 0.0):.3g}"
                                                 for s in others)
        out.append(PhasePlane(pl, title, F if len(pl) == 2 else None,
                              tuple(tuple(map(float, e)) for e in eq), not singular))
    return PhasePortrait(model, tuple(out), tuple(runs), tuple(numeric), tuple(labels), in_text,
                         t_final)


# ------------------------------------------------------------------ report
def write_report(subject: "Model | Analysis | Design", directory: str | Path, *,
                 controller: Any = None,
                 force: bool = False, stage: Callable[[str], None] | None = None
                 ) -> list[Path]:
    """The whole workflow written up in ``directory``: report.html, report.tex,
    report.md, the figures and the MATLAB/Octave script (``setpoint report``).

    Parameters
    ----------
    subject : a Model (analysed and designed here), an Analysis (designed here, or
        its model's [controller] checked, as the command does) or a Design (written up
        as it is).
    directory : created if missing.
    controller : check this controller in the report instead (as for design_controller).
    force : overwrite an existing report.

    Returns
    -------
    list[Path] : the files written.

    Raises
    ------
    OutputExistsError : a report is already there and force is False (nothing written).

    Example
    -------
    >>> setpoint.write_report(design, "rov-report")
    """
    from . import reportinputs
    from ._files import check_directory
    from .report import build

    check_directory(directory, force)           # before the (long) computation
    model, analysis, design = _parts(subject)
    if controller is not None:
        if design is not None:
            raise _error("a Design and a controller to check exclude each other",
                         "pass the Analysis with controller=, or the Design alone")
        analysis = analysis or analyze(model)
        design = design_controller(analysis, controller=controller)
    stage = stage or (lambda name: None)
    inputs = reportinputs.prepare(analysis or analyze(model), design, stage=stage)
    built = build.build(inputs, stage=stage)
    return build.write(built, directory, force=force)


def _error(message: str, hint: str):
    from .errors import ModelError
    return ModelError(message, hint=hint)
