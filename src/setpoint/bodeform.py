"""The Bode (time-constant) form as a value, in the order an engineer writes it.

    K (1 + τ's)(1 + 2ζ's/ω'n + s²/ω'n²) / (s^h (1 + τs)(1 + 2ζs/ωn + s²/ωn²))

SymPy's printers sort the terms of a sum and the factors of a product by their own
rules (``0.662358 s + 1``, ``0.558316·2 s``), so the form is not a SymPy expression:
it is this small structure, built once (``transfer.bode_expression``) and printed by
one printer per output — the terminal (``pretty.bode``), LaTeX (``render.latex``,
which the Markdown's ``$$…$$`` math is too) and MathML (``render.mathml``).  Each
printer walks ``numerator``/``denominator`` and each factor's ``terms()``; none of
them reorders anything.  The numbers are the ones printed (6 significant digits, an
integer when they are one), as SymPy numbers each printer writes in its own syntax.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class Monomial:
    """One term of a Bode factor: ``sign · numbers… · s^power / over^over_power``.

    ``1`` is (no numbers, power 0); ``τ s`` is ((τ,), 1); ``2ζ s/ωn`` is ((2, ζ), 1, ωn, 1);
    ``s²/ωn²`` is ((), 2, ωn, 2).  ``numbers`` are magnitudes; a unit one is not kept."""

    negative: bool
    numbers: tuple[sp.Number, ...] = ()
    power: int = 0
    over: sp.Number | None = None
    over_power: int = 1


@dataclass(frozen=True)
class Origin:
    """s^power: poles (denominator) or zeros (numerator) at the origin."""

    power: int


@dataclass(frozen=True)
class BodeTerm:
    """1 + τs (``tau``), or 1 + 2ζs/ωn + s²/ωn² (``wn``, ``zeta``), to ``power``.
    ωn and ωn² are left standing (never folded into one coefficient: a reader checks
    ζ and ωn against the table)."""

    tau: sp.Number | None = None
    wn: sp.Number | None = None
    zeta: sp.Number | None = None
    power: int = 1

    def terms(self) -> tuple[Monomial, ...]:
        one = Monomial(False)
        if self.wn is None:
            tau = self.tau
            return (one, Monomial(tau < 0, () if abs(tau) == 1 else (abs(tau),), 1))
        over = None if self.wn == 1 else self.wn      # 1 + 2ζs + s², not s/1 and s²/1²
        middle = (Monomial(self.zeta < 0, (sp.Integer(2), abs(self.zeta)), 1, over),) \
            if self.zeta else ()
        return (one, *middle, Monomial(False, (), 2, over, 2))


Factor = Origin | BodeTerm


@dataclass(frozen=True)
class BodeForm:
    """K · ∏ zeros / (s^h ∏ poles); ``h`` < 0 puts s^−h in the numerator."""

    gain: sp.Number
    h: int
    zeros: tuple[BodeTerm, ...]
    poles: tuple[BodeTerm, ...]

    @property
    def negative(self) -> bool:
        return bool(self.gain < 0)

    @property
    def numerator(self) -> tuple[Factor, ...]:
        return ((Origin(-self.h),) if self.h < 0 else ()) + self.zeros

    @property
    def denominator(self) -> tuple[Factor, ...]:
        return ((Origin(self.h),) if self.h > 0 else ()) + self.poles

    @property
    def coefficient(self) -> sp.Number | None:
        """|K| as written before the numerator's factors: not written when it is 1 and
        there is a factor to stand in its place (``(1 + s)/s``, not ``1 (1 + s)/s``)."""
        k = abs(self.gain)
        return None if k == 1 and self.numerator else k
