"""The report's frequency-domain figures, drawn with numpy and matplotlib (Agg).

Bode with the asymptotic diagrams of the Bode form, pole–zero map, root
locus and Nyquist.  Each figure is written twice: SVG (text as paths, so
the HTML needs no fonts) and PDF (for pdflatex).  matplotlib is imported
inside the functions: nothing that ``setpoint analyze`` imports pays for it.
"""

from __future__ import annotations

import io
import math

import numpy as np

from ..render.quote import PLOT_TEXT, file_stem
from .document import Figure

SIZE = (6.4, 3.9)       # inches; printed at ~0.9 of an A4 text width: 10 pt labels stay 9 pt


def _plt():
    import matplotlib
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    plt.rcParams.update({
        "font.size": 10, "axes.titlesize": 10.5, "axes.labelsize": 10, "legend.fontsize": 8.5,
        "xtick.labelsize": 9, "ytick.labelsize": 9, "axes.grid": True, "grid.alpha": 0.35,
        "grid.linewidth": 0.6, "lines.linewidth": 1.5, "figure.dpi": 100,
        "svg.fonttype": "path", "axes.axisbelow": True, **PLOT_TEXT,
        "axes.prop_cycle": matplotlib.cycler(color=[
            "#1f5fa8", "#d1495b", "#2e8b57", "#e08e0b", "#6a4c93", "#00798c", "#7a7a7a"]),
    })
    return plt


def tf_view(num, den):
    """The lti.TransferFunction of a loop or a controller (zeros, poles, Bode factors) in
    lowest terms, as the plant's are."""
    from ..lti import TransferFunction
    return TransferFunction(num, den).minreal()


def save(fig, name: str, caption: str, width: float = 0.9, own: bool = True) -> Figure:
    """SVG and PDF of a figure, reproducible (fixed ids, no dates).  ``own``: drawn
    here with fixed margins; otherwise a grid from setpoint.plots, resized so its
    9 pt text prints at about 8 pt on an A4 page, and laid out again."""
    import matplotlib.pyplot as plt
    name = file_stem(name, 120)     # figures/<name>.svg: built from model names
    plt.rcParams["svg.hashsalt"] = name
    plt.rcParams["svg.fonttype"] = "path"       # self-contained SVG: no fonts needed
    w, h = fig.get_size_inches()
    if own:
        _fixed_margins(fig)
    elif w > 7.6:
        k = 7.6 / w
        fig.set_size_inches(w * k, max(h * k, 2.2 * math.ceil(len(fig.axes) / 3)))
        fig.tight_layout(rect=(0, 0, 0.86, 1) if fig.legends else (0, 0, 1, 1))
    for ax in fig.axes:
        # Plain tick labels on log axes: matplotlib's mathtext for 10^k is slow.
        if ax.get_xscale() == "log":
            ax.xaxis.set_major_formatter(_log_formatter())
            ax.xaxis.set_minor_formatter(_null_formatter())
    # Figures from setpoint.plots put their legend beside the axes: keep it in the picture.
    extra = {} if own else {"bbox_inches": "tight", "pad_inches": 0.05}
    sbuf = io.StringIO()
    fig.savefig(sbuf, format="svg", metadata={"Date": None}, **extra)
    pbuf = io.BytesIO()
    fig.savefig(pbuf, format="pdf", metadata={"CreationDate": None, "ModDate": None}, **extra)
    plt.close(fig)
    svg = sbuf.getvalue()
    svg = svg[svg.index("<svg"):]          # drop the XML prolog and DOCTYPE for inlining
    return Figure(name, caption, svg, pbuf.getvalue(), width)


def _fixed_margins(fig) -> None:
    """The margins of the report's own figures (tight_layout draws the figure once more
    just to measure it)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=0.9 / w, right=1 - 0.15 / w, bottom=0.5 / h, top=1 - 0.15 / h,
                        hspace=0.12)


def _log_formatter():
    from matplotlib.ticker import FuncFormatter

    def fmt(v, _pos):
        if v <= 0:
            return ""
        k = math.log10(v)
        if abs(k - round(k)) > 1e-9:
            return ""
        return f"{v:g}" if -3 <= k <= 3 else f"1e{int(round(k))}"
    return FuncFormatter(fmt)


def _null_formatter():
    from matplotlib.ticker import NullFormatter
    return NullFormatter()


# ---------------------------------------------------------------- frequency response
def freqresp(num, den, w: np.ndarray) -> np.ndarray:
    s = 1j * w
    return np.polyval(num, s) / np.polyval(den, s)


def _breaks(factors) -> list[float]:
    out = []
    for f in factors:
        if f.kind == "real":
            out.append(1.0 / abs(f.tau))
        elif f.kind == "complex":
            out.append(f.wn)
    return out


def frequency_grid(*factor_sets, extra=()) -> np.ndarray:
    # A margin that does not exist (no crossover) comes as None or inf.
    br = [b for fs in factor_sets for b in _breaks(fs)] + [
        x for x in extra if x is not None and math.isfinite(x) and x > 0]
    if not br:
        br = [1.0]
    lo = math.floor(math.log10(min(br))) - 1
    hi = math.ceil(math.log10(max(br))) + 1
    return np.logspace(lo, hi, 1200)


def asymptotes(tf, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Asymptotic magnitude (dB) and phase (deg) of the Bode form
    K·∏(1 + τ's)·∏(1 + 2ζ's/ω'n + s²/ω'n²) / (s^h·∏(1 + τs)·∏(...))."""
    K = tf.bode_gain
    mag = 20 * np.log10(abs(K)) * np.ones_like(w) - 20 * tf.type * np.log10(w)
    phase = np.full_like(w, start_phase(tf))
    # A zero and a pole that nearly cancel (a controller zero on a plant pole)
    # break at one frequency, so their phase steps cancel instead of spiking.
    breaks = sorted((1.0 / abs(f.tau) if f.kind == "real" else f.wn) for f in tf.factors
                    if f.kind != "origin")
    snap = {}
    for b in breaks:
        base = next((v for v in snap.values() if abs(b - v) <= 0.05 * v), b)
        snap[b] = base
    for f in tf.factors:
        if f.kind == "origin":
            continue
        sign = 1 if f.role == "zero" else -1
        k = f.multiplicity
        wb = 1.0 / abs(f.tau) if f.kind == "real" else f.wn
        slope, turn = (20, 90.0) if f.kind == "real" else (40, 180.0)
        mag += sign * k * slope * np.log10(np.maximum(1.0, w / wb))
        lhp = f.root.real < 0
        phase += np.where(w >= snap[wb], sign * k * (turn if lhp else -turn), 0.0)
    return mag, phase


def start_phase(tf) -> float:
    """Low-frequency phase of K/s^h, in (−270°, 90°] (a negative gain reads +90° for h = 1)."""
    p = (-180.0 if tf.bode_gain < 0 else 0.0) - 90.0 * tf.type
    while p <= -270.0:
        p += 360.0
    while p > 90.0:
        p -= 360.0
    return p


def _unwrap_to(phase_deg: np.ndarray, start: float) -> np.ndarray:
    p = np.degrees(np.unwrap(np.radians(phase_deg)))
    return p - 360.0 * round((p[0] - start) / 360.0)


def bode(tfs, name: str, caption: str, labels=None, asymptotic: bool = True,
         margins: dict | None = None, time_unit: str = "s") -> Figure:
    """Bode diagrams of one or more TransferFunction-like objects (num, den,
    bode_gain, type, factors); the first gets its asymptotes."""
    plt = _plt()
    tfs = list(tfs)
    w = frequency_grid(*[t.factors for t in tfs],
                       extra=[margins.get("wc", 0), margins.get("w180", 0)] if margins else ())
    fig, (am, ap) = plt.subplots(2, 1, figsize=(6.4, 5.4), sharex=True)
    for i, t in enumerate(tfs):
        G = freqresp(t.num, t.den, w)
        if getattr(t, "delay", 0.0):         # the exact dead time: a phase of −ωT
            G = G * np.exp(-1j * w * t.delay)
        a_mag, a_ph = asymptotes(t, w)
        lab = (labels[i] if labels else None)
        line, = am.semilogx(w, 20 * np.log10(np.abs(G)), label=lab)
        ap.semilogx(w, _unwrap_to(np.degrees(np.angle(G)), a_ph[0]), color=line.get_color())
        if asymptotic and i == 0:
            am.semilogx(w, a_mag, "--", color=line.get_color(), lw=1.0, alpha=0.8,
                        label="asymptotes" if lab is None else lab + ", asymptotes")
            ap.semilogx(w, a_ph, "--", color=line.get_color(), lw=1.0, alpha=0.8)
    if margins:
        if margins.get("wc"):
            am.axvline(margins["wc"], color="0.4", lw=0.8, ls=":")
            ap.axvline(margins["wc"], color="0.4", lw=0.8, ls=":")
            am.annotate(f"ωc = {margins['wc']:.3g} rad/{time_unit}", (margins["wc"], 0),
                        xytext=(5, 6), textcoords="offset points", fontsize=8.5)
        if margins.get("pm") is not None and margins.get("wc"):
            ap.annotate(f"PM = {margins['pm']:.1f}°", (margins["wc"], -180 + margins["pm"]),
                        xytext=(5, -12), textcoords="offset points", fontsize=8.5)
    am.axhline(0, color="0.3", lw=0.7)
    ap.axhline(-180, color="0.3", lw=0.7)
    am.set_ylabel("magnitude [dB]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel(f"ω [rad/{time_unit}]")
    _phase_ticks(ap)
    if labels or asymptotic:
        am.legend(loc="best")
    return save(fig, name, caption)


def _phase_ticks(ax):
    lo, hi = ax.get_ylim()
    step = 45 if hi - lo <= 360 else 90
    ax.set_yticks(np.arange(math.floor(lo / step) * step, hi + step, step))
    ax.set_ylim(lo, hi)


def pzmap(tf, name: str, caption: str, time_unit: str = "s") -> Figure:
    plt = _plt()
    fig, ax = plt.subplots(figsize=SIZE)
    p = np.array(tf.poles, dtype=complex)
    z = np.array(tf.zeros, dtype=complex)
    ax.axhline(0, color="0.3", lw=0.7)
    ax.axvline(0, color="0.3", lw=0.7)
    if p.size:
        ax.plot(p.real, p.imag, "x", ms=9, mew=2, color="#d1495b", label="poles")
    if z.size:
        ax.plot(z.real, z.imag, "o", ms=8, mfc="none", mew=1.8, color="#1f5fa8", label="zeros")
    pts = np.concatenate([p, z]) if (p.size + z.size) else np.array([0j])
    _square_limits(ax, pts)
    _fixed_margins(fig)                   # the label placement needs the final axes
    _label_roots(ax, list(p) + list(z))
    ax.set_xlabel(f"Re s [1/{time_unit}]")
    ax.set_ylabel(f"Im s [1/{time_unit}]")
    if ax.get_legend_handles_labels()[0]:      # a pure gain has neither poles nor zeros
        ax.legend(loc="best")
    return save(fig, name, caption)


def _label_roots(ax, roots, fontsize: float = 8) -> None:
    """Each distinct root's value beside it ("×2" when repeated), where the label covers
    no other label and no marker: the first free place of eight around the point, further
    out (with a leader line) when all are taken, as near the origin where a pole at 0,
    a slow real pole and a complex pair crowd together."""
    groups: dict[tuple, list] = {}
    for v in roots:
        groups.setdefault((round(v.real, 9), round(v.imag, 9)), []).append(v)
    to_pt = lambda v: ax.transData.transform((v.real, v.imag)) * 72.0 / ax.figure.dpi
    frame = ax.get_window_extent()
    frame = np.array([frame.x0, frame.y0, frame.x1, frame.y1]) * 72.0 / ax.figure.dpi
    marks = [to_pt(v) for v in roots]
    taken: list[np.ndarray] = []
    for key in sorted(groups, key=lambda k: (k[0], k[1])):
        v, k = groups[key][0], len(groups[key])
        txt = (f"{v.real:.4g}" if abs(v.imag) < 1e-12 else f"{v.real:.4g}{v.imag:+.4g}j") \
            + (f" (×{k})" if k > 1 else "")
        w, h = 0.58 * fontsize * len(txt), 1.15 * fontsize
        x, y = to_pt(v)
        dx, dy = _free_place(x, y, w, h, taken, marks, frame)
        taken.append(np.array([x + dx, y + dy, x + dx + w, y + dy + h]))
        far = abs(dx) > 2 * w or abs(dy) > 3 * h
        ax.annotate(txt, (v.real, v.imag), xytext=(dx, dy), textcoords="offset points",
                    fontsize=fontsize, ha="left", va="bottom",
                    arrowprops=dict(arrowstyle="-", lw=0.5, color="0.45") if far else None)


def _free_place(x, y, w, h, taken, marks, frame) -> tuple[float, float]:
    """Offset (points) of a w×h label's lower-left corner from (x, y) that overlaps no
    box in ``taken``, no marker (a 6 pt square) and stays inside ``frame``."""
    def clear(b):
        if b[0] < frame[0] or b[1] < frame[1] or b[2] > frame[2] or b[3] > frame[3]:
            return False
        if any(b[0] < t[2] and t[0] < b[2] and b[1] < t[3] and t[1] < b[3] for t in taken):
            return False
        return not any(b[0] < mx + 6 and mx - 6 < b[2] and b[1] < my + 6 and my - 6 < b[3]
                       for mx, my in marks)
    for ring in range(8):
        d = 5 + 12 * ring
        for dx, dy in ((d, d / 2), (d, -h - d / 2), (-w - d, d / 2), (-w - d, -h - d / 2),
                       (-w / 2, d + 2), (-w / 2, -h - d - 2)):
            if clear((x + dx, y + dy, x + dx + w, y + dy + h)):
                return dx, dy
    return 5.0, 2.0                       # nowhere free: beside the point, as before


def _square_limits(ax, pts, pad: float = 0.25):
    re, im = pts.real, pts.imag
    xr = max(re.max() - re.min(), 1e-3)
    yr = max(im.max() - im.min(), 1e-3, 0.4 * xr)
    ax.set_xlim(re.min() - pad * xr - 0.05 * yr, re.max() + pad * xr + 0.05 * yr)
    ax.set_ylim(im.min() - pad * yr - 0.05 * xr, im.max() + pad * yr + 0.05 * xr)


def root_locus(num, den, name: str, caption: str, gain_label: str = "k",
               design: float | None = 1.0, time_unit: str = "s") -> Figure:
    """Roots of den + k·num for k ≥ 0 (the loop gain scaled by k; k = 1 is the design)."""
    from scipy.optimize import linear_sum_assignment
    plt = _plt()
    num = np.atleast_1d(np.asarray(num, float))
    den = np.atleast_1d(np.asarray(den, float))
    n = len(den) - 1
    ks = np.concatenate([[0.0], np.logspace(-4, 3, 900)])
    pad = np.concatenate([np.zeros(len(den) - len(num)), num])
    branches = np.empty((len(ks), n), dtype=complex)
    prev = None
    for i, k in enumerate(ks):
        r = np.roots(den + k * pad)
        if len(r) < n:
            r = np.concatenate([r, np.full(n - len(r), np.nan + 0j)])
        if prev is not None:
            cost = np.abs(prev[:, None] - r[None, :])
            cost = np.where(np.isfinite(cost), cost, 1e12)
            _, col = linear_sum_assignment(cost)
            r = r[col]
        branches[i] = r
        prev = r
    fig, ax = plt.subplots(figsize=SIZE)
    ax.axhline(0, color="0.3", lw=0.7)
    ax.axvline(0, color="0.3", lw=0.7)
    for j in range(n):
        ax.plot(branches[:, j].real, branches[:, j].imag, color="#1f5fa8", lw=1.3)
    p0 = np.roots(den)
    z0 = np.roots(num) if len(np.trim_zeros(num, "f")) > 1 else np.array([])
    ax.plot(p0.real, p0.imag, "x", ms=9, mew=2, color="#d1495b", label="open-loop poles")
    if z0.size:
        ax.plot(z0.real, z0.imag, "o", ms=8, mfc="none", mew=1.8, color="#2e8b57",
                label="open-loop zeros")
    pts = np.concatenate([p0, z0])
    if design is not None:
        cl = np.roots(den + design * pad)
        ax.plot(cl.real, cl.imag, "s", ms=6, color="#e08e0b",
                label=f"closed loop, {gain_label} = {design:g}")
        pts = np.concatenate([pts, cl])
    _square_limits(ax, pts, pad=0.35)
    ax.set_xlabel(f"Re s [1/{time_unit}]")
    ax.set_ylabel(f"Im s [1/{time_unit}]")
    ax.legend(loc="best")
    return save(fig, name, caption)


def nyquist(num, den, name: str, caption: str, margins: dict | None = None) -> Figure:
    plt = _plt()
    tf = tf_view(num, den)
    w = frequency_grid(tf.factors)
    w = np.logspace(math.log10(w[0]) - 2, math.log10(w[-1]) + 1, 4000)
    L = freqresp(num, den, w)
    fig, ax = plt.subplots(figsize=(5.6, 4.6))
    ax.axhline(0, color="0.3", lw=0.7)
    ax.axvline(0, color="0.3", lw=0.7)
    th = np.linspace(0, 2 * np.pi, 300)
    ax.plot(np.cos(th), np.sin(th), ":", color="0.5", lw=0.8, label="|L| = 1")
    ax.plot(L.real, L.imag, color="#1f5fa8", label="ω > 0")
    ax.plot(L.real, -L.imag, "--", color="#1f5fa8", lw=1.0, alpha=0.7, label="ω < 0")
    ax.plot([-1], [0], "+", ms=12, mew=2, color="#d1495b", label="−1")
    # Arrows in the direction of increasing ω.
    for frac in (0.35, 0.6):
        i = int(frac * len(w))
        ax.annotate("", xy=(L.real[i + 5], L.imag[i + 5]), xytext=(L.real[i], L.imag[i]),
                    arrowprops=dict(arrowstyle="->", color="#1f5fa8", lw=1.2))
    # The view: the critical point and the finite part of the curve.
    finite = np.abs(L) < 1e6
    R = 2.5
    if margins and margins.get("gm"):
        R = max(R, 1.5 / margins["gm"])
    inside = finite & (np.abs(L) <= max(R, 1.2))
    pts = np.concatenate([L[inside], np.conj(L[inside]), [-1 + 0j, 1j, -1j]])
    xr = pts.real.max() - pts.real.min()
    yr = pts.imag.max() - pts.imag.min()
    m = 0.08 * max(xr, yr)
    ax.set_xlim(pts.real.min() - m, pts.real.max() + m)
    ax.set_ylim(pts.imag.min() - m, pts.imag.max() + m)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("Re L(jω)")
    ax.set_ylabel("Im L(jω)")
    ax.legend(loc="best")
    return save(fig, name, caption)
