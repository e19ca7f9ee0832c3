"""`setpoint analyze examples/rov.toml` wall time as a ratio to `python -c "import sympy"`.

Goal (issue 2): at most 2×.  Both are run as fresh processes, alternating, and the
median of several runs is compared, so machine load affects both alike.

    python benchmarks/bench_analyze.py [--runs 7]
"""

from __future__ import annotations

import argparse
import compileall
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def wall(cmd: list[str], env: dict) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the child): CPU time is what a loaded machine
    disturbs least, wall time is what the user waits."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=ROOT)
    elapsed = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return elapsed, cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--model", default=str(ROOT / "examples" / "rov.toml"))
    args = ap.parse_args()
    # What `pip install .` leaves behind: byte-compiled modules.  (Without this, on
    # a machine with PYTHONDONTWRITEBYTECODE set, every run would recompile
    # setpoint's sources, ~60 ms that no installed copy pays.)
    compileall.compile_dir(str(ROOT / "src" / "setpoint"), quiet=1)
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    baseline_cmd = [sys.executable, "-c", "import sympy"]
    analyze_cmd = [sys.executable, "-m", "setpoint", "analyze", args.model]
    wall(baseline_cmd, env)  # warm the OS caches for both
    wall(analyze_cmd, env)
    base, ours = [], []
    for _ in range(args.runs):
        base.append(wall(baseline_cmd, env))
        ours.append(wall(analyze_cmd, env))
    for k, label in ((0, "wall"), (1, "CPU")):
        b = statistics.median(x[k] for x in base)
        o = statistics.median(x[k] for x in ours)
        print(f"{label:>4}: python -c 'import sympy' median {b:.3f} s;  setpoint analyze "
              f"{Path(args.model).name} median {o:.3f} s;  ratio {o / b:.2f}x "
              f"(goal ≤ 2.0x: {'met' if o / b <= 2.0 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
