"""LinearModel → transfer functions, symbolic (lowest terms) and numeric.

G(s) = C adj(sI − A) B / det(sI − A) + D, then one ``cancel``: inverting
sI − A symbolically and simplifying blew up to degree 75 on the ROV, the
adjugate/determinant route takes a fraction of a second.  Numeric
coefficients are the symbolic ones evaluated, so a coefficient that is
exactly zero (the ROV's pole at the origin) stays exactly zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import sympy as sp

from . import budget as budgets
from ._stage import of_linear, stage
from .budget import Budget
from .errors import AnalysisError, SymbolicTimeout
from .linearize import CharpolyDifferences, LinearModel
from .lti.roots import polynomial_roots, sorted_roots
from .lti.state_space import LARGE_STATES, siso_coefficients, siso_pair
from .lti import TransferFunction as NumericTF
from .lti.transfer_function import BodeFactor, bode_factors
from .bodeform import BodeForm, BodeTerm
from .steps import Relation, Step

S = sp.Symbol("s")
CANCEL_TOL = 1e-6
TIDY_OPS = 300


@dataclass(frozen=True)
class TransferFunction:
    input: str
    output: str
    kind: str                         # "input" or "disturbance"
    num_sym: sp.Expr | None           # polynomial in s (None if symbolic timed out)
    den_sym: sp.Expr | None           # monic polynomial in s
    num: tuple[float, ...]            # descending powers
    den: tuple[float, ...]            # monic
    zeros: tuple[complex, ...]
    poles: tuple[complex, ...]
    gain: float                       # K0 of the zero-pole-gain form
    type: int                         # poles at the origin
    bode_gain: float                  # lim s→0 s^type G(s)
    factors: tuple[BodeFactor, ...]
    minimum_phase: bool
    cancelled: tuple[complex, ...]    # hidden modes: eigenvalues of A that are not poles
    steps: tuple[Step, ...] = field(default_factory=tuple)
    symbolic_note: str = ""           # why num_sym is None, when it is
    # a dead time on the input or the output ([model] delay): G(s) = N/D · e^{−s·delay}.
    # num, den, zeros and poles are the rational part's (a rational root locus or pole
    # list needs a Padé approximant, design.sampling.PADE_ORDER, said where used)
    delay: float = 0.0

    @property
    def expression(self) -> sp.Expr | None:
        if self.num_sym is None:
            return None
        return self.num_sym / self.den_sym

    def numeric_expression(self, digits: int = 6) -> sp.Expr:
        num = sum(sp.Float(c, digits) * S ** (len(self.num) - 1 - i) for i, c in enumerate(self.num) if c)
        den = sum(sp.Float(c, digits) * S ** (len(self.den) - 1 - i) for i, c in enumerate(self.den) if c)
        return num / den

    def __call__(self, s: complex) -> complex:
        g = complex(np.polyval(self.num, s) / np.polyval(self.den, s))
        return g * complex(np.exp(-s * self.delay)) if self.delay else g

    @cached_property
    def numeric(self) -> NumericTF:
        """The rational part as setpoint's one numeric transfer function (lti), with the
        zeros and poles found here (the dead time, ``delay``, is not in it)."""
        return NumericTF(self.num, self.den, input=self.input, output=self.output,
                         zeros=self.zeros, poles=self.poles)

    def to_control(self):
        """G(s) (its rational part) as a python-control TransferFunction from ``input``
        to ``output``."""
        return self.numeric.to_control()


def _numeric_coeffs(poly: sp.Poly, subs: dict) -> np.ndarray:
    fl = {k: sp.Float(v, 17) for k, v in subs.items()}
    out = []
    for c in poly.all_coeffs():
        if c == 0:
            out.append(0.0)
        else:
            out.append(float(sp.N(c.xreplace(fl), 17)))
    return np.array(out, dtype=float)


def _lowest_terms(num: sp.Expr, lin: LinearModel, subs: dict, budget: Budget
                  ) -> tuple[sp.Poly, sp.Poly]:
    """num / det(sI − A) in lowest terms, monic denominator.

    det(sI − A) is known factored (irreducible factors over the parameters), so a
    common factor can only be one of those: a factor is divided out when its roots
    are (numerically) roots of num at the operating point and the symbolic
    division then leaves no remainder.  This replaces a multivariate gcd over every
    parameter (``cancel``), which dominated the analysis time."""
    lead, factors = lin.characteristic_factors(budget)
    pn = num if isinstance(num, sp.Poly) else sp.Poly(num, S)
    num_c = _numeric_coeffs(pn, subs) if not pn.is_zero else np.array([0.0])
    kept: list[tuple[sp.Expr, int]] = []
    for f, k in factors:
        pf = sp.Poly(f, S)
        left = k
        if np.any(num_c) and pf.degree() > 0:
            roots = np.roots(_numeric_coeffs(pf, subs))
            scale = max(1.0, float(np.max(np.abs(num_c))))
            while left and all(abs(np.polyval(num_c, r)) <= 1e-8 * scale * max(1.0, abs(r)) ** len(num_c)
                               for r in roots):
                q, r = sp.div(pn, pf)
                if not all(sp.cancel(c) == 0 for c in r.all_coeffs()):
                    break
                pn = sp.Poly([sp.cancel(c) for c in q.all_coeffs()], S)
                num_c = _numeric_coeffs(pn, subs)
                left -= 1
        if left:
            kept.append((f, left))
    den = sp.Poly(sp.expand(sp.Mul(*[f ** k for f, k in kept])), S) if kept else sp.Poly(1, S)
    if lead != 1:
        pn = sp.Poly([c / lead for c in pn.all_coeffs()], S)
    return pn, den


def _tidy_polynomial(p: sp.Poly) -> sp.Expr:
    """Σ c_k s^k with each coefficient in lowest terms and its common factors taken
    out: ((J + M b²) cos θ̄ / (J M))·s, not cos θ̄/M + b² cos θ̄/J.  Built as an
    expression on purpose: a Poly would expand the coefficients into its domain
    again, and every printer (text, JSON, report) reads this form as it is."""
    deg = p.degree()
    return sp.Add(*[_tidy_coefficient(c) * S ** (deg - i)
                    for i, c in enumerate(p.all_coeffs()) if c != 0])


def _tidy_coefficient(c: sp.Expr) -> sp.Expr:
    # cancel's multivariate gcd grows fast with size: on the double pendulum's
    # coefficients (thousands of operations) it took seconds each for a form no
    # one reads term by term; there one fraction (together) is enough.
    if sp.count_ops(c) > TIDY_OPS:
        return sp.factor_terms(sp.together(c))
    return sp.factor_terms(sp.cancel(c))


@stage("the transfer functions", AnalysisError, subject=of_linear,
       hint="extreme parameter values (near 1e308 or 1e-308) make the matrices "
            "unusable: rescale the model's units")
def transfer_functions(lin: LinearModel, budget: Budget | None = None
                       ) -> tuple[TransferFunction, ...]:
    """Every G(s) from an input or disturbance to an output; ``budget`` bounds the
    closed forms in the parameters (setpoint.budget)."""
    budget = budgets.of(budget, lin.model)
    n = lin.n
    subs = lin.numeric_subs()
    pairs = [(j, name, "input", lin.B_sym, lin.D_sym, lin.B, lin.D)
             for j, name in enumerate(lin.inputs)]
    pairs += [(j, name, "disturbance", lin.E_sym, lin.F_sym, lin.E, lin.F)
              for j, name in enumerate(lin.disturbances)]
    why_not = lin.closed_forms_skipped(budget)
    CadjB = {}
    if not why_not:
        try:
            with budget.limit("transfer", "the symbolic transfer functions"):
                A_at = sp.Matrix(lin.at_point(lin.A_sym))
                differences = CharpolyDifferences(A_at)
                for j, _, kind, Bs, Ds, _, _ in pairs:
                    for i in range(len(lin.outputs)):
                        c = sp.Matrix(lin.at_point(lin.C_sym)[i, :])
                        b = sp.Matrix(lin.at_point(Bs)[:, j])
                        # Matrix determinant lemma: c·adj(P)·b = det(P + b c) − det(P);
                        # one characteristic polynomial per pair instead of the adjugate.
                        core = differences(A_at - b * c)
                        dij = lin.at_point(Ds)[i, j]
                        num = core + lin.characteristic_polynomial() * dij if dij != 0 else core
                        pn, pd = _lowest_terms(num, lin, subs, budget)
                        CadjB[(kind, j, i)] = (pn, pd)
        except SymbolicTimeout as exc:
            why_not = str(exc)
    symbolic_ok = not why_not

    # Multiple eigenvalues merged (as in the free evolution), so that they match the
    # poles, which are merged the same way.
    from .modes import cluster_eigenvalues
    eig = [z for z, k in cluster_eigenvalues(np.asarray(lin.A)) for _ in range(k)] if n else []
    out = []
    tidy: dict = {}
    for j, name, kind, _, _, Bn, Dn in pairs:
        for i, oname in enumerate(lin.outputs):
            large = None
            if symbolic_ok:
                pn, pd = CadjB[(kind, j, i)]
                num = _numeric_coeffs(pn, subs)
                den = _numeric_coeffs(pd, subs)
                if pd not in tidy:     # every G(s) of a square plant shares det(sI − A)
                    tidy[pd] = _tidy_polynomial(pd)
                num_sym, den_sym = _tidy_polynomial(pn), tidy[pd]
            else:
                b, c = np.asarray(Bn)[:, j], np.asarray(lin.C)[i, :]
                d = float(np.asarray(Dn)[i, j])
                large = siso_pair(np.asarray(lin.A), b, c, d) if n > LARGE_STATES \
                    else None
                num, den = large[:2] if large else siso_coefficients(np.asarray(lin.A), b, c, d)
                num_sym = den_sym = None
            g = _finish(name, oname, kind, num, den, num_sym, den_sym, eig,
                        why_not, roots=large[2:] if large else None)
            out.append(_delayed(g, lin))
    return tuple(out)


def _delayed(g: TransferFunction, lin: LinearModel) -> TransferFunction:
    """G with the model's dead times on its input and output (an input channel only:
    a disturbance enters where the model's equations put it)."""
    hw = getattr(lin.model.sections, "hardware", None)
    if hw is None or g.kind != "input":
        return g
    T = hw.delay(g.input) + hw.delay(g.output)
    return replace(g, delay=T) if T else g


def _finish(iname, oname, kind, num, den, num_sym, den_sym, eig,
            why_not: str = "", roots=None) -> TransferFunction:
    """``roots``: (zeros, poles) when known better than from num and den."""
    num = np.asarray(num, dtype=float)
    den = np.asarray(den, dtype=float)
    scale = max(1.0, float(np.max(np.abs(den))))
    # Numerically zero leading coefficients (e.g. cos θ̄ = 0 at this point); from the
    # state space (roots given) the leading coefficient is a Markov parameter, exact
    # however far the others' magnitudes spread (78 zeros: 13 orders of magnitude)
    nscale = float(np.max(np.abs(num))) if num.size else 0.0
    if roots is None:
        num = np.where(np.abs(num) < 1e-13 * max(nscale, 1e-300), 0.0, num)
    num = np.trim_zeros(num, "f")
    if num.size == 0:
        num = np.array([0.0])
    den = den / den[0]
    if not np.any(num):
        # G = 0 in lowest terms is 0/1: no poles, every mode is hidden.
        den = np.array([1.0])
        if num_sym is not None:
            num_sym, den_sym = sp.Integer(0), sp.Integer(1)
    if roots is not None:
        zeros, poles = (list(roots[0]) if np.any(num) else []), list(roots[1])
    else:
        zeros = polynomial_roots(num) if np.any(num) else []
        poles = polynomial_roots(den)
    # Pole–zero cancellations (hidden modes).
    cancelled = []
    zs = list(zeros)
    ps = list(poles)
    for z in list(zs):
        for p in ps:
            if abs(z - p) <= CANCEL_TOL * max(1.0, abs(p)):
                cancelled.append(p)
                zs.remove(z)
                ps.remove(p)
                break
    if cancelled and np.any(num):
        k0 = num[0] / den[0]
        num = k0 * np.real(np.poly(zs)) if zs else np.array([k0])
        den = np.real(np.poly(ps)) if ps else np.array([1.0])
        if num_sym is not None:
            # say why the closed form is dropped (the JSON had symbolic: null, no note)
            why_not = ("a pole–zero cancellation found numerically at the operating "
                       "point, which the closed form in the parameters does not show")
        num_sym = den_sym = None
    zeros = sorted_roots(zs)
    poles = sorted_roots(ps)
    # Eigenvalues of A that are not poles of this G(s): hidden modes (cancelled
    # symbolically or numerically; uncontrollable or unobservable from this pair).
    hidden = []
    left = list(poles)
    scale = max([1.0] + [abs(e) for e in eig])
    for e in sorted(eig, key=lambda z: abs(z)):
        match = min(left, key=lambda p: abs(p - e), default=None)
        # Defective eigenvalues split by ~sqrt(eps): match loosely.
        if match is not None and abs(match - e) <= 1e-5 * scale:
            left.remove(match)
        else:
            hidden.append(0j if abs(e) <= 1e-7 * scale else complex(e))
    cancelled = hidden
    gain = float(num[0]) if np.any(num) else 0.0
    p0 = sum(1 for p in poles if p == 0)
    z0 = sum(1 for z in zeros if z == 0)
    typ = p0 - z0
    # lim s→0 s^type G(s): ratio of the lowest non-zero coefficients.
    if np.any(num):
        nlow = np.trim_zeros(num, "b")[-1]
        dlow = np.trim_zeros(den, "b")[-1]
        bode = float(nlow / dlow)
    else:
        bode = 0.0
    factors = bode_factors(zeros, "zero") + bode_factors(poles, "pole")
    minimum_phase = all(z.real <= 0 for z in zeros) and all(p.real <= 0 for p in poles)
    steps = []
    if num_sym is not None:
        steps.append(Step.of(f"Transfer function {oname}/{iname} (symbolic)",
                             "G(s) = C adj(sI − A) B / det(sI − A) + D, in lowest terms:",
                             Relation(sp.Symbol(f"G_{oname},{iname}(s)"), num_sym / den_sym)))
    elif why_not:
        steps.append(Step.of(f"Transfer function {oname}/{iname} (symbolic)",
                             f"Not in closed form: {why_not}."))
    G = sp.Symbol(f"G_{oname},{iname}(s)")
    numeric = _poly_expr(num) / _poly_expr(den)
    steps.append(Step.of(
        f"Transfer function {oname}/{iname} (numeric)",
        f"Zeros, poles (type {typ}: {p0} at the origin), the zero-pole-gain gain K0 and the "
        f"Bode gain lim s→0 s^{typ}·G(s)."
        + (" Non-minimum phase." if not minimum_phase else " Minimum phase.")
        + (" Hidden modes (eigenvalues of A that are not poles): "
           + ", ".join(_fmt(z) for z in cancelled) + "." if cancelled else ""),
        Relation(G, numeric),
        *_root_rows("z", "zeros", zeros), *_root_rows("p", "poles", poles),
        Relation(sp.Symbol("K_0"), sp.Float(gain, 8)),
        Relation(sp.Symbol("K_Bode"), sp.Float(bode, 8)),
        Relation(G, _bode_expr(bode, typ, factors))))
    return TransferFunction(
        input=iname, output=oname, kind=kind, num_sym=num_sym, den_sym=den_sym,
        num=tuple(float(c) for c in num), den=tuple(float(c) for c in den),
        zeros=zeros, poles=poles, gain=gain, type=typ, bode_gain=bode,
        factors=tuple(factors), minimum_phase=minimum_phase,
        cancelled=sorted_roots(cancelled), steps=tuple(steps),
        symbolic_note="" if num_sym is not None else why_not)


def _fmt(z: complex) -> str:
    if z.imag == 0:
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag > 0 else '−'} {abs(z.imag):.6g}j"


def _c(z: complex) -> sp.Expr:
    re = sp.Float(z.real, 8) if z.real else sp.Integer(0)
    return re if z.imag == 0 else re + sp.Float(z.imag, 8) * sp.I


def _root_rows(name: str, what: str, roots) -> list[Relation]:
    """z_1 = …, z_2 = …: one row per root (a matrix row of complex numbers was cut
    into placeholder entries by the report's layout); "zeros = none" without any."""
    if not roots:
        return [Relation(sp.Symbol(what), sp.Symbol("none"))]
    return [Relation(sp.Symbol(f"{name}_{i + 1}"), _c(r)) for i, r in enumerate(roots)]


def _poly_expr(coeffs) -> sp.Expr:
    n = len(coeffs) - 1
    # a unit coefficient is not written ("s⁴", not "1s⁴")
    return sp.Add(*[_number(c) * S ** (n - i) for i, c in enumerate(coeffs) if c])


def _number(v: float) -> sp.Expr:
    """A coefficient for display, 6 significant digits (an integer when it is one)."""
    r = float(f"{v:.6g}")
    return sp.Integer(int(r)) if r.is_integer() and abs(r) < 1e15 else sp.Float(r, 6)


def _bode_term(f) -> BodeTerm:
    """1 + τs, or 1 + 2ζs/ωn + s²/ωn², to its multiplicity, with the printed numbers."""
    if f.kind == "real":
        return BodeTerm(tau=_number(f.tau), power=f.multiplicity)
    return BodeTerm(wn=_number(f.wn), zeta=_number(f.zeta) if f.zeta else None,
                    power=f.multiplicity)


def bode_expression(tf) -> BodeForm:
    """The Bode (time-constant) form K ∏(1 + τ's)∏(1 + 2ζ's/ω'n + s²/ω'n²) /
    (s^h ∏(1 + τs)∏(...)) as a ``BodeForm``, the terms in that order: the one value the
    analysis, the report (LaTeX, MathML, Markdown), the terminal and the controller's
    section print.  ``tf``: anything with ``bode_gain``, ``type`` and ``factors``."""
    return _bode_expr(tf.bode_gain, tf.type, tf.factors)


def _bode_expr(k: float, typ: int, factors) -> BodeForm:
    return BodeForm(
        gain=_number(k), h=typ,
        zeros=tuple(_bode_term(f) for f in factors if f.kind != "origin" and f.role == "zero"),
        poles=tuple(_bode_term(f) for f in factors if f.kind != "origin" and f.role == "pole"))
