"""Vector figures for the report: loop Bode before/after, closed-loop Bode,
root locus, step responses linear vs nonlinear, control effort."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import closed_loop as cloop
from .designer import Design


FIGURES = ("bode_loop", "bode_closed_loop", "root_locus", "step_linear_vs_nonlinear",
           "control_effort")


def plot_paths(directory: str, fmt: str = "svg", prefix: str = "") -> list[Path]:
    """The files write_plots writes (checked before the design runs)."""
    return [Path(directory) / f"{prefix}{name}.{fmt}" for name in FIGURES]


def write_plots(d: Design, directory: str, *, fmt: str = "svg", force: bool = False,
                prefix: str = "") -> list[Path]:
    """The design's figures as ``directory/<prefix><figure>.<fmt>`` (bode_loop,
    bode_closed_loop, root_locus, step_linear_vs_nonlinear, control_effort)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .._files import check_writable
    from ..render.quote import PLOT_TEXT
    plt.rcParams.update(PLOT_TEXT)

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    plant, K = d.plant, d.controller
    w = cloop.frequency_grid(plant, K, 1500)
    G = plant.frequency_response(w)[:, 0, 0]
    L = cloop.loop_response(plant, K, w)

    def save(fig, name):
        p = check_writable(out / f"{prefix}{name}.{fmt}", force)
        fig.savefig(p, bbox_inches="tight")
        plt.close(fig)
        files.append(p)

    # 1. Bode of the loop before and after design
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for H, lab in ((G, "G(jω) (before)"), (L, "L(jω) = C G (after)")):
        a1.semilogx(w, 20 * np.log10(np.abs(H)), label=lab)
        a2.semilogx(w, np.degrees(np.unwrap(np.angle(H))), label=lab)
    a1.axhline(0, color="k", lw=0.5)
    a2.axhline(-180, color="k", lw=0.5)
    if np.isfinite(d.margins.crossover):
        a1.axvline(d.margins.crossover, color="gray", ls=":")
    a1.set_ylabel("magnitude [dB]")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel(f"ω [rad/{d.time_unit}]")
    a1.legend()
    gm = (f"{d.margins.gain_margin_db:.3g} dB" if np.isfinite(d.margins.gain_margin_db) else "∞")
    a1.set_title(f"{d.model_name}: loop before and after design "
                 f"(GM {gm}, PM {d.margins.phase_margin:.3g}°)")
    save(fig, "bode_loop")
    # 2. closed-loop Bode (r → δy), from the closed-loop state space
    cl = cloop.close(plant, K)
    T = cl.frequency_response(w)[:, 0, 0]
    S = 1.0 / (1.0 + L)
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    a1.semilogx(w, 20 * np.log10(np.abs(T)), label="G_c(jω) = δY/R")
    a1.semilogx(w, 20 * np.log10(np.abs(S)), label="S(jω) = 1/(1 + L)")
    a2.semilogx(w, np.degrees(np.unwrap(np.angle(T))))
    a1.set_ylabel("magnitude [dB]")
    a2.set_ylabel("phase of G_c [deg]")
    a2.set_xlabel(f"ω [rad/{d.time_unit}]")
    a1.legend()
    save(fig, "bode_closed_loop")
    # 3. root locus of the loop gain k·K(s), k from 0.01 to 100 (k = 1 marked)
    fig, ax = plt.subplots(figsize=(6, 5))
    for k in np.logspace(-2, 2, 300):
        p = cloop.close(plant, K.scaled(k)).poles
        ax.plot(p.real, p.imag, ".", color="tab:blue", ms=1.5)
    p = np.array(d.poles)
    # as in every textbook: × poles, ○ zeros (open loop); the design's closed loop ■
    marks = [("plant", d.G, "k")] if not K.discrete else []     # G, C are in s
    if d.C is not None and d.Ci is None and not K.discrete:
        marks.append(("controller", d.C, "tab:purple"))
    for who, tf, colour in marks:
        for kind, roots, style in (("poles", tf.poles, dict(marker="x", mew=2)),
                                   ("zeros", tf.zeros, dict(marker="o", mfc="none", mew=1.5))):
            r = np.array(roots, dtype=complex)
            if r.size:
                ax.plot(r.real, r.imag, ls="none", ms=9, color=colour, label=f"{who} {kind}",
                        **style)
    ax.plot(p.real, p.imag, "s", color="tab:red", ms=6, label="closed loop (k = 1)")
    z = "z" if K.discrete else "s"
    h = d.hardware
    if K.discrete:               # the stability boundary of a discrete loop
        th = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(th), np.sin(th), color="k", lw=0.5)
    else:
        ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel(f"Re {z}")
    ax.set_ylabel(f"Im {z}")
    ax.legend()
    ax.set_title(f"root locus of 1 + k·L({z})" + (
        f" (dead time: Padé of order {h.pade_order})" if h is not None and h.delay
        and not K.discrete else ""))
    lim = max(1.0, 1.5 * float(np.max(np.abs(p)))) if p.size else 1.0
    if K.discrete:
        ax.set_xlim(-1.2, 1.2)
        ax.set_ylim(-1.2, 1.2)
    else:
        ax.set_xlim(-min(lim, 3 * max(1.0, -min(p.real))), lim * 0.3)
    save(fig, "root_locus")
    # 4. step responses and 5. control effort
    checks = [c for c in (d.linear, d.nonlinear, d.disturbance) if c is not None and c.t is not None]
    fig, ax = plt.subplots(figsize=(7, 4))
    for c in checks:
        ax.plot(c.t, c.y, label=f"{c.kind} ({c.amplitude:g})")
    sp_ = d.specs
    if d.linear is not None:
        # the settling band around the final value (the reference step), always: it is
        # what the settling time is read against, with or without a required T_s
        a = d.linear.amplitude
        lo, hi = sorted((a * (1 - sp_.band), a * (1 + sp_.band)))
        ax.axhspan(lo, hi, color="green", alpha=0.12,
                   label=f"settling band ±{100 * sp_.band:g} %")
        for edge in (lo, hi):
            ax.axhline(edge, color="green", lw=0.6, ls="--")
        if sp_.settling_time:
            ax.axvline(sp_.settling_time, color="green", ls=":", label="required T_s")
    ax.set_xlabel(f"t [{d.time_unit}]")
    ax.set_ylabel(f"δ{d.output}")
    ax.legend()
    save(fig, "step_linear_vs_nonlinear")
    fig, ax = plt.subplots(figsize=(7, 4))
    for c in checks:
        ax.plot(c.t, c.u, label=f"{c.kind} ({c.amplitude:g})")
    ax.set_xlabel(f"t [{d.time_unit}]")
    ax.set_ylabel(f"δ{d.input}")
    ax.legend()
    save(fig, "control_effort")
    return files
