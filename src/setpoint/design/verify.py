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

from ..controller import LinearController
from ..errors import DesignError
from . import lti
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


def judge(fig: dict, sp_: Specifications, *, tracking: bool, ok: bool = True,
          message: str = "") -> tuple[bool, tuple[str, ...]]:
    fails = []
    if not ok:
        fails.append(f"the simulation failed: {message}")
    ts = fig.get("settling_time", math.nan)
    if sp_.settling_time is not None and not (ts <= sp_.settling_time):
        fails.append(f"settling time {_over(ts, sp_.settling_time)} > {sp_.settling_time:g}"
                     if math.isfinite(ts)
                     else "it does not settle")
    if not fig.get("settled", True) and not any("settle" in f for f in fails):
        fails.append("it has not settled at the end of the horizon")
    if tracking:
        os_ = fig.get("overshoot", math.nan)
        if sp_.overshoot is not None and not (os_ <= sp_.overshoot + 1e-9):
            fails.append(f"overshoot {_over(100 * os_, 100 * sp_.overshoot)} % > {100 * sp_.overshoot:g} %")
        e = fig.get("steady_state_error", math.nan)
        if not (e <= 0.1 * sp_.band):
            fails.append(f"steady-state error {100 * e:.3g} %")
    else:
        e = fig.get("residual", 0.0)
        if not (e <= sp_.band):
            fails.append(f"residual deviation {100 * e:.3g} % of the peak")
    mc = sp_.limits.max_control
    if mc is not None and fig.get("peak_control", 0.0) > mc:
        fails.append(f"peak |δu| {_over(fig['peak_control'], mc, 4)} > max_control {mc:g}")
    return not fails, tuple(fails)


def _figs(f: lti.StepFigures) -> dict:
    return {"settling_time": f.settling_time, "overshoot": f.overshoot,
            "undershoot": f.undershoot, "steady_state_error": f.steady_state_error,
            "rise_time": f.rise_time, "final_value": f.final_value,
            "peak_control": f.peak_control, "settled": f.settled}


def _horizon(sp_: Specifications, cl: lti.ClosedLoop | None = None) -> float:
    if sp_.settling_time:
        return 5.0 * sp_.settling_time
    a = cl.spectral_abscissa() if cl is not None else -1.0
    return 10.0 / max(-a, 1e-3)


def linear_check(plant: lti.Plant, K: LinearController, sp_: Specifications,
                 amplitude: float) -> tuple[Check, lti.ClosedLoop]:
    cl = lti.close(plant, K)
    a = cl.spectral_abscissa()
    T = _horizon(sp_, cl)
    if a >= 0:
        t, y, u = lti.step(cl, amplitude, T, 1001)
        fig = {"settling_time": math.inf, "overshoot": math.inf, "undershoot": math.inf,
               "steady_state_error": math.inf, "peak_control": math.inf, "settled": False}
        return Check("linear", amplitude, fig, False,
                     (f"the closed loop is unstable (pole at {max(cl.poles, key=lambda p: p.real):.4g})",),
                     True, "", t, y, u), cl
    yf, _ = cl.dc_gain()
    t, y, u = lti.step(cl, amplitude, T, 2001)
    f = lti.step_figures(t, y, u, amplitude, sp_.band, True, yf * amplitude)
    fig = _figs(f)
    meets, fails = judge(fig, sp_, tracking=True)
    return Check("linear", amplitude, fig, meets, fails, True, "", t, y, u), cl


def linear_disturbance_check(cl: lti.ClosedLoop, sp_: Specifications, amplitude: float,
                             which: int = 0) -> Check:
    """Regulation: the linear closed loop's response to the disturbance step the
    nonlinear loop is checked on, judged the same way (recovery time, residual)."""
    T = _horizon(sp_, cl)
    if cl.E is None:
        raise DesignError("no disturbance channel to check",
                          hint='declare [model] disturbances, or use tracking = "step"')
    if cl.spectral_abscissa() >= 0:
        fig = {"settling_time": math.inf, "peak": math.inf, "residual": math.inf,
               "settled": False, "peak_control": math.inf}
        return Check("linear", amplitude, fig, False, ("the closed loop is unstable",))
    for _ in range(4):   # as for the nonlinear check: extend while the tail still drifts
        t, y, u = lti.step(cl, amplitude, T, 2001, channel="w", which=which)
        fig = _regulation_metrics(t, y, sp_.band)
        if fig.get("settled"):
            break
        T *= 2
    fig["peak_control"] = float(np.max(np.abs(u))) if u.size else math.nan
    meets, fails = judge(fig, sp_, tracking=False)
    return Check("linear", amplitude, fig, meets, fails, True, "", t, y, u)


def _nl_figures(tr, ybar: float, ubar: float, output: str, input_: str, amplitude: float,
                band: float, tracking: bool):
    from ..sim.metrics import step_metrics
    dy = tr.outputs[output] - ybar
    du = tr.inputs[input_] - ubar
    if tracking:
        m = step_metrics(tr.t, dy, amplitude, band) if tr.t.size > 2 and np.all(np.isfinite(dy)) \
            else {"settling_time": math.inf, "settled": False}
    else:
        m = _regulation_metrics(tr.t, dy, band)
    m["peak_control"] = float(np.max(np.abs(du))) if du.size else math.nan
    m.pop("settling_band", None)
    return m, dy, du


def _regulation_metrics(t, dy, band) -> dict:
    """Disturbance step: peak deviation, recovery time to within band·peak of the final
    value, residual |y_f| / peak."""
    if t.size < 3 or not np.all(np.isfinite(dy)):
        return {"settling_time": math.inf, "peak": math.inf, "residual": math.inf, "settled": False}
    yf = float(dy[-1])
    peak = float(np.max(np.abs(dy)))
    if peak == 0:
        return {"settling_time": 0.0, "peak": 0.0, "residual": 0.0, "settled": True}
    out = np.flatnonzero(np.abs(dy - yf) > band * peak)
    ts = 0.0 if out.size == 0 else float(t[min(out[-1] + 1, t.size - 1)])
    return {"settling_time": ts, "peak": peak, "residual": abs(yf) / peak,
            "settled": bool(ts <= 0.8 * t[-1]), "final_value": yf}


class Nonlinear:
    """Runs the nonlinear closed loop through the simulation core (or the fallback)."""

    def __init__(self, op, K: LinearController, sp_: Specifications, output: str, input_: str,
                 ybar: float):
        from .nlsim import get_simulator
        self.op, self.K, self.sp = op, K, sp_
        self.output, self.input = output, input_
        self.ybar, self.ubar = ybar, op.values[input_]
        self.sim = get_simulator()
        self.runs = 0

    def run(self, amplitude: float, T: float, disturbance: dict | None = None, points=None):
        self.runs += 1
        ref = 0.0 if disturbance else amplitude
        return self.sim(self.op, self.K, reference=ref, t_final=T, disturbance=disturbance,
                        points=points or min(8001, int(2000 * T / _horizon(self.sp)) + 1))

    def check(self, amplitude: float, *, disturbance: str | None = None, kind="nonlinear") -> Check:
        sp_ = self.sp
        tracking = disturbance is None
        T = _horizon(sp_)
        for _ in range(4):   # extend the horizon while the tail still drifts
            tr = self.run(amplitude, T, {disturbance: amplitude} if disturbance else None)
            fig, dy, du = _nl_figures(tr, self.ybar, self.ubar, self.output, self.input,
                                      amplitude, sp_.band, tracking)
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
