"""Report sections for the analysis: model, equations of motion, equilibrium,
linearization, free evolution, stability, transfer functions and Bode form.

Each section shows the steps the stage recorded (symbolic, then numeric)
and adds what a reader of the exam expects next to them: the tables, the
zero–pole–gain and Bode forms, M(A, x0) column by column, the figures.
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from ..steps import Relation, Step
from . import figures
from .document import Math, Note, Para, Section, Table

S = sp.Symbol("s")
DIGITS = 6


def _f(v: float, digits: int = DIGITS) -> sp.Expr:
    """A computed float for display with ``digits`` significant digits (0 stays
    0, and so does rounding noise below 1e-14)."""
    return sp.Integer(0) if abs(v) < 1e-14 else _shown(v, digits)


def _shown(v: float, digits: int) -> sp.Expr:
    """Any float for display with ``digits`` significant digits."""
    if v == 0:
        return sp.Integer(0)
    r = float(f"{v:.{digits}g}")
    if not math.isfinite(r):
        r = v                     # 1.7976931348623157e308 rounds up past the largest double
    if r.is_integer() and abs(r) < 1e15:
        return sp.Integer(int(r))
    return sp.Float(r, digits)


def _legible(exact: sp.Expr) -> bool:
    """Whether an exact value reads as written: a number of hundreds of digits
    (1e300*1e300 is exact) would run off the page."""
    return not (exact.is_Rational and len(str(exact)) > 40)


def _c(z: complex, digits: int = DIGITS) -> sp.Expr:
    re = _f(z.real, digits) if abs(z.real) > 1e-12 * max(1, abs(z)) else sp.Integer(0)
    if abs(z.imag) <= 1e-12 * max(1, abs(z)):
        return re
    return re + _f(z.imag, digits) * sp.I


def _txt(v: float, digits: int = DIGITS) -> str:
    return f"{v:.{digits}g}"


def _ctxt(z: complex) -> str:
    if abs(z.imag) < 1e-12:
        return _txt(z.real)
    return f"{_txt(z.real)} {'+' if z.imag > 0 else '−'} {_txt(abs(z.imag))}j"


def unit_of(model, name: str) -> str:
    u = model.unit(name)
    if u:
        return u
    base = name.rstrip("'")
    k = len(name) - len(base)
    u = model.unit(base)
    if u and k:
        tu = model.time_unit or "s"
        return f"{u}/{tu}" if k == 1 else f"{u}/{tu}^{k}"
    return ""


# ---------------------------------------------------------------- 1 model
def model_section(model) -> Section:
    blocks = []
    if model.description:
        blocks.append(Para(model.description + "."))
    blocks.append(Para(f"Model file: {model.source}. "
                       + ("The equations of motion are derived from the energies by "
                          "Euler–Lagrange (section 2)." if model.form == "lagrangian" else
                          "The equations of motion are given as written in the model file.")))
    rows = []
    for role, syms in (("state", model.states), ("input", model.inputs),
                       ("output", model.outputs), ("unknown (fixed by the equilibrium)", model.unknowns),
                       ("disturbance", model.disturbances)):
        for s in syms:
            rows.append((s, role, unit_of(model, s.name) or "—"))
    blocks.append(Table(("variable", "role", "unit"), tuple(rows), "Variables"))
    pv = model.numeric_parameters()
    prow = []
    for p, expr in model.parameters:
        # a model's constant is never rounding noise: 5e-20 is not 0
        shown = _shown(pv[p], 10)
        exact = expr if not isinstance(expr, sp.Float) else _shown(float(expr), DIGITS)
        if not _legible(exact):
            exact = shown
        prow.append((p, exact, shown if exact is not shown and not isinstance(
            expr, (sp.Integer, sp.Float)) else "", model.unit(p.name) or "—"))
    blocks.append(Table(("parameter", "value", "numeric", "unit"), tuple(prow), "Parameters"))
    if model.outputs:
        blocks.append(Math(tuple(Relation(y, h) for y, h in zip(model.outputs, model.h))))
    return Section("Model and parameters", tuple(blocks))


# ---------------------------------------------------------------- 2 equations of motion
def equations_section(model) -> Section:
    blocks = []
    if model.form == "lagrangian":
        blocks.append(Para("The Lagrangian L = T − V of the kinetic and potential energy gives one "
                           "Euler–Lagrange equation per coordinate, d/dt ∂L/∂q' − ∂L/∂q = Q "
                           "(Q the generalized force), each shown with its partial derivatives."))
    blocks.extend(model.steps)
    return Section("Equations of motion", tuple(blocks), "2" if model.form == "lagrangian" else "")


# ---------------------------------------------------------------- 3 equilibrium
def equilibrium_section(a) -> Section:
    op = a.op
    blocks: list = list(op.steps)
    if len(op.solutions) > 1:
        names = [n for n, _ in op.solutions[0].numeric]
        rows = [(str(i + 1) + (" (used)" if i == op.chosen else ""),
                 *[_f(v, 8) for _, v in sol.numeric]) for i, sol in enumerate(op.solutions)]
        blocks.append(Table(("solution", *[sp.Symbol(n + "_bar") for n in names]), tuple(rows),
                            "Every equilibrium found"))
    if op.method == "numeric":
        blocks.append(Note("No closed form was found in time: the operating point was solved "
                           "numerically from the guess."))
    return Section("Equilibrium", tuple(blocks), "1a")


# ---------------------------------------------------------------- 4 linearization
def linearization_section(a) -> Section:
    lin = a.linear
    blocks: list = list(lin.steps)
    if lin.outputs:
        blocks.append(Step.of("Output at the operating point", "The output deviation is δy = y − ȳ with",
                              *[Relation(sp.Symbol(y + "_bar"), _f(v, 10))
                                for y, v in zip(lin.outputs, lin.y_bar)]))
    return Section("Linearization", tuple(blocks), "1b")


# ---------------------------------------------------------------- 5 free evolution
def free_section(a) -> Section:
    fe, lin = a.free, a.linear
    steps = [s for s in fe.steps if s.title != "Stability"]
    n = lin.n
    x0 = sp.Matrix([sp.Symbol(f"x0_{i + 1}") for i in range(n)])
    t = sp.Symbol("t")
    blocks: list = list(steps)
    blocks.append(Para("The initial state in deviation variables is x0 = ("
                       + ", ".join(f"x0_{i + 1}" for i in range(n)) + ") = ("
                       + ", ".join("δ" + s for s in lin.states) + ") at t = 0."))
    cols = []
    terms = []
    for k, mode in enumerate(fe.modes, 1):
        G = np.asarray(mode.coefficient, float)
        col = sp.Matrix([sum((_f(G[i, j]) * x0[j] for j in range(n) if abs(G[i, j]) > 1e-12),
                             sp.Integer(0)) for i in range(n)])
        cols.append(Relation(sp.Symbol(f"M_{k}"), sp.ImmutableMatrix(col)))
        terms.append(sp.Symbol(f"m_{k}(t)"))
    msum = " + ".join(f"m_{k}(t)·M_{k}" for k in range(1, len(fe.modes) + 1))
    blocks.append(Step.of(
        "Free evolution M(A, x0)·m(t)",
        "x(t) = e^{At}x0 = M(A, x0)·m(t) = " + msum + ", where column k of M(A, x0) is the "
        "coefficient matrix of mode k applied to x0:",
        Relation(sp.Symbol("m(t)"), sp.ImmutableMatrix([m.expression(t) for m in fe.modes])),
        *cols))
    # Check the closed form against the matrix exponential.
    from scipy.linalg import expm
    rng = np.random.default_rng(0)
    xs = rng.standard_normal(n)
    err = max(float(np.max(np.abs(fe.evolve(xs, tt) - expm(np.asarray(lin.A) * tt) @ xs)))
              / max(1.0, float(np.max(np.abs(expm(np.asarray(lin.A) * tt) @ xs))))
              for tt in (0.5, 2.0, 10.0))
    blocks.append(Para(f"Check: M(A, x0)·m(t) agrees with e^{{At}}x0 computed numerically to "
                       f"{err:.1e} (relative) at t = 0.5, 2 and 10 for a random x0."))
    return Section("Free evolution and modes", tuple(blocks), "1c")


# ---------------------------------------------------------------- 6 stability
def stability_section(a) -> Section:
    fe = a.free
    rows = []
    for e in fe.eigenvalues:
        if e.value.imag < 0:
            continue
        modes = [m for m in fe.modes if m.eigenvalue == e.value]
        val = _c(e.value) if e.value.imag == 0 else \
            f"{_txt(e.value.real)} ± {_txt(e.value.imag)}j"
        t = sp.Symbol("t")
        rows.append((val, str(e.algebraic), str(e.geometric), str(e.index),
                     tuple(m.expression(t) for m in modes),
                     "; ".join(sorted({m.behaviour() for m in modes}))))
    step = next(s for s in fe.steps if s.title == "Stability")
    blocks = [Table(("eigenvalue", "alg.", "geom.", "index", "modes", "behaviour"),
                    tuple(rows), "Eigenvalues of A and the modes they generate (alg., geom.: algebraic and geometric multiplicity; index: multiplicity in the minimal polynomial)"), step]
    return Section("Stability", tuple(blocks), "1d")


# ---------------------------------------------------------------- 7 transfer functions
def _poly_display(c, digits=DIGITS) -> sp.Expr:
    n = len(c) - 1
    return sp.Add(*[_f(ck, digits) * S ** (n - k) for k, ck in enumerate(c) if ck != 0])


def _over(n, d) -> sp.Expr:
    """n/d as written (unevaluated); 1/d and −1/d without a written 1 (not "1 \\frac{1}{s}")."""
    inv = sp.Pow(d, -1, evaluate=False)
    if n == 1:
        return inv
    return sp.Mul(sp.Integer(-1) if n == -1 else n, inv, evaluate=False)


def numeric_tf(num, den, digits=DIGITS) -> sp.Expr:
    return _over(_poly_display(num, digits), _poly_display(den, digits))


def zpk_expression(tf) -> sp.Expr:
    def factors(roots):
        counts: dict = {}
        for r in roots:
            key = (round(r.real, 9), round(r.imag, 9))
            counts[key] = counts.get(key, 0) + 1
        out = []
        for (re, im), k in counts.items():
            base = S if (re, im) == (0, 0) else _s_minus(complex(re, im))
            out.append(base if k == 1 else sp.Pow(base, k, evaluate=False))
        return out
    zeros, poles = factors(tf.zeros), factors(tf.poles)
    k = _f(tf.gain)
    # "s/(s + 1)²" and "−s/(s + 1)", not "1 s/…" or "(−1) 1 s/…": a unit K0 is not
    # written before a factor; one flat product, so the printers set a minus in front
    lead = [] if k == 1 and (zeros or poles) else \
        [sp.Integer(-1)] if k == -1 and (zeros or poles) else [k]
    parts = lead + zeros
    if poles:
        parts.append(sp.Pow(poles[0] if len(poles) == 1 else sp.Mul(*poles, evaluate=False),
                            -1, evaluate=False))
    return parts[0] if len(parts) == 1 else sp.Mul(*parts, evaluate=False)


def _s_minus(z: complex) -> sp.Expr:
    """s − z as one sum, "s + 0.115 − 0.170884j" (not "s + (0.115 − 0.170884j)")."""
    c = -_c(z)
    re, im = c.as_real_imag()
    terms = [S] + ([re] if re else []) + ([sp.Mul(im, sp.I, evaluate=False)] if im else [])
    return sp.Add(*terms, evaluate=False)


def _collected(tf) -> Relation | None:
    """G(s) with the common denominator of the coefficients cleared, collected in s."""
    if tf.num_sym is None:
        return None
    num, den = sp.Poly(tf.num_sym, S), sp.Poly(tf.den_sym, S)
    dens = [sp.fraction(sp.together(c))[1] for c in num.all_coeffs() + den.all_coeffs()]
    common = sp.lcm_list(dens) if dens else sp.Integer(1)
    n = sp.Add(*[sp.factor_terms(sp.cancel(c * common)) * S ** (num.degree() - i)
                 for i, c in enumerate(num.all_coeffs()) if c != 0])
    d = sp.Add(*[sp.factor_terms(sp.cancel(c * common)) * S ** (den.degree() - i)
                 for i, c in enumerate(den.all_coeffs()) if c != 0])
    return Relation(sp.Symbol(f"G_{tf.output},{tf.input}(s)"),
                    _over(n, d))


def transfer_section(a, unit: str) -> Section:
    from ..transfer import bode_expression

    subs = []
    for tf in a.transfer:
        blocks: list = []
        lhs = sp.Symbol(f"G_{tf.output},{tf.input}(s)")
        kind = "disturbance " if tf.kind == "disturbance" else ""
        blocks.append(Para(f"From the {kind}input δ{tf.input} to the output δ{tf.output}, "
                           "G(s) = C(sI − A)⁻¹B + D = C adj(sI − A) B / det(sI − A) + D."))
        blocks.extend(tf.steps)
        if not any(tf.num):
            # δu does not reach δy at all in the linearization (the PVTOL's thrust on its
            # horizontal position at hover): nothing to factor, no Bode diagram.
            blocks.append(Para(f"G(s) = 0: the {kind}input δ{tf.input} does not reach "
                               f"δ{tf.output} in the linearized model, so there are no zeros, "
                               "no Bode form and no frequency response to draw."))
            subs.append(Section(f"G(s) from {tf.input} to {tf.output}", tuple(blocks)))
            continue
        col = _collected(tf)
        if col is not None:
            blocks.append(Step.of("Collected in s", "Clearing the common denominator of the "
                                  "coefficients:", col))
        blocks.append(Step.of("Numeric", "With the parameter values and the operating point:",
                              Relation(lhs, numeric_tf(tf.num, tf.den))))
        if tf.delay:
            from ..design.sampling import PADE_ORDER
            blocks.append(Step.of(
                "Dead time", f"[model] delay puts {_txt(tf.delay)} {unit} of dead time on this "
                "channel: G(s) is the rational part times e^(−sT). Margins and the Bode "
                "diagram use the exact delay (a phase of −ωT); the zeros and poles below are "
                f"the rational part's, and a root locus uses a Padé approximant of order "
                f"{PADE_ORDER}.", Relation(lhs, sp.Mul(numeric_tf(tf.num, tf.den), sp.exp(
                    -sp.Float(tf.delay, 6) * S), evaluate=False))))
        blocks.append(Step.of("Zero–pole–gain form", "G(s) = K0·∏(s − z_i)/∏(s − p_i), K0 = "
                              + _txt(tf.gain) + ":", Relation(lhs, zpk_expression(tf))))
        rows = []
        for role, roots in (("zero", tf.zeros), ("pole", tf.poles)):
            seen: dict = {}
            for r in roots:
                key = (round(r.real, 9), round(r.imag, 9))
                seen[key] = seen.get(key, 0) + 1
            for (re, im), k in seen.items():
                z = complex(re, im)
                where = ("origin" if z == 0 else "left half-plane" if re < 0 else
                         "right half-plane" if re > 0 else "imaginary axis")
                rows.append((role, _c(z), str(k), where))
        blocks.append(Table(("", "value", "multiplicity", "location"), tuple(rows),
                            "Zeros and poles"))
        notes = [f"Type {tf.type} (poles at the origin)."]
        rhp = [z for z in tf.zeros if z.real > 0]
        if rhp:
            notes.append("Zero" + ("s " if len(rhp) > 1 else " ") + ", ".join(_ctxt(z) for z in rhp)
                         + " in the right half-plane: non-minimum phase (the step response "
                           "starts the wrong way).")
        elif tf.minimum_phase:
            notes.append("Minimum phase.")
        if tf.cancelled:
            notes.append("Cancelled (hidden) modes: " + ", ".join(_ctxt(z) for z in tf.cancelled)
                         + " — they do not appear in G(s).")
        stable = all(p.real < 0 for p in tf.poles)
        notes.append("BIBO stable: every pole has negative real part." if stable else
                     "Not BIBO stable: " + ("a pole at the origin" if all(p.real <= 0 for p in tf.poles)
                                            else "a pole in the right half-plane") + ".")
        blocks.append(Para(" ".join(notes)))
        frows = []
        for f in tf.factors:
            if f.kind == "origin":
                frows.append((f.role, "origin", str(f.multiplicity), "—", "—", "—"))
            elif f.kind == "real":
                frows.append((f.role, "real", str(f.multiplicity), _f(f.tau), "—", _f(1 / abs(f.tau))))
            else:
                frows.append((f.role, "complex pair", str(f.multiplicity), "—",
                              _f(f.zeta), _f(f.wn)))
        blocks.append(Step.of("Bode form", "G(s) = K·∏(1 + τ's)·∏(1 + 2ζ's/ω'n + s²/ω'n²) / "
                              f"(s^h·∏(1 + τs)·∏(1 + 2ζs/ωn + s²/ωn²)), Bode gain K = "
                              f"lim s→0 s^h·G(s) = {_txt(tf.bode_gain)}, h = {tf.type}:",
                              Relation(lhs, bode_expression(tf))))
        blocks.append(Table(("factor", "kind", "mult.", f"τ [{unit}]", "ζ", f"ω [rad/{unit}]"),
                            tuple(frows), "Time constants, damping and natural frequencies"))
        tag = f"{tf.output}_{tf.input}"
        blocks.append(figures.bode([tf], f"bode_G_{tag}",
                                   f"Bode diagrams of G(s) = δ{tf.output}/δ{tf.input} with the "
                                   "asymptotes of the Bode form (dashed).", time_unit=unit))
        blocks.append(figures.pzmap(tf, f"pzmap_G_{tag}",
                                    f"Poles (×) and zeros (○) of G(s) = δ{tf.output}/δ{tf.input}.",
                                    time_unit=unit))
        subs.append(Section(f"G(s) from {tf.input} to {tf.output}", tuple(blocks)))
    return Section("Transfer function, poles, zeros and Bode form", (), "1e–1f, 2c",
                   tuple(subs))


def analysis_sections(a) -> list[Section]:
    model = a.model
    unit = model.time_unit or "s"
    return [model_section(model), equations_section(model), equilibrium_section(a),
            linearization_section(a), free_section(a), stability_section(a),
            transfer_section(a, unit)]
