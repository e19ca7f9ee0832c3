"""Parametric studies and Monte Carlo: which runs to make, and what each run reports."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError
from .metrics import meets_batch, step_metrics_batch


@dataclass(frozen=True)
class Run:
    parameters: dict[str, float]    # what differs from the nominal run
    group: str                      # the varied name (one-at-a-time), "grid" or "sample"
    label: str


def one_at_a_time(vary: dict[str, list[float]]) -> list[Run]:
    return [Run({name: float(v)}, name, f"{name} = {v:g}")
            for name, values in vary.items() for v in values]


def grid(vary: dict[str, list[float]]) -> list[Run]:
    names = list(vary)
    runs = []
    for combo in itertools.product(*(vary[n] for n in names)):
        d = {n: float(v) for n, v in zip(names, combo)}
        runs.append(Run(d, "grid", ", ".join(f"{n} = {v:g}" for n, v in d.items())))
    return runs


def monte_carlo(nominal: dict[str, float], perturb: dict[str, float], samples: int, seed: int,
                distribution: str = "uniform") -> list[Run]:
    """Each named value times (1 + δ): δ uniform in [−f, f], or normal with σ = f."""
    if samples < 1:
        raise ModelError("--samples must be at least 1")
    rng = np.random.default_rng(seed)
    names = list(perturb)
    if distribution == "uniform":
        delta = rng.uniform(-1.0, 1.0, (samples, len(names))) * np.array([perturb[n] for n in names])
    elif distribution == "normal":
        delta = rng.standard_normal((samples, len(names))) * np.array([perturb[n] for n in names])
    else:
        raise ModelError(f"unknown distribution {distribution!r}", hint="uniform or normal")
    runs = []
    for i in range(samples):
        d = {n: nominal[n] * (1.0 + float(delta[i, j])) for j, n in enumerate(names)}
        runs.append(Run(d, "sample", f"sample {i + 1}"))
    return runs


def summaries(finished, *, closed_loop: bool, output: str | None = None, ybar: float = 0.0,
              reference: float | None = None, requirements=None) -> list[dict]:
    """One entry of the sweep's "runs" list per (Run, Trajectory) pair: parameters,
    ok (else message and failed_at), closed loop the step figures of json-output.md
    (computed for all successful runs at once) and meets, final and max |x|."""
    docs = [{"parameters": r.parameters, "ok": bool(tr.ok)} for r, tr in finished]
    for d, (_, tr) in zip(docs, finished):
        if not tr.ok:
            d["message"] = tr.message
            d["failed_at"] = tr.failed_at
    ok = [i for i, (_, tr) in enumerate(finished) if tr.ok]
    if closed_loop and ok:
        band = requirements.settling_band if requirements else 0.02
        t = finished[ok[0]][1].t
        DY = np.stack([finished[i][1].outputs[output] for i in ok]) - ybar
        f = step_metrics_batch(t, DY, reference, band)
        passed = meets_batch(f, requirements)
        for j, i in enumerate(ok):
            for k in _FIGURES:
                v = f[k][j]
                docs[i][k] = bool(v) if k == "settled" else (
                    None if not math.isfinite(v) else float(v))
            docs[i]["meets"] = bool(passed[j])
    # final and max |x|: one array of a run's states at a time (its samples lie
    # together in memory; one state across all runs would read every run's block once
    # per state: 1000 runs, 13 ms against 34 ms)
    for d, (_, tr) in zip(docs, finished):
        if len(tr.t):
            d["t_end"] = float(tr.t[-1])
            names = list(tr.states)
            S = np.array([tr.states[k] for k in names]).reshape(len(names), len(tr.t))
            d["final"] = dict(zip(names, S[:, -1].tolist()))
            d["max_abs"] = dict(zip(names, np.abs(S).max(axis=1).tolist()))
    return docs


_FIGURES = ("settling_time", "overshoot", "undershoot", "steady_state_error", "rise_time",
            "final_value", "settled")
