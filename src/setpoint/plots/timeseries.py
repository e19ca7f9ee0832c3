"""Trajectories against time: one run, or a study overlaid (one colour per value)."""

from __future__ import annotations

import math

import numpy as np

from .style import label, pyplot, time_label


def _grid(n: int) -> tuple[int, int]:
    cols = 2 if n <= 4 else 3
    return math.ceil(n / cols), cols


def path_points(model, run, values: dict[str, float]):
    """The model's [plot] paths (e.g. the pendulum tip) along one run."""
    import sympy as sp
    from ..expr import as_sympy
    from ..model import sym
    out = []
    for name, (hx, hy) in model.sections.plot.paths:
        subs = {sym(k): v for k, v in values.items()}
        args = [sym(s) for s in run.states]
        fx = sp.lambdify(args, as_sympy(hx).subs(subs), modules="numpy")
        fy = sp.lambdify(args, as_sympy(hy).subs(subs), modules="numpy")
        cols = [run.states[s] for s in run.states]
        px = np.broadcast_to(fx(*cols), run.t.shape)
        py = np.broadcast_to(fy(*cols), run.t.shape)
        out.append((name, px, py))
    return out


def plot_run(model, run, *, title: str, values: dict[str, float] | None = None,
             target: tuple[str, float, float, float] | None = None):
    """Every state, then outputs and inputs, against time.  ``target`` = (output, ȳ, r,
    band) draws the reference and the settling band on the output the loop controls."""
    plt = pyplot()
    names = [("state", s) for s in run.states] + [("output", y) for y in run.outputs] + \
        [("input", u) for u in run.inputs]
    paths = path_points(model, run, values or {}) if values is not None else []
    rows, cols = _grid(len(names) + len(paths))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.6 * rows), squeeze=False)
    axes = axes.ravel()
    for ax, (kind, name) in zip(axes, names):
        data = run.states.get(name) if kind == "state" else \
            run.outputs.get(name) if kind == "output" else run.inputs.get(name)
        ax.plot(run.t, data, lw=1.2, color={"state": "C0", "output": "C2", "input": "C3"}[kind])
        ax.set_xlabel(time_label(model))
        ax.set_ylabel(label(model, name))
        ax.set_title(f"{kind} {name}")
        if kind == "output" and target is not None and name == target[0]:
            _, ybar, r, band = target
            ax.axhline(ybar + r, color="k", lw=0.8, ls="--", label="reference ȳ + r")
            ax.axhspan(ybar + r - band * abs(r), ybar + r + band * abs(r), color="k",
                       alpha=0.08, label=f"±{band:.0%} band")
            ax.legend(loc="best")
    k = len(names)
    for name, px, py in paths:
        ax = axes[k]
        ax.plot(px, py, lw=1.0, color="C4")
        ax.set_title(f"path of {name}")
        ax.set_xlabel("horizontal")
        ax.set_ylabel("vertical")
        ax.set_aspect("equal", adjustable="datalim")
        k += 1
    for ax in axes[k:]:
        ax.set_visible(False)
    if not run.ok:
        for ax in axes[:k]:
            ax.axvline(run.failed_at, color="r", lw=0.8, ls=":")
        title += f"\nFAILED at t = {run.failed_at:.4g}: {run.message}"
    fig.suptitle(title)
    fig.tight_layout()
    return fig


FAILED_COLOUR = "tab:red"     # a failing run in every overlay (Monte Carlo, sweep)


def plot_overlay(model, runs, labels, *, title: str, values: list[dict[str, float]] | None,
                 legend_title: str = "", show: tuple[str, ...] | None = None,
                 target: tuple[float, float, float] | None = None, max_legend: int = 12,
                 bands=None, runs_in_study: tuple[int, int] | None = None):
    """Runs overlaid on one panel per state (and output), one colour per run;
    the [plot] paths in their own panel.  Many runs (Monte Carlo) are thin grey lines,
    drawn over ``bands`` (a bands.BandSummary of the whole study: envelope, 5–95 %
    and median) when the runs drawn are a sample of it; ``runs_in_study``: its
    (finished, failed) counts for the title."""
    plt = pyplot()
    first = next((r for r in runs if len(r.t)), runs[0])
    names = list(show) if show else list(first.states) + list(first.outputs)
    has_paths = bool(model.sections.plot.paths) and values is not None
    rows, cols = _grid(len(names) + (len(model.sections.plot.paths) if has_paths else 0))
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 2.8 * rows), squeeze=False)
    axes = axes.ravel()
    many = len(runs) > max_legend
    cmap = plt.get_cmap("viridis" if many else "tab10")
    failed_drawn = sum(not r.ok for r in runs)
    first_ok = next((i for i, r in enumerate(runs) if r.ok), None)
    first_failed = next((i for i, r in enumerate(runs) if not r.ok), None)
    for i, run in enumerate(runs):
        color = cmap(i / max(len(runs) - 1, 1)) if many else cmap(i % 10)
        if not many:
            kw = dict(lw=1.3, color=color)
            lab = labels[i] + ("" if run.ok else " (failed)")
        elif run.ok:      # many: thin grey lines, one legend entry for all of them
            kw = dict(lw=0.5, alpha=0.35, color="0.35")
            lab = "runs" if i == first_ok else None
        else:             # a failing run stands out in red, over the others
            kw = dict(lw=0.9, alpha=0.85, color=FAILED_COLOUR, zorder=5)
            lab = f"failed ({failed_drawn})" if i == first_failed else None
        for ax, name in zip(axes, names):
            ax.plot(run.t, run.at(name), label=lab, **kw)
        if has_paths:
            for j, (pname, px, py) in enumerate(path_points(model, run, values[i])):
                axes[len(names) + j].plot(px, py, label=lab, **kw)
    if bands is not None:
        _draw_bands(axes, names, bands)
    for ax, name in zip(axes, names):
        ax.set_xlabel(time_label(model))
        ax.set_ylabel(label(model, name))
        ax.set_title(name)
        if target is not None and name in first.outputs:
            ybar, r, band = target
            ax.axhline(ybar + r, color="k", lw=0.8, ls="--")
            ax.axhspan(ybar + r - band * abs(r), ybar + r + band * abs(r), color="C1",
                       alpha=0.15, label=f"±{band:.0%} band")
    k = len(names)
    if has_paths:
        for pname, _ in model.sections.plot.paths:
            ax = axes[k]
            ax.set_title(f"path of {pname} in the plane")
            ax.set_xlabel("horizontal")
            ax.set_ylabel("vertical")
            k += 1
    for ax in axes[k:]:
        ax.set_visible(False)
    if not many:
        handles, labs = axes[0].get_legend_handles_labels()
        fig.suptitle(title)
        fig.tight_layout(rect=(0, 0, 0.9, 1))
        fig.legend(handles, labs, loc="center left", title=legend_title or None,
                   bbox_to_anchor=(0.9, 0.5), frameon=True)
    else:
        failed = sum(not r.ok for r in runs)
        count = f"{len(runs)} runs"
        if runs_in_study is not None and runs_in_study[0] > len(runs):
            count = f"{runs_in_study[0]} runs ({len(runs)} drawn)"
            failed = runs_in_study[1]
        fig.suptitle(f"{title}\n{count}, {failed} failed")
        axes[0].legend(loc="best", fontsize="small")
        fig.tight_layout()
    return fig


def _draw_bands(axes, names, bands) -> None:
    """The study's envelope, 5–95 % band and median under the runs drawn."""
    lo, hi = min(bands.percentiles), max(bands.percentiles)
    mid = sorted(bands.percentiles)[len(bands.percentiles) // 2]
    for ax, name in zip(axes, names):
        if name not in bands.lower:
            continue
        ax.fill_between(bands.t, bands.lower[name], bands.upper[name], color="C0", alpha=0.12,
                        lw=0, label=f"all {bands.count} runs: min–max")
        # over the runs drawn (thin grey lines, zorder 2): the band most runs are in
        ax.fill_between(bands.t, bands.percentiles[lo][name], bands.percentiles[hi][name],
                        color="C0", alpha=0.35, lw=0, label=f"{lo:g}–{hi:g} %", zorder=3)
        ax.plot(bands.t, bands.percentiles[mid][name], color="C0", lw=1.0, label="median",
                zorder=4)
    axes[0].legend(loc="best", fontsize="small")
