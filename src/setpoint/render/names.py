"""How a model name looks on paper: ``theta''`` is θ̈, ``F_L_bar`` is F̄_L.

One parse of the name (base, subscript, accent) serves every output
(LaTeX, MathML, plain Unicode), so the three never disagree.  Steps also
use a few *labels* as left-hand sides (``∂L/∂theta'``, ``G_y,F(s)``,
``det(λI − A)``, ``λ1``); ``label`` recognizes them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

GREEK = {
    "alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "epsilon": "ε", "zeta": "ζ",
    "eta": "η", "theta": "θ", "vartheta": "ϑ", "iota": "ι", "kappa": "κ", "lambda": "λ",
    "mu": "μ", "nu": "ν", "xi": "ξ", "omicron": "ο", "pi": "π", "rho": "ρ", "sigma": "σ",
    "tau": "τ", "upsilon": "υ", "phi": "φ", "varphi": "ϕ", "chi": "χ", "psi": "ψ",
    "omega": "ω",
    "Gamma": "Γ", "Delta": "Δ", "Theta": "Θ", "Lambda": "Λ", "Xi": "Ξ", "Pi": "Π",
    "Sigma": "Σ", "Upsilon": "Υ", "Phi": "Φ", "Psi": "Ψ", "Omega": "Ω",
}
GREEK_BY_CHAR = {v: k for k, v in GREEK.items()}
ACCENT_CHAR = {"dot": "\u0307", "ddot": "\u0308", "bar": "\u0304", "dddot": "\u20db"}


@dataclass(frozen=True)
class Part:
    """One run of a name: a Greek letter, a single letter/digit run, or a word."""

    text: str

    @property
    def greek(self) -> str | None:
        return GREEK.get(self.text)

    @property
    def _greek_numbered(self) -> tuple[str, str] | None:
        """("lambda", "1") for a subscript word lambda1 (N_lambda1 reads N_λ1)."""
        m = re.fullmatch(r"([A-Za-z]+?)(\d+)", self.text)
        return (m.group(1), m.group(2)) if m and m.group(1) in GREEK else None

    def latex(self) -> str:
        if self.greek:
            return "\\" + self.text
        if self._greek_numbered:
            letter, digits = self._greek_numbered
            return "{\\" + letter + "}" + digits
        if any(ch in GREEK_BY_CHAR for ch in self.text):
            # a Greek character inside a word (λ1): pdflatex has no glyph for it in
            # \mathrm{}; each one becomes its command, the runs between stay as they are
            runs = re.findall("[" + "".join(GREEK_BY_CHAR) + "]|[^" + "".join(GREEK_BY_CHAR)
                              + "]+", self.text)
            return "".join("{\\" + GREEK_BY_CHAR[r] + "}" if r in GREEK_BY_CHAR
                           else Part(r).latex() for r in runs)
        if self.text.isdigit() or len(self.text) == 1:
            return self.text
        return r"\mathrm{" + self.text + "}"

    def unicode(self) -> str:
        if self._greek_numbered:
            return GREEK[self._greek_numbered[0]] + self._greek_numbered[1]
        return self.greek or self.text

    @property
    def upright(self) -> bool:
        """Multi-letter words are set upright (``tip``), single letters italic."""
        return not (self.greek or self._greek_numbered) and len(self.text) > 1 \
            and not self.text.isdigit()


@dataclass(frozen=True)
class NiceName:
    base: Part
    subscript: tuple[Part, ...] = ()
    accent: str | None = None          # "dot", "ddot", "dddot", "bar"
    order: int = 0                     # derivative order beyond the accents (primes > 3)

    def latex(self) -> str:
        out = self.base.latex()
        if self.accent:
            out = "\\" + self.accent + "{" + out + "}"
        if self.subscript:
            out += "_{" + ",".join(p.latex() for p in self.subscript) + "}"
        if self.order:
            out += "^{(" + str(self.order) + ")}"
        return out

    def unicode(self) -> str:
        out = self.base.unicode()
        if self.accent:
            out += ACCENT_CHAR[self.accent]
        if self.subscript:
            out += "_" + ",".join(p.unicode() for p in self.subscript)
        if self.order:
            out += f"⁽{self.order}⁾"
        return out

    @property
    def width(self) -> float:
        """Approximate printed width in characters (for line breaking)."""
        w = 1.0 if (self.base.greek or len(self.base.text) == 1) else len(self.base.text)
        w += 0.6 * sum(1 if p.greek else len(p.text) for p in self.subscript)
        return w


def _parts(text: str) -> tuple[Part, ...]:
    """``theta`` → (θ); ``x1`` → (x, 1); ``tip`` → (tip)."""
    if not text:
        return ()
    m = re.fullmatch(r"([A-Za-z]+?)(\d+)", text)
    if m and m.group(1) not in ("",):
        return (Part(m.group(1)), Part(m.group(2)))
    return (Part(text),)


def nice(name: str) -> NiceName:
    """Parse a model symbol name into base, subscript and accent."""
    primes = len(name) - len(name.rstrip("'"))
    core = name[:len(name) - primes] if primes else name
    bar = False
    if core.endswith("_bar") and len(core) > 4:
        core, bar = core[:-4], True
    head, _, tail = core.partition("_")
    base_parts = _parts(head)
    if not base_parts:
        base_parts = (Part(head or name),)
    base = base_parts[0]
    subs = list(base_parts[1:])
    if tail:
        subs += [Part(t) for t in tail.split("_") if t]
    accent = None
    order = 0
    if primes:
        accent = {1: "dot", 2: "ddot", 3: "dddot"}.get(primes)
        if accent is None:
            order = primes
        if bar:   # x'_bar never happens (derivatives are 0 at rest); keep the bar visible
            order = order or 0
    elif bar:
        accent = "bar"
    return NiceName(base, tuple(subs), accent, order)


# ---------------------------------------------------------------- labels
@dataclass(frozen=True)
class Label:
    """A left-hand side that is not a model symbol, in each output form."""

    latex: str
    unicode: str
    mathml: str          # a MathML fragment (no <math> wrapper)


def _mi(t: str, upright: bool = False) -> str:
    v = ' mathvariant="normal"' if upright and len(t) == 1 else ""
    return f"<mi{v}>{_esc(t)}</mi>"


def _esc(t: str) -> str:
    return t.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def name_mathml(n: NiceName) -> str:
    base = n.base
    inner = _mi(base.unicode()) if not base.upright else f'<mi mathvariant="normal">{_esc(base.text)}</mi>'
    if n.accent:
        mark = {"dot": "˙", "ddot": "¨", "dddot": "⃛", "bar": "‾"}[n.accent]
        inner = f'<mover accent="true">{inner}<mo>{mark}</mo></mover>'
    if n.subscript:
        subs = "<mo>,</mo>".join(
            (_mi(p.unicode()) if not p.upright else f'<mi mathvariant="normal">{_esc(p.text)}</mi>')
            if not p.text.isdigit() else f"<mn>{p.text}</mn>" for p in n.subscript)
        inner = f"<msub>{inner}<mrow>{subs}</mrow></msub>"
    if n.order:
        inner = f"<msup>{inner}<mrow><mo>(</mo><mn>{n.order}</mn><mo>)</mo></mrow></msup>"
    return inner


def _frac_ml(a: str, b: str) -> str:
    return f"<mfrac><mrow>{a}</mrow><mrow>{b}</mrow></mfrac>"


_PARTIAL = re.compile(r"^∂([A-Za-z])/∂([A-Za-z][A-Za-z0-9_]*'*)$")
_DDT = re.compile(r"^d/dt ∂([A-Za-z])/∂([A-Za-z][A-Za-z0-9_]*'*)$")
_TF = re.compile(r"^G_([A-Za-z][A-Za-z0-9_']*),([A-Za-z][A-Za-z0-9_']*)\((\w)\)$")
_INDEXED = re.compile(r"^([A-Za-zλ]+)(\d+)$")
_CALL = re.compile(r"^([A-Za-z])\(([a-z, ]+)\)$")
_SUBCALL = re.compile(r"^([A-Za-z])_([A-Za-z0-9]+)\((\w)\)$")
_INDEXCALL = re.compile(r"^([A-Za-z])(\d+)\((\w)\)$")


def label(text: str) -> Label | None:
    """The rendering of a known label, or None for an ordinary name."""
    t = text.strip()
    if t.startswith("\\det "):
        n = nice(t[5:])
        return Label(r"\det " + n.latex(), "det " + n.unicode(),
                     "<mi>det</mi><mo>&#8289;</mo>" + name_mathml(n))
    m = _DDT.match(t)
    if m:
        f, q = nice(m.group(1)), nice(m.group(2))
        lx = (r"\frac{d}{dt}\frac{\partial " + f.latex() + r"}{\partial " + q.latex() + "}")
        ml = (_frac_ml("<mi>d</mi>", "<mi>d</mi><mi>t</mi>")
              + _frac_ml("<mo>∂</mo>" + name_mathml(f), "<mo>∂</mo>" + name_mathml(q)))
        return Label(lx, f"d/dt ∂{f.unicode()}/∂{q.unicode()}", ml)
    m = _PARTIAL.match(t)
    if m:
        f, q = nice(m.group(1)), nice(m.group(2))
        lx = r"\frac{\partial " + f.latex() + r"}{\partial " + q.latex() + "}"
        ml = _frac_ml("<mo>∂</mo>" + name_mathml(f), "<mo>∂</mo>" + name_mathml(q))
        return Label(lx, f"∂{f.unicode()}/∂{q.unicode()}", ml)
    m = _TF.match(t)
    if m:
        y, u, s = nice(m.group(1)), nice(m.group(2)), m.group(3)
        lx = "G_{" + y.latex() + " " + u.latex() + "}(" + s + ")"
        ml = (f"<msub><mi>G</mi><mrow>{name_mathml(y)}{name_mathml(u)}</mrow></msub>"
              f"<mo>(</mo><mi>{s}</mi><mo>)</mo>")
        return Label(lx, f"G_{y.unicode()}{u.unicode()}({s})", ml)
    if t.startswith("det(") and t.endswith(")"):
        inner = t[4:-1].replace("λ", "lambda ").replace("−", "-")
        toks = inner.split()
        lx = r"\det(" + " ".join(r"\lambda" if k == "lambda" else k for k in toks) + ")"
        ml = "<mi>det</mi><mo>(</mo>" + "".join(
            "<mi>λ</mi>" if k == "lambda" else ("<mo>−</mo>" if k == "-" else _mi(k)) for k in toks
        ) + "<mo>)</mo>"
        return Label(lx, t, ml)
    m = _INDEXED.match(t)
    if m and (m.group(1) in GREEK or m.group(1) in GREEK_BY_CHAR):
        g = GREEK_BY_CHAR.get(m.group(1), m.group(1))
        return Label("\\" + g + "_{" + m.group(2) + "}", GREEK[g] + m.group(2),
                     f"<msub><mi>{GREEK[g]}</mi><mn>{m.group(2)}</mn></msub>")
    m = _SUBCALL.match(t) or _INDEXCALL.match(t)
    if m:
        f, sub, arg = nice(m.group(1)), nice(m.group(2)), m.group(3)
        return Label(f.latex() + "_{" + sub.latex() + "}(" + arg + ")", t,
                     f"<msub>{name_mathml(f)}<mrow>{name_mathml(sub)}</mrow></msub>"
                     f"<mo>(</mo><mi>{arg}</mi><mo>)</mo>")
    m = _CALL.match(t)
    if m:
        args = [a.strip() for a in m.group(2).split(",")]
        lx = m.group(1) + "(" + ", ".join(args) + ")"
        ml = _mi(m.group(1)) + "<mo>(</mo>" + "<mo>,</mo>".join(_mi(a) for a in args) + "<mo>)</mo>"
        return Label(lx, t, ml)
    return None
