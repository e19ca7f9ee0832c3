"""Step-figure summary of a Monte Carlo: step_metrics_batch against the scalar loop.

    PYTHONPATH=src python benchmarks/bench_metrics.py [runs] [points]

1000 second-order step responses (ζ, ωn, gain spread at random) × 1000 points
by default; prints the best of several repetitions, the ratio, and whether
every figure agrees bitwise.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from setpoint.sim.metrics import meets, meets_batch, step_metrics, step_metrics_batch
from setpoint.specs import Requirements


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(runs: int = 1000, points: int = 1000) -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 30.0, points)
    z = rng.uniform(0.2, 0.9, (runs, 1))
    wn = rng.uniform(0.5, 2.0, (runs, 1))
    wd = wn * np.sqrt(1 - z ** 2)
    DY = rng.uniform(0.9, 1.1, (runs, 1)) * (
        1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / np.sqrt(1 - z ** 2) * np.sin(wd * t)))
    req = Requirements(settling_time=10.0, overshoot=0.2)

    def scalar():
        figs = [step_metrics(t, r, 1.0) for r in DY]
        return figs, [meets(f, req) for f in figs]

    def batch():
        figs = step_metrics_batch(t, DY, 1.0)
        return figs, meets_batch(figs, req)

    batch()
    scalar()
    tb, ts = best(batch, 20), best(scalar, 3)
    (sf, sm), (bf, bm) = scalar(), batch()
    agree = all(np.array_equal(np.array([f[k] for f in sf]), bf[k], equal_nan=k != "settled")
                for k in bf) and sm == bm.tolist()
    print(f"{runs} runs x {points} points: scalar loop {1e3 * ts:.1f} ms, "
          f"batch {1e3 * tb:.2f} ms, ratio {ts / tb:.1f}x, bitwise equal: {agree}")


if __name__ == "__main__":
    main(*map(int, sys.argv[1:]))
