"""The Model: a validated model file put in state-space form ẋ = f(x, u, w), y = h(x, u, w)."""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from .specs import Sections
from .presentable import Presentable
from .steps import Step


def sym(name: str) -> sp.Symbol:
    """The one way model names become SymPy symbols (so they compare equal)."""
    return sp.Symbol(name, real=True)


@dataclass(frozen=True)
class Equation:
    text: str
    line: int | None
    lhs: sp.Expr
    rhs: sp.Expr

    @property
    def residual(self) -> sp.Expr:
        return self.lhs - self.rhs


@dataclass(frozen=True, repr=False)
class Model(Presentable):
    """A model file in state-space form; ``repr`` is one line, Jupyter shows the
    variables, parameters and equations of motion (setpoint.presentable)."""

    name: str
    source: str
    description: str
    time_unit: str
    parameters: tuple[tuple[sp.Symbol, sp.Expr], ...]
    inputs: tuple[sp.Symbol, ...]
    unknowns: tuple[sp.Symbol, ...]
    disturbances: tuple[sp.Symbol, ...]
    coordinates: tuple[tuple[sp.Symbol, int], ...]   # (q, highest derivative order)
    states: tuple[sp.Symbol, ...]
    f: sp.ImmutableMatrix                             # ẋ, column
    outputs: tuple[sp.Symbol, ...]
    h: sp.ImmutableMatrix                             # y, column
    equations: tuple[Equation, ...]                   # as written or derived by Euler–Lagrange
    explicit: tuple[tuple[sp.Symbol, sp.Expr], ...]   # highest derivative = expression
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...]
    sections: Sections
    form: str                                         # "equations" or "lagrangian"
    units: tuple[tuple[str, str], ...] = ()
    steps: tuple[Step, ...] = field(default_factory=tuple)

    # ------------------------------------------------------------ lookups
    @property
    def parameter_values(self) -> dict[sp.Symbol, sp.Expr]:
        return dict(self.parameters)

    @property
    def state_names(self) -> list[str]:
        return [s.name for s in self.states]

    @property
    def input_names(self) -> list[str]:
        return [s.name for s in self.inputs]

    @property
    def output_names(self) -> list[str]:
        return [s.name for s in self.outputs]

    @property
    def disturbance_names(self) -> list[str]:
        return [s.name for s in self.disturbances]

    @property
    def free_parameters(self) -> tuple[sp.Symbol, ...]:
        """Parameters that stay parameters (disturbances are exogenous inputs)."""
        dist = set(self.disturbances)
        return tuple(p for p, _ in self.parameters if p not in dist)

    def symbol(self, name: str) -> sp.Symbol:
        return sym(name)

    def numeric_parameters(self, overrides: dict[str, float] | None = None) -> dict[sp.Symbol, float]:
        """Parameter values as floats, earlier ones substituted into later ones."""
        values: dict[sp.Symbol, float] = {}
        floats: dict[sp.Symbol, sp.Float] = {}      # kept as it grows: linear in the file
        over = {sym(k): v for k, v in (overrides or {}).items()}
        for p, expr in self.parameters:
            if p in over:
                values[p] = float(over[p])
            else:
                values[p] = float(sp.N(expr.xreplace(floats)))
            floats[p] = sp.Float(values[p])
        return values

    def unit(self, name: str) -> str:
        return dict(self.units).get(name, "")
