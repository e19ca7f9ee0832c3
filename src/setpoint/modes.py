"""LinearModel → free evolution and stability.

x(t) = e^{At} x0 = M(A, x0)·m(t): the modes m(t) are t^j e^{λt} for real λ and
t^j e^{σt}cos ωt, t^j e^{σt}sin ωt for a pair σ ± jω (real modal form), with
j below the eigenvalue's index in the minimal polynomial (Jordan chains).
The coefficients come from the spectral projectors P_λ (built from a basis of
each generalized eigenspace, found by SVD) and the nilpotent parts N = (A − λI)P_λ:
e^{At} = Σ_λ e^{λt} Σ_j t^j/j! N^j P_λ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from sympy.polys.polyroots import roots_linear, roots_quadratic
import sympy as sp

from . import budget as budgets
from ._stage import of_linear, stage
from .budget import Budget
from .errors import AnalysisError, SymbolicTimeout
from .linearize import LinearModel
from .lti.roots import cluster_roots
from .steps import Relation, Step



@dataclass(frozen=True)
class Eigenvalue:
    value: complex
    algebraic: int
    geometric: int
    index: int            # multiplicity in the minimal polynomial


@dataclass(frozen=True)
class Mode:
    eigenvalue: complex
    power: int             # t^power
    kind: str              # "exp", "cos" or "sin"
    coefficient: np.ndarray  # G with x(t) ⊃ m(t)·G x0

    def expression(self, t: sp.Symbol, digits: int = 6) -> sp.Expr:
        lam = self.eigenvalue
        sigma = sp.Float(_clean(lam.real), digits)
        omega = sp.Float(_clean(abs(lam.imag)), digits)
        pre = t ** self.power if self.power else sp.Integer(1)
        growth = sp.exp(sigma * t) if lam.real != 0 else sp.Integer(1)
        if self.kind == "exp":
            return pre * growth
        trig = sp.cos(omega * t) if self.kind == "cos" else sp.sin(omega * t)
        return pre * growth * trig

    def describe(self) -> str:
        lam = self.eigenvalue
        pre = "" if self.power == 0 else ("t·" if self.power == 1 else f"t^{self.power}·")
        if self.kind == "exp":
            core = "1" if lam.real == 0 else f"e^({_times_t(lam.real)})"
            if pre and core == "1":
                return pre[:-1]
            return pre + core
        ex = "" if lam.real == 0 else f"e^({_times_t(lam.real)})·"
        return f"{pre}{ex}{self.kind}({_times_t(abs(lam.imag))})"

    def behaviour(self) -> str:
        re = self.eigenvalue.real
        osc = self.kind != "exp"
        if re < 0:
            return "converges to 0" + (", oscillating" if osc else "")
        if re > 0:
            return "diverges" + (", oscillating" if osc else "")
        if self.power > 0:
            return "diverges (polynomially)"
        return "oscillates with constant amplitude" if osc else "constant"


@dataclass(frozen=True)
class FreeEvolution:
    eigenvalues: tuple[Eigenvalue, ...]
    modes: tuple[Mode, ...]
    stability: str                 # "asymptotically stable" | "marginally stable" | "unstable"
    attractive: bool
    reason: str
    symbolic_eigenvalues: tuple[sp.Expr, ...] | None
    characteristic_polynomial: sp.Expr | None
    steps: tuple[Step, ...] = field(default_factory=tuple)

    @property
    def eigenvalue_list(self) -> list[complex]:
        out: list[complex] = []
        for e in self.eigenvalues:
            out.extend([e.value] * e.algebraic)
        return sorted(out, key=lambda z: (z.real, z.imag))

    def M(self, x0: np.ndarray) -> np.ndarray:
        """M(A, x0): column k multiplies mode k."""
        x0 = np.asarray(x0, dtype=float)
        return np.column_stack([m.coefficient @ x0 for m in self.modes])

    def m(self, t: float) -> np.ndarray:
        vals = []
        for mode in self.modes:
            lam = mode.eigenvalue
            base = t ** mode.power * math.exp(lam.real * t)
            if mode.kind == "cos":
                base *= math.cos(abs(lam.imag) * t)
            elif mode.kind == "sin":
                base *= math.sin(abs(lam.imag) * t)
            vals.append(base)
        return np.array(vals)

    def evolve(self, x0: np.ndarray, t: float) -> np.ndarray:
        return self.M(x0) @ self.m(t)


def _fmt(v: float) -> str:
    return f"{_clean(v):.6g}"


def _times_t(v: float) -> str:
    """v·t as a reader writes it: t, -t, 0.5 t."""
    text = _fmt(v)
    return {"1": "t", "-1": "-t"}.get(text, f"{text} t")


def _clean(v: float) -> float:
    return 0.0 if abs(v) < 1e-14 else float(v)


def _rank(M: np.ndarray, scale: float) -> int:
    if M.size == 0:
        return 0
    s = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(s > 1e-9 * max(scale, 1e-300) * max(M.shape)))


def _null_basis(M: np.ndarray, dim: int) -> np.ndarray:
    _, _, vh = np.linalg.svd(M)
    return vh[-dim:].conj().T


def cluster_eigenvalues(A: np.ndarray) -> list[tuple[complex, int]]:
    n = A.shape[0]
    if n == 0:
        return []
    lam = np.linalg.eigvals(A)
    return cluster_roots(lam, max(1.0, float(np.max(np.abs(lam)))))


@stage("the free evolution (modes)", AnalysisError, subject=of_linear,
       hint="extreme parameter values (near 1e308 or 1e-308) make the matrices "
            "unusable: rescale the model's units")
def free_evolution(lin: LinearModel, budget: Budget | None = None) -> FreeEvolution:
    """Eigenvalues, modes and stability of δẋ = A δx; ``budget`` bounds the closed
    forms in the parameters (setpoint.budget)."""
    budget = budgets.of(budget, lin.model)
    A = np.asarray(lin.A, dtype=float)
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(A)))
    clusters = cluster_eigenvalues(A)
    eigs: list[Eigenvalue] = []
    bases: list[np.ndarray] = []
    for lam, k in clusters:
        N = A - lam * np.eye(n)
        Nk = np.linalg.matrix_power(N, k)
        V = _null_basis(Nk, k)
        geometric = n - _rank(N, scale)
        index = 1
        while index < k and np.linalg.norm(np.linalg.matrix_power(N, index) @ V) > 1e-7 * scale ** index:
            index += 1
        eigs.append(Eigenvalue(lam, k, geometric, index))
        bases.append(V)
    modes: list[Mode] = []
    if n:
        T = np.hstack(bases)
        Tinv = np.linalg.inv(T)
        row = 0
        for e, V in zip(eigs, bases):
            k = e.algebraic
            P = V @ Tinv[row: row + k]
            row += k
            if e.value.imag < 0:
                continue
            N = A - e.value * np.eye(n)
            Nj = np.eye(n, dtype=complex)
            for j in range(e.index):
                G = Nj @ P / math.factorial(j)
                if e.value.imag == 0:
                    modes.append(Mode(e.value, j, "exp", _freeze(G.real)))
                else:
                    modes.append(Mode(e.value, j, "cos", _freeze(2 * G.real)))
                    modes.append(Mode(e.value, j, "sin", _freeze(-2 * G.imag)))
                Nj = Nj @ N
    # Stability from the eigenvalues; the imaginary axis needs the minimal polynomial.
    unstable = [e for e in eigs if e.value.real > 0]
    axis = [e for e in eigs if e.value.real == 0]
    if unstable:
        stability = "unstable"
        reason = ("eigenvalue" + ("s " if len(unstable) > 1 else " ")
                  + ", ".join(_fmt_c(e.value) for e in unstable) + " with positive real part")
    elif any(e.index > 1 for e in axis):
        bad = [e for e in axis if e.index > 1]
        stability = "unstable"
        reason = "; ".join(
            f"eigenvalue {_fmt_c(e.value)} on the imaginary axis has algebraic multiplicity "
            f"{e.algebraic} but geometric multiplicity {e.geometric}: it is not simple in the "
            f"minimal polynomial, so the mode t·e^({_fmt_c(e.value)} t) grows" for e in bad)
    elif axis:
        stability = "marginally stable"
        reason = ("no eigenvalue with positive real part; "
                  + ", ".join(_fmt_c(e.value) for e in axis)
                  + (" is" if len(axis) == 1 else " are")
                  + " on the imaginary axis and simple in the minimal polynomial")
    else:
        stability = "asymptotically stable"
        reason = "every eigenvalue has negative real part"
    attractive = stability == "asymptotically stable"

    sym_eigs, charpoly = _symbolic_eigenvalues(lin, budget)
    lam = sp.Symbol("lambda")
    steps = []
    if charpoly is not None:
        steps.append(Step.of("Characteristic polynomial", "",
                             Relation(sp.Symbol("det(λI − A)"), charpoly)))
    elif lin.closed_forms_skipped(budget):
        steps.append(Step.of("Characteristic polynomial",
                             f"Not in closed form: {lin.closed_forms_skipped(budget)}."))
    if sym_eigs:
        steps.append(Step.of("Eigenvalues (symbolic)", "",
                             *[Relation(sp.Symbol(f"λ{i + 1}"), e) for i, e in enumerate(sym_eigs)]))
    steps.append(Step.of("Eigenvalues (numeric)", "",
                         *[Relation(sp.Symbol(f"λ{i + 1}"), _sym_c(z))
                           for i, z in enumerate(sorted(
                               [e.value for e in eigs for _ in range(e.algebraic)],
                               key=lambda z: (z.real, z.imag)))]))
    t = sp.Symbol("t")
    steps.append(Step.of("Modes", "x(t) = e^{At}x0 = M(A, x0)·m(t), with the modes:",
                         Relation(sp.Symbol("m(t)"),
                                  sp.ImmutableMatrix([m.expression(t) for m in modes]))))
    steps.append(Step.of("Stability", f"{stability.capitalize()}: {reason}. "
                         + ("The equilibrium is attractive." if attractive else
                            "The equilibrium is not attractive.")))
    # Dominant (slowest) modes first, as a student lists them: 1, then e^{σt}cos, ...
    modes.sort(key=lambda md: (-md.eigenvalue.real, md.power, abs(md.eigenvalue.imag),
                               md.kind != "cos"))
    return FreeEvolution(tuple(eigs), tuple(modes), stability, attractive, reason,
                         sym_eigs, charpoly, tuple(steps))


def _freeze(G: np.ndarray) -> np.ndarray:
    big = max(1.0, float(np.max(np.abs(G)))) if G.size else 1.0
    G = np.where(np.abs(G) < 1e-13 * big, 0.0, G)
    # Exact small integers (the 1 of a state's own mode) print as integers.
    near = np.round(G)
    G = np.where((np.abs(G - near) < 1e-12 * big) & (np.abs(near) <= 10), near, G)
    G.setflags(write=False)
    return G


def _fmt_c(z: complex) -> str:
    if z.imag == 0:
        return _fmt(z.real)
    sign = "+" if z.imag > 0 else "−"
    return f"{_fmt(z.real)} {sign} {_fmt(abs(z.imag))}j"


def _sym_c(z: complex) -> sp.Expr:
    re = sp.Float(_clean(z.real), 10) if z.real else sp.Integer(0)
    if z.imag == 0:
        return re
    return re + sp.Float(z.imag, 10) * sp.I


def _quadratic_roots(pf: sp.Poly, budget: Budget = budgets.DEFAULT) -> list[sp.Expr]:
    """SymPy's closed forms, whose simplification of the discriminant can run for
    seconds when the coefficients hold functions of the operating point (tanh of a
    numeric speed: 4 s, then no closed form at all, measured on a servo with
    friction); past a second, the same formula unsimplified."""
    try:
        with budget.limit("quadratic", "simplifying a quadratic's roots"):
            return roots_quadratic(pf)
    except SymbolicTimeout:
        a, b, c = pf.all_coeffs()
        mid, half = -b / (2 * a), sp.sqrt(b ** 2 - 4 * a * c) / (2 * a)
        return [mid - half, mid + half]


def _symbolic_eigenvalues(lin: LinearModel, budget: Budget):
    """Eigenvalues in the parameters, when the characteristic polynomial factors
    into pieces of degree ≤ 2 in reasonable time."""
    lam = sp.Symbol("lambda")
    s = sp.Symbol("s")
    if lin.closed_forms_skipped(budget):
        return None, None
    try:
        with budget.limit("eigenvalues", "the eigenvalues in closed form"):
            lead, factors = lin.characteristic_factors(budget)
            product = lead * sp.Mul(*[f.xreplace({s: lam}) ** k for f, k in factors])
            roots: list[sp.Expr] = []
            for factor, mult in factors:
                deg = sp.degree(factor, s)
                if deg == 0:
                    continue
                if deg > 2:
                    return None, product
                # The factors are irreducible already: SymPy's closed forms directly,
                # without roots()'s own factoring and decomposition pass (a third of
                # the eigenvalue time for the ROV).
                pf = sp.Poly(factor, s)
                for r in (roots_linear(pf) if deg == 1 else _quadratic_roots(pf, budget)):
                    roots.extend([r] * mult)
            # Same order as the numeric list (by real, then imaginary part), so λ1 is λ1 in both.
            fl = {k: sp.Float(v, 20) for k, v in lin.numeric_subs().items()}

            def key(r):
                z = complex(r.xreplace(fl).evalf(15))
                return (round(z.real, 9), round(z.imag, 9))
            roots.sort(key=key)
            return tuple(roots), product
    except (SymbolicTimeout, sp.PolynomialError, NotImplementedError):
        return None, None
    except (TypeError, ValueError, AttributeError):
        # The closed form is a courtesy; a SymPy internal failure must not stop the analysis.
        return None, None
