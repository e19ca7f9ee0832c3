"""How long each symbolic attempt may run, in one place, as a function of the model's size.

Every closed form setpoint tries (the solved equations' normal form, the
equilibrium, det(sI − A) factored, the eigenvalues and G(s) in the parameters) is
bounded twice:

- before trying, a test of its structure says when no attempt can finish, and the
  stage goes to the numeric path at once (a polynomial system with more solutions
  than ``bezout`` by Bézout's bound, equations expanding to more than
  ``solve_terms`` terms, a coupled block of A of more than ``closed_form_block``
  states, an A of more than ``closed_form_ops`` operations);
- otherwise the attempt runs under a CPU-time limit (setpoint._timelimit).

The limits below hold for a model of the examples' size (up to REFERENCE: 8
states, 300 operations in f and h, 40 parameters; every example and test plant is
within it).  A larger model gets proportionally longer, up to MAX_GROWTH times:
the same SymPy step costs more on larger expressions, and a fixed limit would cut
a ten-state model's attempt that was on its way.  The structure tests, which do
not grow, are what keeps a large model from waiting out its limits.

The budget is a value: ``analyze(model, budget=Budget(scale=2))`` gives every
attempt twice as long; the stages use the budget they are given, sized for their
model (``Budget.for_model``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from . import ranges

MAX_GROWTH = 4.0


@dataclass(frozen=True)
class Size:
    """What a symbolic attempt's cost grows with."""

    states: int
    parameters: int
    operations: int       # SymPy's count_ops of the right-hand sides and outputs

    @classmethod
    def of_model(cls, model) -> "Size":
        import sympy as sp
        return cls(len(model.states), len(model.parameters),
                   int(sp.count_ops(model.f) + sp.count_ops(model.h)))

    @property
    def growth(self) -> float:
        """1 up to REFERENCE, then the largest of the three ratios, at most MAX_GROWTH."""
        ratio = max(self.states / REFERENCE.states, self.parameters / REFERENCE.parameters,
                    self.operations / REFERENCE.operations)
        return min(MAX_GROWTH, max(1.0, ratio))


REFERENCE = Size(states=8, parameters=40, operations=300)


@dataclass(frozen=True)
class Budget:
    """CPU seconds of each symbolic attempt at the reference size, a factor on all of
    them (``scale``), the model's size they are for, and the structure limits past
    which no attempt is made."""

    simplify: float = 5.0          # one solved derivative's normal form (statespace.tidy)
    mass_matrix: float = 5.0       # det M ≢ 0 when random points cannot decide
    equilibrium: float = 4.0       # SymPy's solve of f(x̄, ū) = 0
    equilibrium_mixed: float = 1.0  # the same with x next to exp(x): rarely elementary
    exact_check: float = 2.0       # a numeric root recognized as exact, substituted
    factor: float = 3.0            # one block's det(sI − A) factored over the parameters
    eigenvalues: float = 4.0       # the eigenvalues in closed form, all factors
    quadratic: float = 1.0         # one quadratic factor's roots simplified
    transfer: float = 6.0          # every G(s) in the parameters
    controller: float = 2.0        # a controller's transfer function (user text) expanded
    scale: float = 1.0
    size: Size | None = None       # None: the reference size (no growth)
    # structure limits: no attempt past them (they do not grow with the model)
    bezout: int = 64
    solve_terms: int = 500
    closed_form_block: int = 8
    closed_form_ops: int = 250

    def __post_init__(self):
        ranges.SYMBOLIC_BUDGET.check(self.scale, what="the symbolic budget's scale")
        for name in _SECONDS:
            ranges.SECONDS.check(getattr(self, name), what=f"the symbolic budget's {name}")

    def for_model(self, model) -> "Budget":
        """This budget sized for ``model`` (kept when already sized: idempotent)."""
        return self if self.size is not None else replace(self, size=Size.of_model(model))

    def for_size(self, size: Size) -> "Budget":
        return replace(self, size=size)

    def seconds(self, attempt: str) -> float:
        """The CPU seconds ``attempt`` (a field name above) may take for this size."""
        if attempt not in _SECONDS:
            raise KeyError(f"no symbolic attempt {attempt!r} (one of {', '.join(_SECONDS)})")
        growth = self.size.growth if self.size is not None else 1.0
        return getattr(self, attempt) * self.scale * growth

    def limit(self, attempt: str, what: str):
        """The time limit of ``attempt``, a context manager raising SymbolicTimeout."""
        from ._timelimit import time_limit
        return time_limit(self.seconds(attempt), what)


_SECONDS = tuple(f.name for f in fields(Budget) if f.type in ("float", float)
                 and f.name != "scale")


def of(budget: Budget | None, model) -> Budget:
    """The budget a stage uses: the one given, or the default, sized for ``model``."""
    return (budget or DEFAULT).for_model(model)


DEFAULT = Budget()
