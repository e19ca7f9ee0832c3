"""Unicode one-line math for the terminal: θ̄, k_θ, ż shown as z', s², √(…)."""

from __future__ import annotations

import re

import numpy as np
import sympy as sp
from sympy.printing.str import StrPrinter

from .bodeform import Origin

GREEK = {
    "alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "epsilon": "ε", "zeta": "ζ",
    "eta": "η", "theta": "θ", "iota": "ι", "kappa": "κ", "lambda": "λ", "mu": "μ", "nu": "ν",
    "xi": "ξ", "pi": "π", "rho": "ρ", "sigma": "σ", "tau": "τ", "phi": "φ", "chi": "χ",
    "psi": "ψ", "omega": "ω", "Gamma": "Γ", "Delta": "Δ", "Theta": "Θ", "Lambda": "Λ",
    "Xi": "Ξ", "Pi": "Π", "Sigma": "Σ", "Phi": "Φ", "Psi": "Ψ", "Omega": "Ω",
}
SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
MACRON = "\u0304"


def name(text: str) -> str:
    """theta → θ, k_theta → k_θ, theta_bar → θ̄, F_L_bar → F̄_L, theta' stays primed."""
    primes = len(text) - len(text.rstrip("'"))
    core = text[: len(text) - primes]
    barred = core.endswith("_bar")
    if barred:
        core = core[:-4]
    parts = core.split("_")
    parts = [GREEK.get(p, p) for p in parts]
    head = parts[0] + (MACRON if barred else "")
    return "_".join([head] + parts[1:]) + "'" * primes


class UnicodePrinter(StrPrinter):
    def _print_Symbol(self, expr):
        return name(expr.name)

    def _print_Pow(self, expr, rational=False):
        b, e = expr.args
        if e == sp.Rational(1, 2):
            return f"√({self._print(b)})"
        if e == -1:
            return f"1/{self.parenthesize(b, sp.printing.precedence.PRECEDENCE['Pow'])}"
        if e.is_Integer and e > 0:
            return self.parenthesize(b, sp.printing.precedence.PRECEDENCE["Pow"]) + \
                str(int(e)).translate(SUPERSCRIPT)
        return super()._print_Pow(expr, rational)

    def _print_Mul(self, expr):
        return super()._print_Mul(expr).replace("*", "·")

    def _print_Float(self, expr):
        return f"{float(expr):.6g}"

    def _print_Pi(self, expr):
        return "π"

    def _print_ImaginaryUnit(self, expr):
        return "j"

    def _print_Abs(self, expr):
        return f"|{self._print(expr.args[0])}|"

    def _print_BodeForm(self, form):
        return bode(form)


def math(expr) -> str:
    return UnicodePrinter({"order": "none"}).doprint(expr).replace("-", "−")


def number(v: float, digits: int = 6) -> str:
    if v == 0:
        return "0"
    return f"{v:.{digits}g}".replace("-", "−")


def complex_number(z: complex, digits: int = 6) -> str:
    if z.imag == 0:
        return number(z.real, digits)
    sign = "+" if z.imag > 0 else "−"
    return f"{number(z.real, digits)} {sign} {number(abs(z.imag), digits)}j"


def matrix(M: np.ndarray, indent: str = "    ", digits: int = 6) -> str:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.size == 0:
        return indent + "[]"
    cells = [[number(v, digits) for v in row] for row in M]
    width = max(len(c) for row in cells for c in row)
    lines = []
    for i, row in enumerate(cells):
        left, right = ("⎡", "⎤") if i == 0 else (("⎣", "⎦") if i == len(cells) - 1 else ("⎢", "⎥"))
        if len(cells) == 1:
            left, right = "[", "]"
        lines.append(indent + left + "  ".join(c.rjust(width) for c in row) + right)
    return "\n".join(lines)


def polynomial(coeffs, var: str = "s", digits: int = 6) -> str:
    n = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        if c == 0:
            continue
        p = n - i
        mag = abs(c)
        coef = "" if (mag == 1 and p > 0) else number(mag, digits)
        powr = "" if p == 0 else (var if p == 1 else var + str(p).translate(SUPERSCRIPT))
        body = coef + (" " if coef and powr else "") + powr
        sign = "−" if c < 0 else "+"
        terms.append((sign, body))
    if not terms:
        return "0"
    first_sign, first = terms[0]
    text = ("−" if first_sign == "−" else "") + first
    for sign, body in terms[1:]:
        text += f" {sign} {body}"
    return text


def linear_combination(coeffs, names, digits: int = 6) -> str:
    """Σ c_i·name_i in the order given, e.g. "z_0 − 8.01611·z_0'" (no 1·, no +−)."""
    text = ""
    for c, nm in zip(coeffs, names):
        c = float(c)
        if number(abs(c), digits) == "0":
            continue
        body = nm if number(abs(c), digits) == "1" else f"{number(abs(c), digits)}·{nm}"
        if not text:
            text = ("−" if c < 0 else "") + body
        else:
            text += (" − " if c < 0 else " + ") + body
    return text or "0"


def strip_bar_names(text: str) -> str:
    return re.sub(r"_bar\b", MACRON, text)


def _coefficients(expr, var) -> list[tuple[int, sp.Expr]]:
    """(power, coefficient), highest power first.  A sum of c_k·var^k (what the
    transfer functions hand over, coefficients already tidy) is read term by term,
    keeping each coefficient's form; anything else goes through a Poly, and then
    each coefficient is normalised here."""
    if not isinstance(expr, sp.Poly):
        by_power: dict[int, list[sp.Expr]] = {}
        for term in sp.Add.make_args(expr):
            c, rest = term.as_independent(var, as_Add=False)
            if rest == 1:
                k = 0
            elif rest == var:
                k = 1
            elif rest.is_Pow and rest.base == var and rest.exp.is_Integer and rest.exp > 0:
                k = int(rest.exp)
            else:
                break
            by_power.setdefault(k, []).append(c)
        else:
            return [(k, cs[0] if len(cs) == 1 else sp.factor_terms(sp.cancel(sp.Add(*cs))))
                    for k, cs in sorted(by_power.items(), reverse=True) if sp.Add(*cs) != 0]
    poly = expr if isinstance(expr, sp.Poly) else sp.Poly(expr, var, expand=False)
    deg = poly.degree()
    return [(deg - i, sp.factor_terms(sp.cancel(c)))
            for i, c in enumerate(poly.all_coeffs()) if c != 0]


def ratio_symbolic(num, den, var) -> str:
    """num/den as "(…) / (…)", with a common monomial denominator of the coefficients
    (J·M for the ROV) cleared from both: J·M·s⁴ + (D·J + …)·s³ + … reads like the
    page of a notebook, ((D·J + …)/(J·M))·s³ does not.  Only monomials are cleared:
    multiplying by them cancels by SymPy's automatic power arithmetic, no gcd."""
    nc, dc = _coefficients(num, var), _coefficients(den, var)
    common: dict = {}
    for _, c in nc + dc:
        for f in sp.Mul.make_args(sp.fraction(c)[1]):
            if f.is_Number:
                continue
            base, exp = f.as_base_exp()
            if not exp.is_Integer or base.has(sp.Add) or base.has(var):
                common = {}
                break
            common[base] = max(common.get(base, 0), int(exp))
        else:
            continue
        break
    if common:
        m = sp.Mul(*[b ** e for b, e in common.items()])
        nc = [(k, c * m) for k, c in nc]
        dc = [(k, c * m) for k, c in dc]
    n, d = _terms(nc, var), _terms(dc, var)
    return (n if " " not in n else f"({n})") + " / " + (d if " " not in d else f"({d})")


def _terms(coeffs, var) -> str:
    terms = []
    for p, c in coeffs:
        powr = "" if p == 0 else (var.name if p == 1 else var.name + str(p).translate(SUPERSCRIPT))
        ctext = math(c)
        if p and c == 1:
            body = powr
        elif p and c == -1:
            body = "−" + powr
        elif p:
            # A product reads unambiguously before ·s^k; a sum or a fraction needs (…).
            plain = c.is_Atom or (c.is_Mul and "/" not in ctext) or (c.is_Pow and c.exp > 0)
            body = (ctext if plain else f"({ctext})") + "·" + powr
        else:
            body = ctext
        terms.append(body)
    if not terms:
        return "0"
    text = terms[0]
    for t in terms[1:]:
        text += f" − {t[1:]}" if t.startswith("−") else f" + {t}"
    return text


def bode(form) -> str:
    """The Bode form (``transfer.bode_expression``, a ``bodeform.BodeForm``) on one line,
    as an engineer writes it: "K · (1 + τ's) (1 − τ''s) / (s (1 + τs) (1 + 2·ζ·s/ωn +
    s²/ωn²))" — factors side by side, the gain set off by "·", the denominator in one
    pair of parentheses, every factor's terms in the order 1, s, s²."""
    gain, num, den = bode_parts(form)
    # "−s / (1 + s)" for K = −1, "−2 · s / …" otherwise
    text = gain + num if gain == "−" else " · ".join(x for x in (gain, num) if x) or "1"
    if not den:
        return text
    return f"{text} / " + (den if len(form.denominator) == 1 else f"({den})")


def bode_parts(form) -> tuple[str, str, str]:
    """The signed gain ("" when it is +1), the numerator's and the denominator's factors."""
    k = form.coefficient
    gain = ("−" if form.negative else "") + (math(k) if k is not None else "")
    return (gain, " ".join(_bode_factor(f) for f in form.numerator),
            " ".join(_bode_factor(f) for f in form.denominator))


def _bode_factor(f) -> str:
    """s, s², (1 + τ s), (1 + 2·ζ·s/ωn + s²/ωn²), to a power."""
    power = lambda k: str(k).translate(SUPERSCRIPT) if k > 1 else ""
    if isinstance(f, Origin):
        return "s" + power(f.power)
    text = ""
    for t in f.terms():
        body = _bode_term(t)
        text = ("−" if t.negative else "") + body if not text else \
            f"{text} {'−' if t.negative else '+'} {body}"
    return f"({text}){power(f.power)}"


def _bode_term(t) -> str:
    """One term of a Bode factor: "1", "τ s" for a time constant, "2·ζ·s/ωn", "s²/ωn²"."""
    s = ("s" + (str(t.power).translate(SUPERSCRIPT) if t.power > 1 else "")) if t.power else ""
    numbers = "·".join(math(x) for x in t.numbers)
    if t.over is None:
        return " ".join(x for x in (numbers, s) if x) or "1"     # "0.662358 s", "2·0.63 s"
    up = "·".join(x for x in (numbers, s) if x)
    return f"{up}/{math(t.over)}" + (str(t.over_power).translate(SUPERSCRIPT)
                                      if t.over_power > 1 else "")
