"""Time `setpoint design examples/rov.toml` end to end (subprocess, verification and
the nonlinear max-step search included) against the 10 s goal.

Two runs: checking the model's [controller] (the exam's C(s)), and designing a
new controller (--design).  Prints wall and CPU seconds and the ratio to the goal.
Usage: python benchmarks/bench_design.py [repeats]
"""

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOAL = 10.0


def once(args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "setpoint", "design", *args],
                       capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, r.returncode


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    model = str(ROOT / "examples" / "rov.toml")
    once([model])   # warm the compiled-simulation cache and the file cache
    print(f"load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for label, args in (("check exam C(s)", [model]), ("design (--design)", [model, "--design"])):
        runs = [once(args) for _ in range(repeats)]
        wall = min(r[0] for r in runs)
        cpu = min(r[1] for r in runs)
        codes = {r[2] for r in runs}
        print(f"{label:20s} wall {wall:6.2f} s  cpu {cpu:6.2f} s  "
              f"wall/goal {wall / GOAL:5.2f}  exit {sorted(codes)}")


if __name__ == "__main__":
    main()
