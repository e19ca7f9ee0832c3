"""What a report shows that has to be computed, computed before it is written: the
design (or why there is none) and the nonlinear runs of its time, parametric and
phase sections.  ``setpoint.report`` takes a ``ReportInputs`` and computes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping


@dataclass(frozen=True)
class StudyRuns:
    """The model's [study]: each run (parameters, label, group) and its trajectory."""

    vary: Mapping[str, list]
    runs: tuple                      # setpoint.sim.study.Run, in order
    trajectories: tuple              # one Trajectory per run
    nominal: Mapping[str, float]     # the values the varied parameters leave


@dataclass(frozen=True)
class ReportInputs:
    """An analysis and everything computed from it that its report shows."""

    analysis: Any
    design: Any = None               # a Design, or None …
    no_design: str = ""              # … and then why ("the model has no [requirements]")
    time_run: Any = None             # the [simulation] run (a Trajectory), if asked for
    study: StudyRuns | None = None   # the [study] runs, if asked for
    phase: Any = None                # the [phase] portrait (a results.PhasePortrait)
    # The loop of a single-loop controller (report.loop.Loop: L, the closed loop, margins):
    # the design's, or without a design the model's [controller] (``source`` says which),
    # then with its linear step (report.loop.linear_step's figures).
    controller: Any = None
    source: str = ""
    loop: Any = None
    linear_step: dict | None = None


STAGES = 2          # the calls of ``stage`` in prepare


def prepare(analysis, design=None, *, stage: Callable[[str], None] = lambda name: None
            ) -> ReportInputs:
    """The report's inputs for ``analysis``: ``design`` when the caller has one, else the
    check of the model's [controller] or a new design (as ``setpoint design`` does), and
    the model's [simulation], [study] and [phase] runs."""
    stage("controller design and verification")
    why = ""
    if design is None:
        design, why = report_design(analysis)
    stage("simulations")
    return ReportInputs(analysis, design, why, _time_run(analysis), _study(analysis),
                        _phase(analysis), **_loop(analysis, design))


def design_loop(a, design):
    """The loop (report.loop.Loop) of a design's controller when it is a single loop
    (unity feedback, or inner and outer): what the loop figures draw; else None."""
    from .report import loop
    K = design.controller
    if K.discrete:
        # the s-plane figures are the continuous design's, before c2d (none for a
        # controller given in z)
        K = design.hardware.continuous_controller if design.hardware is not None else None
    single = K is not None and K.structure in ("unity", "inner-outer") \
        and K.transfer_function is not None and len(K.inputs) == 2
    return loop.controller_loop(a, K) if single else None


def _loop(a, design) -> dict:
    """The controller the report's loop figures show, its loop and (without a design,
    which has its own verification) its linear step."""
    from .report import loop
    if design is not None:
        return {"controller": design.controller, "source": "the design",
                "loop": design_loop(a, design)}
    if a.model.sections.controller is None:
        return {"source": "the model file has no [controller] section and no design is "
                          "available"}
    from .controller import from_model
    K = from_model(a.model, a.op.parameter_values)
    out = {"controller": K, "source": "the model file's [controller] section"}
    if not a.model.sections.hardware.ideal:
        return out          # sampled, delayed or limited: only a design verifies that loop
    return {**out, "loop": loop.controller_loop(a, K), "linear_step": loop.linear_step(a, K)}


def report_design(a):
    """The design (or the check of the model's own [controller]), or (None, why)."""
    from .errors import SetpointError
    from .workflow import design_controller
    if a.model.sections.requirements is None:
        return None, "the model has no [requirements] section"
    try:
        return design_controller(a), ""
    except SetpointError as exc:
        return None, f"the design failed: {exc.message}" + (f" (hint: {exc.hint})" if exc.hint else "")


def _time_run(a):
    from .sim import api
    model = a.model
    sim = model.sections.simulation
    if not sim.t_final or not (sim.input or sim.initial):
        return None
    return api.simulate(model, t_final=sim.t_final, initial=dict(sim.initial),
                        inputs=dict(sim.input), op=a.op, points=sim.points or 2001,
                        rtol=sim.rtol or 1e-8, atol=sim.atol or 1e-10)


def _study(a) -> StudyRuns | None:
    from .sim import api, study
    model = a.model
    st = model.sections.study
    if st is None or not st.vary:
        return None
    sim = model.sections.simulation
    vary = {k: list(v) for k, v in st.vary}
    runs = study.one_at_a_time(vary) if st.mode == "one-at-a-time" else study.grid(vary)
    nominal = dict(api.parameter_values(model)({}))
    nominal.update({u.name: a.op.values[u.name] for u in model.unknowns})
    inputs = dict(sim.input)
    for u in model.input_names:
        if u in inputs and not inputs[u].free_symbols:
            nominal[u] = float(inputs[u])
    trajs = api.simulate_batch(model, [dict(r.parameters) for r in runs],
                               t_final=sim.t_final or 10.0, initial=dict(sim.initial),
                               inputs=inputs, op=a.op, points=sim.points or 1001,
                               rtol=sim.rtol or 1e-8, atol=sim.atol or 1e-10)
    return StudyRuns(vary, tuple(runs), tuple(trajs), nominal)


def _phase(a):
    """The [phase] planes from the [phase] starts (no family of starts around them)."""
    spec = a.model.sections.phase
    if spec is None or not spec.planes:
        return None
    from .workflow import phase_portrait
    return phase_portrait(a, family=False, rtol=1e-8, atol=1e-10)
