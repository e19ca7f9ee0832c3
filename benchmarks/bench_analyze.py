"""`setpoint analyze examples/rov.toml` wall time as a ratio to `python -c "import sympy"`.

Goal (issue 2): at most 2×.  Both are run as fresh processes, alternating, and the
median of several runs is compared, so machine load affects both alike.

    python benchmarks/bench_analyze.py [--runs 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def wall(cmd: list[str], env: dict) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=ROOT)
    return time.perf_counter() - start


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--model", default=str(ROOT / "examples" / "rov.toml"))
    args = ap.parse_args()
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
    b, o = statistics.median(base), statistics.median(ours)
    print(f"python -c 'import sympy'          median {b:.3f} s  (runs: {', '.join(f'{x:.2f}' for x in base)})")
    print(f"setpoint analyze {Path(args.model).name:<15} median {o:.3f} s  (runs: {', '.join(f'{x:.2f}' for x in ours)})")
    ratio = o / b
    print(f"ratio {ratio:.2f}x  (goal ≤ 2.0x: {'met' if ratio <= 2.0 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
