"""One spelling per concept across the commands (issue 14): the model argument, the
figure option; and the figures themselves: × poles and ○ zeros, the settling band,
failing Monte Carlo runs in their own colour, counted."""
import numpy as np
import pytest

from tests.conftest import EXAMPLES

COMMANDS = ("analyze", "simulate", "sweep", "phase", "design", "report")
DRAWING = ("simulate", "sweep", "phase", "design")


@pytest.mark.parametrize("command", COMMANDS)
def test_every_help_names_the_model_argument_the_same_way(cli, command):
    r = cli(command, "--help")
    assert r.returncode == 0
    usage = r.stdout.split("\n\n")[0]
    assert usage.rstrip().endswith("MODEL"), usage
    assert "  MODEL                 the model file (TOML)" in r.stdout or \
           "  MODEL             the model file (TOML)" in r.stdout
    assert " model " not in usage


@pytest.mark.parametrize("command", DRAWING)
def test_every_command_that_draws_takes_plot_file(cli, command):
    r = cli(command, "--help")
    assert "--plot FILE" in r.stdout
    assert "--plots" not in r.stdout


def _figures(monkeypatch, tmp_path):
    """The design figures of the ROV's exam controller, kept open (write_plots closes
    them after saving) to look at their artists."""
    import matplotlib.pyplot as plt
    from setpoint import load_model
    from setpoint.controller import from_model
    from setpoint.design.designer import analysis_for_design, design
    from setpoint.design.plots import write_plots
    model = load_model(EXAMPLES / "rov.toml")
    analysis = analysis_for_design(model)
    d = design(analysis, controller=from_model(model, analysis.op.parameter_values))
    kept = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    files = write_plots(d, str(tmp_path), prefix="rov-")
    return d, dict(zip((p.stem for p in files), kept))


@pytest.mark.slow
def test_design_figures_mark_poles_with_x_zeros_with_o_and_draw_the_band(monkeypatch, tmp_path):
    d, figs = _figures(monkeypatch, tmp_path)
    assert sorted(figs) == ["rov-bode_closed_loop", "rov-bode_loop", "rov-control_effort",
                            "rov-root_locus", "rov-step_linear_vs_nonlinear"]
    ax = figs["rov-root_locus"].axes[0]
    marks = {ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")}
    assert marks["plant poles"].get_marker() == "x"
    assert marks["plant zeros"].get_marker() == "o"
    assert marks["plant zeros"].get_markerfacecolor() == "none"
    assert marks["controller poles"].get_marker() == "x"
    assert marks["controller zeros"].get_marker() == "o"
    assert marks["closed loop (k = 1)"].get_marker() == "s"
    # the ROV's zeros: −1.50976 and 1.37331 (README, setpoint analyze)
    zx = sorted(marks["plant zeros"].get_xdata())
    assert zx == pytest.approx([-1.50976, 1.37331], abs=1e-4)
    assert len(marks["plant poles"].get_xdata()) == 4
    assert not [ln for ln in ax.get_lines() if ln.get_marker() == "o"
                and "zeros" not in ln.get_label()]
    step = figs["rov-step_linear_vs_nonlinear"].axes[0]
    band = [p for p in step.patches if p.get_label().startswith("settling band")]
    assert len(band) == 1 and band[0].get_label() == "settling band ±5 %"
    ys = band[0].get_path().transformed(band[0].get_patch_transform()).vertices[:, 1]
    a = d.linear.amplitude
    assert (ys.min(), ys.max()) == pytest.approx((0.95 * a, 1.05 * a))
    assert "settling band ±5 %" in [t.get_text() for t in step.get_legend().get_texts()]


def _trajectory(t, y, ok):
    from setpoint.sim.trajectory import Trajectory
    n = len(t)
    return Trajectory(t=np.asarray(t), states={"h1": np.asarray(y), "h2": np.asarray(y)},
                      inputs={}, outputs={}, controller_states=np.zeros((0, n)), ok=ok,
                      message="ok" if ok else "diverged", failed_at=None if ok else t[-1])


@pytest.mark.slow
def test_monte_carlo_figure_draws_failing_runs_in_red_with_legend_and_count():
    from setpoint import load_model
    from setpoint.plots.timeseries import FAILED_COLOUR, plot_overlay
    from matplotlib.colors import to_rgba
    model = load_model(EXAMPLES / "tanks.toml")
    t = np.linspace(0, 1, 11)
    runs = [_trajectory(t, np.full(11, i), ok=i % 10 != 3) for i in range(30)]   # 3 fail
    fig = plot_overlay(model, runs, [f"run {i}" for i in range(30)], title="Monte Carlo",
                       values=None, show=("h1", "h2"))
    ax = fig.axes[0]
    red = [ln for ln in ax.get_lines() if to_rgba(ln.get_color()) == to_rgba(FAILED_COLOUR)]
    grey = [ln for ln in ax.get_lines() if to_rgba(ln.get_color()) == to_rgba("0.35")]
    assert len(red) == 3 and len(grey) == 27
    assert sorted(ln.get_ydata()[0] for ln in red) == [3, 13, 23]
    legend = [tx.get_text() for tx in ax.get_legend().get_texts()]
    assert legend == ["runs", "failed (3)"]
    assert fig._suptitle.get_text() == "Monte Carlo\n30 runs, 3 failed"


def test_monte_carlo_title_says_none_failed():
    from setpoint import load_model
    from setpoint.plots.timeseries import plot_overlay
    model = load_model(EXAMPLES / "tanks.toml")
    t = np.linspace(0, 1, 11)
    runs = [_trajectory(t, np.full(11, i), ok=True) for i in range(20)]
    fig = plot_overlay(model, runs, [""] * 20, title="MC", values=None, show=("h1",))
    assert fig._suptitle.get_text() == "MC\n20 runs, 0 failed"
    assert [tx.get_text() for tx in fig.axes[0].get_legend().get_texts()] == ["runs"]
