"""Scale benchmark (issue 15): how time and peak memory grow with the model and the study.

One run measures, each command in its own process (peak resident memory from
getrusage, wall time around the command):

- a chain of N masses with cubic springs (benchmarks/chain.py) for 4, 20, 80 and
  200 states: `setpoint analyze`, `setpoint simulate` (open loop, a force step)
  and a 1000-run Monte Carlo `setpoint sweep`; beside them SciPy's solve_ivp
  (RK45, the same tolerances) on the same chain with a hand-written vectorized
  right-hand side, one run and 1000 runs (extrapolated from 20);
- the ROV closed loop (examples/rov.toml) swept with 10³, 10⁴, 10⁵ and 10⁶
  samples (--skip-million leaves out the last, ~10 minutes on 2 cores);
- the batch's per-run cost against a plain C Dormand–Prince loop
  (benchmarks/bench_sim.py's, compiled here) on one thread, and the throughput on
  two local threads against one (and against plain C on two threads: what the
  machine's cores give);
- the same with a busy loop pinned to one core (another process holding it);
- a local Dask cluster of 2 worker processes against 1;
- `setpoint analyze` of the chain of 5, 10, 20 and 40 masses.

For each series it prints the exponent of a log-log fit (1: linear growth, 0:
flat).  Goals: 10⁶ ROV samples under 500 MB peak; the batch within 1.5× plain C
per run; 2 threads at least 1.8× one.  On a machine shared with other work the
times are noisy (run it `nice`d when the machine is quiet, and say so).

    PYTHONPATH=src python benchmarks/bench_scale.py [--skip-million] [--quick]
        [--only batch|busy|dask|analyze|chain|rov ...]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_sim  # noqa: E402  (the plain C loop: reused, not copied)
from chain import chain_model  # noqa: E402

RTOL, ATOL = 1e-6, 1e-9
# VmHWM (Linux): the command's own high-water mark; getrusage's ru_maxrss would also
# count this script's memory at the fork (Linux keeps the pre-exec figure).
_PEAK = ("import re, resource, sys\n"
         "from setpoint.cli import main\n"
         "code = main(sys.argv[1:])\n"
         "sys.stdout.flush()\n"
         "u = resource.getrusage(resource.RUSAGE_SELF)\n"
         "hwm = int(re.search(r'VmHWM:\\s*(\\d+)', open('/proc/self/status').read()).group(1))\n"
         "sys.stderr.write('\\nPEAK_KB=%d CPU_S=%.3f\\n' % (hwm, u.ru_utime + u.ru_stime))\n"
         "sys.exit(code)\n")


def command(*args, out: Path | None = None, cache: str) -> tuple[float, float, str, float]:
    """Wall seconds, peak MB, stdout (or "" when it went to ``out``) and CPU seconds
    (user + system: what other processes on the machine disturb least) of one CLI run."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), SETPOINT_CACHE=cache)
    t0 = time.perf_counter()
    with (open(out, "w") if out else open(os.devnull, "w")) as sink:
        res = subprocess.run([sys.executable, "-c", _PEAK, *map(str, args)], env=env,
                             stdout=subprocess.PIPE if out is None else sink,
                             stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if res.returncode not in (0, 1):
        raise RuntimeError(f"setpoint {' '.join(map(str, args))}: exit {res.returncode}\n"
                           + res.stderr[-2000:])
    tail = res.stderr.rsplit("PEAK_KB=", 1)[1].split()
    return wall, int(tail[0]) / 1024, res.stdout or "", float(tail[1].split("=")[1])


def tail_keys(path: Path) -> dict:
    """The sweep document's closing keys, read from the end of a (large) file."""
    with open(path, "rb") as f:
        f.seek(max(0, path.stat().st_size - 4096))
        text = f.read().decode("utf-8", "replace")
    return json.loads("{" + text[text.rindex("]") + 3:])


def exponent(xs, ys) -> float:
    """The slope of log y against log x (least squares)."""
    lx, ly = np.log(np.asarray(xs, float)), np.log(np.maximum(np.asarray(ys, float), 1e-9))
    return float(np.polyfit(lx, ly, 1)[0])


def chain_rhs(n: int, k=4.0, kc=0.5, c=0.3, m=1.0):
    """The chain's right-hand side for solve_ivp, vectorized by hand."""
    def f(t, z):
        x, v = z[:n], z[n:]
        d = np.diff(np.concatenate(([0.0], x)))          # stretch of each spring
        s = k * d + kc * d ** 3                           # its force
        force = -s + np.concatenate((s[1:], [1.0 if t >= 1.0 else 0.0]))
        return np.concatenate((v, (force - c * v) / m))
    return f


def scipy_chain(n: int, runs: int) -> float:
    """CPU seconds for ``runs`` solve_ivp runs of the n-mass chain (20 timed, scaled;
    CPU, not wall: other processes on a shared machine move wall times tenfold)."""
    from scipy.integrate import solve_ivp
    f = chain_rhs(n)
    t = np.linspace(0.0, 20.0, 1001)
    timed = min(runs, 20)
    t0 = time.process_time()
    for _ in range(timed):
        solve_ivp(f, (0.0, 20.0), np.zeros(2 * n), method="RK45", t_eval=t, rtol=RTOL,
                  atol=ATOL)
    return (time.process_time() - t0) / timed * runs


def chain_series(sizes, cache: str, tmp: Path) -> None:
    print("chain of masses (cubic springs): time [s] and peak memory [MB]")
    print("  (wall / CPU seconds, peak MB; batch/run: the sweep's elapsed_s per run)")
    print(f"{'states':>7} {'analyze':>22} {'simulate':>22} {'sweep 1000':>22} "
          f"{'batch/run':>10} {'solve_ivp 1':>12} {'solve_ivp 1000':>15} (CPU)")
    rows = []
    for states in sizes:
        model = tmp / f"chain{states}.toml"
        model.write_text(chain_model(states // 2))
        an = command("analyze", model, cache=cache)
        si = command("simulate", model, "--rtol", RTOL, "--atol", ATOL, "--json", cache=cache)
        out = tmp / "chain-sweep.json"
        sw = command("sweep", model, "--samples", 1000, "--perturb", "k=0.1", "--perturb",
                     "c=0.1", "--rtol", RTOL, "--atol", ATOL, "--json", out=out, cache=cache)
        batch = tail_keys(out)["elapsed_s"]
        one, many = scipy_chain(states // 2, 1), scipy_chain(states // 2, 1000)
        rows.append((states, an, si, sw, batch, one, many))
        cells = " ".join(f"{c[0]:>7.1f}/{c[3]:<6.1f} {c[1]:>4.0f} MB" for c in (an, si, sw))
        print(f"{states:>7} {cells} {batch / 1000 * 1e3:>7.3f} ms {one:>10.3f} s "
              f"{many:>13.1f} s", flush=True)
    xs = [r[0] for r in rows]
    print("  growth exponent (log-log fit over states): "
          f"analyze CPU {exponent(xs, [r[1][3] for r in rows]):.2f}, "
          f"simulate CPU {exponent(xs, [r[2][3] for r in rows]):.2f}, "
          f"sweep batch {exponent(xs, [r[4] for r in rows]):.2f}, "
          f"solve_ivp {exponent(xs, [r[5] for r in rows]):.2f}; "
          f"sweep peak memory {exponent(xs, [r[3][1] for r in rows]):.2f}\n")


ROV = ROOT / "examples" / "rov.toml"
ROV_MC = ("--closed-loop", "--perturb", "M=0.2", "--perturb", "D=0.2")


def rov_series(samples, cache: str, tmp: Path) -> None:
    print("ROV closed loop Monte Carlo (--json streamed to a file): time, peak memory")
    print(f"{'samples':>9} {'wall':>9} {'batch':>9} {'per run':>9} {'peak':>9} {'JSON':>9} "
          f"{'CPU/run':>11}")
    rows = []
    for n in samples:
        out = tmp / "rov-sweep.json"
        wall, peak, _, cpu = command("sweep", ROV, *ROV_MC, "--samples", n, "--json", out=out,
                                     cache=cache)
        tail = tail_keys(out)
        size = out.stat().st_size / 2**20
        out.unlink()
        rows.append((n, wall, tail["elapsed_s"], peak, cpu))
        print(f"{n:>9} {wall:>8.1f}s {tail['elapsed_s']:>8.1f}s "
              f"{tail['elapsed_s'] / n * 1e3:>6.3f} ms {peak:>6.0f} MB {size:>6.0f} MB "
              f"{cpu / n * 1e3:>8.3f} ms", flush=True)
    xs = [r[0] for r in rows]
    print(f"  growth exponent over samples: batch time {exponent(xs, [r[2] for r in rows]):.2f}, "
          f"CPU {exponent(xs, [r[4] for r in rows]):.2f}, "
          f"peak memory {exponent(xs, [r[3] for r in rows]):.2f}")
    if rows[-1][0] >= 10**6:
        print(f"  goal 10⁶ samples under 500 MB peak: {rows[-1][3]:.0f} MB "
              f"({'met' if rows[-1][3] < 500 else 'NOT met'})")
    print()


def _rov():
    import setpoint
    from setpoint import controller as ctl
    from setpoint.equilibrium import find_operating_point
    model = setpoint.load_model(ROV)
    op = find_operating_point(model)
    return model, op, ctl.from_model(model)


def _rov_inputs(op, K, n: int = 1000, points: int = 1001):
    """bench_sim's plain C loop and its arguments for an n-run ROV Monte Carlo."""
    pv = {p.name: v for p, v in op.parameter_values.items()}
    ov = op.values
    ybar = float(ov["z"] - pv["b"] * math.sin(ov["theta"]))
    t = np.linspace(0.0, 30.0, points)
    rng = np.random.default_rng(0)
    MD = np.column_stack([pv["M"] * (1 + rng.uniform(-0.2, 0.2, n)),
                          pv["D"] * (1 + rng.uniform(-0.2, 0.2, n))])
    x0 = np.array([ov["z"], ov["theta"], 0.0, 0.0, 0.0, 0.0, 0.0])
    base = bench_sim.Par(pv["M"], pv["J"], pv["B"], pv["b"], pv["k_z"], pv["k_r"],
                         pv["k_theta"], pv["D"], pv["W"], pv["alpha"], pv["d"], ov["F_L"],
                         ov["F"], ybar, 1.0)
    base.A[:] = list(K.A.ravel())
    base.Bk[:] = list(K.B.ravel())
    base.C[:] = list(K.C.ravel())
    base.Dk[:] = list(K.D.ravel())
    return MD, base, x0, t


def plain_c_per_run(op, K, threads: int = 1) -> tuple[float, float]:
    """Wall and CPU seconds per run of bench_sim's plain C loop on a 1000-run ROV
    Monte Carlo (median of 3), on ``threads`` threads each taking an equal share:
    with 2, what the machine's two cores give plain C (the ceiling of any batch)."""
    import threading
    n = 1000
    MD, base, x0, t = _rov_inputs(op, K, n)
    with tempfile.TemporaryDirectory() as tmp:
        lib = bench_sim.plain_c(Path(tmp))
        out = np.zeros((n, t.size, 7))
        bounds = np.linspace(0, n, threads + 1).astype(int)

        def part(j):
            a, b = bounds[j], bounds[j + 1]
            lib.batch(int(b - a), bench_sim.ptr(np.ascontiguousarray(MD[a:b])),
                      ctypes.byref(base), bench_sim.ptr(x0), t.size, bench_sim.ptr(t),
                      ctypes.c_double(RTOL), ctypes.c_double(ATOL),
                      bench_sim.ptr(out[a:b]))
        times = []
        for _ in range(3):
            w0, c0 = time.perf_counter(), time.process_time()
            pool = [threading.Thread(target=part, args=(j,)) for j in range(threads)]
            for th in pool:
                th.start()
            for th in pool:
                th.join()
            times.append(((time.perf_counter() - w0) / n, (time.process_time() - c0) / n))
        return _median(times)


def _median(pairs):
    return tuple(float(np.median([p[k] for p in pairs])) for k in range(len(pairs[0])))


def _rov_study(runs: int):
    from setpoint.sim import api, study
    from setpoint.workflow import step_signals
    model, op, K = _rov()
    plan = api.closed_loop_plan(op, K)
    out, ybar, u, ubar = step_signals(model, op, K)
    report = study.Report(True, out, ybar, 1.0, model.sections.requirements, u, ubar)
    mc = study.monte_carlo({"M": 1000.0, "D": 100.0}, {"M": 0.2, "D": 0.2}, runs, 0)
    return plan, report, mc


def setpoint_per_run(model, op, K, threads: int, runs: int = 1000) -> tuple[float, float]:
    """Wall and CPU seconds per run of setpoint's chunked batch (summaries included)
    on the same Monte Carlo, in this process (median of 3)."""
    from setpoint.sim.core import Options
    from setpoint.sim.pipeline import LocalStream
    from setpoint.sim.plan import grid
    plan, report, mc = _rov_study(runs)
    t = grid(30.0, None, 1001)
    times = []
    for _ in range(3):
        w0, c0 = time.perf_counter(), time.process_time()
        for _chunk in LocalStream(plan, mc, {}, t, Options(rtol=RTOL, atol=ATOL), report,
                                  threads=threads):
            pass
        times.append(((time.perf_counter() - w0) / runs, (time.process_time() - c0) / runs))
    return _median(times)


def batch_against_c(cache: str) -> None:
    print(f"ROV 1000-run batch (summaries included) against plain C, per run "
          f"(median of 3; load {os.getloadavg()[0]:.1f})")
    model, op, K = _rov()
    c_wall, c_cpu = plain_c_per_run(op, K)
    c2_wall, _ = plain_c_per_run(op, K, threads=2)
    one, two = setpoint_per_run(model, op, K, 1), setpoint_per_run(model, op, K, 2)
    cli = []
    for _ in range(3):
        text = command("sweep", ROV, *ROV_MC, "--samples", 1000, cache=cache)[2]
        cli.append(float(re.search(r"batch ([0-9.]+) s", text).group(1)) / 1000)
    print(f"  plain C: {c_wall * 1e3:.3f} ms wall, {c_cpu * 1e3:.3f} ms CPU; on 2 threads "
          f"{c2_wall * 1e3:.3f} ms wall: {c_wall / c2_wall:.2f}× (what the 2 cores give)")
    print(f"  setpoint, 1 thread: {one[0] * 1e3:.3f} ms wall, {one[1] * 1e3:.3f} ms CPU: "
          f"{one[1] / c_cpu:.2f}× plain C in CPU, {one[0] / c_wall:.2f}× in wall (goal ≤ 1.5×)")
    print(f"  setpoint, 2 threads: {two[0] * 1e3:.3f} ms wall: throughput {one[0] / two[0]:.2f}× "
          f"one thread, {two[0] / c2_wall:.2f}× plain C on 2 threads; CPU "
          f"{two[1] * 1e3:.3f} ms a run")
    print(f"  the CLI's sweep --samples 1000 (every core): elapsed_s "
          f"{float(np.median(cli)) * 1e3:.3f} ms a run (median of 3)\n")


def busy_core() -> None:
    """The batch while another process holds a core: a busy loop pinned to CPU 1
    (`taskset -c 1 python -c 'while 1: pass'`), setpoint's batch on 1 and 2 threads
    and plain C (one thread, and two threads splitting the runs in equal halves:
    the static split that waits for its slowest half) beside it."""
    print(f"ROV 1000-run batch with a busy loop pinned to CPU 1 (median of 3; load "
          f"{os.getloadavg()[0]:.1f} before it starts)")
    model, op, K = _rov()
    loop = subprocess.Popen(["taskset", "-c", "1", sys.executable, "-c", "while 1: pass"])
    try:
        time.sleep(1.0)
        c1, c2 = plain_c_per_run(op, K)[0], plain_c_per_run(op, K, threads=2)[0]
        one, two = setpoint_per_run(model, op, K, 1)[0], setpoint_per_run(model, op, K, 2)[0]
    finally:
        loop.kill()
        loop.wait()
    print(f"  plain C: 1 thread {c1 * 1e3:.3f} ms a run, 2 threads in equal halves "
          f"{c2 * 1e3:.3f} ms ({c1 / c2:.2f}× one)")
    print(f"  setpoint: 1 thread {one * 1e3:.3f} ms ({one / c1:.2f}× plain C), 2 threads "
          f"{two * 1e3:.3f} ms ({one / two:.2f}× one thread, {two / c1:.2f}× plain C on one, "
          f"{two / c2:.2f}× plain C in halves)\n")


def dask_scaling(runs: int = 20000) -> None:
    """Throughput of a ROV Monte Carlo on a local Dask cluster of 1 and of 2 worker
    processes (one thread each), after a first study that compiles the library on
    every worker; median of 3 studies each."""
    from distributed import LocalCluster
    from setpoint.sim.core import Options
    from setpoint.sim.distributed import DaskStream
    from setpoint.sim.plan import grid
    plan, report, mc = _rov_study(runs)
    t = grid(30.0, None, 1001)
    print(f"ROV {runs}-run Monte Carlo on a local Dask cluster (median of 3; load "
          f"{os.getloadavg()[0]:.1f})")
    rate = {}
    for workers in (1, 2):
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster:
            def study() -> float:
                w0 = time.perf_counter()
                for _chunk in DaskStream(cluster.scheduler_address, plan, mc, {}, t,
                                         Options(rtol=RTOL, atol=ATOL), report):
                    pass
                return time.perf_counter() - w0
            study()                                   # every worker compiles once
            wall = float(np.median([study() for _ in range(3)]))
        rate[workers] = runs / wall
        print(f"  {workers} worker{'s' if workers > 1 else ''}: {wall:.2f} s, "
              f"{rate[workers]:.0f} runs/s")
    print(f"  2 workers: {rate[2] / rate[1]:.2f}× one worker (goal ≥ 1.8×)\n")


def chain_analyze(masses=(5, 10, 20, 40), cache: str = "", tmp: Path = Path(".")) -> None:
    """`setpoint analyze` of the chain of 5 to 40 masses (10 to 80 states), each in its
    own process: median of 3 of wall and CPU seconds."""
    print(f"setpoint analyze of the chain of masses (median of 3; load "
          f"{os.getloadavg()[0]:.1f})")
    for m in masses:
        model = tmp / f"chain-m{m}.toml"
        model.write_text(chain_model(m))
        runs = [command("analyze", model, cache=cache) for _ in range(3)]
        wall = float(np.median([r[0] for r in runs]))
        cpu = float(np.median([r[3] for r in runs]))
        print(f"  {m:>3} masses ({2 * m:>3} states): {wall:6.2f} s wall, {cpu:6.2f} s CPU")
    print()


SECTIONS = ("batch", "busy", "dask", "analyze", "chain", "rov")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-million", action="store_true",
                    help="leave out the 10⁶-sample ROV sweep")
    ap.add_argument("--quick", action="store_true",
                    help="smaller series (chain up to 80 states, ROV up to 10⁴)")
    ap.add_argument("--only", action="append", choices=SECTIONS,
                    help="run only these sections (repeatable; default: all)")
    args = ap.parse_args()
    only = set(args.only or SECTIONS)
    chains = (4, 20, 80) if args.quick else (4, 20, 80, 200)
    samples = [10**3, 10**4] if args.quick else [10**3, 10**4, 10**5] + (
        [] if args.skip_million else [10**6])
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.1f} at the start\n")
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as tmp:
        if "batch" in only:
            batch_against_c(cache)
        if "busy" in only:
            busy_core()
        if "dask" in only:
            dask_scaling()
        if "analyze" in only:
            chain_analyze(cache=cache, tmp=Path(tmp))
        if "chain" in only:
            chain_series(chains, cache, Path(tmp))
        if "rov" in only:
            rov_series(samples, cache, Path(tmp))
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
