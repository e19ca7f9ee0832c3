"""Shared figure plumbing: the backend, axis labels with units, saving."""

from __future__ import annotations

import io
from pathlib import Path

from .. import expr as ex
from .._files import write_atomic
from ..render.quote import PLOT_TEXT


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.rcParams.update({"figure.dpi": 100, "axes.grid": True, "grid.alpha": 0.3,
                         "font.size": 9, "legend.fontsize": 8, "svg.fonttype": "none",
                         **PLOT_TEXT})
    return plt


def unit_of(model, name: str) -> str:
    """Unit of a state, input or output; a derivative gets the base unit per time unit."""
    u = model.unit(name)
    if u:
        return u
    base, order = ex.split_derivative(name)
    bu = model.unit(base)
    if order and bu:
        tu = model.time_unit or "s"
        return f"{bu}/{tu}" if order == 1 else f"{bu}/{tu}^{order}"
    return ""


def label(model, name: str) -> str:
    u = unit_of(model, name)
    return f"{name} [{u}]" if u else name


def time_label(model) -> str:
    return f"t [{model.time_unit}]" if model.time_unit else "t"


def save(fig, path: str | Path, *, force: bool = False) -> Path:
    p = Path(path)
    fmt = "png" if p.suffix.lower() == ".png" else "pdf" if p.suffix.lower() == ".pdf" else "svg"
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, bbox_inches="tight", dpi=150 if fmt == "png" else None)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return write_atomic(p, buf.getvalue(), force=force)


def numbered(path: str | Path, suffix: str) -> Path:
    """out.svg + "theta" → out-theta.svg (names made file-safe)."""
    p = Path(path)
    safe = "".join(c if c.isalnum() or c in "-_" else ("d" if c == "'" else "_") for c in suffix)
    return p.with_name(f"{p.stem}-{safe}{p.suffix or '.svg'}")
