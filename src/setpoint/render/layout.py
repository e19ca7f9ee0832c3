"""Breaking wide math into rows, the way one writes a long derivation by hand.

Browsers do not break MathML lines and LaTeX does not break display math,
so a wide relation is split before printing: a sum term by term, a wide
fraction into numerator and denominator, a wide matrix into its entries.
Every output format prints the same rows.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import sympy as sp

from ..bodeform import BodeForm
from ..pretty import bode_parts
from ..steps import Relation
from .names import label, nice

LIMIT = 64.0     # characters of printed math per row (A4 text width at 11 pt)


@dataclass(frozen=True)
class Row:
    """``lhs op terms[0] + terms[1] + ...``; lhs None continues the row above."""

    lhs: sp.Basic | None
    op: str
    terms: tuple[sp.Basic, ...]
    note: str = ""       # "where" before a definition row
    coeff: sp.Basic | None = None   # printed before "(" on the first row, ")" ends the last
    close: bool = False


def width(e) -> float:
    """Approximate printed width of an expression in characters."""
    if isinstance(e, sp.MatrixBase):
        if e.shape[0] * e.shape[1] == 0:
            return 2
        cols = [max(width(e[i, j]) for i in range(e.shape[0])) for j in range(e.shape[1])]
        return sum(cols) + 2.0 * len(cols) + 2
    if isinstance(e, sp.Symbol):
        lab = label(e.name)
        return len(lab.unicode) * 0.8 if lab else nice(e.name).width
    if isinstance(e, sp.Float):
        return len(str(e).rstrip("0")) + 0.5
    if isinstance(e, (sp.Integer, sp.Rational)):
        return len(str(e)) * (0.7 if isinstance(e, sp.Rational) and e.q != 1 else 1)
    if isinstance(e, sp.Add):
        return sum(width(a) for a in e.args) + 2.5 * (len(e.args) - 1)
    if isinstance(e, sp.Mul):
        num, den = split_fraction(e)
        if den != 1:
            return max(width(num), width(den)) + 1
        return sum(width(a) + (2 if isinstance(a, sp.Add) else 0.3) for a in e.args)
    if isinstance(e, sp.Pow) and e.exp == -1:
        return width(e.base) + 1
    if isinstance(e, sp.Pow):
        if e.exp == sp.Rational(1, 2):
            return width(e.base) + 1.5
        if e.exp.is_negative:
            return width(e.base) + 1
        return width(e.base) + 0.6 * width(e.exp) + (2 if isinstance(e.base, sp.Add) else 0)
    if isinstance(e, sp.Function):
        return len(type(e).__name__) + sum(width(a) for a in e.args) + 2
    if isinstance(e, Relation):
        return width(e.lhs) + width(e.rhs) + 3
    if isinstance(e, BodeForm):
        # printed as a fraction: the wider of its numerator and denominator
        gain, num, den = bode_parts(e)
        return max(len(gain) + len(num), len(den)) + 1
    if e is sp.I:
        return 1
    return len(str(e))


def split_fraction(e):
    """Numerator and denominator, also of unevaluated products (zpk forms)."""
    num, den = [], []
    for a in (e.args if isinstance(e, sp.Mul) else (e,)):
        if isinstance(a, sp.Pow) and a.exp.is_negative:
            den.append(a.base if a.exp == -1 else sp.Pow(a.base, -a.exp, evaluate=False))
        else:
            num.append(a)
    if not den:
        return sp.fraction(e, exact=True)
    mk = lambda xs: (xs[0] if len(xs) == 1 else sp.Mul(*xs, evaluate=False)) if xs else sp.Integer(1)
    return mk(num), mk(den)


def _as_relation(item) -> Relation:
    if isinstance(item, Relation):
        return item
    if isinstance(item, sp.Eq):
        return Relation(item.lhs, item.rhs)
    return Relation(None, item, "")


def _split_sum(lhs, op, expr, limit) -> list[Row]:
    """Greedy packing of the terms of a sum into rows of at most ``limit``."""
    terms = list(sp.Add.make_args(expr)) if isinstance(expr, sp.Add) else [expr]
    if isinstance(expr, sp.Add):
        terms = list(expr.as_ordered_terms())
    rows: list[Row] = []
    current: list[sp.Basic] = []
    used = width(lhs) + 3 if lhs is not None else 0
    for t in terms:
        w = width(t) + 2.5
        if current and used + w > limit:
            rows.append(Row(lhs if not rows else None, op if not rows else "", tuple(current)))
            current, used = [], 6
        current.append(t)
        used += w
    rows.append(Row(lhs if not rows else None, op if not rows else "", tuple(current)))
    return rows


def rows(item, limit: float = LIMIT, _depth: int = 0) -> list[Row]:
    """The rows one math item prints as."""
    rel = _as_relation(item)
    lhs, rhs, op = rel.lhs, rel.rhs, rel.op
    if width(rhs) + (width(lhs) + 3 if lhs is not None else 0) <= limit or _depth > 2 \
            or isinstance(rhs, BodeForm):
        return [Row(lhs, op, (rhs,))]
    name = _short(lhs)
    if isinstance(rhs, sp.MatrixBase):
        # Entries too wide to show in place get a name and a row of their own.
        M = sp.Matrix(rhs)
        extra: list[Row] = []
        noted = False
        budget = max(8.0, (limit - width(lhs) - 4) / max(1, M.shape[1]) - 2)
        for i in range(M.shape[0]):
            for j in range(M.shape[1]):
                if width(M[i, j]) > budget:
                    idx = f"{i + 1}{j + 1}" if M.shape[1] > 1 else f"{i + 1}"
                    ph = sp.Symbol(f"{name}_{idx}")
                    sub = rows(Relation(ph, M[i, j]), limit, _depth + 1)
                    extra += sub if noted else _with_note(sub)
                    noted = True
                    M[i, j] = ph
        return [Row(lhs, op, (sp.ImmutableMatrix(M),))] + extra
    if isinstance(rhs, sp.Add) and not _is_fraction(rhs):
        return _split_sum(lhs, op, rhs, limit)
    num, den = (split_fraction(rhs) if isinstance(rhs, (sp.Mul, sp.Pow)) else
                sp.fraction(sp.together(rhs), exact=True))
    if max(width(num), width(den)) + (width(lhs) + 3 if lhs is not None else 0) <= limit:
        return [Row(lhs, op, (rhs,))]
    if den != 1 and width(den) <= 12 and isinstance(num, sp.Add):
        # A short denominator: (1/den)·(sum), the sum broken over rows.
        body = _split_sum(lhs, op, num, limit - width(den) - 4)
        body[0] = replace(body[0], coeff=1 / den)
        body[-1] = replace(body[-1], close=True)
        return body
    if den != 1:
        n_s, d_s = sp.Symbol(f"N_{name}"), sp.Symbol(f"D_{name}")
        out = [Row(lhs, op, (n_s / d_s,))]
        out += _with_note(rows(Relation(n_s, num), limit, _depth + 1))
        out += rows(Relation(d_s, den), limit, _depth + 1)
        return out
    if isinstance(rhs, sp.Mul):
        # A product of wide factors: keep the coefficient, break the widest sum.
        return [Row(lhs, op, (rhs,))]
    return [Row(lhs, op, (rhs,))]


def _with_note(rs: list[Row]) -> list[Row]:
    if rs:
        rs[0] = replace(rs[0], note="where")
    return rs


def _is_fraction(e) -> bool:
    return isinstance(e, sp.Mul) and split_fraction(e)[1] != 1


def _short(lhs) -> str:
    """A subscript-safe short name for placeholders (A → A, G_y,F(s) → G)."""
    if isinstance(lhs, sp.Symbol):
        n = lhs.name
        lab = label(n)
        if lab is None and n.replace("_", "").isalnum() and "_" not in n:
            return n
        return "".join(ch for ch in n.split("_")[0].split("(")[0] if ch.isalnum()) or "E"
    return "E"
