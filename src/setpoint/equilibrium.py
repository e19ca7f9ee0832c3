"""Model → OperatingPoint: every derivative zero, fixed values imposed, the rest solved.

Symbolic first (closed forms in the parameters, as a student writes F̄), then
a numeric search from ``guess`` when SymPy finds no closed form in time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import sympy as sp

from . import expr as ex
from . import ranges
from ._stage import of_model, stage
from . import budget as budgets
from ._timelimit import time_limit
from .budget import Budget
from .errors import EquilibriumError, SetpointError, SolverError, SymbolicTimeout
from .model import Model, sym
from .steps import Relation, Step

IMAG_TOL = 1e-9
# The closed form's limits (setpoint.budget): a polynomial system with more solutions
# than Budget.bezout (Bézout's bound, the product of the equations' degrees) is beyond
# SymPy's solve in any time: a chain of 5 masses with cubic springs (3⁵ = 243) spent
# its 4 s there and then went numeric anyway.  SymPy's solve expands polynomial
# equations first: -(x + u + k + 1)^64 = 0 is 47,905 terms, and whether it finished
# in time depended on the machine's load (2 runs in 6 found x = -k - 1, the others
# no equilibrium); past Budget.solve_terms it is decided by size instead, before
# trying: every model of the examples and tests stays under 100.
# A numeric root recognized as exact: 0, or a rational with a denominator this small.
EXACT_DENOMINATOR = 1000


@dataclass(frozen=True)
class Solution:
    symbolic: tuple[tuple[str, sp.Expr], ...]      # name -> closed form (or Float)
    numeric: tuple[tuple[str, float], ...]


@dataclass(frozen=True)
class OperatingPoint:
    model: Model
    symbolic: tuple[tuple[str, sp.Expr], ...]   # every state, input, unknown, disturbance
    numeric: tuple[tuple[str, float], ...]
    parameters: tuple[tuple[sp.Symbol, float], ...]   # numeric parameter values in force
    free: tuple[str, ...]
    solved: tuple[str, ...]
    solutions: tuple[Solution, ...]
    chosen: int
    method: str                                   # "symbolic" or "numeric"
    steps: tuple[Step, ...] = field(default_factory=tuple)
    # numeric: the unknowns whose values the search landed next to an exact number
    # (0, a simple rational) that substitution proved a solution
    recognized: tuple[str, ...] = ()

    @property
    def values(self) -> dict[str, float]:
        return dict(self.numeric)

    @property
    def exact(self) -> dict[str, sp.Expr]:
        return dict(self.symbolic)

    @property
    def parameter_values(self) -> dict[sp.Symbol, float]:
        return dict(self.parameters)

    def value(self, name: str) -> float:
        return dict(self.numeric)[name]


def _n(e: sp.Expr, subs: dict) -> complex:
    if ex.overflows(e, subs):
        # evalf would work at a precision growing with the magnitude: sin(exp(exp(20)))
        raise SolverError(f"a value overflows a double evaluating {ex.to_text(e)[:200]}")
    # xreplace with Floats: much cheaper than subs, and exact symbols stay exact until evalf.
    v = complex(e.xreplace({k: sp.Float(x, 20) for k, x in subs.items()}).evalf(17))
    if not (math.isfinite(v.real) and math.isfinite(v.imag)):
        raise SolverError(f"non-finite value {v} evaluating {e}")
    return v


def check_fixed(model: Model, fixed: dict[str, float], option: str = "fixed value") -> None:
    """Every name of ``fixed`` is a coordinate, input, unknown or parameter of the model:
    a misspelt one would be ignored and the equilibrium found without it.  ``option``
    is how the caller names the values (the CLI: ``--fix``)."""
    known = ([q.name for q, _ in model.coordinates] + model.input_names
             + [u.name for u in model.unknowns] + [p.name for p, _ in model.parameters])
    ex.check_names(model.name, fixed, known, option=option,
                   what="a coordinate, input, unknown or parameter", plural="names")


@stage("the equilibrium", EquilibriumError, subject=of_model,
       hint="give a guess near the expected point in [operating_point] guess, or fix "
            "more values in [operating_point] fixed")
def find_operating_point(model: Model, *, fixed: dict[str, float] | None = None,
                         guess: dict[str, float] | None = None,
                         budget: Budget | None = None) -> OperatingPoint:
    """Solve f(x̄, ū) = 0 under the model's [operating_point] (plus overrides).

    Inputs that are neither fixed nor listed in ``solve`` are first taken at 0 (the
    plant at rest with nothing applied, as a simulation starts); when that is no
    equilibrium, they are solved for instead (holding a fixed posture needs them),
    and the steps say so.  Coordinates and unknowns not fixed are always solved for.
    ``budget`` bounds the closed-form attempts (default: setpoint.budget's, sized for
    the model)."""
    check_fixed(model, fixed or {})
    budget = budgets.of(budget, model)
    spec = model.sections.operating
    for name, value in (fixed or {}).items():
        ranges.VALUE.check(value, what=f"the fixed value of {name}")
    given = dict(spec.fixed_map)
    given.update(fixed or {})
    idle = [u.name for u in model.inputs if u.name not in given and u.name not in spec.solve]
    if not idle:
        return _find(model, fixed, guess, {}, budget)
    try:
        return _find(model, fixed, guess, {n: 0 for n in idle}, budget)
    except EquilibriumError as first:
        try:
            op = _find(model, fixed, guess, {}, budget)
        except EquilibriumError:
            raise first from None
        note = Step.of("Inputs solved for",
                       f"With {', '.join(idle)} = 0 there is no equilibrium ({first.message}); "
                       f"{', '.join(idle)} {'is' if len(idle) == 1 else 'are'} solved for instead.")
        return OperatingPoint(**{**op.__dict__, "steps": (note,) + op.steps})


def _find(model: Model, fixed: dict | None, guess: dict | None,
          idle_inputs: dict[str, int], budget: Budget) -> OperatingPoint:
    spec = model.sections.operating
    fixed_exprs: dict[str, sp.Expr] = spec.fixed_map
    for k, v in (fixed or {}).items():
        fixed_exprs[k] = sp.nsimplify(v) if isinstance(v, (int, float)) else v
    for k, v in idle_inputs.items():
        fixed_exprs[k] = sp.Integer(v)
    guesses = spec.guess_map
    guesses.update(guess or {})
    param_syms = {p.name: p for p in model.parameter_values}
    dist_names = set(model.disturbance_names)
    # reverse file order: a parameter of parameters resolves to numbers (subs is sequential)
    overrides = {k: float(sp.N(v.subs(model.parameters[::-1]))) for k, v in fixed_exprs.items()
                 if k in param_syms and k not in dist_names}
    pvals = model.numeric_parameters(overrides)
    psubs = dict(pvals)

    coords = [c for c, _ in model.coordinates]
    derivs = [s for s in model.states if s not in coords]
    zero = {d: sp.Integer(0) for d in derivs}
    for c, k in model.coordinates:
        zero[sym(ex.derivative_name(c.name, k))] = sp.Integer(0)
    residuals = [sp.expand_mul(eq.residual.xreplace(zero)) for eq in model.equations]

    # Exact substitution of what is fixed (not parameters: they stay symbols).
    exact_fixed = {}
    for k, v in fixed_exprs.items():
        if k in param_syms and k not in dist_names:
            continue
        exact_fixed[sym(k)] = v
    if exact_fixed:
        at_fixed = [r.xreplace(exact_fixed) for r in residuals]
        for i, e in enumerate(at_fixed):
            # before SymPy touches them: it evaluates numeric parts on its own, and
            # evalf of sin(exp(exp(20))) never returns
            if ex.overflows(e, psubs):
                raise EquilibriumError(
                    f"equation {i + 1} overflows a double at the fixed values: "
                    f"0 = {ex.to_text(e)[:200]}", file=model.source,
                    line=model.equations[i].line,
                    hint="a value beyond about 1.8e308 (exp of a large number?) at the "
                         "operating point: check the fixed values, or rescale the model")
    eqs = [sp.expand_mul(r.subs(exact_fixed)) for r in residuals] if exact_fixed else residuals

    solve_names = list(spec.solve)
    unknown_syms: list[sp.Symbol] = [sym(n) for n in solve_names]
    implicit = [s for s in list(coords) + list(model.inputs) + list(model.unknowns)
                if s.name not in fixed_exprs and s not in unknown_syms]
    present = set().union(*(e.free_symbols for e in eqs)) if eqs else set()
    free: list[str] = []
    for s in implicit:
        if s in present:
            unknown_syms.append(s)
        elif s in coords:
            free.append(s.name)
        elif s in model.unknowns or s in model.inputs:
            # An input or unknown that no equation involves at rest: it is free too.
            free.append(s.name)
    # docs/reference/model-format.md: a coordinate that does not appear at rest is free, "reported as
    # arbitrary and set to its fixed value or 0" — fixing it does not make it less free.
    at_rest = set().union(*(r.free_symbols for r in residuals)) if residuals else set()
    for c in coords:
        if c.name in fixed_exprs and c not in at_rest and c.name not in free:
            free.append(c.name)
    for s in list(unknown_syms):
        if s not in present:
            if s in coords:
                unknown_syms.remove(s)
                free.append(s.name)
            else:
                raise EquilibriumError(
                    f"infinitely many equilibria: {s.name} does not appear in the equations "
                    "once the derivatives vanish, so nothing determines it",
                    symbol=s.name, file=model.source,
                    hint=f"fix it in [operating_point] fixed, e.g. {s.name} = 0")

    steps = [Step.of("Equilibrium conditions",
                     "At an equilibrium every derivative vanishes"
                     + (", and " + ", ".join(f"{k} = {ex.to_text(v)}" for k, v in fixed_exprs.items())
                        + " are imposed" if fixed_exprs else "") + ":",
                     *[Relation(e, sp.Integer(0)) for e in eqs])]

    # Equations with nothing left to solve must already hold.
    unknown_set = set(unknown_syms)
    for i, e in enumerate(eqs, 1):
        if not (e.free_symbols & unknown_set):
            val = _n(e, psubs)
            if abs(val) > 1e-9 * max(1.0, _scale(e, psubs)):
                raise EquilibriumError(
                    f"the fixed values are no equilibrium: equation {i} gives {val.real:.6g} ≠ 0 "
                    "with every derivative zero",
                    file=model.source, line=model.equations[i - 1].line,
                    values={"residual": val.real},
                    hint="free one of the fixed values (move it to solve), or check the fixed values")
    eqs_to_solve = [e for e in eqs if e.free_symbols & unknown_set]

    method = "symbolic"
    solutions: list[dict[sp.Symbol, sp.Expr]] = []
    complex_only = None
    recognized: tuple[str, ...] = ()
    if unknown_syms:
        try:
            if _beyond_closed_form(eqs_to_solve, unknown_syms, budget):
                raise SymbolicTimeout("a polynomial system with too many solutions")
            seconds = budget.seconds(
                "equilibrium_mixed" if _exponential_and_algebraic(eqs_to_solve, unknown_set)
                else "equilibrium")
            raw = _closed_form(eqs_to_solve, unknown_syms, psubs, seconds, budget)
            # no real solution (none at all, or only complex ones): the numeric solver
            # below confirms before the command says there is no equilibrium
            solutions = [s for s in raw if _is_real(s, psubs)]
            complex_only = raw if not solutions else None
            for s in solutions:
                missing = [u for u in unknown_syms if u not in s]
                depends = [u for u in unknown_syms if u in s and s[u].free_symbols & unknown_set]
                if missing or depends:
                    names = [u.name for u in missing + depends]
                    raise EquilibriumError(
                        f"infinitely many equilibria: {', '.join(names)} "
                        f"{'is' if len(names) == 1 else 'are'} not determined by the equations",
                        file=model.source, symbol=names[0],
                        hint=f"fix {names[0]} in [operating_point] fixed")
        except (SymbolicTimeout, NotImplementedError, ZeroDivisionError):
            # ZeroDivisionError: SymPy's Gröbner basis on a chain of two masses with
            # cubic springs (polynomial division inside groebner); the numeric search
            # and the exact check below still find x̄ = 0
            solutions = []
            method = "numeric"
        sympy_found_none = method == "symbolic" and not solutions
        if not solutions:
            if method == "symbolic":
                # SymPy says no solution: confirm numerically before saying so.
                method = "numeric"
            try:
                found = _numeric_solve(eqs_to_solve, unknown_syms, psubs, guesses)
                exact = _recognize_exact(eqs_to_solve, found, psubs, budget)
                if exact is not None:
                    found, recognized = exact, tuple(u.name for u in unknown_syms)
                solutions = [found]
            except SolverError as exc:
                unset = _nothing_imposed(model, fixed_exprs, idle_inputs, unknown_syms)
                if complex_only:
                    raise EquilibriumError(
                        "no real equilibrium" + unset + ": every solution SymPy finds is "
                        "complex (" + "; ".join(_complex_values(s, psubs) for s in complex_only)
                        + "), and " + exc.message,
                        file=model.source, values={"solutions": complex_only},
                        hint=_operating_point_example(model, at_rest) if unset else
                        "check the fixed values; a force or angle may be out of reach") from None
                raise EquilibriumError(
                    ("no equilibrium" + unset + ": SymPy finds no real solution of "
                     + ", ".join(f"{ex.to_text(e)} = 0" for e in eqs_to_solve)
                     + ", and " if sympy_found_none else
                     "no equilibrium found" + unset + ": ") + exc.message,
                    file=model.source,
                    hint=_operating_point_example(model, at_rest) if unset else
                    "give a guess in [operating_point] guess near the expected point, "
                    "or check the fixed values") from None
    else:
        solutions = [{}]

    # Order: stable by numeric values; choose nearest the guess.
    def numeric_of(s):
        return {u: _n(v, psubs).real for u, v in s.items()}
    nums = [numeric_of(s) for s in solutions]
    order = sorted(range(len(solutions)),
                   key=lambda i: tuple(round(nums[i][u], 9) for u in unknown_syms))
    solutions = [solutions[i] for i in order]
    nums = [nums[i] for i in order]
    chosen = 0
    if guesses and len(solutions) > 1:
        def dist(i):
            # math.dist scales before squaring: a guess of -1e308 must not overflow
            pairs = [(nums[i][sym(k)], v) for k, v in guesses.items() if sym(k) in nums[i]]
            return math.dist([a for a, _ in pairs], [b for _, b in pairs])
        chosen = min(range(len(solutions)), key=dist)

    sol = solutions[chosen]
    symbolic: dict[str, sp.Expr] = {}
    numeric: dict[str, float] = {}
    for s in model.states:
        if s in derivs:
            symbolic[s.name], numeric[s.name] = sp.Integer(0), 0.0
    for s in list(coords) + list(model.inputs) + list(model.unknowns) + list(model.disturbances):
        if s.name in fixed_exprs:
            e = fixed_exprs[s.name]
        elif s in sol:
            e = sol[s]
        elif s in model.disturbances:
            e = s     # nominal value: the parameter itself
        else:
            e = sp.Integer(0)
        symbolic[s.name] = e
        numeric[s.name] = _n(e, psubs).real
    ordered = [n for n in model.state_names] + [n for n in model.input_names] + \
        [u.name for u in model.unknowns] + model.disturbance_names
    sym_t = tuple((n, symbolic[n]) for n in ordered if n in symbolic)
    num_t = tuple((n, numeric[n]) for n in ordered if n in numeric)
    all_solutions = tuple(
        Solution(tuple((u.name, s[u]) for u in unknown_syms),
                 tuple((u.name, nums[i][u]) for u in unknown_syms))
        for i, s in enumerate(solutions))

    if unknown_syms:
        steps.append(Step.of(
            "Solution" + ("s" if len(solutions) > 1 else ""),
            ("Solved in closed form." if method == "symbolic" else
             "No closed form found: solved numerically from the guess."
             + (" The values found are exact numbers: substituted, every equation "
                "vanishes." if recognized else ""))
            + (f" {len(solutions)} solutions; using solution {chosen + 1}"
               + (" (nearest the guess)." if guesses else " (first in order).")
               if len(solutions) > 1 else ""),
            *[Relation(sp.Symbol(ex.derivative_name(u.name, 0) + "_bar"), sol[u])
              for u in unknown_syms]))
    if free:
        steps.append(Step.of("Free variables",
                             ", ".join(free) + (" does" if len(free) == 1 else " do")
                             + " not appear once the derivatives vanish: arbitrary, set to "
                             + ", ".join(f"{n} = {numeric[n]:g}" for n in free) + "."))
    steps.append(Step.of("Operating point (numeric)", "",
                         *[Relation(sp.Symbol(n + "_bar"), sp.Float(v, 10)) for n, v in num_t
                           if not ex.split_derivative(n)[1]]))
    return OperatingPoint(
        model=model, symbolic=sym_t, numeric=num_t,
        parameters=tuple(pvals.items()), free=tuple(free),
        solved=tuple(u.name for u in unknown_syms), solutions=all_solutions, chosen=chosen,
        method=method, steps=tuple(steps), recognized=recognized)


def _beyond_closed_form(eqs, unknowns, budget: Budget = budgets.DEFAULT) -> bool:
    """Whether the system expands to more than ``budget.solve_terms`` terms, or is
    polynomial in the unknowns with more than ``budget.bezout`` solutions by Bézout's
    bound: no closed form to wait for, the numeric search at once."""
    if sum(expanded_terms(e) for e in eqs) > budget.solve_terms:
        return True           # before sp.Poly below, which expands them (unbounded)
    bound = 1
    for e in eqs:
        try:
            p = sp.Poly(e, *unknowns)
        except sp.PolynomialError:
            return False
        if any(c.has(*unknowns) for c in p.coeffs()):      # e.g. sin(x) as a generator
            return False
        bound *= max(p.total_degree(), 1)
        if bound > budget.bezout:
            return True
    return False


def _exact_candidate(v: float, scale: float) -> sp.Rational | None:
    """0 or a rational of small denominator within the search's resolution of v."""
    from fractions import Fraction
    tol = 1e-9 * max(1.0, scale)
    if abs(v) <= tol:
        return sp.Integer(0)
    f = Fraction(v).limit_denominator(EXACT_DENOMINATOR)
    return sp.Rational(f.numerator, f.denominator) if abs(float(f) - v) <= tol else None


def _recognize_exact(eqs, found: dict, psubs, budget: Budget = budgets.DEFAULT
                     ) -> dict | None:
    """The numeric root as exact numbers, when each value sits next to 0 or a simple
    rational and substituting them makes every equation vanish exactly (in the
    parameters as symbols, else at their values as exact binary fractions), under
    a time bound.  A chain of masses at rest: x̄ = 0, not 1.98e−323."""
    values = {u: float(v) for u, v in found.items()}
    scale = max([abs(v) for v in values.values()] + [1.0])
    exact = {u: _exact_candidate(v, scale) for u, v in values.items()}
    if any(c is None for c in exact.values()):
        return None
    at_values = {k: sp.Rational(v) for k, v in psubs.items()}
    try:
        with budget.limit("exact_check", "checking an exact equilibrium"):
            for e in eqs:
                r = sp.expand(e.xreplace(exact))
                if r != 0 and sp.expand(r.xreplace(at_values)) != 0:
                    return None
    except (SymbolicTimeout, TypeError, ValueError):
        return None
    return exact


def _nothing_imposed(model: Model, fixed_exprs: dict, idle_inputs: dict,
                     unknowns: list[sp.Symbol]) -> str:
    """When [operating_point] fixes nothing, what setpoint assumed instead (for the
    error: "check the fixed values" misleads when there are none); else ""."""
    if set(fixed_exprs) - set(idle_inputs) or model.sections.operating.solve:
        return ""
    took = ", ".join(f"{n} = 0" for n in idle_inputs)
    return (" with nothing fixed in [operating_point]: setpoint "
            + (f"took {took} and " if took else "")
            + "solved for " + ", ".join(u.name for u in unknowns))


def _operating_point_example(model: Model, at_rest: set) -> str:
    """An [operating_point] for this model: a coordinate that matters at rest is fixed,
    the inputs and unknowns are solved for."""
    held = [c.name for c, _ in model.coordinates if c in at_rest][:1]
    solve = [s.name for s in (*model.inputs, *model.unknowns)]
    return ("say which equilibrium you want: add [operating_point] with "
            + (f"fixed = {{ {held[0]} = ... }} (the posture to hold) and " if held else "")
            + "solve = [" + ", ".join(f'"{n}"' for n in solve) + "] (what holds it there)")


def _complex_values(solution: dict, psubs) -> str:
    """A complex solution by its numbers (the closed forms are SymPy's, long and
    unreadable in a one-line error)."""
    def value(v) -> str:
        try:
            z = _n(v, psubs)
        except (SolverError, TypeError, ValueError):
            return ex.to_text(v)
        return f"{z.real:.6g}{z.imag:+.6g}j" if abs(z.imag) > 1e-12 else f"{z.real:.6g}"
    return ", ".join(f"{u.name} = {value(v)}" for u, v in solution.items())


def _exponential_and_algebraic(eqs, unknowns: set) -> bool:
    """An unknown both inside exp/log/hyperbolic functions and outside them in the
    same equation (Arrhenius: C·exp(−E/(R T)) next to T; x + eˣ/10): such equations
    have no elementary closed form apart from Lambert-W special cases, and SymPy
    spent its whole budget (4 s of CPU) on each before the numeric search.  They get
    a short one.  Trigonometric functions of an angle next to the angle's own forces
    (T sin θ = …, T cos θ = m g) are not counted: SymPy does solve those."""
    kinds = (sp.exp, sp.log, sp.sinh, sp.cosh, sp.tanh)
    for e in eqs:
        inside = set()
        for f in e.atoms(*kinds):
            inside |= f.free_symbols & unknowns
        if not inside:
            continue
        bare = e.replace(lambda a: isinstance(a, kinds), lambda a: sp.Dummy())
        if bare.free_symbols & inside:
            return True
    return False


def _closed_form(eqs: list[sp.Expr], unknowns: list[sp.Symbol], psubs, seconds: float,
                 budget: Budget) -> list[dict]:
    """SymPy's solutions, or NotImplementedError when it finds no closed form: out of
    time, or failing inside (its Gröbner basis divides by zero on the two-mass chain
    with cubic springs; solveset calls atan2(u, 0) a nonlinear term).  Either way the
    numeric search takes over."""
    try:
        with time_limit(seconds, "solving for the equilibrium"):
            return _solve(eqs, unknowns, psubs, budget)
    except SymbolicTimeout:
        raise NotImplementedError("no closed form in time") from None
    except SetpointError:
        raise
    except (ArithmeticError, ValueError, TypeError, AttributeError, LookupError,
            NotImplementedError, RecursionError, sp.PolynomialError) as exc:
        raise NotImplementedError(f"SymPy failed: {type(exc).__name__}") from None


def expanded_terms(e: sp.Expr, cap: int = 10**9) -> int:
    """An upper bound on the number of terms of ``e`` expanded (a power of a sum by
    the multinomial count), computed from its structure without expanding."""
    if e.is_Add:
        return min(cap, sum(expanded_terms(a, cap) for a in e.args))
    if e.is_Mul:
        n = 1
        for a in e.args:
            n = min(cap, n * expanded_terms(a, cap))
        return n
    if e.is_Pow and e.exp.is_Integer and e.exp > 0:
        t = expanded_terms(e.base, cap)
        k = min(int(e.exp), 10**6)
        return min(cap, math.comb(k + t - 1, t - 1)) if t < 64 else cap
    return 1


def _solve(eqs: list[sp.Expr], unknowns: list[sp.Symbol], psubs, budget: Budget
           ) -> list[dict]:
    """All solutions.  Equations linear in the unknowns (the common case: the
    inputs and constant forces that hold a fixed posture) go through Gaussian
    elimination, which is much cheaper than SymPy's general ``solve``."""
    uset = set(unknowns)
    linear = all(not (sp.diff(e, u).free_symbols & uset) for e in eqs for u in unknowns)
    if linear:
        A, b = sp.linear_eq_to_matrix(eqs, unknowns)
        if A.shape[0] == A.shape[1] and A.shape[0] and not _identically_zero(A.det(), budget):
            x = A.LUsolve(b)
            return [{u: sp.factor_terms(sp.cancel(v)) for u, v in zip(unknowns, x)}]
    # check=False: SymPy's own check of each solution (checksol, simplifying every
    # residual symbolically) took two thirds of the solve, 1.6 of 2.3 s on the PVTOL
    # hover (measured), for the same solutions; the check below, at the nominal
    # values, drops what it would have (spurious roots, zero denominators).
    return [s for s in sp.solve(eqs, unknowns, dict=True, check=False)
            if _holds(eqs, s, psubs)]


def _holds(eqs: list[sp.Expr], sol: dict, psubs) -> bool:
    """Whether ``sol`` satisfies every equation at the nominal values (a solution
    still in terms of other unknowns is left to the caller's checks)."""
    if any(v.has(sp.Piecewise, sp.nan) for v in sol.values()):
        # sign conditions SymPy could not settle (|w|·w = g/k: "√(g/k) if √(g/k) ≥ 0,
        # else nan"), which its own check rejected too: no closed form, the numeric
        # search takes over
        return False
    if any(v.free_symbols - set(psubs) for v in sol.values()):
        return True
    for e in eqs:
        r = e.xreplace(sol)
        try:
            v = _n(r, psubs)
            scale = max([1.0] + [abs(_n(t, psubs)) for t in sp.Add.make_args(r)])
        except (SolverError, TypeError):
            # a zero denominator, a log of 0, or a complex candidate inside abs/sign's
            # comparison (SymPy raises TypeError there): no solution
            return False
        if abs(v) > 1e-9 * scale:
            return False
    return True


def _identically_zero(e: sp.Expr, budget: Budget) -> bool:
    from .statespace import _identically_zero as zero

    return zero(e, budget)


def _scale(e: sp.Expr, psubs) -> float:
    terms = sp.Add.make_args(sp.expand(e))
    try:
        return max(abs(_n(t, psubs)) for t in terms)
    except (SolverError, TypeError, ValueError):
        return 1.0


def _is_real(sol: dict, psubs) -> bool:
    for v in sol.values():
        if v.free_symbols - set(psubs):
            continue
        z = _n(v, psubs)
        if abs(z.imag) > IMAG_TOL * max(1.0, abs(z.real)):
            return False
    return True


def _numeric_solve(eqs, unknowns, psubs, guesses) -> dict[sp.Symbol, sp.Expr]:
    """Newton from the guess (SciPy's hybrid method with the exact Jacobian)."""
    import numpy as np
    from scipy.optimize import least_squares, root

    F = [e.subs(psubs) for e in eqs]
    # d sign(u)/du is 2·DiracDelta(u): 0 wherever it has a value, which is what a
    # numeric Jacobian sees too (the math module has no DiracDelta to call).
    J = ex.sparse_jacobian(sp.Matrix(F), unknowns).replace(
        sp.DiracDelta, lambda *a: sp.Integer(0))
    f_num = sp.lambdify([unknowns], F, modules="math")     # SymPy objects, not text
    j_num = sp.lambdify([unknowns], J.tolist(), modules="math")
    x0 = np.array([guesses.get(u.name, 0.1) for u in unknowns], dtype=float)

    def values(g, x):
        # complex, so that a residual like u − log(−1) = u − iπ is never cast to u (real
        # arithmetic cannot reach it: no equilibrium); math's ValueError (log of a
        # negative met on the way) is a point with no value, not a crash
        try:
            return np.asarray(g(list(x)), dtype=complex)
        except (ValueError, OverflowError, ZeroDivisionError):
            return np.full((len(F),) if g is f_num else (len(F), len(unknowns)), np.nan)

    def fun(x):
        return values(f_num, x).real

    def jac(x):
        return values(j_num, x).real

    if len(F) == len(unknowns):
        res = root(fun, x0, jac=jac, method="hybr")
        x = res.x
    else:
        res = least_squares(fun, x0, jac=jac)
        x = res.x
    rc = values(f_num, x)
    r = np.where(np.abs(rc.imag) > 0, np.abs(rc), rc.real)
    try:
        # A regular root: one more Newton step must be negligible (exp(x) = 0 "converges"
        # to x = −20 with a tiny residual, but the step there is still of order 1).
        step = np.linalg.lstsq(jac(x), r, rcond=None)[0]
    except (np.linalg.LinAlgError, ValueError):
        step = np.full_like(x, np.inf)
    if (not np.all(np.isfinite(r)) or np.max(np.abs(r)) > 1e-8 * max(1.0, np.max(np.abs(x)))
            or not np.all(np.isfinite(step)) or np.max(np.abs(step)) > 1e-6 * (1 + np.max(np.abs(x)))):
        raise SolverError(f"the numeric search from { {u.name: float(v) for u, v in zip(unknowns, x0)} } "
                          f"did not converge (residual {np.max(np.abs(r)):.3g})")
    return {u: sp.Float(float(v), 15) for u, v in zip(unknowns, x)}
