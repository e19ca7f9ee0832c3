"""Derivation steps: what each stage actually did, in order, for the report."""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp


@dataclass(frozen=True)
class Relation:
    """``lhs = rhs`` (or another relation symbol) as SymPy objects."""

    lhs: sp.Basic
    rhs: sp.Basic
    op: str = "="


@dataclass(frozen=True)
class Step:
    """One derivation step: a title, a sentence of prose, and the math shown."""

    title: str
    text: str = ""
    math: tuple[Relation | sp.Basic, ...] = field(default_factory=tuple)

    @staticmethod
    def of(title: str, text: str = "", *math: Relation | sp.Basic) -> "Step":
        return Step(title, text, tuple(math))
