"""OperatingPoint → LinearModel: Jacobians at the equilibrium, symbolic and numeric.

In deviation variables δx = x − x̄, δu = u − ū, δw = w − w̄, δy = y − ȳ:
δẋ = A δx + B δu + E δw,  δy = C δx + D δu + F δw.
The symbolic matrices keep the operating point as symbols (θ̄, F̄, ...), the way
a student writes them; ``bar_values`` says what each stands for.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy as sp

from . import expr as ex
from ._stage import of_operating_point, stage
from .budget import DEFAULT, Budget
from .equilibrium import OperatingPoint
from .errors import AnalysisError, EquilibriumError
from .lti import StateSpace
from .steps import Relation, Step


S = sp.Symbol("s")
# Closed forms in the parameters for coupled blocks of A up to Budget.closed_form_block
# states: a larger block's characteristic polynomial (degree > 8 in s, coefficients in
# the parameters) has no factors SymPy finds in its budget, eigenvalues in closed form
# need degree ≤ 2, and G(s) runs to pages (a chain of 10 masses: 14 s of factoring
# for nothing).  Every example and test plant has at most 6 states.


def bar(name: str) -> sp.Symbol:
    return sp.Symbol(name + "_bar", real=True)


@dataclass(frozen=True)
class LinearModel:
    op: OperatingPoint
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    disturbances: tuple[str, ...]
    A_sym: sp.ImmutableMatrix
    B_sym: sp.ImmutableMatrix
    C_sym: sp.ImmutableMatrix
    D_sym: sp.ImmutableMatrix
    E_sym: sp.ImmutableMatrix
    F_sym: sp.ImmutableMatrix
    bar_values: tuple[tuple[sp.Symbol, sp.Expr], ...]   # θ̄ -> π/4, F̄ -> closed form, ...
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: np.ndarray
    F: np.ndarray
    y_bar: tuple[float, ...]
    steps: tuple[Step, ...] = field(default_factory=tuple)

    @cached_property
    def system(self) -> StateSpace:
        """The numeric linearization as one lti.StateSpace: the inputs, then the
        disturbances (B | E, D | F), outputs and states by name, in deviation variables."""
        return StateSpace(self.A, np.hstack([self.B, self.E]), self.C,
                          np.hstack([self.D, self.F]), self.inputs + self.disturbances,
                          self.outputs, self.states)

    def to_control(self):
        """This linearization as a python-control StateSpace: states, inputs (then the
        disturbances: B | E, D | F) and outputs by name, in deviation variables."""
        return self.system.to_control(name=self.op.model.name)

    def characteristic_polynomial(self) -> sp.Poly:
        """det(sI − A) at the operating point as a polynomial in s."""
        cached = self.__dict__.get("_charpoly")
        if cached is None:
            cached = charpoly(sp.Matrix(self.at_point(self.A_sym)))
            object.__setattr__(self, "_charpoly", cached)
        return cached

    def closed_forms_skipped(self, budget: Budget = DEFAULT) -> str:
        """Why the closed forms in the parameters (det(sI − A) factored, symbolic
        eigenvalues and G(s)) are not attempted, or "" when they are.  Their size
        grows like (entries of A)^n: past budget.closed_form_ops operations in A they run
        to thousands of terms nobody reads, and computing them only waits out the
        time limits (the double pendulum at a tilted posture: 509 operations,
        about 8 s for nothing)."""
        ops = self.__dict__.get("_ops")
        if ops is None:
            ops = int(sp.count_ops(self.at_point(self.A_sym)))
            object.__setattr__(self, "_ops", ops)
        block = self.__dict__.get("_block")
        if block is None:
            block = _largest_block(self.A)
            object.__setattr__(self, "_block", block)
        if block > budget.closed_form_block:
            return (f"A couples {block} states in one block (limit {budget.closed_form_block}"
                    "): no closed form to find at that degree; numeric values below")
        if ops > budget.closed_form_ops:
            return (f"the symbolic A has {ops} operations (limit {budget.closed_form_ops}): a closed "
                    f"form would run to thousands of terms")
        return ""

    def characteristic_factors(self, budget: Budget = DEFAULT
                               ) -> tuple[sp.Expr, tuple[tuple[sp.Expr, int], ...]]:
        """det(sI − A) = lead · Π fᵢ(s)^kᵢ with each fᵢ monic and irreducible over the
        parameters.  A is first split into the strongly connected blocks of its
        sparsity graph (block-triangular form), so each factorization is small: for
        the ROV that is z, z' and (θ, θ'), instead of one quartic with symbols."""
        cached = self.__dict__.get("_charfactors")
        if cached is None:
            cached = _block_factors(sp.Matrix(self.at_point(self.A_sym)), budget)
            object.__setattr__(self, "_charfactors", cached)
        return cached

    @property
    def model(self):
        return self.op.model

    @property
    def n(self) -> int:
        return len(self.states)

    def at_point(self, M: sp.ImmutableMatrix) -> sp.ImmutableMatrix:
        """M with the operating-point symbols whose value is a plain number replaced
        by it (θ̄ = 0 collapses sin θ̄ cos θ̄ terms), unless that brings in irrational
        constants (θ̄ = π/4 gives √2, which makes every later cancel slow and the
        result unreadable: then cos θ̄ stays, as a student writes it).  Values that
        depend on parameters (F̄ = −(W d cos α + …)/b) stay symbols, and so do the
        Floats of a numeric search: terms that cancel exactly in T̄ (the CSTR's
        E·UA/T̄ − E·UA·T̄/T̄²) would leave 1e-19·E·UA behind in G(s)."""
        memo = self.__dict__.setdefault("_at_point_memo", {})
        if M in memo:
            return memo[M]
        memo[M] = result = self._at_point(M)
        return result

    def _at_point(self, M: sp.ImmutableMatrix) -> sp.ImmutableMatrix:
        simple = {b: v for b, v in self.bar_values if not v.free_symbols and not v.has(sp.Float)}
        if not simple:
            return M
        def irrational(mat):
            return {a for a in mat.atoms(sp.Pow, sp.Function)
                    if a.is_number and not a.is_Rational}
        base = irrational(M)
        current = sp.ImmutableMatrix(M)
        # All at once first: √(h̄1 − h̄2) with h̄1 = 2, h̄2 = 1 only simplifies when both go
        # in together; one at a time, neither is accepted and every later step works on
        # radicals of symbols (the factorization and G(s) then time out).
        together = current.xreplace(simple)
        if not (irrational(together) - base):
            together = together.applyfunc(sp.cancel)
            if sp.count_ops(together) < sp.count_ops(current):
                current = together
        for b, v in simple.items():
            if b not in current.free_symbols:
                continue
            trial = current.xreplace({b: v})
            if irrational(trial) - base:
                continue
            trial = trial.applyfunc(sp.cancel)
            # Only when it makes the matrix simpler (θ̄ = 0 does; h̄ = 1/2 in √(h̄1 − h̄2) does not).
            if sp.count_ops(trial) < sp.count_ops(current):
                current = trial
        return sp.ImmutableMatrix(current)

    def numeric_subs(self) -> dict[sp.Symbol, float]:
        subs: dict[sp.Symbol, float] = dict(self.op.parameters)
        vals = self.op.values
        for b, _ in self.bar_values:
            subs[b] = vals[b.name[:-4]]
        # A disturbance's symbol is its parameter; a value fixed in [operating_point]
        # replaces the nominal one here too (A, B, ... already use it).
        for w in self.model.disturbances:
            subs[w] = vals[w.name]
        return subs


def _largest_block(A: np.ndarray) -> int:
    """The size of the largest strongly connected block of A's sparsity graph."""
    n = A.shape[0]
    if n == 0:
        return 0
    edges = {i: [j for j in np.flatnonzero(A[i]) if j != i] for i in range(n)}
    return max(len(c) for c in _strong_components(n, edges))


def _strong_components(n: int, edges: dict[int, list[int]]) -> list[list[int]]:
    """Tarjan's algorithm (iterative): the strongly connected components."""
    index: dict[int, int] = {}
    low: dict[int, int] = {}
    on_stack: set[int] = set()
    stack: list[int] = []
    out: list[list[int]] = []
    counter = 0
    for root in range(n):
        if root in index:
            continue
        work = [(root, iter(edges.get(root, [])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(edges.get(w, []))))
                    advanced = True
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                out.append(sorted(comp))
    return out


def _non_polynomial_atoms(M: sp.Matrix) -> set:
    """Function values and non-integer powers: what keeps M out of a polynomial ring."""
    return set(M.atoms(sp.Function)) | {p for p in M.atoms(sp.Pow) if not p.exp.is_Integer}


def atomize(*mats: sp.Matrix) -> tuple[list[sp.Matrix], dict]:
    """Replace cos θ̄, √(g h̄), ... by plain symbols, so SymPy's polynomial domains
    (fast, exact) apply instead of its slow EX domain, which also trips on trig
    coefficients in ``charpoly``.  Relations between them (sin² + cos² = 1) are not
    used; the numeric cancellation check catches what that misses."""
    atoms: set = set().union(*(_non_polynomial_atoms(M) for M in mats))
    rep = {a: sp.Dummy(f"a{i}") for i, a in enumerate(sorted(atoms, key=sp.default_sort_key))}
    return [M.xreplace(rep) for M in mats], {v: k for k, v in rep.items()}


def charpoly(A: sp.Matrix) -> sp.Poly:
    """det(sI − A) as a polynomial in s (coefficients in the parameters)."""
    if A.shape[0] == 0:
        return sp.Poly(1, S)
    (Aa,), back = atomize(A)
    return sp.Poly([c.xreplace(back) for c in Aa.charpoly(S).all_coeffs()], S)


class CharpolyDifferences:
    """det(sI − B) − det(sI − A) for several B = A − b·c, with det(sI − A) computed
    once.  Subtracted while both are polynomials over the same atomized ring:
    subtracting finished polynomials makes SymPy unify two expression domains,
    which took most of the transfer-function time."""

    def __init__(self, A: sp.Matrix):
        self.n = A.shape[0]
        self.rep: dict = {}
        if self.n:
            self.base = self._atomize(A).charpoly(S)

    def _atomize(self, M: sp.Matrix) -> sp.Matrix:
        for a in sorted(_non_polynomial_atoms(M) - set(self.rep), key=sp.default_sort_key):
            self.rep[a] = sp.Dummy(f"a{len(self.rep)}")
        return M.xreplace(self.rep)

    def __call__(self, B: sp.Matrix) -> sp.Poly:
        if self.n == 0:
            return sp.Poly(0, S)
        diff = self._atomize(B).charpoly(S) - self.base
        back = {v: k for k, v in self.rep.items()}
        return sp.Poly([c.xreplace(back) for c in diff.all_coeffs()], S)


def _irreducible_by_specialization(p: sp.Poly) -> bool:
    """True when p(s) is certainly irreducible over its coefficient field: a
    specialization of the other symbols that keeps the degree and is irreducible
    over Q proves it (a factorization would specialize too).  Univariate factoring
    over Q is fast; SymPy's multivariate factor_list took 2.5 s on the double
    pendulum's quartic only to return it whole."""
    import random

    gens = sorted(set().union(*(c.free_symbols for c in p.all_coeffs())) - {S},
                  key=lambda x: x.name if hasattr(x, "name") else str(x))
    if not gens or p.degree() < 2:
        return False
    rng = random.Random(20261213)
    for _ in range(2):
        point = {g: sp.Integer(rng.randint(3, 97)) for g in gens}
        coeffs = [c.xreplace(point) for c in p.all_coeffs()]
        # A vanishing denominator gives zoo/nan, a vanishing leading coefficient a
        # lower degree: neither specialization proves anything.
        if not all(c.is_Rational for c in coeffs) or coeffs[0] == 0:
            continue
        q = sp.Poly(coeffs, S, domain="QQ")
        if q.degree() == p.degree() and q.is_irreducible:
            return True
    return False


def _block_factors(A: sp.Matrix, budget: Budget):
    from .errors import SymbolicTimeout

    n = A.shape[0]
    if n == 0:
        return sp.Integer(1), ()
    edges = {i: [j for j in range(n) if j != i and A[i, j] != 0] for i in range(n)}
    lead = sp.Integer(1)
    factors: dict[sp.Expr, int] = {}
    for comp in _strong_components(n, edges):
        (block,), back = atomize(A.extract(comp, comp))
        cp = block.charpoly(S)
        try:
            with budget.limit("factor", "factoring the characteristic polynomial"):
                pcp = sp.Poly.new(cp.rep, S)   # the PurePoly as it is (no expression round trip)
                if _irreducible_by_specialization(pcp):
                    c, parts = pcp.LC(), [(pcp.monic(), 1)]
                else:
                    c, parts = sp.factor_list(pcp)
        except (SymbolicTimeout, sp.PolynomialError, NotImplementedError, TypeError):
            # TypeError: SymPy's factoring over RR with symbols (a numeric equilibrium
            # in exp(−E/(R T̄)) leaves Floats among the parameters) calls abs() on a
            # rational function; keep the polynomial unfactored, as after a timeout.
            c, parts = sp.Integer(1), [(sp.Poly.new(cp.rep, S), 1)]
        c = sp.Mul(c).xreplace(back)
        parts = [(sp.Poly(f.as_expr().xreplace(back), S), k) for f, k in parts]
        lead *= c
        for f, k in parts:
            monic = f.monic() if f.LC() != 1 else f
            lead *= f.LC() ** k if f.LC() != 1 else 1
            e = monic.as_expr()
            factors[e] = factors.get(e, 0) + k
    return sp.cancel(lead), tuple(factors.items())


def _abs_products(e: sp.Expr) -> sp.Expr:
    """x·sign(x) → |x| (the symbols are real): d(n|n|)/dn = |n| + n·sign(n) then reads
    2|n̄|, as a student writes it, instead of n̄·sign(n̄) + |n̄|."""
    if not e.has(sp.sign):
        return e

    def fold(m):
        args = list(m.args)
        for s in [a for a in args if isinstance(a, sp.sign)]:
            if s.args[0] in args and s in args:
                args.remove(s)
                args.remove(s.args[0])
                args.append(sp.Abs(s.args[0]))
        return sp.Mul(*args)
    return e.replace(lambda m: m.is_Mul and any(isinstance(a, sp.sign) for a in m.args), fold)


def _complex(e: sp.Expr) -> complex:
    """An evaluated entry as a complex number; nan for what has no number (zoo, nan,
    DiracDelta(0) from the derivative of sign(x') at x' = 0)."""
    try:
        return complex(e)
    except (TypeError, ValueError):
        return complex("nan")


def _output_value(model, name: str, value: sp.Expr, e: sp.Expr) -> float:
    """ȳ of one output: a finite real number, or the output cannot be linearized
    around this point ((-8)^(1/3) is the complex principal root, asin(9) complex)."""
    v = _complex(sp.N(value, 17))
    if not (np.isfinite(v) and abs(v.imag) <= 1e-12 * max(1.0, abs(v.real))):
        raise EquilibriumError(
            f"output {name} = {ex.to_text(e)} is not a finite real number at the operating "
            f"point ({ex.to_text(value)})", file=model.source, symbol=name,
            hint="outputs must be real at the equilibrium: for a real cube root of a "
                 "negative number write -(8)^(1/3); check asin/acos/log/sqrt arguments")
    return v.real


@stage("the linearization", AnalysisError, subject=of_operating_point,
       hint="the operating point may sit where the model is not differentiable (sign, abs, min, "
            "max at their corner; a division by zero): move it, or smooth the model")
def linearize(op: OperatingPoint) -> LinearModel:
    model = op.model
    x = list(model.states)
    u = list(model.inputs)
    w = list(model.disturbances)
    f, h = model.f, model.h
    vals = op.values
    exact = op.exact

    # x̄ etc. as symbols; derivative states are 0 at rest.
    at: dict[sp.Symbol, sp.Expr] = {}
    bars: list[tuple[sp.Symbol, sp.Expr]] = []
    for s in x + u + list(model.unknowns) + w:
        base, k = ex.split_derivative(s.name)
        if k:
            at[s] = sp.Integer(0)
        elif s in w:
            at[s] = s               # a disturbance's nominal value is its parameter
        else:
            b = bar(s.name)
            at[s] = b
            bars.append((b, exact[s.name]))

    def jac(vec, wrt):
        if not wrt:
            return sp.ImmutableMatrix(sp.zeros(len(vec), 0))
        return sp.ImmutableMatrix(ex.sparse_jacobian(vec, wrt).xreplace(at)
                                  .applyfunc(_abs_products))

    A_s, B_s, E_s = jac(f, x), jac(f, u), jac(f, w)
    C_s, D_s, F_s = jac(h, x), jac(h, u), jac(h, w)
    # Drop bars that end up unused (e.g. the ROV's z̄): they only clutter.
    used = set().union(*(M.free_symbols for M in (A_s, B_s, C_s, D_s, E_s, F_s)))
    bars = [(b, v) for b, v in bars if b in used]

    subs: dict[sp.Symbol, float] = dict(op.parameters)
    for s in x + u + list(model.unknowns):
        if not ex.split_derivative(s.name)[1]:
            subs[bar(s.name)] = vals[s.name]
    for s in w:
        subs[s] = vals[s.name]

    def num(M: sp.ImmutableMatrix, label: str, rows: list, cols: list) -> np.ndarray:
        if M.shape[0] * M.shape[1] == 0:
            arr = np.zeros(M.shape)
            arr.setflags(write=False)
            return arr
        fl = {k: sp.Float(v, 17) for k, v in subs.items()}
        # an entry that overflows a double (evalf of it may never return) is infinite
        huge = {e for e in set(M) if ex.overflows(e, subs)}
        if huge:
            M = M.xreplace({e: sp.oo for e in huge})
        try:
            out = np.array(M.xreplace(fl).evalf(17).tolist(), dtype=complex)
        except TypeError:           # zoo / nan left symbolic by evalf
            out = np.array([[_complex(e) for e in M.xreplace(fl).evalf(17).row(i)]
                            for i in range(M.rows)])
        bad = ~np.isfinite(out) | (np.abs(np.nan_to_num(out.imag)) > 1e-12)
        if np.any(bad):
            # The user's operating point sits where f or h is not differentiable
            # (1/x at x = 0, √h at h = 0): a model input error, exit 2, say where.
            i, j = (int(k) for k in np.argwhere(bad)[0])
            v = out[i, j]
            what = (f"is complex ({v.real:.6g} {'-' if v.imag < 0 else '+'} "
                    f"{abs(v.imag):.6g}j)"
                    if np.isfinite(v) else "is infinite or undefined")
            raise EquilibriumError(
                f"the linearization is not finite and real at this operating point: "
                f"{label}[{rows[i]}, {cols[j]}] = {sp.sstr(M[i, j])} {what} there",
                file=model.source, values={"matrix": label, "entry": (rows[i], cols[j])},
                hint="move the operating point away from the singularity (a division "
                     "by zero or a square root of a negative number)")
        arr = out.real.copy()
        arr.setflags(write=False)
        return arr

    xs, us, ws = [v.name for v in x], [v.name for v in u], [v.name for v in w]
    ys = list(model.output_names)
    A, B, C, D, E, F = (num(M, lab, r, c) for M, lab, r, c in (
        (A_s, "A", xs, xs), (B_s, "B", xs, us), (C_s, "C", ys, xs), (D_s, "D", ys, us),
        (E_s, "E", xs, ws), (F_s, "F", ys, ws)))
    y_bar_full = h.subs({s: vals[s.name] for s in x + u + list(model.unknowns) + w}
                        ).subs(op.parameters)
    y_bar = tuple(_output_value(model, name, v, y) for name, v, y in
                  zip(model.output_names, y_bar_full, model.h))

    steps = [
        Step.of("Deviation variables",
                "Around the operating point: " + ", ".join(
                    f"δ{s.name} = {s.name} − {s.name}̄" for s in x if not ex.split_derivative(s.name)[1])
                + "; " + ", ".join(f"δ{s.name} = {s.name} − {s.name}̄" for s in u) + "."),
        Step.of("Jacobians (symbolic)",
                "First-order Taylor expansion: A = ∂f/∂x, B = ∂f/∂u, C = ∂h/∂x, D = ∂h/∂u "
                "at the operating point.",
                Relation(sp.Symbol("A"), A_s), Relation(sp.Symbol("B"), B_s),
                Relation(sp.Symbol("C"), C_s), Relation(sp.Symbol("D"), D_s),
                *([Relation(sp.Symbol("E"), E_s), Relation(sp.Symbol("F"), F_s)] if w else [])),
        Step.of("Operating point values", "",
                *[Relation(b, v) for b, v in bars]),
        Step.of("Jacobians (numeric)", "",
                Relation(sp.Symbol("A"), sp.ImmutableMatrix(A.round(10))),
                Relation(sp.Symbol("B"), sp.ImmutableMatrix(B.round(10))),
                Relation(sp.Symbol("C"), sp.ImmutableMatrix(C.round(10))),
                Relation(sp.Symbol("D"), sp.ImmutableMatrix(D.round(10)))),
        Step.of("Linear model", "In deviation variables: δẋ = A δx + B δu"
                + (" + E δw" if w else "") + ",  δy = C δx + D δu" + (" + F δw" if w else "")
                + "."),
    ]
    return LinearModel(
        op=op, states=tuple(model.state_names), inputs=tuple(model.input_names),
        outputs=tuple(model.output_names), disturbances=tuple(model.disturbance_names),
        A_sym=A_s, B_sym=B_s, C_sym=C_s, D_sym=D_s, E_sym=E_s, F_sym=F_s,
        bar_values=tuple(bars), A=A, B=B, C=C, D=D, E=E, F=F, y_bar=y_bar,
        steps=tuple(steps))
