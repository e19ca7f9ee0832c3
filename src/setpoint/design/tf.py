"""A light numeric SISO transfer function (num/den, descending) with the
zero-pole-gain and time-constant (Bode) forms the exam writes C(s) in."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

S = sp.Symbol("s")


def _trim(c) -> np.ndarray:
    c = np.trim_zeros(np.atleast_1d(np.asarray(c, float)), "f")
    return c if c.size else np.array([0.0])


def _clean_roots(c) -> list[complex]:
    c = _trim(c)
    k = 0
    while c.size > 1 and c[-1] == 0:
        c, k = c[:-1], k + 1
    r = [complex(x) for x in (np.roots(c) if c.size > 1 else [])]
    r = [complex(x.real, 0.0) if abs(x.imag) < 1e-9 * max(1, abs(x)) else x for x in r]
    return sorted(r + [0j] * k, key=lambda v: (round(v.real, 12), v.imag))


@dataclass(frozen=True)
class Tf:
    num: tuple[float, ...]
    den: tuple[float, ...]

    @staticmethod
    def of(num, den) -> "Tf":
        num, den = _trim(num), _trim(den)
        return Tf(tuple(num / den[0]), tuple(den / den[0]))

    @staticmethod
    def zpk(zeros, poles, k) -> "Tf":
        return Tf.of(k * np.real(np.poly(list(zeros))) if len(zeros) else [k],
                     np.real(np.poly(list(poles))) if len(poles) else [1.0])

    @property
    def zeros(self) -> list[complex]:
        return _clean_roots(self.num) if np.any(self.num) else []

    @property
    def poles(self) -> list[complex]:
        return _clean_roots(self.den)

    @property
    def gain(self) -> float:
        return float(self.num[0])

    @property
    def type(self) -> int:
        return sum(abs(p) == 0 for p in self.poles) - sum(abs(z) == 0 for z in self.zeros)

    @property
    def bode_gain(self) -> float:
        n = np.trim_zeros(np.asarray(self.num), "b")
        d = np.trim_zeros(np.asarray(self.den), "b")
        return float(n[-1] / d[-1]) if n.size else 0.0

    @property
    def factors(self):
        """The Bode factors (1 + τs), (1 + 2ζs/ωn + s²/ωn²), s, as ``transfer`` finds them
        for G(s): what ``transfer.bode_expression`` writes C(s) from."""
        from ..lti.transfer_function import bode_factors
        return tuple(bode_factors(tuple(self.zeros), "zero") + bode_factors(tuple(self.poles), "pole"))

    def __call__(self, s):
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def __mul__(self, o: "Tf") -> "Tf":
        return Tf.of(np.polymul(self.num, o.num), np.polymul(self.den, o.den))

    def feedback(self, h: "Tf") -> "Tf":
        """self / (1 + self·h)."""
        return Tf.of(np.polymul(self.num, h.den),
                     np.polyadd(np.polymul(self.den, h.den), np.polymul(self.num, h.num)))

    def minreal(self, tol: float = 1e-6) -> "Tf":
        zs, ps = list(self.zeros), list(self.poles)
        for z in list(zs):
            for p in ps:
                if abs(z - p) <= tol * max(1.0, abs(p)):
                    zs.remove(z)
                    ps.remove(p)
                    break
        return Tf.zpk(zs, ps, self.gain)

    # ------------------------------------------------------------ printed forms
    def zpk_expr(self, digits: int = 4) -> sp.Expr:
        def fac(r):
            if abs(r.imag) > 0:
                return S ** 2 - sp.Float(2 * r.real, digits) * S + sp.Float(abs(r) ** 2, digits)
            return S - sp.Float(r.real, digits) if r != 0 else S
        num = sp.Float(self.gain, digits)
        for z in self.zeros:
            if z.imag >= 0:
                num *= fac(z)
        den = sp.Integer(1)
        for p in self.poles:
            if p.imag >= 0:
                den *= fac(p)
        return sp.Mul(num, sp.Pow(den, -1), evaluate=False)

    def text(self, digits: int = 4) -> str:
        """k·(s − z)…/(s − p)…, as a student writes it (the Bode form is
        ``pretty.bode(transfer.bode_expression(tf))``, the one for every transfer function)."""
        g = lambda v: f"{v:.{digits}g}"
        def fac(r):
            if r == 0:
                return "s"
            if abs(r.imag) > 0:
                return f"(s^2 {'+' if r.real < 0 else '-'} {g(abs(2 * r.real))}s + {g(abs(r) ** 2)})"
            return f"(s {'+' if r.real < 0 else '-'} {g(abs(r.real))})"
        zs = [fac(z) for z in self.zeros if z.imag >= 0]
        ps = [fac(p) for p in self.poles if p.imag >= 0]
        num = g(self.gain) + ("·" + "".join(zs) if zs else "")
        if not ps:
            return num
        den = "".join(ps)
        return f"{num} / " + (den if len(ps) == 1 and not den.startswith("s") else f"({den})" if len(ps) > 1 else den)

    def latex(self, digits: int = 4) -> str:
        return sp.latex(self.zpk_expr(digits))
