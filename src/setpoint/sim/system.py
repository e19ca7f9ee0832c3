"""What one compiled right-hand side computes: a System, and how to build one.

A System is the plant (ẋ = f, y = h as SymPy expressions), the input
expressions of the inputs it does not close the loop on, and optionally a
linear controller of fixed order.  Everything that changes between runs of a
study (parameter values, constant inputs, ū, ȳ, references, controller
matrices) is a runtime array, so one compiled System serves every run.

Runtime parameter vector ``p``: one slot per Symbol in ``System.slots``.
Controller array ``k``: Ak, Bk, Ck, Dk row-major, one after the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from ..expr import as_sympy

from .. import expr as ex
from ..errors import ModelError
from ..model import Model, sym
from .plan import Layout

TIME = ex.TIME


def slot(kind: str, name: str) -> sp.Symbol:
    """A runtime value that is no model parameter (ū, ȳ, a reference, a constant input)."""
    return sp.Symbol(f"{kind}:{name}", real=True)


@dataclass(frozen=True)
class ControllerLayout:
    """Where the controller's inputs come from and where its outputs go."""
    order: int
    sources: tuple[tuple[str, int, int], ...]   # ("r", slot, -1) or ("y", output index, ȳ slot)
    targets: tuple[tuple[int, int], ...]        # (input index, ū slot)
    # per target (min, max) of the actuator, absolute units (±inf: none); () no limits
    limits: tuple[tuple[float, float], ...] = ()

    @property
    def n_in(self) -> int:
        return len(self.sources)

    @property
    def n_out(self) -> int:
        return len(self.targets)

    @property
    def size(self) -> int:
        n, m, p = self.order, self.n_in, self.n_out
        return n * n + n * m + p * n + p * m


@dataclass(frozen=True)
class System:
    label: str
    states: tuple[sp.Symbol, ...]            # plant states
    inputs: tuple[sp.Symbol, ...]
    outputs: tuple[str, ...]
    f: tuple[sp.Expr, ...]
    h: tuple[sp.Expr, ...]
    input_exprs: tuple[sp.Expr | None, ...]  # None: set by the controller
    slots: tuple[sp.Symbol, ...]
    controller: ControllerLayout | None = None
    breakpoints: tuple[sp.Expr, ...] = ()   # t0 of each step(t − t0), in the slots

    @property
    def n_plant(self) -> int:
        return len(self.states)

    @property
    def n(self) -> int:
        return self.n_plant + (self.controller.order if self.controller else 0)

    @property
    def state_names(self) -> tuple[str, ...]:
        names = tuple(s.name for s in self.states)
        if self.controller:
            names += tuple(f"xk{i + 1}" for i in range(self.controller.order))
        return names

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(u.name for u in self.inputs)

    @property
    def record_names(self) -> tuple[str, ...]:
        return tuple(self.outputs) + self.input_names

    @property
    def late_outputs(self) -> tuple[int, ...]:
        """Outputs that depend on an input the controller drives (feedthrough, e.g. an
        electric power V*i): no controller input measures them, so they are computed
        after the controller has set u."""
        if self.controller is None:
            return ()
        driven = {self.inputs[j] for j, _ in self.controller.targets}
        return tuple(i for i, e in enumerate(self.h) if e.free_symbols & driven)

    def layout(self) -> Layout:
        return Layout(self.label, self.state_names, self.n_plant, tuple(self.outputs),
                      self.input_names)

    def slot_index(self) -> dict[str, int]:
        return {s.name: i for i, s in enumerate(self.slots)}


# ------------------------------------------------------------------ helpers
def model_slots(model: Model) -> list[sp.Symbol]:
    """Model parameters (disturbances included) then unknowns, in file order."""
    return [p for p, _ in model.parameters] + list(model.unknowns)


def breakpoint_times(exprs) -> tuple[sp.Expr, ...]:
    """The time t0 of every step(t - t0) (Heaviside with an argument linear in t), as
    an expression of the parameters: each run evaluates it with its own values, so a
    sweep over t0, or --parameter t0=50, moves the integrator's stop with the step
    (at the nominal t0 only, a step of 0.01 s elsewhere was stepped over unseen)."""
    out: list[sp.Expr] = []
    for e in exprs:
        if e is None:
            continue
        for hv in e.atoms(sp.Heaviside):
            arg = sp.expand(hv.args[0])
            if TIME not in arg.free_symbols:
                continue
            a, b = arg.coeff(TIME, 1), arg.coeff(TIME, 0)
            if a == 0 or a.has(TIME) or b.has(TIME) or sp.expand(a * TIME + b - arg) != 0:
                continue
            t0 = -b / a
            if t0 not in out:
                out.append(t0)
    return tuple(out)


def check_input_expr(name: str, e: sp.Expr, allowed: set[sp.Symbol]) -> sp.Expr:
    e = as_sympy(e)
    extra = e.free_symbols - allowed - {TIME}
    if extra:
        raise ModelError(f"input {name} = {ex.to_text(e)} uses "
                         f"{', '.join(sorted(s.name for s in extra))}, which is no parameter",
                         hint="inputs are constants or expressions of t and the parameters")
    return e


def open_loop(model: Model, inputs: dict[str, object]) -> System:
    """The plant with every input given: a constant becomes a runtime slot (so a
    sweep over it reuses the compiled code), an expression of t is compiled in."""
    slots = model_slots(model)
    allowed = set(slots)
    f, h = list(model.f), list(model.h)
    exprs: list[sp.Expr] = []
    dist_exprs: dict[sp.Symbol, sp.Expr] = {}
    for name, value in inputs.items():
        s = sym(name)
        if s in model.disturbances:
            e = check_input_expr(name, value, allowed)
            if e.free_symbols - {s}:
                # an expression of t or of the parameters is compiled in; a number
                # is the disturbance's parameter slot's value (sim.api.open_loop_plan)
                dist_exprs[s] = e
        elif s not in model.inputs:
            raise ModelError(f"{name!r} is not an input of {model.name}",
                             hint="inputs: " + ", ".join(model.input_names))
    if dist_exprs:
        f = [e.xreplace(dist_exprs) for e in f]
        h = [e.xreplace(dist_exprs) for e in h]
    for u in model.inputs:
        value = inputs.get(u.name, 0.0)
        e = check_input_expr(u.name, value, allowed)
        if e.has(TIME) or e.free_symbols:
            exprs.append(e)
        else:
            s = slot("u", u.name)
            slots.append(s)
            exprs.append(s)
    bps = breakpoint_times(exprs + list(dist_exprs.values()))
    return System(f"{model.name} (open loop)", tuple(model.states), tuple(model.inputs),
                  tuple(model.output_names), tuple(f), tuple(h), tuple(exprs), tuple(slots),
                  None, bps)


def _layout(model: Model, controller, inputs, slots: list[sp.Symbol], h,
            limits: dict[str, tuple[float, float]] | None = None) -> ControllerLayout:
    outs = model.output_names
    sources = []
    nref = 0
    for name in controller.inputs:
        if name in outs:
            s = slot("ybar", name)
            slots.append(s)
            sources.append(("y", outs.index(name), len(slots) - 1))
        else:
            s = slot("r", str(nref))
            nref += 1
            slots.append(s)
            sources.append(("r", len(slots) - 1, -1))
    targets = []
    names = [u.name for u in inputs]
    for name in controller.outputs:
        if name not in names:
            raise ModelError(f"the controller drives {name!r}, which is not an input of "
                             f"{model.name}", hint="inputs: " + ", ".join(names))
        s = slot("ubar", name)
        slots.append(s)
        targets.append((names.index(name), len(slots) - 1))
    driven = {inputs[i] for i, _ in targets}
    # only a measured output closes an algebraic loop; another output may depend on
    # the controlled input (it is computed after the controller, System.late_outputs)
    for kind, a, _ in sources:
        if kind == "y" and h[a].free_symbols & driven:
            raise ModelError(f"the output {outs[a]!r} depends directly on a controlled "
                             "input (an algebraic loop through the controller)",
                             hint="the closed loop needs a measured output without "
                                  "feedthrough")
    bounds = ()
    if limits:
        bounds = tuple((float(lo), float(hi)) for lo, hi in
                       (limits.get(name, (-np.inf, np.inf)) for name in controller.outputs))
    return ControllerLayout(controller.order, tuple(sources), tuple(targets), bounds)


def closed_loop(model: Model, controller, *, linear=None, held: dict[str, float] | None = None,
                limits: dict[str, tuple[float, float]] | None = None) -> System:
    """Plant and controller: u = ū + Ck xk + Dk [r; y − ȳ] on the controlled inputs,
    the other inputs held at runtime slots.  ``linear`` (a LinearModel) replaces the
    plant by its linearization around the operating point (numeric matrices).
    ``limits`` ({input: (min, max)}, absolute) saturates a command inside the
    right-hand side (an actuator's range, for a continuous controller)."""
    slots = model_slots(model)
    inputs = tuple(model.inputs)
    if linear is None:
        f, h = list(model.f), list(model.h)
    else:
        f, h = _linear_plant(model, linear)
    layout = _layout(model, controller, inputs, slots, h, limits)
    driven = {i for i, _ in layout.targets}
    exprs: list[sp.Expr | None] = []
    for i, u in enumerate(inputs):
        if i in driven:
            exprs.append(None)
        else:
            s = slot("u", u.name)
            slots.append(s)
            exprs.append(s)
    label = f"{model.name} ({'linearized' if linear is not None else 'nonlinear'} closed loop)"
    return System(label, tuple(model.states), inputs, tuple(model.output_names), tuple(f),
                  tuple(h), tuple(exprs), tuple(slots), layout, ())


def _linear_plant(model: Model, lin) -> tuple[list[sp.Expr], list[sp.Expr]]:
    """ẋ = A (x − x̄) + B (u − ū) + E (w − w̄), y = ȳ + C (x − x̄) + D (u − ū) + F (w − w̄)."""
    vals = lin.op.values
    x = sp.Matrix([s - vals[s.name] for s in model.states])
    u = sp.Matrix([s - vals[s.name] for s in model.inputs])
    w = sp.Matrix([s - vals[s.name] for s in model.disturbances])

    def M(a, rows, cols):
        a = np.asarray(a, float).reshape(rows, cols)
        return sp.Matrix(rows, cols, [sp.Float(v, 17) for v in a.ravel()])

    n, m, p, q = len(x), len(u), len(model.outputs), len(w)
    f = M(lin.A, n, n) * x + M(lin.B, n, m) * u
    h = sp.Matrix([sp.Float(v, 17) for v in lin.y_bar]) + M(lin.C, p, n) * x + M(lin.D, p, m) * u
    if q:
        f += M(lin.E, n, q) * w
        h += M(lin.F, p, q) * w
    return list(f), list(h)
