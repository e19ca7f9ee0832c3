"""The results of ``setpoint.simulate``, ``setpoint.sweep`` and ``setpoint.phase_portrait``.

Each holds the runs the simulation package made (``setpoint.sim.trajectory.Trajectory``)
with what they were runs of (the model, the loop, the step figures), and gives them
back as NumPy arrays, as the JSON documents of ``setpoint simulate|sweep|phase
--json``, and (where pandas is installed) as DataFrames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ._optional import require
from .presentable import Presentable


def _pandas():
    return require("pandas", "pandas", "to_pandas()")


@dataclass(frozen=True, repr=False)
class Simulation(Presentable):
    """One run of the nonlinear (or linearized) model, open or closed loop.

    ``trajectory`` holds the samples; ``figures`` the step-response figures of the
    controlled ``output`` (closed loop, a successful run) with ``meets``.
    """

    model: Any                                  # setpoint.model.Model
    trajectory: Any                             # setpoint.sim.trajectory.Trajectory
    closed_loop: bool
    title: str
    linear: bool = False
    reference: float | None = None
    output: str | None = None                   # the controlled output (closed loop)
    ybar: float = 0.0
    band: float = 0.02
    figures: dict = field(default_factory=dict)
    backend: str = "c"
    values: dict = field(default_factory=dict)  # the parameter values the run used

    @property
    def ok(self) -> bool:
        return bool(self.trajectory.ok)

    @property
    def t(self) -> np.ndarray:
        return self.trajectory.t

    def __getitem__(self, name: str) -> np.ndarray:
        """The samples of a state, output or input, by name."""
        return self.trajectory.at(name)

    def columns(self) -> list[tuple[str, np.ndarray]]:
        """(name, samples): t, the states, the controller states xk1..., the inputs and
        the outputs, in the order of ``setpoint simulate --csv``."""
        tr = self.trajectory
        return ([("t", tr.t)] + list(tr.states.items())
                + [(f"xk{i + 1}", v) for i, v in enumerate(tr.controller_states)]
                + list(tr.inputs.items()) + list(tr.outputs.items()))

    def to_numpy(self) -> tuple[list[str], np.ndarray]:
        """The column names and a (samples × columns) array of ``columns()``."""
        cols = self.columns()
        return [n for n, _ in cols], np.column_stack([v for _, v in cols])

    def to_pandas(self):
        """A DataFrame of ``columns()`` indexed by t (needs pandas)."""
        pd = _pandas()
        names, data = self.to_numpy()
        return pd.DataFrame(data[:, 1:], columns=names[1:],
                            index=pd.Index(data[:, 0], name="t"))

    def to_json(self) -> dict:
        """The ``setpoint.simulation/1`` document of ``setpoint simulate --json``."""
        from .jsonout import simulation_document
        return simulation_document(self)

    def raise_if_failed(self) -> "Simulation":
        self.trajectory.raise_if_failed()
        return self


@dataclass(frozen=True, repr=False)
class Sweep(Presentable):
    """A parametric study or a Monte Carlo: one run per parameter set.

    ``runs`` are the sets (``setpoint.sim.study.Run``), ``trajectories`` their
    samples, ``summaries`` the entries of the sweep document's "runs" list (step
    figures and ``meets`` in closed loop, the final and the largest absolute states)."""

    model: Any
    mode: str                                   # one-at-a-time, grid or monte-carlo
    closed_loop: bool
    runs: tuple
    trajectories: tuple
    summaries: tuple
    document: dict                              # the setpoint.sweep/1 document
    reference: float | None = None
    output: str | None = None
    ybar: float = 0.0
    band: float = 0.02
    vary: dict = field(default_factory=dict)
    perturb: dict = field(default_factory=dict)
    values: tuple = ()                          # each run's parameter values (figures)

    @property
    def t(self) -> np.ndarray:
        return next((tr.t for tr in self.trajectories if tr.ok), np.empty(0))

    @property
    def ok(self) -> np.ndarray:
        return np.array([bool(tr.ok) for tr in self.trajectories])

    def array(self, name: str) -> np.ndarray:
        """The samples of a state, output or input: (runs × len(t)), NaN past a failed
        run's end (the mask ``ok`` says which runs are whole)."""
        t = self.t
        out = np.full((len(self.trajectories), len(t)), np.nan)
        for i, tr in enumerate(self.trajectories):
            v = tr.at(name)
            out[i, :len(v)] = v
        return out

    def table(self) -> tuple[list[str], np.ndarray]:
        """Column names and a (runs × columns) float array: the varied values, then
        the step figures (closed loop), NaN where undefined."""
        names = sorted({k for r in self.runs for k in r.parameters})
        figs = [k for k in ("settling_time", "overshoot", "undershoot", "steady_state_error",
                            "rise_time", "final_value")
                if any(k in s for s in self.summaries)]
        cols = names + figs + (["meets"] if self.closed_loop else []) + ["ok"]
        rows = []
        for r, s in zip(self.runs, self.summaries):
            row = [r.parameters.get(n, np.nan) for n in names]
            row += [np.nan if s.get(k) is None else float(s[k]) for k in figs]
            row += [float(bool(s.get("meets")))] if self.closed_loop else []
            rows.append(row + [float(bool(s["ok"]))])
        return cols, np.array(rows, float).reshape(len(rows), len(cols))

    def to_pandas(self):
        """One row per run: its label, the varied values and the figures (needs pandas)."""
        pd = _pandas()
        cols, data = self.table()
        df = pd.DataFrame(data, columns=cols, index=pd.Index([r.label for r in self.runs],
                                                             name="run"))
        for k in ("ok", "meets"):
            if k in df:
                df[k] = df[k].astype(bool)
        return df

    def to_json(self) -> dict:
        """The ``setpoint.sweep/1`` document of ``setpoint sweep --json``."""
        return self.document


@dataclass(frozen=True)
class PhasePlane:
    """One plane (two states) or phase space (three) of a portrait."""

    axes: tuple[str, ...]
    title: str
    field: Callable | None                      # the sliced vector field (2D only)
    equilibria: tuple                           # points of the plane, one array each
    isolated: bool


@dataclass(frozen=True, repr=False)
class PhasePortrait(Presentable):
    """Trajectories from several initial states, drawn on the model's planes."""

    model: Any
    planes: tuple[PhasePlane, ...]
    runs: tuple                                 # Trajectory per initial state
    starts: tuple                               # the initial states, by name
    labels: tuple
    inputs: str                                 # the inputs, as the titles say them
    t_final: float

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.runs)

    def figures(self) -> list:
        """One matplotlib figure per plane (the caller closes them)."""
        from .plots.phase import portrait_2d, portrait_3d
        good = [(r, lab) for r, lab in zip(self.runs, self.labels) if len(r.t) > 1]
        runs, labels = [g[0] for g in good], [g[1] for g in good]
        out = []
        for pl in self.planes:
            eq = [np.asarray(e) for e in pl.equilibria]
            if len(pl.axes) == 2:
                fig, _ = portrait_2d(self.model, pl.axes, runs, labels, pl.field, eq,
                                     not pl.isolated, title=pl.title)
            else:
                fig, _ = portrait_3d(self.model, pl.axes, runs, labels, eq, not pl.isolated,
                                     title=pl.title)
            out.append(fig)
        return out

    def to_json(self, files: list[str] | None = None) -> dict:
        """The ``setpoint.phase/1`` document of ``setpoint phase --json`` (``files``:
        where each plane's figure was written)."""
        from .jsonout import phase_document
        return phase_document(self, files)
