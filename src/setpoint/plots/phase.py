"""Phase portraits: 2D (trajectories, vector field, equilibria) and 3D (trajectories)."""

from __future__ import annotations

import numpy as np

from ..sim.phase import box as _box
from .style import label, pyplot


def portrait_2d(model, axes, runs, labels, F, eq, singular, *, title):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 5.5))
    (x0, x1), (y0, y1) = box = _box(runs, axes)
    gx, gy = np.meshgrid(np.linspace(x0, x1, 25), np.linspace(y0, y1, 25))
    names = model.state_names
    with np.errstate(all="ignore"):
        f = F(gx, gy)
    u, v = f[names.index(axes[0])], f[names.index(axes[1])]
    speed = np.hypot(u / (x1 - x0), v / (y1 - y0))
    if np.all(np.isfinite(speed)) and np.any(speed > 0):
        ax.streamplot(gx, gy, u, v, color=speed, cmap="Greys", density=1.1, linewidth=0.6,
                      arrowsize=0.8, zorder=1)
    for i, (r, lab) in enumerate(zip(runs, labels)):
        ax.plot(r.states[axes[0]], r.states[axes[1]], lw=1.4, color=f"C{i}", label=lab, zorder=3)
        ax.plot(r.states[axes[0]][0], r.states[axes[1]][0], "o", color=f"C{i}", ms=5, zorder=4)
    if eq:
        e = np.array(eq)
        ax.plot(e[:, 0], e[:, 1], "X" if not singular else ".", color="crimson", ms=9,
                zorder=5, label="equilibria" + (" (not isolated)" if singular else ""))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel(label(model, axes[0]))
    ax.set_ylabel(label(model, axes[1]))
    ax.set_title(title)
    ax.legend(loc="upper right", framealpha=0.9)
    fig.tight_layout()
    return fig, box


def portrait_3d(model, axes, runs, labels, eq, singular=False, *, title):
    plt = pyplot()
    fig = plt.figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    for i, (r, lab) in enumerate(zip(runs, labels)):
        ax.plot(r.states[axes[0]], r.states[axes[1]], r.states[axes[2]], lw=1.1, color=f"C{i}",
                label=lab)
        ax.scatter([r.states[a][0] for a in axes[:1]], [r.states[axes[1]][0]],
                   [r.states[axes[2]][0]], color=f"C{i}", s=18)
    if eq:
        e = np.array(eq)
        ax.scatter(e[:, 0], e[:, 1], e[:, 2], marker="." if singular else "X",
                   color="crimson", s=30 if singular else 60,
                   label="equilibria" + (" (not isolated: samples of lines)" if singular else ""))
    for setter, a in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), axes):
        setter(label(model, a))
    ax.set_title(title)
    ax.legend(loc="upper left")
    fig.tight_layout()
    return fig, _box(runs, axes)
