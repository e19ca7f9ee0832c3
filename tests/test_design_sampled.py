"""Controllers for hardware in the designer (design.sampling, design.hardware_loop,
lti.discrete): discretization, the ZOH plant with dead times, margins with the
exact delay and in discrete time — each against python-control (the referee) or an
independent simulation written here — and the designs of issue 12's "done means"."""

from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint.controller import unity
from setpoint.design import closed_loop as cloop, sampling as sm
from setpoint.design.designer import analysis_for_design, design
from setpoint.errors import DesignError, LinearSystemError
from setpoint.lti import StateSpace, discrete

ct = pytest.importorskip("control")
ROOT = Path(__file__).resolve().parents[1]
HW = ROOT / "tests" / "plants" / "hardware"

# a second-order plant 1/((s + 1)(s + 2)) and a PI-lead controller
A = np.array([[0.0, 1.0], [-2.0, -3.0]])
PLANT = StateSpace(A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)),
                   ("u",), ("y",))
G_CT = ct.tf([1], [1, 3, 2])


def response(K, w):
    return K.system.subsystem(inputs=K.inputs[:1]).frequency_response(w)[:, 0, 0]


@pytest.mark.parametrize("method, kw", [("tustin", dict(prewarp_frequency=2.0)),
                                        ("tustin", {}), ("zoh", {})])
def test_c2d_agrees_with_python_control(method, kw):
    K = unity([2.0, 3.0, 1.0], [1.0, 4.0, 0.0], "y", "u")
    Kd = sm.c2d(K, 0.1, method, prewarp=kw.get("prewarp_frequency"))
    ref = ct.sample_system(ct.tf([2, 3, 1], [1, 4, 0]), 0.1,
                           method="bilinear" if method == "tustin" else method, **kw)
    w = np.array([0.3, 2.0, 10.0, 25.0])
    assert response(Kd, w) == pytest.approx(ref(np.exp(1j * w * 0.1)), rel=1e-10)
    assert Kd.sample_time == 0.1 and Kd.discrete


def test_tustin_prewarped_is_exact_at_the_prewarp_frequency():
    K = unity([1.0, 1.0], [1.0, 0.0], "y", "u")
    Kd = sm.c2d(K, 0.2, "tustin", prewarp=3.0)
    assert response(Kd, [3.0])[0] == pytest.approx(1 + 1 / 3j, rel=1e-12)


def test_matched_agrees_with_python_control_without_an_integrator():
    K = unity([1.0, 3.0], [1.0, 5.0], "y", "u")
    Kd = sm.c2d(K, 0.1, "matched")
    ref = ct.sample_system(ct.tf([1, 3], [1, 5]), 0.1, method="matched")
    w = np.array([0.5, 5.0, 20.0])
    assert response(Kd, w) == pytest.approx(ref(np.exp(1j * w * 0.1)), rel=1e-9)


def test_matched_keeps_an_integrators_gain_and_maps_infinite_zeros_to_minus_one():
    Cz = discrete.matched(setpoint.lti.TransferFunction((2.0,), (1.0, 1.0, 0.0)), 0.1)
    assert sorted(np.round(np.real(Cz.poles), 12)) == pytest.approx(sorted([1.0, np.exp(-0.1)]))
    assert Cz.zeros == pytest.approx([-1.0, -1.0])          # relative degree 2
    # low frequency: C(z)·(z − 1)/Ts → lim s·C(s) = 2
    z = np.exp(1j * 1e-5 * 0.1)
    assert (np.polyval(Cz.num, z) / np.polyval(Cz.den, z) * (z - 1) / 0.1).real == \
        pytest.approx(2.0, rel=1e-4)


@pytest.mark.parametrize("T, n", [(0.2, 1), (0.2, 4), (1.5, 6)])
def test_pade_is_python_controls(T, n):
    num, den = discrete.pade(T, n)
    rn, rd = ct.pade(T, n)
    assert num == pytest.approx(np.asarray(rn) / rd[0], rel=1e-12)
    assert den == pytest.approx(np.asarray(rd) / rd[0], rel=1e-12)


def test_pade_refuses_a_negative_delay():
    with pytest.raises(LinearSystemError):
        discrete.pade(-0.1, 3)


@pytest.mark.parametrize("tau, d", [(0.0, 0), (0.2, 0), (0.25, 0), (0.13, 1), (0.0, 1)])
def test_zoh_plant_with_dead_time_matches_a_simulation(tau, d):
    """The sampled plant with a whole and fractional dead time against solve_ivp on
    the continuous plant fed the delayed, held commands."""
    from scipy.integrate import solve_ivp
    Ts, total = 0.1, tau + d * 0.1
    Pd = sm.zoh_plant(PLANT, Ts, tau, d)
    u = np.random.default_rng(1).normal(size=40)

    def held(t):
        k = int(np.floor((t - total) / Ts + 1e-12))
        return u[k] if 0 <= k < u.size else 0.0
    x, ref = np.zeros(2), []
    edges = sorted({k * Ts for k in range(41)} | {k * Ts + total for k in range(41)})
    for k in range(30):
        ref.append(x[0])
        a, b = k * Ts, (k + 1) * Ts
        pts = [a] + [e for e in edges if a < e < b] + [b]
        for lo, hi in zip(pts[:-1], pts[1:]):
            v = held((lo + hi) / 2)
            x = solve_ivp(lambda t, s: A @ s + np.array([0.0, v]), (lo, hi), x,
                          rtol=1e-11, atol=1e-13).y[:, -1]
    xi, got = np.zeros(Pd.n), []
    for k in range(30):
        got.append(float(Pd.C[0] @ xi))
        xi = Pd.A @ xi + Pd.B[:, 0] * u[k]
    assert got == pytest.approx(ref, abs=1e-9)


def test_zoh_plant_is_python_controls_sample_system_times_z_to_the_minus_m():
    Pd = sm.zoh_plant(PLANT, 0.1, 0.3)
    ref = ct.sample_system(G_CT, 0.1, "zoh") * ct.tf([1], [1, 0, 0, 0], 0.1)
    w = np.array([0.5, 3.0, 20.0])
    got = Pd.frequency_response(w)[:, 0, 0]
    assert got == pytest.approx(ref(np.exp(1j * w * 0.1)), rel=1e-9)


@pytest.mark.slow
def test_margins_with_the_exact_delay_agree_with_python_control():
    """Exact e^{−jωT} against python-control's margin on a Padé of order 12
    (converged: the orders 10 and 12 agree to 1e-9 here)."""
    K = unity([3.0, 1.0], [1.0, 0.0], "y", "u")
    m = cloop.margins(cloop.with_input_delay(PLANT, 0.2), K)
    n, d = ct.pade(0.2, 12)
    gm, pm, wg, wp = ct.margin(ct.tf([3, 1], [1, 0]) * G_CT * ct.tf(n, d))
    assert (m.gain_margin, m.phase_margin, m.phase_crossover, m.crossover) == pytest.approx(
        (gm, pm, wg, wp), rel=1e-6)
    # the delay margin: what the loop tolerates beyond the 0.2 s it has
    assert m.delay_margin == pytest.approx(np.radians(pm) / wp, rel=1e-6)


def test_discrete_margins_agree_with_python_control():
    K = unity([3.0, 1.0], [1.0, 0.0], "y", "u")
    Kd = sm.c2d(K, 0.1, "tustin", prewarp=1.0)
    Pd = sm.zoh_plant(PLANT, 0.1, 0.2)
    m = cloop.margins(Pd, Kd)
    Cz = Kd.transfer_function
    Ld = ct.tf(list(Cz.num), list(Cz.den), 0.1) * ct.sample_system(G_CT, 0.1, "zoh") \
        * ct.tf([1], [1, 0, 0], 0.1)
    gm, pm, wg, wp = ct.margin(Ld)
    assert (m.gain_margin, m.phase_margin, m.phase_crossover, m.crossover) == pytest.approx(
        (gm, pm, wg, wp), rel=1e-6)


def test_a_discrete_controller_on_a_continuous_plant_is_refused():
    Kd = sm.c2d(unity([1.0], [1.0, 1.0], "y", "u"), 0.1, "zoh")
    with pytest.raises(DesignError, match="sample time"):
        cloop.close(PLANT, Kd)


def test_discrete_closed_loop_step_is_the_difference_equation():
    K = sm.c2d(unity([3.0, 1.0], [1.0, 0.0], "y", "u"), 0.1, "tustin")
    Pd = sm.zoh_plant(PLANT, 0.1)
    cl = cloop.close(Pd, K)
    t, y, u = cloop.step(cl, 1.0, 3.0)
    assert t[1] - t[0] == pytest.approx(0.1) and t[-1] == pytest.approx(3.0)
    Cz = K.transfer_function
    Tz = ct.feedback(ct.tf(list(Cz.num), list(Cz.den), 0.1) * ct.sample_system(G_CT, 0.1, "zoh"))
    ref = ct.step_response(Tz, T=t).outputs
    assert y == pytest.approx(np.ravel(ref), abs=1e-10)
    assert cl.spectral_abscissa() < 0 and cloop.final_values(cl)[0] == pytest.approx(1.0)


def test_proposed_sample_time_says_why():
    c = sm.propose_sample_time(0.5, computation_delay=1)
    assert c.sample_time == pytest.approx(0.3)
    assert "ω_c·Ts" in c.reason and "phase" in c.reason
    assert c.phase_cost_deg == pytest.approx(np.degrees(0.5 * 0.3 * 1.5))
    with pytest.raises(DesignError):
        sm.propose_sample_time(float("nan"))


# ------------------------------------------------------------------ done means
@pytest.fixture(scope="module")
def rov_sampled():
    text = (ROOT / "examples" / "rov.toml").read_text()
    text = text.split("[controller]")[0] + ("[controller]\nsample_time = 0.1\n"
                                             "[actuator.F]\nmin = -400\nmax = 400\n"
                                             "[simulation]\nt_final = 30\n")
    model = setpoint.model_from_text(text, "rov-sampled.toml")
    return design(analysis_for_design(model))


@pytest.mark.slow
def test_rov_sampled_with_a_limited_thrust_designs_and_verifies(rov_sampled):
    d = rov_sampled
    assert d.meets, d.verdict
    K = d.controller
    assert K.sample_time == 0.1 and d.hardware.sample_time == 0.1
    assert all(abs(p) < 1 for p in d.poles)
    # the largest step is searched on the sampled loop with the limit, and the limit binds
    assert d.max_step is not None and d.max_step.amplitude > 1
    assert "-400" in d.max_step.reason
    doc = d.to_json()
    assert doc["controller"]["sample_time"] == 0.1
    assert doc["actuator"] == {"input": "F", "min": -400.0, "max": 400.0, "rate": None,
                               "resolution": None}
    assert doc["internally_stable"] is True


@pytest.mark.slow
def test_rov_discrete_matrices_are_the_discretized_controller(rov_sampled):
    d = rov_sampled
    K = d.controller
    ref = ct.sample_system(ct.tf(list(d.C.num), list(d.C.den)), 0.1, "bilinear",
                           prewarp_frequency=d.hardware.continuous_margins.crossover)
    w = np.array([0.1, 1.0, 10.0])
    assert response(K, w) == pytest.approx(ref(np.exp(1j * w * 0.1)), rel=1e-8)


@pytest.mark.slow
def test_dead_time_design_agrees_with_python_control():
    """The 0.2 s input delay: the design's margins (exact delay) and its linear step
    figures (Padé of the stated order) against python-control."""
    model = setpoint.load_model(HW / "dead_time.toml")
    d = design(analysis_for_design(model))
    assert d.meets, d.verdict
    assert d.hardware.delay == 0.2 and d.hardware.pade_order == sm.PADE_ORDER
    C = ct.tf(list(d.C.num), list(d.C.den))
    G = ct.tf([2.0], [1.0, 1.0])
    n, den = ct.pade(0.2, 12)
    gm, pm, wg, wp = ct.margin(C * G * ct.tf(n, den))
    assert d.margins.phase_margin == pytest.approx(pm, rel=1e-5)
    assert d.margins.delay_margin == pytest.approx(np.radians(pm) / wp, rel=1e-5)
    n, den = ct.pade(0.2, sm.PADE_ORDER)
    T = ct.feedback(C * G * ct.tf(n, den))
    info = ct.step_info(T, SettlingTimeThreshold=model.sections.requirements.settling_band,
                        T=np.linspace(0, 15, 15001))
    assert d.linear.figures["settling_time"] == pytest.approx(info["SettlingTime"], abs=0.01)
    assert d.linear.figures["overshoot"] == pytest.approx(info["Overshoot"] / 100, abs=1e-3)
    # the nonlinear check has the exact delay: close to the Padé step, not equal
    assert d.nonlinear.figures["settling_time"] == pytest.approx(info["SettlingTime"], rel=0.05)


def tank_text(sample_time: float, overshoot: float, pump: str = "") -> str:
    """The PI tank of tests/plants/hardware with requirements, sampled, maybe a pump limit."""
    return (HW / "pi_tank.toml").read_text().split("[controller]")[0] + f"""
[requirements]
settling_time = 20
overshoot = {overshoot}
reference = 0.5
[controller]
sample_time = {sample_time}
transfer_function = "0.8*(1 + 1/(1.5*s))"
{pump}
[simulation]
t_final = 60
"""


@pytest.mark.slow
def test_a_saturating_integrator_gets_anti_windup_and_the_step_without_it():
    model = setpoint.model_from_text(tank_text(0.5, 0.1, "[actuator.q]\nmin = 0\nmax = 0.6"),
                                     "tank.toml")
    d = setpoint.design_controller(analysis_for_design(model))     # checks the file's PI
    assert d.checked_only
    h = d.hardware
    assert h.anti_windup == "back-calculation" and "Hanus" in h.anti_windup_why
    w = h.without_anti_windup
    assert w is not None and not w.meets and d.nonlinear.meets
    assert w.figures["overshoot"] > d.nonlinear.figures["overshoot"]
    doc = d.to_json()["sampling"]["anti_windup"]
    assert doc["method"] == "back-calculation" and doc["without"]["meets"] is False


# ------------------------------------------------------------------ the CLI and analysis
@pytest.mark.slow
def test_analysis_shows_the_dead_time_and_its_json_the_seconds():
    from tests.conftest import run_cli
    r = run_cli("analyze", HW / "dead_time.toml")
    assert r.returncode == 0, r.stderr
    assert "G(s) = (2) / (s + 1) · e^(−0.2·s)" in r.stdout
    assert "exact e^(−jωT)" in r.stdout
    model = setpoint.load_model(HW / "dead_time.toml")
    g = setpoint.analyze(model).tf("u", "y")
    assert g.delay == 0.2 and g(1j) == pytest.approx(2 / (1 + 1j) * np.exp(-0.2j))


@pytest.mark.slow
def test_design_sample_time_auto_proposes_ts_and_says_why(tmp_path):
    import json
    from tests.conftest import run_cli
    r = run_cli("design", HW / "dead_time.toml", "--sample-time", "auto", "--json")
    assert r.returncode in (0, 1), r.stderr
    doc = json.loads(r.stdout)
    s = doc["sampling"]
    ts = s["sample_time"]
    assert ts and doc["controller"]["sample_time"] == ts
    p = s["proposed_sample_time"]
    assert p["sample_time"] == ts and p["omega_c_ts"] == pytest.approx(0.15, rel=0.1)
    assert "ω_c·Ts" in p["reason"]
    assert doc["delay"] == {"seconds": 0.2, "pade_order": sm.PADE_ORDER}
    assert doc["discrete_transfer_function"]["variable"] == "z"


@pytest.mark.parametrize("value", ["0", "-1", "fast", "nan"])
def test_design_sample_time_option_refuses(value):
    from tests.conftest import run_cli
    r = run_cli("design", HW / "dead_time.toml", "--sample-time", value)
    assert r.returncode == 2 and "--sample-time" in r.stderr


def _rov_text(lo: float, hi: float) -> str:
    text = (ROOT / "examples" / "rov.toml").read_text().split("[controller]")[0]
    return text + (f"[controller]\nsample_time = 0.1\n[actuator.F]\nmin = {lo}\nmax = {hi}\n"
                   "[simulation]\nt_final = 30\n")


@pytest.mark.slow
def test_a_loop_that_fails_saturated_says_what_range_would_meet():
    model = setpoint.model_from_text(_rov_text(-140, -60), "rov-tight.toml")
    d = design(analysis_for_design(model))
    assert not d.meets
    notes = " ".join(d.explanation)
    assert "meets in continuous time" in notes and "fails once sampled every 0.1 s and " \
        "saturated" in notes
    assert "an actuator with that range would meet" in notes
    assert d.to_json()["sampling"]["notes"] == list(d.hardware.notes)


@pytest.mark.slow
def test_a_loop_that_fails_sampled_says_so():
    model = setpoint.model_from_text(tank_text(2.5, 0.3), "t.toml")
    d = setpoint.design_controller(analysis_for_design(model))
    assert not d.meets
    notes = " ".join(d.explanation)
    assert "meets in continuous time" in notes and "fails once sampled every 2.5 s" in notes
    assert "outside the unit circle" in notes


@pytest.mark.slow
def test_dead_time_design_agrees_with_a_sampled_data_simulation_written_here():
    """The delayed loop simulated here, independently: every h = 1 ms the controller
    (SciPy's ZOH equivalent at h) reads y, its command is held and reaches the plant
    (exact ZOH over h) 200 samples later — the exact 0.2 s dead time.  setpoint's
    nonlinear check (its sampled-data core) gives the same step figures."""
    from scipy.signal import cont2discrete
    from setpoint.response import step_figures
    model = setpoint.load_model(HW / "dead_time.toml")
    d = design(analysis_for_design(model))
    K = d.controller
    h, lag = 1e-3, 200
    Ks = K.system
    Ak, Bk, Ck, Dk, _ = cont2discrete((Ks.A, Ks.B, Ks.C, Ks.D), h, method="zoh")
    tau, k = 1.0, 2.0                                   # the file's plant, y = x
    phi = float(np.exp(-h / tau))
    gam = k * (1 - phi)
    n = int(round(15.0 / h))
    x, xk, held = 0.0, np.zeros(K.order), [0.0] * lag
    t, y, u = np.arange(n) * h, np.zeros(n), np.zeros(n)
    for i in range(n):
        v = np.array([1.0, x])                          # [r; δy], reference step 1
        du = float(Ck[0] @ xk + Dk[0] @ v)
        y[i], u[i] = x, du
        xk = Ak @ xk + Bk @ v
        held.append(du)
        x = phi * x + gam * held.pop(0)                 # the command of 0.2 s ago
    f = step_figures(t, y, u, amplitude=1.0, band=d.specs.band, definition="setpoint").as_dict()
    nl = d.nonlinear.figures
    assert nl["settling_time"] == pytest.approx(f["settling_time"], rel=0.01)
    assert nl["overshoot"] == pytest.approx(f["overshoot"], abs=2e-3)
    assert nl["peak_control"] == pytest.approx(f["peak_control"], rel=0.02)


@pytest.mark.slow
def test_design_cli_writes_figures_and_latex_for_a_sampled_loop(tmp_path):
    from tests.conftest import run_cli
    path = tmp_path / "rov-sampled.toml"
    path.write_text(_rov_text(-400, 400))
    (tmp_path / "fig").mkdir()
    r = run_cli("design", path, "--plot", tmp_path / "fig" / "rov.svg", "--latex",
                tmp_path / "d.tex")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Sampled every Ts = 0.1 s (tustin, prewarped at the crossover)" in r.stdout
    assert "C(z) = [" in r.stdout and "discrete: z = e^{jωTs}" in r.stdout
    figs = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert "rov-root_locus.svg" in figs and len(figs) == 5
    assert "Im z" in (tmp_path / "fig" / "rov-root_locus.svg").read_text()
    assert (tmp_path / "d.tex").read_text().strip()


@pytest.mark.slow
def test_report_shows_the_step_with_and_without_anti_windup(tmp_path):
    from tests.conftest import run_cli
    path = tmp_path / "tank.toml"
    path.write_text(tank_text(0.5, 0.1, "[actuator.q]\nmin = 0\nmax = 0.6"))
    r = run_cli("report", path, "-o", tmp_path / "out")
    assert r.returncode == 0, r.stderr[-2000:]
    md = (tmp_path / "out" / "report.md").read_text()
    assert "figures/step_anti_windup.svg" in md
    assert "| figure of merit | without anti-windup | with anti-windup |" in md
    assert "The controller is discrete (Ts = 0.5 s)" in md
    script = next((tmp_path / "out").glob("*.m")).read_text()
    assert "c2d(Kcs, Ts, 'prewarp', wp)" in script and "Gd = c2d(ss(A, b, Cm, dm), Ts, 'zoh')" \
        in script
    # the controller for the target beside the report: what `setpoint export --c` writes
    assert "setpoint export --c" in md
    e = run_cli("export", path, "--c", tmp_path / "c")
    assert e.returncode == 0, e.stderr[-2000:]
    for name in ("setpoint_controller.h", "setpoint_controller.c"):
        assert (tmp_path / "out" / "c" / name).read_text() == (tmp_path / "c" / name).read_text()


@pytest.mark.slow
def test_delivered_controller_is_the_verified_one():
    """What an export should run for a file's continuous C(s): the design's own c2d."""
    from setpoint.design.hardware_loop import delivered_controller
    model = setpoint.model_from_text(tank_text(0.5, 0.1), "tank.toml")
    a = analysis_for_design(model)
    d = setpoint.design_controller(a)
    K = setpoint.controller.from_model(model, a.op.parameter_values)
    Kd = delivered_controller(a, K, model.sections.hardware)
    for m in "ABCD":
        assert np.array_equal(getattr(Kd.system, m), getattr(d.controller.system, m))


def test_the_pade_block_is_scaled_to_its_delay():
    """design.sampling.with_pade for τ = 1 ms: entries at most 1680/τ (the companion form
    of the Padé for τ held 2.7e16), the same transfer function."""
    from setpoint.design.sampling import with_pade
    from setpoint.lti import StateSpace
    from setpoint.lti.discrete import pade
    plant = StateSpace(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]),
                       np.array([[0.0]]), ("u",), ("y",), ("x",))
    tau = 1e-3
    P = with_pade(plant, tau)
    assert np.max(np.abs(P.A)) < 1e4 / tau        # 1680/τ; it was 2.7e16
    num, den = pade(tau, 4)
    w = np.array([1.0, 200.0, 1e3, 1e4])
    want = np.polyval(num, 1j * w) / np.polyval(den, 1j * w) / (1j * w + 1)
    got = P.frequency_response(w)[:, 0, 0]
    assert np.allclose(got, want, rtol=1e-9, atol=0)


@pytest.mark.slow
def test_the_maglev_designs_sampled_at_one_millisecond():
    """examples/maglev.toml with --sample-time 0.001 stopped at "the mode at 44.29 is
    not controllable" (the badly scaled Padé block of the hold's lag)."""
    a = analysis_for_design(setpoint.load_model(ROOT / "examples" / "maglev.toml"))
    d = setpoint.design_controller(a, design=True, sample_time=0.001)
    assert d.controller.sample_time == 0.001
    assert d.meets, d.verdict
