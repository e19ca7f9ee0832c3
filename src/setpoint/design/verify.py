"""Verification (exam items 2e, 2f): the linear closed loop on every pole,
the nonlinear plant in shifted variables, the largest step that still meets
the requirements, and a disturbance step.  Nothing here trusts the designer:
each figure comes from a fresh simulation of the interconnection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ..controller import Controller
from ..lti import StateSpace
from ..errors import DesignError
from ..response import disturbance_figures, step_figures, undefined_figures
from . import closed_loop as cloop
from .specs import Specifications


@dataclass(frozen=True)
class Check:
    kind: str                  # "linear", "nonlinear", "disturbance"
    amplitude: float
    figures: dict
    meets: bool
    failures: tuple[str, ...]
    ok: bool = True            # the simulation ran to the end
    message: str = ""
    t: np.ndarray = field(default=None, repr=False)
    y: np.ndarray = field(default=None, repr=False)
    u: np.ndarray = field(default=None, repr=False)

    def to_json(self) -> dict:
        d = {"amplitude": float(self.amplitude)}
        for k, v in self.figures.items():
            d[k] = (None if isinstance(v, float) and not math.isfinite(v) else v)
        d["meets"] = bool(self.meets)
        if self.failures:
            d["failures"] = list(self.failures)
        if not self.ok:
            d["simulation_failed"] = self.message
        return d


@dataclass(frozen=True)
class MaxStep:
    amplitude: float           # largest amplitude found to meet (0 if none)
    failing: float | None      # smallest amplitude found to fail (None: met up to the bound)
    bound: float
    reason: str
    runs: int


def _over(value: float, bound: float, digits: int = 3) -> str:
    """value printed with enough digits to differ from the bound it exceeds: a
    settling time of 3.0004 against 3 reads "3.0004 > 3", not "3 > 3"."""
    for d in range(digits, 10):
        text = f"{value:.{d}g}"
        if text != f"{bound:.{d}g}":
            return text
    return f"{value:.10g}"


def _within(v, bound) -> bool:
    """v ≤ bound for a defined figure; an undefined one (None) or NaN fails."""
    return v is not None and v <= bound


@dataclass(frozen=True)
class Requirement:
    """One requirement judged on one response: its name ("settling_time", "settled",
    "overshoot", "steady_state_error", "residual", "peak_control", "simulation"),
    whether it holds, and the failure's text when it does not."""

    name: str
    holds: bool
    failure: str = ""


def requirements_judged(fig: dict, sp_: Specifications, *, tracking: bool, ok: bool = True,
                        message: str = "") -> tuple[Requirement, ...]:
    """Each requirement that applies, judged on the figures ``fig`` of one step response
    (the one definition judge() and the studio's table read)."""
    out: list[Requirement] = []

    def add(name: str, failure: str | None) -> None:
        out.append(Requirement(name, failure is None, failure or ""))
    add("simulation", None if ok else f"the simulation failed: {message}")
    ts = fig.get("settling_time")
    if sp_.settling_time is not None:
        add("settling_time", None if _within(ts, sp_.settling_time) else (
            f"settling time {_over(ts, sp_.settling_time)} > {sp_.settling_time:g}"
            if ts is not None and math.isfinite(ts) else "it does not settle"))
    settle_failed = any(not r.holds for r in out if r.name == "settling_time")
    add("settled", None if fig.get("settled", True) or settle_failed else
        "it has not settled at the end of the horizon (output outside the "
        "band, or the input still moving)")
    if tracking:
        os_ = fig.get("overshoot")
        if sp_.overshoot is not None:
            add("overshoot", None if _within(os_, sp_.overshoot + 1e-9) else (
                f"overshoot {_over(100 * os_, 100 * sp_.overshoot)} % > "
                f"{100 * sp_.overshoot:g} %" if os_ is not None
                else "overshoot undefined (final value 0)"))
        e = fig.get("steady_state_error")
        add("steady_state_error", None if _within(e, 0.1 * sp_.band) else (
            f"steady-state error {100 * e:.3g} % of the step" if e is not None
            else "steady-state error undefined"))
    else:
        e = fig.get("residual", 0.0)
        add("residual", None if _within(e, sp_.band) else (
            f"residual deviation {100 * e:.3g} % of the peak" if e is not None
            else "residual deviation undefined"))
    mc = sp_.limits.max_control
    pc = fig.get("peak_control")
    if mc is not None:
        add("peak_control", None if pc is None or pc <= mc else
            f"peak |δu| {_over(pc, mc, 4)} > max_control {mc:g}")
    return tuple(out)


def judge(fig: dict, sp_: Specifications, *, tracking: bool, ok: bool = True,
          message: str = "") -> tuple[bool, tuple[str, ...]]:
    fails = tuple(r.failure for r in requirements_judged(fig, sp_, tracking=tracking, ok=ok,
                                                         message=message) if not r.holds)
    return not fails, fails


def _horizon(sp_: Specifications, cl: StateSpace | None = None) -> float:
    if sp_.settling_time:
        return 5.0 * sp_.settling_time
    a = cl.spectral_abscissa() if cl is not None else -1.0
    return 10.0 / max(-a, 1e-3)


def linear_check(plant: StateSpace, K: Controller, sp_: Specifications,
                 amplitude: float) -> tuple[Check, StateSpace]:
    cl = cloop.close(plant, K)
    a = cl.spectral_abscissa()
    T = _horizon(sp_, cl)
    if a >= 0:
        t, y, u = cloop.step(cl, amplitude, T, 1001)
        fig = undefined_figures(amplitude, sp_.band, "the closed loop is unstable",
                                sp_.step_definition).as_dict()
        return Check("linear", amplitude, fig, False,
                     (f"the closed loop is unstable (pole at {max(cl.poles, key=abs if cl.timebase.is_discrete else lambda p: p.real):.4g})",),
                     True, "", t, y, u), cl
    yf, uf = cloop.final_values(cl)
    t, y, u = cloop.step(cl, amplitude, T, 2001)
    fig = step_figures(t, y, u, amplitude=amplitude, band=sp_.band, final=yf * amplitude,
                       final_input=uf * amplitude, definition=sp_.step_definition,
                       evaluate=lambda times: cloop.step_at(cl, amplitude, times)).as_dict()
    meets, fails = judge(fig, sp_, tracking=True)
    return Check("linear", amplitude, fig, meets, fails, True, "", t, y, u), cl


def linear_disturbance_check(cl: StateSpace, sp_: Specifications, amplitude: float,
                             which: int = 0) -> Check:
    """Regulation: the linear closed loop's response to the disturbance step the
    nonlinear loop is checked on, judged the same way (recovery time, residual)."""
    T = _horizon(sp_, cl)
    if len(cl.inputs) <= 1 + which:
        raise DesignError("no disturbance channel to check",
                          hint='declare [model] disturbances, or use tracking = "step"')
    if cl.spectral_abscissa() >= 0:
        fig = {"settling_time": None, "peak": None, "residual": None, "settled": False,
               "peak_control": None}
        return Check("linear", amplitude, fig, False, ("the closed loop is unstable",))
    w = cl.inputs[1 + which]
    yf, uf = cloop.final_values(cl, w)
    for _ in range(4):   # as for the nonlinear check: extend while the tail still drifts
        t, y, u = cloop.step(cl, amplitude, T, 2001, w)
        f = disturbance_figures(
            t, y, u, amplitude=amplitude, band=sp_.band, final=yf * amplitude,
            final_input=uf * amplitude, definition=sp_.step_definition,
            evaluate=lambda times: cloop.step_at(cl, amplitude, times, w))
        if f.settled:
            break
        T *= 2
    fig = f.as_dict()
    meets, fails = judge(fig, sp_, tracking=False)
    return Check("linear", amplitude, fig, meets, fails, True, "", t, y, u)


def _nl_figures(tr, ybar: float, ubar: float, output: str, input_: str, amplitude: float,
                sp_: Specifications, tracking: bool, evaluate=None):
    dy = tr.outputs[output] - ybar
    du = tr.inputs[input_] - ubar
    if tr.t.size < 2:
        return undefined_figures(amplitude, sp_.band, "the simulation stopped at its start",
                                 sp_.step_definition).as_dict(), dy, du
    how = step_figures if tracking else disturbance_figures
    f = how(tr.t, dy, du, amplitude=amplitude, band=sp_.band, definition=sp_.step_definition,
            evaluate=evaluate if tr.ok else None)
    return f.as_dict(), dy, du


class Nonlinear:
    """Runs the nonlinear closed loop through the simulation core (or the fallback)."""

    def __init__(self, op, K: Controller, sp_: Specifications, output: str, input_: str,
                 ybar: float):
        from ..sim import simulate_closed_loop
        self.op, self.K, self.sp = op, K, sp_
        self.output, self.input = output, input_
        self.ybar, self.ubar = ybar, op.values[input_]
        self.sim = simulate_closed_loop
        self.runs = 0

    def run(self, amplitude: float, T: float, disturbance: dict | None = None, points=None,
            t_eval=None):
        self.runs += 1
        ref = 0.0 if disturbance else amplitude
        return self.sim(self.op, self.K, reference=ref, t_final=T, disturbance=disturbance,
                        points=points or min(8001, int(2000 * T / _horizon(self.sp)) + 1),
                        t_eval=t_eval)

    def _evaluator(self, amplitude: float, disturbance: dict | None):
        """δy, δu at any times of a run (the same run read there: dense output)."""
        from ..sim.api import closed_loop_evaluator
        return closed_loop_evaluator(self.op, self.K, 0.0 if disturbance else amplitude,
                                     self.output, self.ybar, self.input,
                                     disturbance=disturbance)

    def check(self, amplitude: float, *, disturbance: str | None = None, kind="nonlinear") -> Check:
        sp_ = self.sp
        tracking = disturbance is None
        T = _horizon(sp_)
        dist = {disturbance: amplitude} if disturbance else None
        for _ in range(4):   # extend the horizon while the tail still drifts
            tr = self.run(amplitude, T, dist)
            fig, dy, du = _nl_figures(tr, self.ybar, self.ubar, self.output, self.input,
                                      amplitude, sp_, tracking, self._evaluator(amplitude, dist))
            if not tr.ok or dy.size < 10:
                break
            tail = dy[int(0.8 * dy.size):]
            scale = abs(dy[-1]) if tracking else max(float(np.max(np.abs(dy))), 1e-300)
            if np.ptp(tail) <= 0.02 * sp_.band * max(scale, 1e-300) and fig.get("settled"):
                break
            T *= 2
        meets, fails = judge(fig, sp_, tracking=tracking, ok=tr.ok, message=tr.message)
        return Check(kind, amplitude, fig, meets, fails, tr.ok, tr.message, tr.t, dy, du)


def nonlinear_variables(model) -> list[str]:
    """States and inputs that f or h depend on nonlinearly."""
    names = list(model.states) + list(model.inputs)
    out = []
    for v in names:
        for e in list(model.f) + list(model.h):
            d = sp.diff(e, v)
            if d.free_symbols & set(names):
                out.append(v.name)
                break
    return out


def max_step(nl: Nonlinear, reference: float, bound: float | None, model,
             disturbance: str | None = None) -> MaxStep:
    """The largest step (of the reference, or of ``disturbance`` for a regulation
    design) for which the nonlinear closed loop still meets the requirements."""
    def check(a):
        if disturbance is None:
            return nl.check(a)
        return nl.check(a, disturbance=disturbance, kind="disturbance")

    a0 = abs(reference) if reference else 1.0
    sgn = 1.0 if reference >= 0 else -1.0
    bound = bound if bound else 20.0 * a0
    grid = [a0 * f for f in (1, 1.5, 2, 3, 4, 6, 8, 12, 16, 20, 30, 50) if a0 * f <= bound * (1 + 1e-12)]
    if grid[-1] < bound:
        grid.append(bound)
    passed, failed, fcheck = 0.0, None, None
    for a in grid:
        c = check(sgn * a)
        if c.meets:
            passed = a
        else:
            failed, fcheck = a, c
            break
    if failed is not None and passed > 0:
        lo, hi = passed, failed
        for _ in range(6):
            mid = math.sqrt(lo * hi)
            c = check(sgn * mid)
            if c.meets:
                lo = mid
            else:
                hi, fcheck = mid, c
        passed, failed = lo, hi
    if failed is None:
        reason = f"meets the requirements for every step up to the search bound {bound:g}"
    else:
        reason = (f"at a step of {sgn * failed:.4g}: " + "; ".join(fcheck.failures)
                  + "." + _why(nl, fcheck, model, disturbance))
    return MaxStep(sgn * passed, None if failed is None else sgn * failed, bound, reason, nl.runs)


def _why(nl: Nonlinear, c: Check, model, disturbance: str | None = None) -> str:
    """Which nonlinear variables moved how far from the operating point."""
    try:
        tr = nl.run(c.amplitude, float(c.t[-1]) if c.t is not None and c.t.size else _horizon(nl.sp),
                    {disturbance: c.amplitude} if disturbance else None)
    except Exception:   # diagnosis only: never mask the verdict
        return ""
    op = nl.op.values
    parts = []
    for name in nonlinear_variables(model):
        v = tr.states.get(name, tr.inputs.get(name))
        if v is None or not np.all(np.isfinite(v)) or v.size == 0:
            continue
        parts.append(f"{name} ranges over [{np.min(v):.4g}, {np.max(v):.4g}] "
                     f"(operating point {op.get(name, 0.0):.4g})")
    if not parts:
        return ""
    return (" The model is nonlinear in " + ", ".join(nonlinear_variables(model))
            + "; in this run " + "; ".join(parts)
            + ": far from the point the controller was designed at, the linearization "
              "(and the margins computed on it) no longer describe the loop.")
