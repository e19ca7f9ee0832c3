"""The optional sections of a model file, validated into immutable records."""

from __future__ import annotations

from dataclasses import dataclass, field

from typing import TYPE_CHECKING

from .hardware import Hardware

if TYPE_CHECKING:       # annotations only: a cached sweep rebuilds Requirements without SymPy
    import sympy as sp


@dataclass(frozen=True)
class OperatingSpec:
    fixed: tuple[tuple[str, sp.Expr], ...] = ()
    solve: tuple[str, ...] = ()
    guess: tuple[tuple[str, float], ...] = ()

    @property
    def fixed_map(self) -> dict[str, sp.Expr]:
        return dict(self.fixed)

    @property
    def guess_map(self) -> dict[str, float]:
        return dict(self.guess)


@dataclass(frozen=True)
class Requirements:
    settling_time: float | None = None
    settling_band: float = 0.02
    overshoot: float | None = None
    tracking: str = "step"          # "step" (zero error to constants) or "none"
    reference: float = 1.0
    output: str | None = None       # controlled output (default: the first)
    input: str | None = None        # manipulated input (default: the first)
    max_control: float | None = None   # bound on |δu| for the reference step
    max_bandwidth: float | None = None  # rad/s bound on the loop crossover
    max_step: float | None = None   # search bound for the largest nonlinear step


@dataclass(frozen=True)
class ControllerSpec:
    """A controller the file gives: C (and Ci) in ``variable`` — "s", or "z" for one
    written directly in discrete time, whose coefficients hold for ``sample_time``."""
    transfer_function: sp.Expr | None = None
    inner_transfer_function: sp.Expr | None = None
    text: str = ""
    inner_text: str = ""
    variable: str = "s"
    sample_time: float | None = None

    @property
    def discrete(self) -> bool:
        return self.variable == "z"


@dataclass(frozen=True)
class SimulationSpec:
    t_final: float | None = None
    initial: tuple[tuple[str, sp.Expr], ...] = ()
    input: tuple[tuple[str, sp.Expr], ...] = ()
    rtol: float | None = None
    atol: float | None = None
    points: int | None = None


@dataclass(frozen=True)
class StudySpec:
    vary: tuple[tuple[str, tuple[float, ...]], ...] = ()
    mode: str = "one-at-a-time"


@dataclass(frozen=True)
class PlotSpec:
    paths: tuple[tuple[str, tuple[sp.Expr, sp.Expr]], ...] = ()
    units: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class PhaseSpec:
    planes: tuple[tuple[str, ...], ...] = ()
    initial: tuple[tuple[tuple[str, sp.Expr], ...], ...] = ()
    input: tuple[tuple[str, sp.Expr], ...] = ()
    t_final: float | None = None


@dataclass(frozen=True)
class Sections:
    operating: OperatingSpec = field(default_factory=OperatingSpec)
    requirements: Requirements | None = None
    controller: ControllerSpec | None = None
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    study: StudySpec | None = None
    plot: PlotSpec = field(default_factory=PlotSpec)
    phase: PhaseSpec | None = None
    # the actuator limits, sensor resolutions, sampling and dead times of the file
    hardware: Hardware = field(default_factory=Hardware)
