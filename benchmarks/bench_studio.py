"""Drag → redraw latency of `setpoint studio` on the ROV, in a headless Chromium.

The goal (issue 13): a drag updates the linear views in under 50 ms and the
nonlinear step in under 200 ms, measured from the browser's event to the redraw.
The page stamps each answer it draws (window.studioTimings: the pointer event's
timeStamp, the answer of /api/linear received, the linear views drawn, the
nonlinear step drawn; performance.now() milliseconds) and this script reads them.
Each move is one event, far enough apart that requests do not queue.

Usage: python benchmarks/bench_studio.py [moves]     (chromium and chromedriver needed)
"""

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOALS = {"linear": 50.0, "nonlinear": 200.0}


def _studio(model: Path) -> tuple[subprocess.Popen, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.Popen([sys.executable, "-m", "setpoint", "studio", str(model),
                             "--no-browser"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env=env)
    return proc, proc.stdout.readline().strip()


def _driver():
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service
    opts = Options()
    opts.binary_location = shutil.which("chromium")
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1700,1150"):
        opts.add_argument(a)
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)


def _wait(d, n):
    t0 = time.time()
    while time.time() - t0 < 60:
        if d.execute_script("const S = window.studio; return S && !S.inflight && !S.pending "
                            "&& window.studioTimings.length") >= n:
            return
        time.sleep(0.02)
    raise RuntimeError("the page did not answer")


def _moves(d, element, x, y, steps):
    """One pointer event per step; each waits for its redraw."""
    from selenium.webdriver.common.action_chains import ActionChains
    w, h = element.size["width"], element.size["height"]
    ActionChains(d, duration=0).move_to_element_with_offset(
        element, int(x - w / 2), int(y - h / 2)).click_and_hold().perform()
    for dx, dy in steps:
        n = d.execute_script("return window.studioTimings.length")
        ActionChains(d, duration=0).move_by_offset(dx, dy).perform()
        _wait(d, n + 1)
    ActionChains(d, duration=0).release().perform()
    _wait(d, 1)


def _report(label, rows):
    print(f"{label}: {len(rows)} drags")
    for key, goal in GOALS.items():
        v = sorted(r[key] - r["event"] for r in rows)
        p90 = v[int(0.9 * (len(v) - 1))]
        print(f"  event → {key} drawn: median {statistics.median(v):6.1f} ms, p90 {p90:6.1f}, "
              f"max {v[-1]:6.1f}  (goal < {goal:g} ms: {'met' if p90 < goal else 'NOT met'} at p90)")
    rt = [r["received"] - r["event"] for r in rows]
    print(f"  of which the /api/linear round trip: median {statistics.median(rt):6.1f} ms")


def _server_side(model: Path, moves: int) -> None:
    """The engine's share, in this process: wall and CPU time per answer (CPU time is
    what an idle machine's wall time would be, near enough)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    sys.path.insert(0, str(ROOT / "src"))
    from setpoint.studio.engine import Loop
    loop = Loop.open(str(model))
    rows = {"views (gain moved)": [], "views (zero moved)": [], "steps": []}
    for i in range(moves):
        k = 1 + 0.01 * (i % 2 + 1)
        for label, call in (
                ("views (gain moved)", lambda: loop.views(loop.start.scaled(k))),
                ("views (zero moved)", lambda: loop.views(type(loop.start)(
                    tuple(z * k for z in loop.start.zeros), loop.start.poles, loop.start.gain))),
                ("steps", lambda: loop.steps(loop.start.scaled(k), loop.amplitude))):
            w, c = time.perf_counter(), time.process_time()
            call()
            rows[label].append((1e3 * (time.perf_counter() - w), 1e3 * (time.process_time() - c)))
    print("engine, in process:")
    for label, r in rows.items():
        print(f"  {label:20s} wall median {statistics.median(x for x, _ in r):6.1f} ms, "
              f"CPU median {statistics.median(y for _, y in r):6.1f} ms")


def main():
    moves = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    with tempfile.TemporaryDirectory() as tmp:
        model = Path(tmp) / "rov.toml"
        model.write_text((ROOT / "examples" / "rov.toml").read_text())
        proc, url = _studio(model)
        d = _driver()
        try:
            d.get(url)
            _wait(d, 1)
            print(f"load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
            over = d.find_element("css selector", "#bode-mag .u-over")
            n0 = d.execute_script("return window.studioTimings.length")
            _moves(d, over, 30, 30, [(0, 1), (0, -1)] * (moves // 2))
            gain = d.execute_script("return window.studioTimings.slice(arguments[0])", n0)
            canvas = d.find_element("id", "pzmap")
            x, y = d.execute_script(
                "const h = window.studioViews.pzmap.handles.find(h => h.type === 'root' && "
                "h.list === 'zeros' && !window.studio.ctl.zeros[h.index][1]); return [h.px, h.py]")
            n1 = d.execute_script("return window.studioTimings.length")
            _moves(d, canvas, x, y, [(-1, 0), (1, 0)] * (moves // 2))
            zero = d.execute_script("return window.studioTimings.slice(arguments[0])", n1)
        finally:
            d.quit()
            proc.terminate()
            proc.wait(timeout=30)
        _report("gain on the Bode magnitude", [r for r in gain if "nonlinear" in r])
        _report("a zero of C(s) on the pole-zero map", [r for r in zero if "nonlinear" in r])
        _server_side(model, moves)


if __name__ == "__main__":
    main()
