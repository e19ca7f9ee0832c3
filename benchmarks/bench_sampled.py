"""Sampled-data against continuous nonlinear verification of the ROV (issue 12's goal:
the sampled one within 3x of the continuous one).

    PYTHONPATH=src python benchmarks/bench_sampled.py

The ROV closed loop with the exam's controller, 30 s, the reference steps of a
verification (0.5, 1, 2 and 5 m), rtol 1e-6, atol 1e-9, 3001 output points: the
continuous loop (sim.closed_loop_batch) against the sampled-data loop
(sim.sampled_closed_loop_batch: the controller discretized by Tustin at Ts = 0.01,
run every sample with a zero-order hold; the integrator restarts at each of the 3000
samples).  Both warm (compiled once before timing), best of 7, one thread.  A
separate script from bench_sim.py, whose one run includes minutes of cold CLI
commands and python-control.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import setpoint  # noqa: E402
from setpoint import controller as ctl  # noqa: E402
from setpoint.equilibrium import find_operating_point  # noqa: E402
from setpoint.hardware import Hardware, Sampling  # noqa: E402
from setpoint.response import step_figures  # noqa: E402
from setpoint.sim import closed_loop_batch  # noqa: E402
from setpoint.sim.api import closed_loop_evaluator, y_bar  # noqa: E402
from setpoint.sim.sampled import discretize, sampled_closed_loop_batch, sampled_evaluator  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_sim import best  # noqa: E402  (best of n wall times)

T_FINAL, POINTS, TS, REFS = 30.0, 3001, 0.01, [0.5, 1.0, 2.0, 5.0]


def main() -> None:
    model = setpoint.load_model(ROOT / "examples" / "rov.toml")
    op = find_operating_point(model)
    K = ctl.from_model(model)
    hw = Hardware(sampling=Sampling(TS))
    law = discretize(K, TS, "tustin")

    def continuous():
        return closed_loop_batch(op, K, references=REFS, t_final=T_FINAL, points=POINTS,
                                 threads=1)

    def sampled():
        return sampled_closed_loop_batch(op, law, hw, references=REFS, t_final=T_FINAL,
                                         points=POINTS, threads=1)
    c_runs, s_runs = continuous(), sampled()          # compile both, once
    assert all(r.ok for r in c_runs) and all(r.ok for r in s_runs)
    tc, ts = best(continuous, 7), best(sampled, 7)
    gap = max(float(np.max(np.abs(c.outputs["y"] - s.trajectory.outputs["y"])))
              for c, s in zip(c_runs, s_runs))
    print(f"ROV, {len(REFS)} reference steps {REFS}, {T_FINAL:g} s, {POINTS} points, "
          f"Ts = {TS:g} ({int(T_FINAL / TS)} samples)")
    print(f"  continuous closed loop        {tc * 1e3:8.2f} ms")
    print(f"  sampled-data closed loop      {ts * 1e3:8.2f} ms")
    print(f"  ratio sampled / continuous    {ts / tc:8.2f}  (goal <= 3)")
    print(f"  max |y sampled - y continuous| over the runs: {gap:.2e} m (the cost of "
          f"sampling at {TS:g} s)")

    # a verification: the runs and their step figures, refined between output points
    # by re-reading the same run (the evaluator), as design.verify does
    ybar, ubar = y_bar(op)["y"], op.values["F"]

    def figures(runs, evaluator):
        out = []
        for r, tr in zip(REFS, runs):
            tr = getattr(tr, "trajectory", tr)
            out.append(step_figures(tr.t, tr.outputs["y"] - ybar, tr.inputs["F"] - ubar,
                                    amplitude=r, band=0.05, evaluate=evaluator(r)))
        return out

    def verify_continuous():
        return figures(continuous(), lambda r: closed_loop_evaluator(op, K, r, "y", ybar, "F"))

    def verify_sampled():
        return figures(sampled(), lambda r: sampled_evaluator(op, law, hw, r, "y", ybar, "F"))
    vc, vs = best(verify_continuous, 5), best(verify_sampled, 5)
    fc, fs = verify_continuous(), verify_sampled()
    print(f"\nverification (the runs, then their step figures refined between points)")
    print(f"  continuous                    {vc * 1e3:8.2f} ms")
    print(f"  sampled-data                  {vs * 1e3:8.2f} ms")
    print(f"  ratio sampled / continuous    {vs / vc:8.2f}  (goal <= 3)")
    print("  settling times (5 %), continuous / sampled: " + ", ".join(
        f"{a.settling_time:.3f} / {b.settling_time:.3f} s" for a, b in zip(fc, fs)))


if __name__ == "__main__":
    main()
