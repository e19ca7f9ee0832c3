"""System → C source of the model's library: the right-hand side, the recorded
values and their sizes (the integrator is a library of its own, dopri5.c).

SymPy's C printer writes the expressions after common-subexpression
elimination; model symbols become array references (x[i], u[j], p[k]) so
the code is independent of parameter values.  The controller is a plain
matrix loop over the runtime array k.
"""

from __future__ import annotations

import math
import re

import sympy as sp
from sympy.printing.c import C99CodePrinter

from ..errors import ModelError
from ..expr import as_sympy
from ..render.exact_numbers import ExactNumbers
from ..render.quote import c_comment, c_double

from .system import TIME, System


# sympy.ccode writes M_SQRT2, M_PI, ...; strict -std=c99 math.h does not define them.
_MATH_CONSTANTS = [f"#ifndef {k}\n#define {k} {v!r}\n#endif" for k, v in {
    "M_E": 2.718281828459045, "M_LOG2E": 1.4426950408889634, "M_LOG10E": 0.4342944819032518,
    "M_LN2": 0.6931471805599453, "M_LN10": 2.302585092994046, "M_PI": 3.141592653589793,
    "M_PI_2": 1.5707963267948966, "M_PI_4": 0.7853981633974483, "M_1_PI": 0.3183098861837907,
    "M_2_PI": 0.6366197723675814, "M_2_SQRTPI": 1.1283791670955126,
    "M_SQRT2": 1.4142135623730951, "M_SQRT1_2": 0.7071067811865476}.items()]


# The only names the source may contain: the arrays, time and the temporaries
# named here; a model symbol that escaped the mapping is a bug, not C to print.
_OWN_NAME = re.compile(r"(?:[xupk])\[\d+\]|t|sp_[ciq]\d+")


class _Printer(ExactNumbers, C99CodePrinter):
    """SymPy's C99 printer with every number a correctly rounded double literal
    (render.quote.c_double) and no name but the generated ones."""

    literal = staticmethod(c_double)

    def __init__(self):
        super().__init__({"strict": True})

    def _print_Symbol(self, expr):
        if not _OWN_NAME.fullmatch(expr.name):
            raise RuntimeError(f"codegen: symbol {expr.name!r} was not mapped to an array")
        return expr.name

    def _print_ImaginaryUnit(self, expr):
        raise ModelError("the model's equations contain the imaginary unit I",
                         hint="the simulation is real: check square roots and logarithms "
                              "of negative constants")

    def _print_Heaviside(self, expr):
        # step(t - t0) is 1 from t0 on (Heaviside(x, 1)); other H0 values as given.
        arg = self._print(expr.args[0])
        h0 = expr.args[1] if len(expr.args) > 1 else sp.S.Half
        return f"(({arg}) > 0 ? 1.0 : (({arg}) < 0 ? 0.0 : {self._print(sp.Float(h0))}))"

    def _print_sign(self, expr):
        a = self._print(expr.args[0])
        return f"((double)(({a}) > 0) - (double)(({a}) < 0))"


def _block(exprs, targets, prefix) -> list[str]:
    """Assignments targets[i] = exprs[i] (already in C names), with shared
    subexpressions hoisted."""
    if not exprs:
        return []
    temps = sp.numbered_symbols(prefix)
    repl, reduced = sp.cse(exprs, symbols=temps, optimizations="basic")
    pr = _Printer()
    lines = [f"    const double {s} = {pr.doprint(e)};" for s, e in repl]
    lines += [f"    {tgt} = {pr.doprint(e)};" for tgt, e in zip(targets, reduced)]
    return lines


class _RunConstants:
    """Subexpressions of the runtime parameters alone (sin(alpha)^2, 1/M, W*d*cos(alpha)),
    computed once per run into p[n_slots + j] instead of at every right-hand-side
    call.  Measured on the ROV closed loop: together with the shared
    subexpressions of h and f below, the batch ran ~1.5x faster."""

    def __init__(self, params: set[sp.Symbol], first: int):
        self.params, self.first = params, first
        self.table: dict[sp.Expr, sp.Symbol] = {}

    def _only_params(self, e) -> bool:
        # values only: a relation or a (expression, condition) pair keeps its place
        fs = e.free_symbols
        return isinstance(e, sp.Expr) and bool(fs) and fs <= self.params

    def _name(self, e: sp.Expr) -> sp.Symbol:
        q = self.table.get(e)
        if q is None:
            q = self.table[e] = sp.Symbol(f"p[{self.first + len(self.table)}]")
        return q

    def hoist(self, e: sp.Expr) -> sp.Expr:
        if e.is_Atom or not e.free_symbols:
            return e
        if self._only_params(e):
            return self._name(e)
        if e.is_Add or e.is_Mul:
            const = [a for a in e.args if self._only_params(a)]
            if len(const) > 1 or (const and not const[0].is_Atom):
                rest = [self.hoist(a) for a in e.args if not self._only_params(a)]
                return e.func(self._name(e.func(*const)), *rest)
        return e.func(*[self.hoist(a) for a in e.args])

    def setup_lines(self) -> list[str]:
        return _block(list(self.table), [str(q) for q in self.table.values()], "sp_q")


def _joint(h, f, late=()) -> tuple[list[str], list[str], list[str]]:
    """y = h and dx = f with their shared subexpressions computed once (sin θ is in
    both for the ROV).  The temporaries the outputs need go before the controller;
    the rest, which may use the controller's u, after it, and so do the ``late``
    outputs (those that depend on a controlled input): (pre, mid, post) with mid
    the late outputs and their temporaries, post the derivatives."""
    repl, reduced = sp.cse(list(h) + list(f), symbols=sp.numbered_symbols("sp_c"),
                           optimizations="basic")
    red_h, red_f = reduced[:len(h)], reduced[len(h):]
    defs = dict(repl)
    early = [e for i, e in enumerate(red_h) if i not in late]
    need: set[sp.Symbol] = set()
    todo = [s for e in early for s in e.free_symbols if s in defs]
    while todo:
        s = todo.pop()
        if s not in need:
            need.add(s)
            todo += [d for d in defs[s].free_symbols if d in defs]
    pr = _Printer()
    pre = [f"    const double {s} = {pr.doprint(e)};" for s, e in repl if s in need]
    pre += [f"    y[{i}] = {pr.doprint(e)};" for i, e in enumerate(red_h) if i not in late]
    rest = [f"    const double {s} = {pr.doprint(e)};" for s, e in repl if s not in need]
    mid = [f"    y[{i}] = {pr.doprint(e)};" for i, e in enumerate(red_h) if i in late]
    post = [f"    dx[{i}] = {pr.doprint(e)};" for i, e in enumerate(red_f)]
    if mid:      # the late outputs may need any temporary: all of them before `out`
        return pre, rest + mid, post
    return pre, [], rest + post


def _saturated(value: str, lay, i: int) -> str:
    """``value`` within the actuator's range of the controller's i-th output, if any
    (a continuous controller's command saturated inside the right-hand side)."""
    lo, hi = lay.limits[i] if lay.limits else (-math.inf, math.inf)
    if math.isfinite(lo):
        value = f"fmax({value}, {c_double(lo)})"
    if math.isfinite(hi):
        value = f"fmin({value}, {c_double(hi)})"
    return value


def c_source(system: System) -> str:
    n, npl = system.n, system.n_plant
    nu, ny = len(system.inputs), len(system.outputs)
    mapping: dict[sp.Symbol, sp.Symbol] = {TIME: sp.Symbol("t")}
    for i, s in enumerate(system.states):
        mapping[s] = sp.Symbol(f"x[{i}]")
    for j, s in enumerate(system.inputs):
        mapping[s] = sp.Symbol(f"u[{j}]")
    for k, s in enumerate(system.slots):
        mapping[s] = sp.Symbol(f"p[{k}]")
    consts = _RunConstants({mapping[s] for s in system.slots}, len(system.slots))

    def mapped(exprs):
        return [consts.hoist(as_sympy(e).xreplace(mapping)) for e in exprs]

    body = [f"    double u[{max(nu, 1)}], y[{max(ny, 1)}];"]
    given = [(j, e) for j, e in enumerate(system.input_exprs) if e is not None]
    body += _block(mapped([e for _, e in given]), [f"u[{j}]" for j, _ in given], "sp_i")
    pre, mid, post = _joint(mapped(system.h), mapped(system.f), system.late_outputs)
    body += pre
    lay = system.controller
    if lay is not None:
        nk, ne, nc = lay.order, lay.n_in, lay.n_out
        oa, ob = 0, nk * nk
        oc, od = ob + nk * ne, ob + nk * ne + nc * nk
        body.append(f"    double e[{ne}];")
        for i, (kind, a, b) in enumerate(lay.sources):
            body.append(f"    e[{i}] = p[{a}];" if kind == "r" else f"    e[{i}] = y[{a}] - p[{b}];")
        body.append(f"    const double *xk = x + {npl};")
        for i, (j, ubar) in enumerate(lay.targets):
            body.append("    { double du = 0.0;")
            if nk:
                body.append(f"      for (int c = 0; c < {nk}; c++) du += k[{oc} + {i * nk} + c] * xk[c];")
            body.append(f"      for (int c = 0; c < {ne}; c++) du += k[{od} + {i * ne} + c] * e[c];")
            body.append(f"      u[{j}] = {_saturated(f'p[{ubar}] + du', lay, i)}; }}")
    body += mid
    body.append("    if (out) {")
    body += [f"        out[{i}] = y[{i}];" for i in range(ny)]
    body += [f"        out[{ny + j}] = u[{j}];" for j in range(nu)]
    body.append("    }")
    body.append("    if (!dx) return;")
    body += post
    if lay is not None and lay.order:
        body.append(f"    for (int r = 0; r < {nk}; r++) {{")
        body.append("        double s = 0.0;")
        body.append(f"        for (int c = 0; c < {nk}; c++) s += k[{oa} + r * {nk} + c] * xk[c];")
        body.append(f"        for (int c = 0; c < {ne}; c++) s += k[{ob} + r * {ne} + c] * e[c];")
        body.append(f"        dx[{npl} + r] = s;")
        body.append("    }")
    head = [
        c_comment(f"generated by setpoint for {system.label}"),
        "#include <math.h>",
        *_MATH_CONSTANTS,
        "void sp_setup(double *p) {",
        "    (void)p;",
        *consts.setup_lines(),
        "}",
        "static inline void sp_eval(double t, const double *x, const double *p, "
        "const double *k, double *out, double *dx) {",
        "    (void)t; (void)k; (void)p;",
    ]
    tail = [
        "}",
        "void sp_rhs(double t, const double *x, const double *p, const double *k, "
        "double *dx) { sp_eval(t, x, p, k, 0, dx); }",
        "void sp_record(double t, const double *x, const double *p, const double *k, "
        "double *y) { sp_eval(t, x, p, k, y, 0); }",
        # what the integrator (dopri5.c, its own library) needs to run the model, and
        # the sizes a stored plan is checked against before it runs (plan._Compiled)
        f"int sp_nstates(void) {{ return {n}; }}",
        f"int sp_nrecord(void) {{ return {ny + nu}; }}",
        f"int sp_nslots(void) {{ return {len(system.slots)}; }}",
        f"int sp_nconstants(void) {{ return {len(consts.table)}; }}",
        f"int sp_ncontroller(void) {{ return {lay.size if lay is not None else 0}; }}",
        "",
    ]
    return "\n".join(head + body + tail)


def controller_array(controller) -> "list[float]":
    """Ak, Bk, Ck, Dk row-major, in the order c_source reads them."""
    import numpy as np
    k = controller.system
    return np.concatenate([np.asarray(m, float).ravel() for m in (k.A, k.B, k.C, k.D)])
