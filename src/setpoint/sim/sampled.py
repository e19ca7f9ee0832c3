"""The sampled-data closed loop: the continuous nonlinear plant in the compiled
core, a discrete controller updated every Ts with a zero-order hold, the
actuator's and sensor's limits, an optional computation delay and exact dead
times (sampled.c says what happens at each instant).

This is how a controller that goes to hardware is verified: the plant is the
open-loop System of sim.system (every input a runtime slot), so the loop runs on
the same generated plant code as every other simulation, and the generated C
controller of setpoint.export computes the same commands sample by sample.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, replace

import numpy as np

from .._stage import of_operating_point, stage
from ..errors import ModelError, SolverError
from ..hardware import Hardware
from . import core
from .plan import grid
from .trajectory import Trajectory, from_raw

ANTI_WINDUP = ("back-calculation", "conditional")


@dataclass(frozen=True, eq=False)
class DiscreteLaw:
    """A discrete controller as the loop runs it: every ``dt``, with v = [r; δy],
    x[k+1] = A x[k] + B v[k] and δu[k] = C x[k] + D v[k]; ``inputs`` name v's
    entries (references "r", then measured outputs), ``outputs`` the commands."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    dt: float

    def __post_init__(self) -> None:
        n = np.asarray(self.A).reshape(-1).size
        order = math.isqrt(n)
        m, p = len(self.inputs), len(self.outputs)
        for name, shape in (("A", (order, order)), ("B", (order, m)), ("C", (p, order)),
                            ("D", (p, m))):
            arr = np.array(getattr(self, name), dtype=float).reshape(shape)
            if not np.all(np.isfinite(arr)):
                raise ModelError(f"the discrete controller's {name} has non-finite entries")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ModelError(f"the controller's sample time must be positive, got {self.dt!r}")

    @property
    def order(self) -> int:
        return self.A.shape[0]


def discretize(controller, sample_time: float, method: str = "tustin", *,
               prewarp: float | None = None) -> DiscreteLaw:
    """A continuous controller's discrete equivalent (setpoint.lti.discrete.c2d: tustin,
    prewarped at ``prewarp`` rad per time unit when given; zoh; matched for a SISO one)."""
    from ..errors import LinearSystemError
    from ..lti.discrete import c2d
    from ..lti.state_space import StateSpace
    A, B, C, D, inputs, outputs = controller_matrices(controller)
    try:
        sd = c2d(StateSpace(A, B, C, D), sample_time, method, prewarp=prewarp)
    except LinearSystemError as exc:
        raise ModelError(f"discretizing the controller: {exc.message}", hint=exc.hint) from None
    return DiscreteLaw(sd.A, sd.B, sd.C, sd.D, inputs, outputs, float(sample_time))


def controller_matrices(controller):
    """(A, B, C, D, inputs, outputs) of a controller: the one place that reads them
    (a Controller, holding an lti.StateSpace as ``system``)."""
    sys_ = getattr(controller, "system", controller)
    try:
        mats = [np.atleast_2d(np.asarray(getattr(sys_, k), float)) for k in "ABCD"]
    except AttributeError:
        raise ModelError(f"a {type(controller).__name__} is no state-space controller",
                         hint="give a Controller or a DiscreteLaw") from None
    inputs = tuple(getattr(controller, "inputs", None) or getattr(sys_, "inputs"))
    outputs = tuple(getattr(controller, "outputs", None) or getattr(sys_, "outputs"))
    n = mats[0].shape[0] if mats[0].size else 0
    A = mats[0].reshape(n, n)
    B = mats[1].reshape(n, len(inputs))
    C = mats[2].reshape(len(outputs), n)
    D = mats[3].reshape(len(outputs), len(inputs))
    return A, B, C, D, inputs, outputs


def as_law(controller, hardware: Hardware) -> DiscreteLaw:
    """The discrete law the loop runs: a DiscreteLaw as it is (its dt must be the
    hardware's sample time, if any), a continuous controller discretized at the
    hardware's sample time by its method."""
    sampling = hardware.sampling
    ts = sampling.sample_time if sampling is not None else None
    if isinstance(controller, DiscreteLaw):
        if ts is not None and not math.isclose(ts, controller.dt, rel_tol=1e-12):
            raise ModelError(f"the controller runs every {controller.dt:g}, the hardware "
                             f"samples every {ts:g}", symbol="sample_time",
                             hint="discretize the controller at the hardware's sample time")
        return controller
    # a discrete controller: an lti system's dt, a Controller's sample_time
    dt = getattr(controller, "dt", None) or getattr(controller, "sample_time", None)
    if dt:
        A, B, C, D, ins, outs = controller_matrices(controller)
        return as_law(DiscreteLaw(A, B, C, D, ins, outs, float(dt)), hardware)
    if ts is None:
        raise ModelError("a sampled-data simulation needs a sample time",
                         symbol="sample_time",
                         hint="set [controller] sample_time, or give a discrete controller")
    return discretize(controller, ts, sampling.method)


def runs_sampled(controller, hardware: Hardware) -> bool:
    """Does this loop run sampled: a discrete controller, or a hardware sample time?"""
    sampling = hardware.sampling
    return (isinstance(controller, DiscreteLaw) or bool(getattr(controller, "dt", None))
            or bool(getattr(controller, "sample_time", None))
            or (sampling is not None and not sampling.automatic))


@dataclass(frozen=True)
class AntiWindup:
    """How a controller with integral action stops winding up while its command is
    limited: ``back-calculation`` adds ``gain`` (order × commands, the tracking gain)
    times (u − u_unlimited) to the next state; ``conditional`` integration holds the
    state while a command is past a limit and the update would push it further."""

    method: str
    gain: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.method not in ANTI_WINDUP:
            raise ModelError(f"unknown anti-windup {self.method!r}",
                             hint=f"one of: {', '.join(ANTI_WINDUP)}")
        if self.method == "back-calculation":
            if self.gain is None:
                raise ModelError("back-calculation needs its tracking gain",
                                 hint="AntiWindup('back-calculation', gain=L), L order × inputs")
            g = np.array(self.gain, dtype=float)
            g.setflags(write=False)
            object.__setattr__(self, "gain", g)

    @property
    def code(self) -> int:
        return ANTI_WINDUP.index(self.method) + 1

    def gain_for(self, order: int, commands: int) -> np.ndarray:
        if self.method != "back-calculation":
            return np.zeros((order, commands))
        try:
            return np.asarray(self.gain, float).reshape(order, commands)
        except ValueError:
            raise ModelError(f"the tracking gain has shape {np.shape(self.gain)}, the "
                             f"controller needs ({order}, {commands})") from None


@dataclass(frozen=True, repr=False)
class SampledRun:
    """One sampled-data run: the continuous plant on the output grid (``trajectory``,
    its inputs the held commands the plant received), and per sample k at
    ``sample_times[k]``: ``commands[k]`` (u[k], absolute, limited), ``unlimited[k]``
    (ū + δu[k] before the limits), ``measurements[k]`` (v[k] = [r; δy]) and
    ``controller_states[k]`` (x[k]).  The per-sample arrays stop where the run
    failed (the trajectory says why)."""

    trajectory: Trajectory
    law: DiscreteLaw
    sample_times: np.ndarray
    commands: np.ndarray
    unlimited: np.ndarray
    measurements: np.ndarray
    controller_states: np.ndarray
    u_min: np.ndarray               # per command: the actuator's limits (±inf: none)
    u_max: np.ndarray

    @property
    def ok(self) -> bool:
        return self.trajectory.ok

    @property
    def saturated(self) -> bool:
        """Did the unlimited command leave the actuator's range at any sample?"""
        return bool(np.any((self.unlimited > self.u_max) | (self.unlimited < self.u_min)))

    def __repr__(self) -> str:
        return (f"<SampledRun every {self.law.dt:g}: {len(self.sample_times)} samples, "
                f"{self.trajectory!r}>")


# ------------------------------------------------------------------ the C loop
_I, _D = ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_double)


class _Loop(ctypes.Structure):
    """sampled.c's sp_loop."""
    _fields_ = [("nk", ctypes.c_int), ("ne", ctypes.c_int), ("nc", ctypes.c_int),
                ("nsamp", ctypes.c_int), ("delay", ctypes.c_int), ("antiwindup", ctypes.c_int),
                ("Ts", ctypes.c_double), ("ctrl", _D), ("src", _I), ("ybar", _D),
                ("yres", _D), ("ydelay", _D), ("slot", _I), ("ubar", _D), ("umin", _D),
                ("umax", _D), ("urate", _D), ("ures", _D), ("udelay", _D)]


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_I if a.dtype == np.intc else _D)


@dataclass(frozen=True, eq=False)
class LoopArrays:
    """The numbers sampled.c's loop reads, by name (kept alive while it runs)."""

    law: DiscreteLaw
    nsamp: int
    delay: int
    antiwindup: int
    ctrl: np.ndarray
    src: np.ndarray
    ybar: np.ndarray
    yres: np.ndarray
    ydelay: np.ndarray
    slot: np.ndarray
    ubar: np.ndarray
    umin: np.ndarray
    umax: np.ndarray
    urate: np.ndarray
    ures: np.ndarray
    udelay: np.ndarray

    def struct(self) -> _Loop:
        k = self.law
        return _Loop(k.order, len(k.inputs), len(k.outputs), self.nsamp, self.delay,
                     self.antiwindup, k.dt, *(_ptr(getattr(self, f)) for f in (
                         "ctrl", "src", "ybar", "yres", "ydelay", "slot", "ubar", "umin",
                         "umax", "urate", "ures", "udelay")))


def loop_arrays(law: DiscreteLaw, hardware: Hardware, model, slots: tuple[str, ...],
                ubar: dict[str, float], ybar: dict[str, float], t_span: float,
                anti_windup: AntiWindup | None) -> LoopArrays:
    """What the C loop needs, from the law, the hardware and the operating point:
    each entry of v a reference or a measured output (its ȳ, resolution, dead time),
    each command a plant input slot (its ū and limits)."""
    outs, ins = model.output_names, model.input_names
    src, nref = [], 0
    for name in law.inputs:
        if name in outs:
            src.append(outs.index(name))
        else:
            src.append(-1 - nref)
            nref += 1
    for name in law.outputs:
        if name not in ins:
            raise ModelError(f"the controller drives {name!r}, which is not an input of "
                             f"{model.name}", symbol=name, hint="inputs: " + ", ".join(ins))
    for d in hardware.delays:
        if d.seconds and d.signal not in law.outputs and d.signal not in law.inputs:
            raise ModelError(f"a delay on {d.signal!r}, which the controller neither "
                             "drives nor measures", symbol=d.signal,
                             hint="delays apply to a controlled input or a measured output")
    meas = [n if n in outs else None for n in law.inputs]
    acts = [hardware.actuator(n) for n in law.outputs]
    sens = [hardware.sensor(n) if n else None for n in meas]
    sampling = hardware.sampling
    aw = anti_windup.gain_for(law.order, len(law.outputs)) if anti_windup else \
        np.zeros((law.order, len(law.outputs)))
    ctrl = np.concatenate([m.ravel() for m in (law.A, law.B, law.C, law.D, aw)])

    def col(values) -> np.ndarray:
        return np.ascontiguousarray(np.array(list(values), dtype=float).reshape(-1))
    return LoopArrays(
        law, sample_count(law.dt, t_span, model.source),
        sampling.computation_delay if sampling is not None else 0,
        anti_windup.code if anti_windup else 0, np.ascontiguousarray(ctrl),
        np.array(src, dtype=np.intc),
        col(ybar[n] if n else 0.0 for n in meas),
        col(s.resolution if s else 0.0 for s in sens),
        col(hardware.delay(n) if n else 0.0 for n in meas),
        np.array([slots.index(f"u:{n}") for n in law.outputs], dtype=np.intc),
        col(ubar[n] for n in law.outputs),
        col(a.min if a else -math.inf for a in acts),
        col(a.max if a else math.inf for a in acts),
        col((a.rate or 0.0) if a else 0.0 for a in acts),
        col((a.resolution or 0.0) if a else 0.0 for a in acts),
        col(hardware.delay(n) for n in law.outputs))


def sample_count(dt: float, t_span: float, source: str | None = None) -> int:
    """The controller's samples in a run of ``t_span`` (the first at its start), at
    most ranges.MAX_SAMPLES: a sample time far below the run would allocate and step
    without bound.  (One past the run is a run with one sample: the step figures'
    evaluator runs such short pieces.)"""
    from ..ranges import MAX_SAMPLES
    ratio = t_span / dt * (1 + 1e-12) + 1e-9        # inf for a subnormal dt
    count = math.floor(ratio) + 1 if ratio <= MAX_SAMPLES else math.inf
    if count > MAX_SAMPLES:
        raise ModelError(f"the controller's sample time {dt:g} makes {ratio + 1:.3g} samples "
                         f"in the run of {t_span:g}; at most {MAX_SAMPLES:,}", file=source,
                         symbol="sample_time", hint=f"give a sample_time of at least "
                         f"{_up2(t_span / (MAX_SAMPLES - 1)):g}, or a shorter t_final")
    return int(count)


def _up2(v: float) -> float:
    """``v`` rounded up to two significant digits (a bound to quote in a hint)."""
    step = 10.0 ** (math.floor(math.log10(v)) - 1)
    return math.ceil(v / step) * step


def run_loop(lib, loop: LoopArrays, p: np.ndarray, refs: np.ndarray, x0: np.ndarray,
             t: np.ndarray, options: core.Options, n: int, ny: int):
    """One run of sp_sampled: (status, tfail, nout, X, Y, per-sample arrays)."""
    law, ns = loop.law, loop.nsamp
    nk, ne, nc = law.order, len(law.inputs), len(law.outputs)
    t = np.ascontiguousarray(t, float)
    npts = t.size
    X, Y = np.empty((npts, n)), np.empty((npts, max(ny, 1)))
    ucmd, uraw = np.zeros((ns, nc)), np.zeros((ns, nc))
    vout, xkout = np.zeros((ns, ne)), np.zeros((ns, max(nk, 1)))
    snap, lg, lx = np.zeros((ns, max(ne, 1))), np.empty(npts + 2), np.empty((npts + 2, n))
    nout, tfail = ctypes.c_int(0), ctypes.c_double(0.0)
    stop = ctypes.c_int(0)
    struct = loop.struct()
    p = np.ascontiguousarray(p, float)
    refs = np.ascontiguousarray(np.atleast_1d(np.asarray(refs, float)))
    x0 = np.ascontiguousarray(x0, float)
    status = lib.sampled(_ptr(p), ctypes.byref(struct), _ptr(refs), _ptr(x0), npts, _ptr(t),
                         _ptr(options.array()), _ptr(X), _ptr(Y), ctypes.byref(nout),
                         _ptr(ucmd), _ptr(uraw), _ptr(vout), _ptr(xkout), _ptr(snap),
                         _ptr(lg), _ptr(lx), ctypes.byref(tfail), ctypes.byref(stop))
    return status, tfail.value, nout.value, X, Y[:, :ny], (ucmd, uraw, vout, xkout[:, :nk])


# ------------------------------------------------------------------ the API
_SAMPLED = dict(error=SolverError, hint="check the controller's sample time and the "
                "actuator limits; a loop that only fails sampled may need a shorter Ts")


@stage("the sampled-data simulation", subject=of_operating_point, **_SAMPLED)
def sampled_closed_loop_batch(op, controller, hardware: Hardware, *,
                              references: list[float] | None = None,
                              parameter_sets: list[dict] | None = None,
                              reference: float | None = None, t_final: float,
                              disturbance: dict | None = None, points: int = 1001,
                              t_eval=None, rtol: float = 1e-6, atol: float = 1e-9,
                              anti_windup: AntiWindup | None = None,
                              options: core.Options | None = None,
                              threads: int | None = None) -> list[SampledRun]:
    """Sampled-data step responses from the operating point, one per reference and/or
    parameter set: the nonlinear plant (each set's parameters) from x̄, the controller
    (discrete, or continuous and discretized at ``hardware``'s sample time) from
    x = 0, run every Ts with ``hardware``'s limits, delays and quantization; the
    reference steps at t = 0 (the first sample).  The runs share ``threads`` threads
    (default: every core)."""
    from .api import open_loop_plan, y_bar
    model = op.model
    law = as_law(controller, hardware)
    refs, sets = _runs(references, parameter_sets, reference)
    plan = open_loop_plan(model, op=op)
    engine = plan._engine
    engine.wait()                   # a failed compile switches the backend to SciPy
    if engine.backend != "c":
        raise SolverError("the sampled-data simulation runs on the compiled core, and "
                          "there is no C compiler", hint="install gcc (or set CC)")
    t = grid(t_final, t_eval, points)
    loop = loop_arrays(law, hardware, model, plan.slots,
                       {u: op.values[u] for u in model.input_names}, y_bar(op),
                       float(t[-1] - t[0]), anti_windup)
    P, _, X0, _ = plan.arrays(sets, disturbance=disturbance)
    opts = options or core.Options(rtol=rtol, atol=atol)
    lay = replace(plan.layout, label=f"{model.name} (sampled closed loop, Ts = {law.dt:g})")
    nref = int(np.sum(loop.src < 0))

    def one(r: int) -> SampledRun:
        rr = np.broadcast_to(np.asarray(refs[r], float).ravel(), (max(nref, 1),))
        status, tfail, nout, X, Y, per = run_loop(engine.lib, loop, P[r], rr,
                                                  X0[min(r, X0.shape[0] - 1)], t, opts,
                                                  lay.n, lay.n_record)
        tr = from_raw(lay, t, X, Y, status, tfail, nout, opts, parameters=sets[r],
                      reference=float(rr[0]) if nref else None)
        return _run(tr, law, loop, float(t[0]), per)
    workers = min(threads or core.default_threads(), len(sets))
    if workers <= 1:
        return [one(r) for r in range(len(sets))]
    # ctypes releases the GIL during each run: the runs of a batch share the cores
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(one, range(len(sets))))


def _runs(references, parameter_sets, reference):
    if references is None and parameter_sets is None:
        references = [1.0 if reference is None else reference]
    n = len(references) if references is not None else len(parameter_sets)
    if references is not None and parameter_sets is not None and \
            len(references) != len(parameter_sets):
        raise ModelError("references and parameter_sets must have the same length")
    refs = list(references) if references is not None else [
        1.0 if reference is None else reference] * n
    return refs, [dict(s or {}) for s in (parameter_sets or [{}] * n)]


def _run(tr: Trajectory, law: DiscreteLaw, loop: LoopArrays, t0: float, per) -> SampledRun:
    """The SampledRun of a run, its per-sample arrays cut at the last sample reached."""
    reached = tr.t[-1] if len(tr.t) else t0
    if not tr.ok and tr.failed_at is not None:
        reached = tr.failed_at
    k = min(loop.nsamp, int(math.floor((reached - t0) / law.dt * (1 + 1e-12) + 1e-9)) + 1)
    times = t0 + law.dt * np.arange(k)
    ucmd, uraw, vout, xk = (np.array(a[:k]) for a in per)
    for a in (times, ucmd, uraw, vout, xk):
        a.setflags(write=False)
    return SampledRun(tr, law, times, ucmd, uraw, vout, xk, loop.umin.copy(), loop.umax.copy())


def simulate_sampled(op, controller, hardware: Hardware, *, reference: float,
                     t_final: float, parameters: dict | None = None,
                     disturbance: dict | None = None, points: int = 1001, t_eval=None,
                     rtol: float = 1e-6, atol: float = 1e-9,
                     anti_windup: AntiWindup | None = None) -> SampledRun:
    """One sampled-data step response (sampled_closed_loop_batch with one run)."""
    return sampled_closed_loop_batch(op, controller, hardware, references=[reference],
                                     parameter_sets=[parameters or {}], t_final=t_final,
                                     disturbance=disturbance, points=points, t_eval=t_eval,
                                     rtol=rtol, atol=atol, anti_windup=anti_windup,
                                     threads=1)[0]


def sampled_evaluator(op, controller, hardware: Hardware, reference: float, output: str,
                      ybar: float, input_: str, *, anti_windup: AntiWindup | None = None,
                      disturbance: dict | None = None, **options):
    """δy, δu of a sampled-data run at any times inside it (the same run, read there),
    for refining step figures between output points (response.step_figures'
    ``evaluate``), as sim.api.closed_loop_evaluator does for the continuous loop.
    NaN where the run fails."""
    ubar = op.values[input_]

    def evaluate(times):
        te = np.concatenate([[0.0], np.asarray(times, float)])
        run = simulate_sampled(op, controller, hardware, reference=reference,
                               t_final=float(te[-1]), t_eval=te, disturbance=disturbance,
                               anti_windup=anti_windup, **options)
        tr = run.trajectory
        if not tr.ok or tr.t.size != te.size:
            nan = np.full(te.size - 1, math.nan)
            return nan, nan
        return tr.outputs[output][1:] - ybar, tr.inputs[input_][1:] - ubar
    return evaluate
