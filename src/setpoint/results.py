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
    """A parametric study or a Monte Carlo: one run per parameter set, held as
    ``setpoint sweep`` streams it, in a few numbers a run whatever their number.

    ``runs`` are the sets (``setpoint.sim.study.Run``; a Monte Carlo's drawn on
    demand), ``columns`` what each finished run reports (``setpoint.sim.study.Columns``:
    parameters, ok, failure, step figures and ``meets`` closed loop, the final and the
    largest absolute states), ``summaries`` the same as the entries of the sweep document's "runs" list.
    ``trajectories`` are the runs a figure draws: every run of a study of up to 300,
    else 300 spread evenly over it and the failing runs up to 100 (``drawn``: their
    index and Run), over ``bands`` (envelope and percentiles of every ok run)."""

    model: Any
    mode: str                                   # one-at-a-time, grid or monte-carlo
    closed_loop: bool
    runs: Any                                   # a Sequence of Run
    columns: Any                                # setpoint.sim.study.Columns
    drawn: tuple                                # (index, Run) of each trajectory
    trajectories: tuple
    head: dict                                  # the sweep document's keys before "runs"
    tail: dict                                  # and after (counts, times, backend)
    t: np.ndarray
    reference: float | None = None
    output: str | None = None
    ybar: float = 0.0
    band: float = 0.02
    vary: dict = field(default_factory=dict)
    perturb: dict = field(default_factory=dict)
    values: tuple = ()                          # each drawn run's parameter values (figures)
    bands: Any = None                           # setpoint.sim.bands.BandSummary, or None

    @property
    def summaries(self) -> tuple[dict, ...]:
        return tuple(self.columns.docs())

    @property
    def document(self) -> dict:
        return self.to_json()

    @property
    def ok(self) -> np.ndarray:
        """Whether each finished run succeeded (every run, not only the drawn)."""
        return np.asarray(self.columns.ok, bool)

    def array(self, name: str) -> np.ndarray:
        """The samples of a state, output or input of the drawn runs: (drawn × len(t)),
        NaN past a failed run's end (``drawn`` says which runs the rows are)."""
        out = np.full((len(self.trajectories), len(self.t)), np.nan)
        for i, tr in enumerate(self.trajectories):
            v = tr.at(name)
            out[i, :len(v)] = v
        return out

    def table(self) -> tuple[list[str], np.ndarray]:
        """Column names and a (finished runs × columns) float array: the varied
        values, then the step figures (closed loop), NaN where undefined."""
        c = self.columns
        order = sorted(range(len(c.names)), key=lambda j: c.names[j])
        figs = [k for k in ("settling_time", "overshoot", "undershoot", "steady_state_error",
                            "rise_time", "final_value")] if self.closed_loop and c.ok.any() else []
        parts = [c.values[:, order].reshape(len(c), len(order))]
        parts += [np.where(c.ok, c.figures[k], np.nan)[:, None] for k in figs]
        if self.closed_loop:
            parts.append((c.ok & c.meets).astype(float)[:, None])
        parts.append(np.asarray(c.ok, float)[:, None])
        cols = [c.names[j] for j in order] + figs + (["meets"] if self.closed_loop else [])
        return cols + ["ok"], np.hstack(parts)

    def labels(self) -> list[str]:
        """The label of each finished run (the rows of ``table``)."""
        wanted = set(self.columns.index.tolist()) if len(self.columns) < len(self.runs) else None
        return [r.label for i, r in enumerate(self.runs) if wanted is None or i in wanted]

    def to_pandas(self):
        """One row per run: its label, the varied values and the figures (needs pandas)."""
        pd = _pandas()
        cols, data = self.table()
        df = pd.DataFrame(data, columns=cols, index=pd.Index(self.labels(), name="run"))
        for k in ("ok", "meets"):
            if k in df:
                df[k] = df[k].astype(bool)
        return df

    def to_json(self) -> dict:
        """The ``setpoint.sweep/1`` document of ``setpoint sweep --json`` (built when
        asked: its "runs" list is a dictionary a run)."""
        return {**self.head, "runs": list(self.columns.docs()), **self.tail}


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
