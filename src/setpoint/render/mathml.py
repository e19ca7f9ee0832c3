"""Steps as HTML with MathML: browsers render it natively, offline.

SymPy's presentation printer with three changes: model names through
``names`` (θ̇, F̄_L), ``e^{−σt}`` kept in the numerator the way the LaTeX
printer keeps it, and j for the imaginary unit.
"""

from __future__ import annotations

import html
import re
import unicodedata
from xml.dom.minidom import parseString

import sympy as sp
from sympy.printing.mathml import MathMLPresentationPrinter

from ..bodeform import Origin
from ..steps import Relation, Step
from .latex import math_tokens
from .layout import Row, rows
from .names import label, name_mathml, nice
from .quote import html_text


class _Printer(MathMLPresentationPrinter):
    def __init__(self):
        super().__init__({"mat_delim": "["})

    def _fragment(self, xml: str):
        return parseString("<mrow>" + xml + "</mrow>").documentElement

    def _print_Symbol(self, sym, style="plain"):
        lab = label(sym.name)
        return self._fragment(lab.mathml if lab else name_mathml(nice(sym.name)))

    def _print_ImaginaryUnit(self, e):
        x = self.dom.createElement("mi")
        x.setAttribute("mathvariant", "normal")
        x.appendChild(self.dom.createTextNode("j"))
        return x

    def _print_Exp1(self, e):
        x = self.dom.createElement("mi")
        x.setAttribute("mathvariant", "normal")
        x.appendChild(self.dom.createTextNode("e"))
        return x

    def _print_log(self, expr):
        # Natural logarithm, written ln as in the course.
        mrow = self.dom.createElement("mrow")
        mi = self.dom.createElement("mi")
        mi.appendChild(self.dom.createTextNode("ln"))
        mrow.appendChild(mi)
        mrow.appendChild(self._fragment("<mo>&#8289;</mo>"))
        paren = self.dom.createElement("mrow")
        for ch, node in (("(", None), (None, expr.args[0]), (")", None)):
            if ch:
                mo = self.dom.createElement("mo")
                mo.appendChild(self.dom.createTextNode(ch))
                paren.appendChild(mo)
            else:
                paren.appendChild(self._print(node))
        mrow.appendChild(paren)
        return mrow

    def _print_Float(self, expr):
        if float(expr).is_integer() and abs(float(expr)) < 1e15:
            return self._print(sp.Integer(int(expr)))
        return super()._print_Float(expr)

    def _print_Mul(self, expr):
        # Like the LaTeX printer: only genuine denominators go below the bar.
        num, den = sp.fraction(expr, exact=True)
        if den != 1 and not expr.could_extract_minus_sign():
            frac = self.dom.createElement("mfrac")
            frac.appendChild(self._print(num))
            frac.appendChild(self._print(den))
            return frac
        if den == 1 and not expr.could_extract_minus_sign():
            return self._plain_product(expr)
        if den != 1:
            mrow = self.dom.createElement("mrow")
            mo = self.dom.createElement("mo")
            mo.appendChild(self.dom.createTextNode("-"))
            mrow.appendChild(mo)
            mrow.appendChild(self._print(-expr))
            return mrow
        return super()._print_Mul(expr)

    def _print_BodeForm(self, form):
        """K (1 + τ's)… over s^h (1 + τs)(1 + 2·ζ s/ωn + s²/ωn²)…, in that order (the
        factors joined by an invisible times, so that a reader's tool multiplies them)."""
        k = form.coefficient
        den = form.denominator
        # a lone factor above or below the bar needs no parentheses
        num = _TIMES.join(([self._print(k).toxml()] if k is not None else [])
                          + [self._bode_factor(f, bare=bool(den) and k is None
                                               and len(form.numerator) == 1)
                             for f in form.numerator])
        den = _TIMES.join(self._bode_factor(f, bare=len(den) == 1) for f in den)
        body = f"<mfrac><mrow>{num}</mrow><mrow>{den}</mrow></mfrac>" if den else num
        return self._fragment(("<mo>-</mo>" if form.negative else "") + body)

    def _bode_factor(self, f, bare: bool = False) -> str:
        if isinstance(f, Origin):
            return _power("<mi>s</mi>", f.power)
        body = ""
        for t in f.terms():
            if t.negative or body:
                body += "<mo>-</mo>" if t.negative else "<mo>+</mo>"
            body += self._bode_term(t)
        if bare and f.power == 1:
            return body
        return _power("<mrow><mo>(</mo>" + body + "<mo>)</mo></mrow>", f.power)

    def _bode_term(self, t) -> str:
        parts = [self._print(x).toxml() for x in t.numbers]
        up = "<mo>·</mo>".join(parts)
        if t.power:
            up += (_TIMES if up else "") + _power("<mi>s</mi>", t.power)
        up = up or "<mn>1</mn>"
        if t.over is None:
            return up
        over = self._print(t.over).toxml()
        if not over.startswith("<mn>"):
            over = "<mrow><mo>(</mo>" + over + "<mo>)</mo></mrow>"   # s/(1.5·10⁻⁵)
        return up + "<mo>/</mo>" + _power(over, t.over_power)

    def _plain_product(self, expr):
        from sympy.printing.precedence import PRECEDENCE
        coeff, terms = expr.as_coeff_mul()
        terms = list(sp.Mul._from_args(terms).as_ordered_factors())
        mrow = self.dom.createElement("mrow")
        items = ([coeff] if coeff != 1 else []) + terms
        for i, t in enumerate(items):
            if i:
                mo = self.dom.createElement("mo")
                mo.appendChild(self.dom.createTextNode("\u2062"))   # invisible times
                mrow.appendChild(mo)
            mrow.appendChild(self.parenthesize(t, PRECEDENCE["Mul"]))
        return mrow


_TIMES = "<mo>\u2062</mo>"     # invisible times


def _power(base: str, k: int) -> str:
    return f"<msup>{base}<mn>{k}</mn></msup>" if k > 1 else base


_PRINTER = _Printer()
_NEG_MN = re.compile(r"<mn>-([0-9.]+)</mn>")


def _p(e) -> str:
    """Print, with a real minus sign (U+2212) instead of the hyphen."""
    out = _PRINTER.doprint(e)
    out = out.replace("<mo>-</mo>", "<mo>−</mo>")
    # one child (an msup's exponent −5 stays its second child)
    return _NEG_MN.sub(r"<mrow><mo>−</mo><mn>\1</mn></mrow>", out)
_OPS = {"=": "=", "<=": "≤", ">=": "≥", "≈": "≈", "->": "→", "!=": "≠", ":=": "≔"}


def expr_to_mathml(e) -> str:
    """A MathML fragment (no ``<math>`` wrapper)."""
    if isinstance(e, Relation):
        return _row(Row(e.lhs, e.op, (e.rhs,)))
    return _p(e)


def _terms(terms, first: bool) -> str:
    out = []
    for i, t in enumerate(terms):
        lead = i > 0 or not first
        if lead and isinstance(t, sp.Expr) and t.could_extract_minus_sign():
            out.append("<mo>−</mo>" + _p(-t))
        elif lead:
            out.append("<mo>+</mo>" + _p(t))
        else:
            out.append(_p(t))
    return "".join(out)


def _row(r: Row) -> str:
    body = _terms(r.terms, first=r.lhs is not None or bool(r.op))
    if r.coeff is not None:
        body = _p(r.coeff) + '<mo stretchy="false">(</mo>' + body
    if r.close:
        body += '<mo stretchy="false">)</mo>'
    lhs = _p(r.lhs) if r.lhs is not None else ""
    op = f"<mo>{html.escape(_OPS.get(r.op, r.op))}</mo>" if r.op else ""
    return lhs + op + body


def math_to_html(item) -> str:
    """One display-math item: a single <math>, several rows as an aligned table."""
    rs = rows(item)
    if len(rs) == 1 and not rs[0].note:
        return f'<math display="block">{_row(rs[0])}</math>'
    trs = []
    for r in rs:
        body = _terms(r.terms, first=r.lhs is not None or bool(r.op))
        if r.coeff is not None:
            body = _p(r.coeff) + '<mo stretchy="false">(</mo>' + body
        if r.close:
            body += '<mo stretchy="false">)</mo>'
        lhs = _p(r.lhs) if r.lhs is not None else ""
        note = '<mtext>where&#160;</mtext>' if r.note else ""
        op = f"<mo>{html.escape(_OPS.get(r.op, r.op))}</mo>" if r.op else "<mspace width=\"2em\"/>"
        trs.append(f'<mtr><mtd class="l">{note}{lhs}</mtd><mtd class="r">{op}{body}</mtd></mtr>')
    return '<math display="block"><mtable class="rows">' + "".join(trs) + "</mtable></math>"


def inline(item) -> str:
    return f"<math>{expr_to_mathml(item)}</math>"


def text_to_html(text: str) -> str:
    """Prose with model names as inline MathML (θ̇ reads better than theta')."""
    out = []
    for kind, chunk in math_tokens(text.replace("⁽ⁿ⁾", "^{(n)}")):
        if kind == "math":
            out.append(_latexish_to_mathml(chunk))
        elif kind == "code":
            out.append("<code>" + html_text(chunk) + "</code>")
        else:
            out.append(re.sub(r"\^\{([^{}]*)\}", r"<sup>\1</sup>",
                              html_text(unicodedata.normalize("NFC", chunk))))
    return "".join(out)


def _latexish_to_mathml(tex: str) -> str:
    """The few token shapes ``math_tokens`` makes (δ, accents, subscripts)."""
    delta = tex.startswith(r"\delta ")
    core = tex[len(r"\delta "):] if delta else tex
    ml = _tex_name_to_mathml(core)
    return "<math>" + ("<mi>δ</mi>" if delta else "") + ml + "</math>"


def _tex_name_to_mathml(core: str) -> str:
    import re
    from .names import GREEK
    m = re.fullmatch(r"\\(bar|dot|ddot)\{(.+)\}", core)
    if m:
        mark = {"bar": "‾", "dot": "˙", "ddot": "¨"}[m.group(1)]
        return f'<mover accent="true"><mrow>{_tex_name_to_mathml(m.group(2))}</mrow><mo>{mark}</mo></mover>'
    m = re.fullmatch(r"(.+?)_\{(.+)\}", core)
    if m:
        return f"<msub><mrow>{_tex_name_to_mathml(m.group(1))}</mrow><mrow>{_tex_name_to_mathml(m.group(2))}</mrow></msub>"
    m = re.fullmatch(r"\\mathrm\{(.+)\}", core)
    if m:
        return f'<mi mathvariant="normal">{html.escape(m.group(1))}</mi>'
    m = re.fullmatch(r"\\([A-Za-z]+)", core)
    if m and m.group(1) in GREEK:
        return f"<mi>{GREEK[m.group(1)]}</mi>"
    if "," in core:
        return "<mo>,</mo>".join(_tex_name_to_mathml(p) for p in core.split(","))
    if core.isdigit():
        return f"<mn>{core}</mn>"
    m = re.fullmatch(r"(.)\^\{(.+)\}", core)
    if m:
        return f"<msup><mi>{html.escape(m.group(1))}</mi><mi>{html.escape(m.group(2))}</mi></msup>"
    return f"<mi>{html.escape(core)}</mi>"


def step_to_html(step: Step, level: int = 4) -> str:
    out = [f'<div class="step"><h{level}>{text_to_html(step.title)}</h{level}>']
    if step.text:
        out.append(f"<p>{text_to_html(step.text)}</p>")
    for m in step.math:
        out.append(math_to_html(m))
    out.append("</div>")
    return "\n".join(out)
