"""Parametric studies and Monte Carlo: which runs to make, and what each run reports.

A study runs in chunks (``run_chunk``): the integrator fills one chunk's
trajectories, the chunk keeps of them only what the sweep reports per run (a
``ChunkResult``: parameters, ok, failure, step figures, final and max |x|),
the few trajectories a figure draws (``Keep``) and the values its bands are
made of, and the arrays go.  So a study's memory is one chunk's per thread,
whatever the number of runs.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .. import ranges
from ..errors import ModelError
from ..response import meets_batch, step_figures_batch
from .trajectory import Trajectory, from_raw


@dataclass(frozen=True)
class Run:
    parameters: dict[str, float]    # what differs from the nominal run
    group: str                      # the varied name (one-at-a-time), "grid" or "sample"
    label: str


def _check_values(vary: dict[str, list[float]]) -> None:
    for name, values in vary.items():
        if not len(values):
            raise ModelError(f"no values to vary {name} over", symbol=name,
                             hint=f"give at least one value, e.g. {name}=[1, 2]")
        for v in values:
            ranges.VALUE.check(v, what=f"a value of {name}")


def one_at_a_time(vary: dict[str, list[float]]) -> list[Run]:
    _check_values(vary)
    ranges.check_run_count(sum(len(v) for v in vary.values()))
    return [Run({name: float(v)}, name, f"{name} = {v:g}")
            for name, values in vary.items() for v in values]


def grid(vary: dict[str, list[float]]) -> list[Run]:
    _check_values(vary)
    ranges.check_run_count(math.prod(len(v) for v in vary.values()))
    names = list(vary)
    runs = []
    for combo in itertools.product(*(vary[n] for n in names)):
        d = {n: float(v) for n, v in zip(names, combo)}
        runs.append(Run(d, "grid", ", ".join(f"{n} = {v:g}" for n, v in d.items())))
    return runs


class MonteCarlo(Sequence):
    """The samples of a Monte Carlo, drawn block by block as they are run (10⁶ Run
    objects would take half a gigabyte).  Each named value times (1 + δ): δ uniform
    in [−f, f], or normal with σ = f.  The draws are those of one call for every
    sample (NumPy's generators fill an array in order), so a run's values do not
    depend on how the study is cut."""

    BLOCK = 4096

    def __init__(self, nominal: dict[str, float], perturb: dict[str, float], samples: int,
                 seed: int, distribution: str = "uniform"):
        ranges.SAMPLES.check(samples)
        ranges.SEED.check(seed)
        for name, fraction in perturb.items():
            ranges.FRACTION.check(fraction, what=f"the perturbation of {name}")
        if distribution not in ("uniform", "normal"):
            raise ModelError(f"unknown distribution {distribution!r}", hint="uniform or normal")
        self.names = list(perturb)
        self.nominal = {n: float(nominal[n]) for n in self.names}
        self.scale = np.array([perturb[n] for n in self.names], float)
        self.samples, self.seed, self.distribution = int(samples), seed, distribution

    def __len__(self) -> int:
        return self.samples

    def __getitem__(self, i):
        if isinstance(i, slice):
            return list(itertools.islice(iter(self), *i.indices(self.samples)))
        if not -self.samples <= i < self.samples:
            raise IndexError(i)
        return next(itertools.islice(iter(self), i % self.samples, None))

    def __iter__(self) -> Iterator[Run]:
        rng = np.random.default_rng(self.seed)
        k = len(self.names)
        for start in range(0, self.samples, self.BLOCK):
            n = min(self.BLOCK, self.samples - start)
            raw = (rng.uniform(-1.0, 1.0, (n, k)) if self.distribution == "uniform"
                   else rng.standard_normal((n, k)))
            delta = raw * self.scale
            for i in range(n):
                d = {nm: self.nominal[nm] * (1.0 + float(delta[i, j]))
                     for j, nm in enumerate(self.names)}
                yield Run(d, "sample", f"sample {start + i + 1}")


def monte_carlo(nominal: dict[str, float], perturb: dict[str, float], samples: int, seed: int,
                distribution: str = "uniform") -> MonteCarlo:
    """Each named value times (1 + δ): δ uniform in [−f, f], or normal with σ = f."""
    return MonteCarlo(nominal, perturb, samples, seed, distribution)


def chunks(runs, size: int, *, workers: int = 0, smallest: int = 16
           ) -> Iterator[tuple[int, list[Run]]]:
    """(index of the first run, the runs) in blocks of ``size``; with ``workers``,
    blocks that shrink as the study nears its end (guided self-scheduling): each the
    runs left over twice the workers, between ``smallest`` and ``size``.  A worker
    slowed down by another process on its core then holds at most a small last
    block while the others finish, where equal blocks leave the others waiting for
    its whole one."""
    it = iter(runs)
    start, left = 0, len(runs) if workers else 0
    while True:
        n = max(smallest, min(size, -(-left // (2 * workers)))) if workers else size
        block = list(itertools.islice(it, n))
        if not block:
            return
        yield start, block
        start += len(block)
        left -= len(block)


@dataclass(frozen=True)
class Report:
    """What each run of a study reports besides ok: closed loop the step figures
    of ``output`` around ``ybar`` for a step of ``reference`` (docs/reference/json-output.md),
    with the plant input ``input`` around ``ubar`` (a run has settled when that input
    has stopped moving too, as setpoint.response.step_figures judges one run)."""
    closed_loop: bool
    output: str | None = None
    ybar: float = 0.0
    reference: float | None = None
    requirements: object = None             # a specs.Requirements, or None
    input: str | None = None                # the controller's output (the plant input)
    ubar: float = 0.0


@dataclass(frozen=True)
class Keep:
    """Which trajectories a chunk keeps for a figure: ``overlay`` runs spread evenly
    over the ``total`` (all of them if there are no more), and every failing run up
    to ``failures`` per chunk (the sweep caps the total); ``bands``: the channels
    whose envelope and percentiles the figure draws (values of every ok run)."""
    total: int = 0
    overlay: int = 0
    failures: int = 0
    bands: tuple[str, ...] = ()

    def overlaid(self, i: int) -> bool:
        if self.overlay <= 0:
            return False
        if self.total <= self.overlay:
            return True
        # the first run of each of ``overlay`` equal strides
        return i == 0 or (i * self.overlay) // self.total != ((i - 1) * self.overlay) // self.total


FIGURES = ("settling_time", "overshoot", "undershoot", "steady_state_error", "rise_time",
           "peak_time", "final_value", "settled")


@dataclass
class ChunkResult:
    """What a chunk of runs reports, column by column (rows: the chunk's runs)."""
    start: int
    runs: list[Run]
    states: tuple[str, ...]                 # the plant's, the columns of final and max_abs
    finished: np.ndarray                    # bool: neither interrupted nor left unrun
    ok: np.ndarray                          # bool
    message: list[str]
    failed_at: np.ndarray                   # NaN where none
    samples: np.ndarray                     # int: grid points reached
    t_end: np.ndarray
    final: np.ndarray                       # runs × plant states
    max_abs: np.ndarray
    figures: dict[str, np.ndarray] = field(default_factory=dict)   # closed loop
    meets: np.ndarray | None = None
    kept: list[tuple[int, Run, Trajectory]] = field(default_factory=list)
    band_values: np.ndarray | None = None   # ok runs × points × Keep.bands
    retried: int = 0                        # times a cluster resubmitted this chunk

    def docs(self) -> Iterator[dict]:
        """One entry of the sweep's "runs" list per finished run, in run order."""
        for i, run in enumerate(self.runs):
            if self.finished[i]:
                yield self.doc(i)

    def doc(self, i: int) -> dict:
        return _entry(self, i, self.runs[i].parameters, self.message[i])


def _entry(c, i: int, parameters: dict, message: str) -> dict:
    """Run i's entry of the sweep's "runs" list from the columns of ``c`` (a
    ChunkResult or the Columns of a whole study: the same keys, docs/reference/json-output.md)."""
    d = {"parameters": parameters, "ok": bool(c.ok[i])}
    if not c.ok[i]:
        d["message"] = message
        d["failed_at"] = _number(c.failed_at[i])
    if c.meets is not None and c.ok[i]:
        for k in FIGURES:
            v = c.figures[k][i]
            d[k] = bool(v) if k == "settled" else _number(v)
        d["meets"] = bool(c.meets[i])
    if c.samples[i]:
        d["t_end"] = float(c.t_end[i])
        d["final"] = dict(zip(c.states, c.final[i].tolist()))
        d["max_abs"] = dict(zip(c.states, c.max_abs[i].tolist()))
    return d


class Columns:
    """Every finished run's report, column by column, added chunk by chunk in run
    order: a few numbers a run (about 200 bytes for the ROV, where its trajectory
    takes 80 kB), so a study's results fit in memory where its trajectories would
    not.  The parameters a run sets are a column per name, NaN where the run leaves
    the name nominal (one at a time); messages are kept for the failed runs only."""

    _ARRAYS = ("index", "ok", "failed_at", "samples", "t_end", "final", "max_abs",
               "values")

    def __init__(self, names: Sequence[str], states: tuple[str, ...], closed_loop: bool):
        self.names, self.states, self.closed_loop = list(names), tuple(states), closed_loop
        self._parts: dict[str, list[np.ndarray]] = {k: [] for k in self._ARRAYS + FIGURES
                                                     + ("meets",)}
        self._messages: dict[int, str] = {}
        self._whole: dict[str, np.ndarray] | None = None

    def add(self, res: ChunkResult) -> None:
        rows = np.flatnonzero(res.finished)
        base = sum(len(p) for p in self._parts["index"])
        values = np.array([[r.parameters.get(n, np.nan) for n in self.names]
                           for r in (res.runs[i] for i in rows)], float).reshape(
                               len(rows), len(self.names))
        for k, v in (("index", res.start + rows), ("ok", res.ok[rows]),
                     ("failed_at", res.failed_at[rows]), ("samples", res.samples[rows]),
                     ("t_end", res.t_end[rows]), ("final", res.final[rows]),
                     ("max_abs", res.max_abs[rows]), ("values", values)):
            self._parts[k].append(v)
        if res.meets is not None:
            self._parts["meets"].append(res.meets[rows])
            for k in FIGURES:
                self._parts[k].append(res.figures[k][rows])
        for j, i in enumerate(rows):
            if not res.ok[i]:
                self._messages[base + j] = res.message[i]
        self._whole = None

    def _column(self, key: str) -> np.ndarray:
        if self._whole is None:
            self._whole = {k: np.concatenate(v) for k, v in self._parts.items() if v}
        return self._whole[key]

    def __getattr__(self, key: str):
        # the ChunkResult names _entry reads: ok, failed_at, samples, ... as arrays
        if key.startswith("_"):
            raise AttributeError(key)
        if key in self._ARRAYS or key in FIGURES or key == "meets":
            if key == "meets" and not self.closed_loop:
                return None
            return self._column(key) if self._parts[key] else np.empty(0)
        raise AttributeError(key)

    @property
    def figures(self) -> dict[str, np.ndarray]:
        return {k: self._column(k) for k in FIGURES}

    def __len__(self) -> int:
        return sum(len(p) for p in self._parts["index"])

    def parameters(self, i: int) -> dict[str, float]:
        row = self.values[i]
        return {n: float(v) for n, v in zip(self.names, row) if not math.isnan(v)}

    def docs(self) -> Iterator[dict]:
        """The "runs" entries, one at a time (as ChunkResult.docs gave them)."""
        for i in range(len(self)):
            yield _entry(self, i, self.parameters(i), self._messages.get(i, ""))


def _number(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def run_chunk(plan, start: int, runs: list[Run], base: dict, t: np.ndarray, options,
              report: Report, keep: Keep = Keep(), *, stop=None, done=None,
              threads: int = 1) -> ChunkResult:
    """Run ``runs`` (the study's runs from index ``start``) on ``plan`` with the
    overrides ``base`` under each run's parameters, and keep what they report."""
    sets = [{**base, **r.parameters} for r in runs]
    refs = [report.reference] * len(sets) if report.closed_loop else None
    failed: dict[int, str] = {}
    raw = plan.run_raw(sets, t, options, references=refs, threads=threads, failed=failed,
                       stop=stop, done=done)
    return summarize(plan.layout, t, raw, start, runs, sets, failed, options, report, keep)


def summarize(layout, t, raw, start: int, runs: list[Run], sets: list[dict],
              failed: dict[int, str], options, report: Report, keep: Keep) -> ChunkResult:
    """A chunk's ChunkResult from the integrator's arrays: the runs that ended
    cleanly (the whole grid, finite) column by column, the others one by one as a
    Trajectory reports them; the figures exactly those of setpoint.response.step_figures."""
    n, npl, npts = len(runs), layout.n_plant, len(t)
    X, Y, status = raw.X, raw.Y, raw.status
    res = ChunkResult(start, runs, tuple(layout.state_names[:npl]),
                      finished=(status != 5) & (status != -1), ok=np.zeros(n, bool),
                      message=["ok"] * n, failed_at=np.full(n, np.nan),
                      samples=raw.nout.astype(int), t_end=np.full(n, np.nan),
                      final=np.full((n, npl), np.nan), max_abs=np.full((n, npl), np.nan))
    clean = (status == 0) & (raw.nout == npts)
    with np.errstate(all="ignore"):   # rows past a failed run's end hold no samples
        # a finite sum proves every sample finite (trajectory._all_finite); whole
        # rows at once: one reduction per chunk, not two per run
        total = np.add.reduce(X.reshape(n, -1), axis=1)
        total += np.add.reduce(Y.reshape(n, -1), axis=1)
        clean &= np.isfinite(total)
        # max |x| over time: a reduction along the middle axis of (runs, points,
        # states) runs at a tenth of the speed of one along a row (25 ms against
        # 4 ms for 200 ROV runs), so one plant state at a time: |x_k| of a (runs,
        # points) view, reduced along its rows (1.1 ms for 200 ROV runs, where
        # transposing all of them into a copy first took 1.6).  np.abs makes the
        # copy: X itself is never written (an in-place abs once made every final
        # value positive: x0 = -1 of x' = x² ended at +0.25)
        peak = np.empty((n, npl))
        for k in range(npl):
            peak[:, k] = np.abs(X[:, :, k]).max(axis=1)
    rows = np.flatnonzero(clean)
    res.ok[rows] = True
    res.t_end[rows] = t[-1]
    res.final[rows] = X[rows, -1, :npl]
    res.max_abs[rows] = peak[rows]
    for r in np.flatnonzero(res.finished & ~clean):
        tr = _trajectory(layout, t, raw, r, sets, failed, options, report)
        res.ok[r], res.message[r], res.samples[r] = tr.ok, tr.message, len(tr.t)
        res.failed_at[r] = np.nan if tr.failed_at is None else tr.failed_at
        if len(tr.t):
            S = np.array([tr.states[k] for k in res.states]).reshape(npl, len(tr.t))
            res.t_end[r], res.final[r] = tr.t[-1], S[:, -1]
            res.max_abs[r] = np.abs(S).max(axis=1)
    ok_rows = np.flatnonzero(res.ok)
    if report.closed_loop:
        _figures(res, layout, t, Y, ok_rows, report)
    _keep(res, layout, t, raw, sets, failed, options, report, keep, ok_rows)
    return res


def _figures(res: ChunkResult, layout, t, Y, ok_rows, report: Report) -> None:
    n = len(res.runs)
    res.figures = {k: np.full(n, np.nan) for k in FIGURES}
    res.figures["settled"] = np.zeros(n, bool)
    res.meets = np.zeros(n, bool)
    if not ok_rows.size:
        return
    req = report.requirements
    band = req.settling_band if req else 0.02
    DY = Y[ok_rows, :, _record(layout, report.output)] - report.ybar
    DU = (Y[ok_rows, :, _record(layout, report.input)] - report.ubar
          if report.input is not None else None)
    f = step_figures_batch(t, DY, DU, amplitude=report.reference, band=band)
    for k in FIGURES:
        res.figures[k][ok_rows] = f[k]
    res.meets[ok_rows] = meets_batch(f, req)


def _record(layout, name: str) -> int:
    """The column of an output or input among the integrator's recorded values (Y)."""
    return (list(layout.outputs) + list(layout.input_names)).index(name)


def _trajectory(layout, t, raw, r, sets, failed, options, report) -> Trajectory:
    """Run r as a Trajectory of its own (copies: the chunk's arrays go)."""
    tr = from_raw(layout, t, raw.X[r].copy(), raw.Y[r].copy(), raw.status[r], raw.tfail[r],
                  raw.nout[r], options, parameters=sets[r],
                  reference=report.reference if report.closed_loop else None)
    if r in failed:
        tr = replace(tr, message=failed[r])
    return tr


def _keep(res, layout, t, raw, sets, failed, options, report, keep: Keep, ok_rows) -> None:
    failures = 0
    for r in range(len(res.runs)):
        if not res.finished[r]:
            continue
        wanted = keep.overlaid(res.start + r)
        if not wanted and not res.ok[r] and failures < keep.failures:
            wanted, failures = True, failures + 1
        if wanted:
            res.kept.append((res.start + r, res.runs[r],
                             _trajectory(layout, t, raw, r, sets, failed, options, report)))
    if keep.bands and ok_rows.size:
        names = list(layout.state_names[:layout.n_plant])
        cols = [raw.X[ok_rows, :, names.index(c)] if c in names
                else raw.Y[ok_rows, :, _record(layout, c)] for c in keep.bands]
        res.band_values = np.stack(cols, axis=-1)


class Collector:
    """What a sweep keeps of its chunks, taken in run order: the counts, the first
    ``listed`` entries (the terminal's list), the kept trajectories (failing runs up
    to ``keep.failures`` in all) and the bands over every ok run."""

    def __init__(self, keep: Keep, t: np.ndarray, listed: int = 40):
        from .bands import Bands
        self.keep, self.listed = keep, listed
        self.finished = self.failed = self.meets = self.retried = 0
        self.first: list[dict] = []
        self.kept: list[tuple[Run, Trajectory]] = []
        self.drawn: list[tuple[int, Run]] = []      # the index and run of each kept
        self._failures_kept = 0
        self.bands = Bands(t, keep.bands) if keep.bands else None

    def add(self, res: ChunkResult) -> None:
        fin = res.finished
        self.finished += int(fin.sum())
        self.failed += int((fin & ~res.ok).sum())
        if res.meets is not None:
            self.meets += int((fin & res.meets).sum())
        self.retried += res.retried
        for i in np.flatnonzero(fin)[:max(0, self.listed - len(self.first))]:
            self.first.append(res.doc(int(i)))
        for index, run, tr in res.kept:
            if not tr.ok and not self.keep.overlaid(index):
                if self._failures_kept >= self.keep.failures:
                    continue
                self._failures_kept += 1
            self.kept.append((run, tr))
            self.drawn.append((index, run))
        if self.bands is not None and res.band_values is not None:
            self.bands.add(res.band_values)
