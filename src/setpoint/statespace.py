"""Equations of motion → explicit state form ẋ = f(x, u).

The highest derivatives must enter linearly, so the equations are
M(x, u)·q⁽ⁿ⁾ = r(x, u); we check that, check det M ≢ 0, and solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from . import expr as ex
from .budget import DEFAULT, Budget, Size
from .errors import ModelError, SymbolicTimeout
from .model import Equation, sym
from .steps import Relation, Step


@dataclass(frozen=True)
class Built:
    coordinates: tuple[tuple[sp.Symbol, int], ...]
    states: tuple[sp.Symbol, ...]
    f: sp.ImmutableMatrix
    h: sp.ImmutableMatrix
    explicit: tuple[tuple[sp.Symbol, sp.Expr], ...]
    steps: tuple[Step, ...]


def _orders(exprs, coords: list[str]) -> dict[str, int]:
    order = {c: 0 for c in coords}
    for e in exprs:
        for s in e.free_symbols:
            base, k = ex.split_derivative(s.name)
            if base in order:
                order[base] = max(order[base], k)
    return order


def tidy(e: sp.Expr, budget: Budget = DEFAULT) -> sp.Expr:
    """A compact, cheap normal form for a solved derivative (bounded in time)."""
    try:
        with budget.limit("simplify", "simplifying the equations of motion"):
            t = sp.factor_terms(sp.cancel(sp.together(e)))
            if sp.count_ops(t) > 4 * sp.count_ops(e) + 10:
                return e
            return _fewer_minus(t)
    except SymbolicTimeout:
        return e


def _fewer_minus(e: sp.Expr) -> sp.Expr:
    """(−a + b)/(l·(−c − d)) → (a − b)/(l·(c + d)): flip the signs of denominator
    factors that lead with a minus, the form a student would write."""
    num, den = sp.fraction(e)
    if den == 1:
        return e
    factors = list(sp.Mul.make_args(den))
    flips = 0
    for i, f in enumerate(factors):
        if isinstance(f, sp.Add) and f.could_extract_minus_sign():
            factors[i] = sp.expand(-f)
            flips += 1
    if flips % 2:
        num = sp.expand(-num)
    return num / sp.Mul(*factors) if flips else e


def _identically_zero(e: sp.Expr, budget: Budget = DEFAULT) -> bool:
    """Zero for every value of its symbols?  Random points decide "no" cheaply;
    only an expression that vanishes at all of them is simplified to be sure."""
    if e == 0:
        return True
    import random

    rng = random.Random(1)
    syms = sorted(e.free_symbols, key=lambda s: s.name)
    for _ in range(3):
        point = {s: sp.Float(rng.uniform(0.3, 1.7), 20) for s in syms}
        try:
            v = complex(e.xreplace(point).evalf(20))
        except (TypeError, ValueError):
            continue
        if abs(v) > 1e-12:
            return False
    try:
        with budget.limit("mass_matrix", "checking the mass matrix"):
            return sp.simplify(e) == 0
    except SymbolicTimeout:
        return True


def _size(residuals, order: dict[str, int], inputs) -> Size:
    """The model's size before its state form exists: the states the orders give, the
    other symbols as parameters, the equations' operations."""
    names = {ex.split_derivative(s.name)[0] for r in residuals for s in r.free_symbols}
    others = names - set(order) - {u.name for u in inputs}
    return Size(sum(order.values()), len(others), int(sum(sp.count_ops(r) for r in residuals)))


def build_state_space(equations: list[Equation], coords: list[str], inputs: list[sp.Symbol],
                      h_exprs: list[sp.Expr], base_order: list[str],
                      budget: Budget = DEFAULT) -> Built:
    """ẋ = f(x, u) from the equations; ``budget`` bounds the symbolic steps, sized
    here for the equations when it is not sized yet (setpoint.budget)."""
    residuals = [eq.residual for eq in equations]
    order = _orders(residuals, coords)
    if budget.size is None:
        budget = budget.for_size(_size(residuals, order, inputs))
    highest = [sym(ex.derivative_name(c, order[c])) for c in coords]
    for c in coords:
        if order[c] == 0:
            raise ModelError(f"coordinate {c!r} has no derivative in any equation", symbol=c,
                             hint=f"its velocity {c}' must appear (in the kinetic energy of a "
                                  f"Lagrangian), or {c} is not a coordinate")
    hset = set(highest)
    for i, (eq, r) in enumerate(zip(equations, residuals), 1):
        present = r.free_symbols & hset
        if not present:
            lower = [s.name for s in r.free_symbols if ex.split_derivative(s.name)[1] > 0]
            if lower:
                msg = (f"equation {i} has no highest derivative ({', '.join(h.name for h in highest)})"
                       f": it only involves {', '.join(sorted(lower))}")
                hint = "each equation must determine a highest derivative; constraints are not supported"
            else:
                msg = f"equation {i} has no derivative: it is an algebraic equation"
                hint = ("make it a definition (name = expression) or an output, or write the "
                        "time derivative it should contain (x' or x'')")
            raise ModelError(msg, hint=hint, values={"equation_line": eq.line})
    n_eq, n_q = len(equations), len(coords)
    if n_eq != n_q:
        listing = ", ".join(h.name for h in highest)
        raise ModelError(
            f"{'too few' if n_eq < n_q else 'too many'} equations: {n_q} coordinate(s) "
            f"({', '.join(coords)}) need {n_q} equation(s) for {listing}, found {n_eq}",
            hint=("add the missing equation of motion" if n_eq < n_q else
                  "remove the extra equation, or use a definition (name = expression) instead"),
            values={"equation_line": equations[-1].line if n_eq > n_q else None})
    for i, (eq, r) in enumerate(zip(equations, residuals), 1):
        present = r.free_symbols & hset
        for a in present:
            da = sp.diff(r, a)
            bad = da.free_symbols & hset
            if bad:
                other = sorted(b.name for b in bad)
                raise ModelError(
                    f"highest derivative {a.name} does not appear linearly in equation {i}"
                    f" (its coefficient depends on {', '.join(other)})",
                    symbol=a.name,
                    hint=f"setpoint solves the equations for {', '.join(h.name for h in highest)}:"
                         " they may only appear multiplied by terms free of them",
                    values={"equation_line": eq.line})
    Mm = sp.Matrix([[sp.diff(r, hq) for hq in highest] for r in residuals])
    zero = {hq: sp.Integer(0) for hq in highest}
    rest = sp.Matrix([-r.xreplace(zero) for r in residuals])
    det = Mm.det(method="berkowitz")
    if _identically_zero(det, budget):
        raise ModelError(
            "singular mass matrix: the equations cannot be solved for "
            + ", ".join(h.name for h in highest),
            hint=("the kinetic energy gives a singular mass matrix (its Hessian in the "
                  "velocities): some combination of velocities carries no inertia; check that "
                  "every coordinate's velocity has a mass or inertia term"
                  if equations and all(e.text.startswith("Euler–Lagrange") for e in equations)
                  else "two equations give the same combination of highest derivatives; "
                       "check for a duplicated or dependent equation"),
            # the Lagrangian's equations all carry the kinetic energy's line
            values={"mass_matrix": Mm,
                    "equation_line": equations[0].line if len({e.line for e in equations}) == 1
                    else None})
    if Mm.is_diagonal():
        sol = [rest[i] / Mm[i, i] for i in range(n_q)]
    else:
        sol = list(Mm.LUsolve(rest))
    sol = [tidy(s, budget) for s in sol]

    # States: coordinates, then their first derivatives, then second, ...
    states: list[sp.Symbol] = []
    for k in range(max(order.values())):
        for c in coords:
            if order[c] > k:
                states.append(sym(ex.derivative_name(c, k)))
    explicit = dict(zip(highest, sol))
    f = []
    for s in states:
        base, k = ex.split_derivative(s.name)
        nxt = sym(ex.derivative_name(base, k + 1))
        f.append(explicit.get(nxt, nxt))
    h = [he.xreplace(explicit) for he in h_exprs]
    for he in h:
        stray = [s.name for s in he.free_symbols if ex.split_derivative(s.name)[1] > 0
                 and s not in states]
        if stray:
            raise ModelError(f"output uses {', '.join(stray)}, which is not a state", symbol=stray[0])
    steps = [
        Step.of("Equations of motion",
                "The equations as written, with every highest derivative solved for "
                "(they enter linearly, so M(x,u)·q⁽ⁿ⁾ = r(x,u)).",
                *[Relation(eq.lhs, eq.rhs) for eq in equations]),
    ]
    if not Mm.is_diagonal():
        steps.append(Step.of("Mass matrix", "Coefficients of the highest derivatives and the "
                             "remaining terms:", Relation(sp.Symbol("M"), sp.ImmutableMatrix(Mm)),
                             Relation(sp.Symbol("r"), sp.ImmutableMatrix(rest)),
                             Relation(sp.Symbol(r"\det M"), det)))
    steps.append(Step.of("Solved for the highest derivatives", "",
                         *[Relation(hq, sv) for hq, sv in explicit.items()]))
    steps.append(Step.of("State form", "State vector x = (" + ", ".join(s.name for s in states)
                         + "); ẋ = f(x, u):",
                         Relation(sp.Symbol("x"), sp.ImmutableMatrix(states)),
                         Relation(sp.Symbol("f(x,u)"), sp.ImmutableMatrix(f))))
    return Built(
        coordinates=tuple((sym(c), order[c]) for c in coords),
        states=tuple(states), f=sp.ImmutableMatrix(f), h=sp.ImmutableMatrix(h),
        explicit=tuple(explicit.items()), steps=tuple(steps))
