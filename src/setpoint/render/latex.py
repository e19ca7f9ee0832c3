"""Steps as LaTeX: display math in ``aligned`` rows, prose with inline math.

``step_to_latex(step)`` is the fragment ``setpoint analyze --latex`` and the
report both print; it needs only ``amsmath`` (and compiles with pdflatex:
non-ASCII prose characters become LaTeX commands).
"""

from __future__ import annotations

import re
import unicodedata

import sympy as sp
from sympy.printing.latex import LatexPrinter

from ..bodeform import Origin
from ..steps import Relation, Step
from .layout import Row, rows
from .names import GREEK, label, nice
from .quote import latex_text


class _Printer(LatexPrinter):
    def __init__(self, settings=None):
        super().__init__({"mat_delim": "[", "mat_str": "matrix", "imaginary_unit": "rj", "ln_notation": True,
                          **(settings or {})})

    def _print_Symbol(self, expr, style="plain"):
        lab = label(expr.name)
        return lab.latex if lab else nice(expr.name).latex()

    def _print_Float(self, expr):
        # 1.0 and 0.0 in a numeric matrix read as 1 and 0.
        if float(expr).is_integer() and abs(float(expr)) < 1e15:
            return str(int(expr))
        return super()._print_Float(expr)

    def _print_BodeForm(self, form):
        """K (1 + τ's)… over s^h (1 + τs)(1 + 2·ζ s/ωn + s²/ωn²)…, in that order."""
        k = form.coefficient
        den = form.denominator
        # a lone factor above or below the bar needs no parentheses: \frac{0.5}{1 + 0.5 s}
        num = " ".join(([self._print(k)] if k is not None else [])
                       + [self._bode_factor(f, bare=bool(den) and k is None
                                            and len(form.numerator) == 1)
                          for f in form.numerator])
        den = " ".join(self._bode_factor(f, bare=len(den) == 1) for f in den)
        return ("- " if form.negative else "") + (r"\frac{" + num + "}{" + den + "}" if den else num)

    def _bode_factor(self, f, bare: bool = False) -> str:
        power = lambda k: "^{" + str(k) + "}" if k > 1 else ""
        if isinstance(f, Origin):
            return "s" + power(f.power)
        body = ""
        for t in f.terms():
            sign = "- " if t.negative else ("+ " if body else "")
            body += (" " if body else "") + sign + self._bode_term(t)
        if bare and f.power == 1:
            return body
        return r"\left(" + body + r"\right)" + power(f.power)

    def _bode_term(self, t) -> str:
        s = ("s" + ("^{" + str(t.power) + "}" if t.power > 1 else "")) if t.power else ""
        up = r" \cdot ".join(self._print(x) for x in t.numbers)
        up = (up + " " + s if up and s else up or s) or "1"
        if t.over is None:
            return up
        # s/(1.5·10⁻⁵) needs its parentheses, a plain number under a power its braces
        over = self._print(t.over)
        over = r"\left(" + over + r"\right)" if " " in over else \
            "{" + over + "}" if t.over_power > 1 else over
        return up + "/" + over + ("^{" + str(t.over_power) + "}" if t.over_power > 1 else "")


_PRINTER = _Printer()


def expr_to_latex(e) -> str:
    if isinstance(e, Relation):
        return row_to_latex(Row(e.lhs, e.op, (e.rhs,)))
    return _PRINTER.doprint(e)


def symbol_names(model) -> dict[sp.Symbol, str]:
    """Every symbol of a model (both assumption variants, and the ``_bar`` ones)
    mapped to its LaTeX, for ``sympy.latex(expr, symbol_names=...)``."""
    names: set[str] = set()
    for s in list(model.states) + list(model.inputs) + list(model.unknowns) \
            + list(model.disturbances) + list(model.outputs):
        names.add(s.name)
    for p, _ in model.parameters:
        names.add(p.name)
    for c, k in model.coordinates:
        for j in range(k + 1):
            names.add(c.name + "'" * j)
    for n in list(names):
        if not n.endswith("'"):
            names.add(n + "_bar")
    out: dict[sp.Symbol, str] = {}
    for n in names:
        tex = nice(n).latex()
        out[sp.Symbol(n, real=True)] = tex
        out[sp.Symbol(n)] = tex
    return out


_OPS = {"=": "=", "<=": r"\le", ">=": r"\ge", "<": "<", ">": ">", "≈": r"\approx",
        "!=": r"\ne", "->": r"\to", ":=": ":=", "≤": r"\le", "≥": r"\ge", "≲": r"\lesssim",
        "≳": r"\gtrsim", "≠": r"\ne", "→": r"\to", "⇒": r"\Rightarrow", "∈": r"\in",
        "≡": r"\equiv", "∝": r"\propto", "≔": ":="}


def _terms(terms, first: bool) -> str:
    out = []
    for i, t in enumerate(terms):
        if (i > 0 or not first) and isinstance(t, sp.Expr) and t.could_extract_minus_sign():
            out.append("- " + _PRINTER.doprint(-t))
        elif i > 0 or not first:
            out.append("+ " + _PRINTER.doprint(t))
        else:
            out.append(_PRINTER.doprint(t))
    return " ".join(out)


def row_to_latex(r: Row) -> str:
    body = _terms(r.terms, first=r.lhs is not None or bool(r.op))
    if r.coeff is not None:
        body = _PRINTER.doprint(r.coeff) + r" \Big( " + body
    if r.close:
        body += r" \Big)"
    if r.lhs is None and not r.op:
        return r"&\quad " + body
    lhs = _PRINTER.doprint(r.lhs) if r.lhs is not None else ""
    op = _OPS.get(r.op) or (r.op if r.op.isascii() else r"\text{" + latex_text(r.op) + "}")
    return f"{lhs} &{op} " + body


def math_to_latex(item) -> str:
    """One math item as the body of an ``aligned`` block (rows joined by ``\\\\``)."""
    lines = []
    for r in rows(item):
        prefix = r"\text{where } " if r.note else ""
        lines.append(prefix + row_to_latex(r))
    return " \\\\\n".join(lines)


def step_to_latex(step: Step, heading: str = r"\paragraph") -> str:
    """A step as a LaTeX fragment: a run-in heading, the prose, the math."""
    out = [heading + "{" + text_to_latex(step.title) + "}"]
    if step.text:
        out.append(text_to_latex(step.text))
    if step.math:
        body = " \\\\[4pt]\n".join(math_to_latex(m) for m in step.math)
        out.append("\\begin{align*}\n" + body + "\n\\end{align*}")
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------- prose
# Identifiers that are surely math in running text: Greek names, names with
# primes, subscripts or a combining accent, δ-prefixed names, x0-style names.
_TOKEN = re.compile(
    r"(?<![\w\\.])(δ?)([A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*)('*)([\u0304\u0307\u0308]?)(?!\w|\.\w)"
    r"|([\u0370-\u03ff][\u0304\u0307\u0308]?(?:_[A-Za-z0-9]+)?)|([a-z][\u0304\u0307\u0308])|(ẋ|ẏ|ż)")
_ACCENTS = {"\u0304": "bar", "\u0307": "dot", "\u0308": "ddot"}
# x^{2}, (…)^{-1}, ^{(n)} in prose become math; only these characters (model text
# written as ^{\input /etc/passwd } stays text, escaped)
_SUPER = re.compile(r"([A-Za-z)])\^\{([-+0-9A-Za-z(),. ]*)\}")


def math_tokens(text: str):
    """Split prose into ("text", str), ("math", LaTeX source) and ("code", str) runs;
    `backticks` mark literals (file names) that stay as they are."""
    text = unicodedata.normalize("NFD", text)
    out = []
    for i, piece in enumerate(text.split("`")):
        if i % 2:
            out.append(("code", unicodedata.normalize("NFC", piece)))
        else:
            out.extend(_math_tokens(piece))
    return out


def _math_tokens(text: str):
    out = []
    pos = 0
    for m in _TOKEN.finditer(text):
        tex = _token_math(m)
        if tex is None:
            continue
        if m.start() > pos:
            out.append(("text", text[pos:m.start()]))
        out.append(("math", tex))
        pos = m.end()
    if pos < len(text):
        out.append(("text", text[pos:]))
    return out


def _token_math(m) -> str | None:
    delta, ident, primes, acc, greek, lat_acc, dotted = m.groups()
    if dotted:
        return r"\dot{" + dotted[0].translate(str.maketrans("ẋẏż", "xyz")) + "}"
    if lat_acc:
        return "\\" + _ACCENTS[lat_acc[1]] + "{" + lat_acc[0] + "}"
    if greek:
        greek, _, sub = greek.partition("_")
        name = next((k for k, v in GREEK.items() if v == greek[0]), None)
        if name is None:
            return None
        core = "\\" + name
        core = "\\" + _ACCENTS[greek[1]] + "{" + core + "}" if len(greek) > 1 else core
        return core + ("_{" + nice("x_" + sub).latex()[3:-1] + "}" if sub else "")
    surely = (bool(delta) or bool(primes) or bool(acc) or ident in GREEK or "_" in ident
              or bool(re.fullmatch(r"[A-Za-z]\d", ident))
              or any(p in GREEK for p in ident.split("_")))
    if not surely:
        return None
    n = nice(ident + primes)
    tex = n.latex()
    if acc:
        tex = "\\" + _ACCENTS[acc] + "{" + tex + "}"
    return (r"\delta " if delta else "") + tex


def text_to_latex(text: str) -> str:
    """Prose (Unicode, model names) as pdflatex-safe LaTeX with inline math."""
    out = []
    text = text.replace("⁽ⁿ⁾", "^{(n)}").replace("⁻¹", "^{-1}")
    for kind, chunk in math_tokens(text):
        if kind == "math":
            out.append("$" + chunk + "$")
            continue
        if kind == "code":
            out.append(r"\texttt{" + latex_text(chunk) + "}")
            continue
        pieces = []
        last = 0
        for sm in _SUPER.finditer(chunk):
            pieces.append(latex_text(chunk[last:sm.start()]))
            pieces.append("$" + sm.group(1) + "^{" + sm.group(2) + "}$")
            last = sm.end()
        pieces.append(latex_text(chunk[last:]))
        out.append("".join(pieces))
    return "".join(out)
