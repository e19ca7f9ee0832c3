"""Euler–Lagrange with Rayleigh dissipation:

    d/dt ∂L/∂q̇ − ∂L/∂q + ∂R/∂q̇ = Q,   L = T − V.
"""

from __future__ import annotations

import sympy as sp

from .model import Equation, sym
from .steps import Relation, Step


def time_derivative(e: sp.Expr, coords: list[str]) -> sp.Expr:
    """d/dt by the chain rule through every coordinate and its velocity."""
    out = sp.Integer(0)
    for c in coords:
        q, qd, qdd = sym(c), sym(c + "'"), sym(c + "''")
        out += sp.diff(e, q) * qd + sp.diff(e, qd) * qdd
    return out


def euler_lagrange(coords: list[str], T: sp.Expr, V: sp.Expr, R: sp.Expr,
                   forces: dict[str, sp.Expr], line: int | None
                   ) -> tuple[list[Equation], list[Step]]:
    L = T - V
    steps = [Step.of(
        "Lagrangian", "Kinetic and potential energy, Rayleigh dissipation function, L = T − V:",
        Relation(sp.Symbol("T"), T), Relation(sp.Symbol("V"), V),
        *( [Relation(sp.Symbol("R"), R)] if R != 0 else []),
        Relation(sp.Symbol("L"), sp.expand(L)))]
    equations: list[Equation] = []
    for c in coords:
        q, qd = sym(c), sym(c + "'")
        p = sp.diff(L, qd)
        dp = sp.expand(time_derivative(p, coords))
        dLq = sp.expand(sp.diff(L, q))
        dR = sp.expand(sp.diff(R, qd))
        Q = forces.get(c, sp.Integer(0))
        lhs = sp.collect(sp.expand(dp - dLq + dR),
                         [sym(k + "''") for k in coords])
        steps.append(Step.of(
            f"Euler–Lagrange equation for {c}",
            f"d/dt ∂L/∂{c}' − ∂L/∂{c}" + (f" + ∂R/∂{c}'" if R != 0 else "") + f" = Q_{c}",
            Relation(sp.Symbol(f"∂L/∂{c}'"), sp.expand(p)),
            Relation(sp.Symbol(f"d/dt ∂L/∂{c}'"), dp),
            Relation(sp.Symbol(f"∂L/∂{c}"), dLq),
            *([Relation(sp.Symbol(f"∂R/∂{c}'"), dR)] if R != 0 else []),
            Relation(lhs, Q)))
        equations.append(Equation(f"Euler–Lagrange ({c})", line, lhs, Q))
    return equations, steps
