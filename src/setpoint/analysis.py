"""The whole symbolic analysis of a model, stage by stage."""

from __future__ import annotations

from dataclasses import dataclass

from . import budget as budgets
from .budget import Budget
from .equilibrium import OperatingPoint, find_operating_point
from .linearize import LinearModel, linearize
from .model import Model
from .presentable import Presentable
from .modes import FreeEvolution, free_evolution
from .transfer import TransferFunction, transfer_functions


@dataclass(frozen=True, repr=False)
class Analysis(Presentable):
    """Every stage of the symbolic analysis with its derivation steps; ``repr`` is one
    line, Jupyter shows the report's analysis sections (setpoint.presentable)."""

    model: Model
    op: OperatingPoint
    linear: LinearModel
    free: FreeEvolution
    transfer: tuple[TransferFunction, ...]

    def tf(self, input: str | None = None, output: str | None = None) -> TransferFunction:
        for g in self.transfer:
            if (input is None or g.input == input) and (output is None or g.output == output):
                return g
        raise KeyError(f"no transfer function {input}→{output}")

    def to_json(self) -> dict:
        """The ``setpoint.analysis/1`` document of ``setpoint analyze --json``."""
        from .jsonout import analysis_document
        return analysis_document(self)

    @property
    def steps(self):
        return (self.model.steps + self.op.steps + self.linear.steps + self.free.steps
                + tuple(s for g in self.transfer for s in g.steps))


def analyze(model: Model, *, fixed: dict | None = None, guess: dict | None = None,
            budget: Budget | None = None) -> Analysis:
    """Every stage in turn; ``budget`` (default setpoint.budget's) is sized for the
    model once and bounds every closed-form attempt of the stages."""
    budget = budgets.of(budget, model)
    op = find_operating_point(model, fixed=fixed, guess=guess, budget=budget)
    lin = linearize(op)
    return Analysis(model, op, lin, free_evolution(lin, budget),
                    transfer_functions(lin, budget))
