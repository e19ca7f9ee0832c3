"""Simulation core benchmark: one ROV closed-loop run and a 1000-sample Monte Carlo.

Compares, in one run: setpoint's compiled core, a plain C Dormand–Prince loop
compiled here (hand-written right-hand side, no setpoint code), SciPy
solve_ivp (a math right-hand side per run, and all samples stacked into one
vectorized system), and python-control input_output_response (extrapolated
from 20 runs); then times the CLI command end to end, cold and warm cache.

    PYTHONPATH=src python benchmarks/bench_sim.py [--python PATH]

The command is timed under --python (default: this interpreter) with this
checkout's sources.  An interpreter whose site-packages run start-up hooks
(.pth files) pays them on every command: the bare start of each interpreter
is printed beside the command's time.  A clean virtualenv, as `pip install .`
into one leaves it, is what a user runs.

ROV closed loop with the exam's controller: 7 states, 30 s, 1000 output
points, rtol 1e-6, atol 1e-9; Monte Carlo with M and D uniform within ±20 %.
"""

from __future__ import annotations

import argparse
import compileall
import ctypes
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# As the CLI does: OpenBLAS worker threads spinning after this process's matrix work
# would take CPU from the commands timed below (2 cores).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import setpoint  # noqa: E402
from setpoint import controller as ctl  # noqa: E402
from setpoint.equilibrium import find_operating_point  # noqa: E402
from setpoint.sim import closed_loop_batch, simulate_closed_loop  # noqa: E402

T_FINAL, POINTS, RTOL, ATOL, SAMPLES = 30.0, 1000, 1e-6, 1e-9, 1000
COLD_PAIRS, PAIR_PC_RUNS = 7, 3

PLAIN_C = r"""
#include <math.h>
#include <string.h>
#include <time.h>
/* ROV plant + linear controller (3 states), written by hand. */
typedef struct { double M, J, B, b, kz, kr, kth, D, W, alpha, d, FL, Fbar, ybar, r;
                 double A[9], Bk[6], C[3], Dk[2]; } par;
static void rhs(double t, const double *x, const par *p, double *dx) {
    (void)t;
    double th = x[1], s = sin(th), c = cos(th);
    double y = x[0] - p->b * s, e1 = y - p->ybar;
    double F = p->Fbar + p->C[0]*x[4] + p->C[1]*x[5] + p->C[2]*x[6] + p->Dk[0]*p->r + p->Dk[1]*e1;
    double sa = sin(p->alpha);
    dx[0] = x[2]; dx[1] = x[3];
    dx[2] = (F*c - p->kz*x[2]*c - p->FL*s*s - p->B - p->D*x[2] - p->W*sa*sa) / p->M;
    dx[3] = (-p->kr*x[3] - p->kth*s - F*p->b - p->D*x[3] - p->W*p->d*cos(p->alpha)) / p->J;
    for (int i = 0; i < 3; i++)
        dx[4+i] = p->A[3*i]*x[4] + p->A[3*i+1]*x[5] + p->A[3*i+2]*x[6] + p->Bk[2*i]*p->r + p->Bk[2*i+1]*e1;
}
#define N 7
static int dopri(const par *p, const double *x0, int npts, const double *tg, double rtol,
                 double atol, double *out) {
    static const double a21=1./5, a31=3./40, a32=9./40, a41=44./45, a42=-56./15, a43=32./9,
      a51=19372./6561, a52=-25360./2187, a53=64448./6561, a54=-212./729,
      a61=9017./3168, a62=-355./33, a63=46732./5247, a64=49./176, a65=-5103./18656,
      b1=35./384, b3=500./1113, b4=125./192, b5=-2187./6784, b6=11./84,
      e1=71./57600, e3=-71./16695, e4=71./1920, e5=-17253./339200, e6=22./525, e7=-1./40,
      d1=-12715105075./11282082432., d3=87487479700./32700410799., d4=-10690763975./1880347072.,
      d5=701980252875./199316789632., d6=-1453857185./822651844., d7=69997945./29380423.;
    double x[N], y[N], w[N], k1[N], k2[N], k3[N], k4[N], k5[N], k6[N], k7[N];
    double t = tg[0], tf = tg[npts-1], h = 1e-3, facold = 1e-4;
    int io = 1, i;
    memcpy(x, x0, sizeof x); memcpy(out, x, sizeof x);
    rhs(t, x, p, k1);
    while (t < tf) {
        if (t + h > tf) h = tf - t;
        for (i=0;i<N;i++) w[i]=x[i]+h*a21*k1[i];                       rhs(t+h/5, w, p, k2);
        for (i=0;i<N;i++) w[i]=x[i]+h*(a31*k1[i]+a32*k2[i]);           rhs(t+.3*h, w, p, k3);
        for (i=0;i<N;i++) w[i]=x[i]+h*(a41*k1[i]+a42*k2[i]+a43*k3[i]); rhs(t+.8*h, w, p, k4);
        for (i=0;i<N;i++) w[i]=x[i]+h*(a51*k1[i]+a52*k2[i]+a53*k3[i]+a54*k4[i]); rhs(t+h*8/9, w, p, k5);
        for (i=0;i<N;i++) w[i]=x[i]+h*(a61*k1[i]+a62*k2[i]+a63*k3[i]+a64*k4[i]+a65*k5[i]); rhs(t+h, w, p, k6);
        for (i=0;i<N;i++) y[i]=x[i]+h*(b1*k1[i]+b3*k3[i]+b4*k4[i]+b5*k5[i]+b6*k6[i]); rhs(t+h, y, p, k7);
        double err = 0;
        for (i=0;i<N;i++) {
            double sk = atol + rtol*fmax(fabs(x[i]), fabs(y[i]));
            double q = h*(e1*k1[i]+e3*k3[i]+e4*k4[i]+e5*k5[i]+e6*k6[i]+e7*k7[i]) / sk;
            err += q*q;
        }
        err = sqrt(err/N);
        double fac11 = pow(err, 0.17);
        if (err <= 1.0) {
            double fac = fmax(0.1, fmin(5.0, fac11 / pow(facold, 0.04) / 0.9));
            facold = fmax(err, 1e-4);
            while (io < npts && tg[io] <= t + h) {
                double th = (tg[io]-t)/h, th1 = 1-th;
                for (i=0;i<N;i++) {
                    double yd = y[i]-x[i], bs = h*k1[i]-yd, r4 = yd-h*k7[i]-bs;
                    double r5 = h*(d1*k1[i]+d3*k3[i]+d4*k4[i]+d5*k5[i]+d6*k6[i]+d7*k7[i]);
                    out[io*N+i] = x[i] + th*(yd + th1*(bs + th*(r4 + th1*r5)));
                }
                io++;
            }
            t += h; memcpy(x, y, sizeof x); memcpy(k1, k7, sizeof k1);
            h = h / fac;
        } else {
            h = h / fmin(5.0, fac11 / 0.9);
        }
    }
    return io;
}
/* runs: parameters per run (M, D); returns seconds of wall time for all runs */
double batch(int nrun, const double *MD, const par *base, const double *x0, int npts,
             const double *tg, double rtol, double atol, double *out) {
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (int r = 0; r < nrun; r++) {
        par p = *base; p.M = MD[2*r]; p.D = MD[2*r+1];
        dopri(&p, x0, npts, tg, rtol, atol, out + (long)r*npts*N);
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    return (b.tv_sec - a.tv_sec) + 1e-9*(b.tv_nsec - a.tv_nsec);
}
"""


class Par(ctypes.Structure):
    _fields_ = [(n, ctypes.c_double) for n in
                "M J B b kz kr kth D W alpha d FL Fbar ybar r".split()] + \
               [("A", ctypes.c_double * 9), ("Bk", ctypes.c_double * 6),
                ("C", ctypes.c_double * 3), ("Dk", ctypes.c_double * 2)]


def plain_c(tmp: Path):
    src = tmp / "plain_dopri.c"
    src.write_text(PLAIN_C)
    lib_path = tmp / "plain_dopri.so"
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(lib_path), str(src), "-lm"],
                   check=True)
    lib = ctypes.CDLL(str(lib_path))
    lib.batch.restype = ctypes.c_double
    return lib


def ptr(a):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def best(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bare_start(python: str) -> float:
    """The interpreter's own start-up and exit (`python -c pass`), best of 5."""
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        subprocess.run([python, "-c", "pass"], check=True)
        best = min(best, time.perf_counter() - t0)
    return best


def python_control_loop(pv, ov, K, ybar, t, x0, MD):
    """The loop a user would write with python-control: one input_output_response
    per sample, with the sample's own M and D (passed as the plant's parameters).
    Returns run(i) -> δy(30) of sample i."""
    import control
    A, B, C, D = (np.asarray(m) for m in (K.A, K.B, K.C, K.D))
    sa2, wdc = math.sin(pv["alpha"]) ** 2, pv["W"] * pv["d"] * math.cos(pv["alpha"])

    def updfcn(tt, x, u, params):
        s, c = math.sin(x[1]), math.cos(x[1])
        M, Dd = params.get("M", pv["M"]), params.get("D", pv["D"])
        F = ov["F"] + u[0]                      # u = δF, in deviation variables
        return [x[2], x[3],
                (F * c - pv["k_z"] * x[2] * c - ov["F_L"] * s * s - pv["B"] - Dd * x[2]
                 - pv["W"] * sa2) / M,
                (-pv["k_r"] * x[3] - pv["k_theta"] * s - F * pv["b"] - Dd * x[3] - wdc)
                / pv["J"]]
    plant = control.nlsys(updfcn, lambda tt, x, u, params: [x[0] - pv["b"] * math.sin(x[1]) - ybar],
                          inputs=["dF"], outputs=["dy"], states=4, name="plant")
    kss = control.ss(A, B, C, D, inputs=["r", "dy"], outputs=["dF"], name="K")
    loop = control.interconnect([plant, kss], inputs=["r"], outputs=["dy"])
    X0 = np.concatenate([x0[:4], np.zeros(3)])

    def run(i: int) -> float:
        res = control.input_output_response(loop, t, np.ones_like(t), X0,
                                            params={"M": MD[i, 0], "D": MD[i, 1]},
                                            solve_ivp_kwargs={"rtol": RTOL, "atol": ATOL})
        return float(res.outputs[-1])
    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python", default=sys.executable,
                    help="the interpreter that runs the CLI command (e.g. a virtualenv's); "
                         "it needs setpoint's dependencies")
    python = ap.parse_args().python
    model = setpoint.load_model(ROOT / "examples" / "rov.toml")
    op = find_operating_point(model)
    K = ctl.from_model(model)
    pv = {p.name: v for p, v in op.parameter_values.items()}
    ov = op.values
    ybar = float(ov["z"] - pv["b"] * math.sin(ov["theta"]))
    t = np.linspace(0.0, T_FINAL, POINTS)
    rng = np.random.default_rng(0)
    MD = np.column_stack([pv["M"] * (1 + rng.uniform(-0.2, 0.2, SAMPLES)),
                          pv["D"] * (1 + rng.uniform(-0.2, 0.2, SAMPLES))])
    sets = [{"M": m, "D": d} for m, d in MD]
    x0 = np.array([ov["z"], ov["theta"], 0.0, 0.0, 0.0, 0.0, 0.0])
    print(f"ROV closed loop: {K.order + 4} states, {T_FINAL:g} s, {POINTS} points, "
          f"rtol {RTOL:g}, atol {ATOL:g}; Monte Carlo {SAMPLES} samples, M and D ±20 %\n")
    rows = []

    # ---- the CLI command, end to end, against python-control.  The machine's speed
    # drifts by up to 2x within minutes here, so each cold run is paired with
    # python-control runs right before and right after it, and the goal is judged on
    # the pairs' median ratio (the separate figures below are each the best of their
    # repeats).
    pc_run = python_control_loop(pv, ov, K, ybar, t, x0, MD)
    pc_run(0)                                     # python-control's own first-call costs
    cmd = [python, "-m", "setpoint", "sweep", str(ROOT / "examples" / "rov.toml"),
           "--closed-loop", "--samples", str(SAMPLES), "--perturb", "M=0.2", "--perturb",
           "D=0.2", "--json"]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    walls = {}
    start_s = bare_start(python)
    # What `pip install .` leaves behind: byte-compiled modules (with
    # PYTHONDONTWRITEBYTECODE set, each run would otherwise recompile the sources).
    compileall.compile_dir(str(ROOT / "src" / "setpoint"), quiet=1)

    def command() -> tuple[float, dict]:
        t0 = time.perf_counter()
        res = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
        return time.perf_counter() - t0, json.loads(res.stdout)

    # Cold: an empty cache (the C compiler runs, SymPy derives the model); warm: the
    # same command again (the compiled library and the stored plan are reused, as on
    # any second sweep of a model).
    cli_docs, pairs = {}, []
    sample = iter(range(1, SAMPLES))

    def pc_per_run(n: int) -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            pc_run(next(sample))
        return (time.perf_counter() - t0) / n

    for i in range(COLD_PAIRS):
        before = pc_per_run(PAIR_PC_RUNS)
        with tempfile.TemporaryDirectory() as cache:
            env["SETPOINT_CACHE"] = cache
            wall, doc = command()
        pairs.append((wall, (before + pc_per_run(PAIR_PC_RUNS)) / 2))
        if wall <= min(w for w, _ in pairs):
            cli_docs["cold cache"] = doc
    walls["cold cache"] = min(w for w, _ in pairs)
    with tempfile.TemporaryDirectory() as cache:
        env["SETPOINT_CACHE"] = cache
        command()
        warm = [command() for _ in range(3)]
    walls["warm cache"], cli_docs["warm cache"] = min(warm, key=lambda r: r[0])
    pair_ratios = sorted(pc * SAMPLES / w for w, pc in pairs)

    # ---- plain C
    with tempfile.TemporaryDirectory() as tmp:
        lib = plain_c(Path(tmp))
        base = Par(pv["M"], pv["J"], pv["B"], pv["b"], pv["k_z"], pv["k_r"], pv["k_theta"],
                   pv["D"], pv["W"], pv["alpha"], pv["d"], ov["F_L"], ov["F"], ybar, 1.0)
        base.A[:] = list(K.A.ravel())
        base.Bk[:] = list(K.B.ravel())
        base.C[:] = list(K.C.ravel())
        base.Dk[:] = list(K.D.ravel())
        out = np.zeros((SAMPLES, POINTS, 7))
        one = np.array([[pv["M"], pv["D"]]] * 200)
        c_single = min(lib.batch(200, ptr(one), ctypes.byref(base), ptr(x0), POINTS, ptr(t),
                                 ctypes.c_double(RTOL), ctypes.c_double(ATOL), ptr(out))
                       for _ in range(3)) / 200
        c_batch = min(lib.batch(SAMPLES, ptr(np.ascontiguousarray(MD)), ctypes.byref(base),
                                ptr(x0), POINTS, ptr(t), ctypes.c_double(RTOL),
                                ctypes.c_double(ATOL), ptr(out)) for _ in range(3))
        c_y1000 = out[:, -1, 0] - pv["b"] * np.sin(out[:, -1, 1])

    # ---- setpoint compiled core
    simulate_closed_loop(op, K, reference=1.0, t_final=T_FINAL, points=POINTS, rtol=RTOL,
                         atol=ATOL)                                  # compile / load once
    sp_single = best(lambda: [simulate_closed_loop(op, K, reference=1.0, t_final=T_FINAL,
                                                   points=POINTS, rtol=RTOL, atol=ATOL)
                              for _ in range(50)], 3) / 50
    stats1, stats2 = {}, {}
    runs = closed_loop_batch(op, K, parameter_sets=sets, reference=1.0, t_final=T_FINAL,
                             points=POINTS, rtol=RTOL, atol=ATOL, threads=1, stats=stats1)
    sp_batch1 = min(stats1["batch_s"], best(lambda: closed_loop_batch(
        op, K, parameter_sets=sets, reference=1.0, t_final=T_FINAL, points=POINTS, rtol=RTOL,
        atol=ATOL, threads=1), 2))
    closed_loop_batch(op, K, parameter_sets=sets, reference=1.0, t_final=T_FINAL,
                      points=POINTS, rtol=RTOL, atol=ATOL, stats=stats2)
    sp_batchN = stats2["batch_s"]
    sp_y = np.array([r.outputs["y"][-1] for r in runs])
    agree = float(np.max(np.abs(sp_y - c_y1000)))

    # ---- SciPy
    from scipy.integrate import solve_ivp
    A, B, C, D = (np.asarray(m) for m in (K.A, K.B, K.C, K.D))
    Mn, Dn = pv["M"], pv["D"]
    sa2, wdc = math.sin(pv["alpha"]) ** 2, pv["W"] * pv["d"] * math.cos(pv["alpha"])

    def rhs_math(tt, x, M=Mn, Dd=Dn):
        s, c = math.sin(x[1]), math.cos(x[1])
        e1 = x[0] - pv["b"] * s - ybar
        xk = x[4:]
        F = ov["F"] + C[0, 0] * xk[0] + C[0, 1] * xk[1] + C[0, 2] * xk[2] + D[0, 0] + D[0, 1] * e1
        dxk = A @ xk + B[:, 0] + B[:, 1] * e1
        return [x[2], x[3],
                (F * c - pv["k_z"] * x[2] * c - ov["F_L"] * s * s - pv["B"] - Dd * x[2]
                 - pv["W"] * sa2) / M,
                (-pv["k_r"] * x[3] - pv["k_theta"] * s - F * pv["b"] - Dd * x[3] - wdc)
                / pv["J"], *dxk]
    sc_single = best(lambda: solve_ivp(rhs_math, (0, T_FINAL), x0, t_eval=t, rtol=RTOL,
                                       atol=ATOL), 3)

    def rhs_vec(tt, X):
        X = X.reshape(SAMPLES, 7)
        s, c = np.sin(X[:, 1]), np.cos(X[:, 1])
        e1 = X[:, 0] - pv["b"] * s - ybar
        xk = X[:, 4:]
        F = ov["F"] + xk @ C[0] + D[0, 0] + D[0, 1] * e1
        out = np.empty_like(X)
        out[:, 0], out[:, 1] = X[:, 2], X[:, 3]
        out[:, 2] = (F * c - pv["k_z"] * X[:, 2] * c - ov["F_L"] * s * s - pv["B"]
                     - MD[:, 1] * X[:, 2] - pv["W"] * sa2) / MD[:, 0]
        out[:, 3] = (-pv["k_r"] * X[:, 3] - pv["k_theta"] * s - F * pv["b"]
                     - MD[:, 1] * X[:, 3] - wdc) / pv["J"]
        out[:, 4:] = xk @ A.T + B[:, 0] + np.outer(e1, B[:, 1])
        return out.ravel()
    sc_stacked = best(lambda: solve_ivp(rhs_vec, (0, T_FINAL), np.tile(x0, SAMPLES), t_eval=t,
                                        rtol=RTOL, atol=ATOL), 1)

    PC_RUNS = 20
    pc_y = np.empty(PC_RUNS)
    t0 = time.perf_counter()
    for i in range(PC_RUNS):
        pc_y[i] = pc_run(i)
    pc_single = (time.perf_counter() - t0) / PC_RUNS
    pc_agree = float(np.max(np.abs(pc_y - (sp_y[:PC_RUNS] - ybar))))

    ms = 1e3
    print(f"{'one run':<44}{'per run':>12}")
    for name, v in [("plain C Dormand-Prince (compiled here)", c_single),
                    ("setpoint simulate_closed_loop (Python API)", sp_single),
                    ("SciPy solve_ivp, math RHS", sc_single),
                    ("python-control input_output_response", pc_single)]:
        print(f"  {name:<42}{v * ms:>9.3f} ms")
        rows.append((name, v))
    print(f"\n{f'{SAMPLES}-sample Monte Carlo':<44}{'total':>12}{'per run':>12}")
    print(f"  (the command runs under {python}: bare start-up {start_s * ms:.0f} ms; "
          f"{sys.executable}: {bare_start(sys.executable) * ms:.0f} ms)")
    for name, v in [("plain C loop, 1 thread", c_batch),
                    ("setpoint batch, 1 thread", sp_batch1),
                    ("setpoint batch, all cores", sp_batchN),
                    ("SciPy solve_ivp, all samples stacked", sc_stacked),
                    ("python-control (20 runs extrapolated)", pc_single * SAMPLES),
                    ("CLI command, cold cache (start-up+compile)", walls["cold cache"]),
                    ("CLI command, warm cache", walls["warm cache"])]:
        print(f"  {name:<42}{v:>10.3f} s{v / SAMPLES * ms:>9.3f} ms")
    print("\nratios")
    print(f"  setpoint batch / plain C, per run, 1 thread:   {sp_batch1 / c_batch:6.2f}  (goal <= 2)")
    print(f"  setpoint batch (all cores) / plain C (1 thread): {sp_batchN / c_batch:6.2f}")
    print(f"  setpoint single run (Python API) / plain C:     {sp_single / c_single:6.2f}")
    print(f"  python-control / CLI command, cold cache, paired: median "
          f"{pair_ratios[len(pair_ratios) // 2]:.0f}x (goal >= 200); each pair: "
          + ", ".join(f"{w:.3f} s against {pc * 1e3:.0f} ms/run ({pc * SAMPLES / w:.0f}x)"
                      for w, pc in pairs))
    print(f"  python-control / CLI command, cold cache, best of each: "
          f"{pc_single * SAMPLES / walls['cold cache']:5.0f}x")
    print(f"  python-control / CLI command, warm cache:   {pc_single * SAMPLES / walls['warm cache']:8.0f}x")
    print(f"  SciPy stacked / setpoint batch (all cores): {sc_stacked / sp_batchN:8.1f}x")
    warm = cli_docs["warm cache"]
    print(f"  CLI sweep's own elapsed_s (batch, all cores) / plain C (1 thread): "
          f"{warm['elapsed_s'] / c_batch:5.2f}")
    # the command's runs are the API's: same samples (seed 0), same figures
    if cli_docs["cold cache"]["runs"] != warm["runs"]:
        raise SystemExit("the cold and the warm CLI runs differ")
    print(f"  CLI: {warm['finished']} runs, {warm['failed']} failed, {warm['meets']} meet R1 "
          f"(cold and warm identical)")
    print(f"\nagreement: max |y(30) setpoint - plain C| over the samples = {agree:.2e}; "
          f"max |δy(30) setpoint - python-control| over its {PC_RUNS} samples = "
          f"{pc_agree:.2e} (python-control's RK45 at the same tolerances)")


if __name__ == "__main__":
    main()
