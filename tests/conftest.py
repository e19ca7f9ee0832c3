import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import settings

# CI must not fail on an example nobody has seen before: there the search is
# derandomized (the same examples every run); locally it keeps exploring.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run_cli(*args, cwd=None, input=None, timeout=300):
    """Run the real entry point (python -m setpoint) with this checkout's sources."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "setpoint", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, env=env,
                          input=input, timeout=timeout)


def on_terminal(*args, timeout=300) -> tuple[int, str]:
    """Run the CLI with a pseudo-terminal as its stdout and stderr; its exit code and
    everything it wrote there."""
    import pty
    import select
    master, slave = pty.openpty()
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen([sys.executable, "-m", "setpoint", *map(str, args)], env=env, cwd=ROOT,
                            stdin=subprocess.DEVNULL, stdout=slave, stderr=slave)
    os.close(slave)
    chunks = []
    try:
        while True:
            ready, _, _ = select.select([master], [], [], timeout)
            if not ready:
                proc.kill()
                pytest.fail(f"setpoint {' '.join(map(str, args))} ran past {timeout} s")
            try:
                data = os.read(master, 65536)
            except OSError:          # the child closed its side (Linux: EIO)
                break
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(master)
    return proc.wait(timeout=timeout), b"".join(chunks).decode("utf-8", "replace")


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def write_model(tmp_path):
    def write(text: str, name: str = "model.toml") -> Path:
        p = tmp_path / name
        p.write_text(text)
        return p
    return write


@pytest.fixture(scope="module")
def rov_closed_loop():
    """The ROV's closed-loop batch plan with the exam's controller and what each of
    its runs reports (the step figures of y for a 1 m step, the model's requirements)."""
    import setpoint
    from setpoint import controller as ctl
    from setpoint.equilibrium import find_operating_point
    from setpoint.sim import api, study
    model = setpoint.load_model(EXAMPLES / "rov.toml")
    op = find_operating_point(model)
    K = ctl.from_model(model)
    plan = api.closed_loop_plan(op, K)
    from setpoint.workflow import step_signals
    out, ybar, u, ubar = step_signals(model, op, K)
    report = study.Report(True, out, ybar, 1.0, model.sections.requirements, u, ubar)
    return plan, report


def pytest_collection_modifyitems(config, items):
    """Tests marked ``long`` (tens of minutes of CPU: the 20,000-case fuzz) run only when
    ``-m`` names them (``sh scripts/test.sh -m long``), so the whole suite, the README's
    test command, stays within its ten minutes on 2 cores."""
    if "long" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="long: run it with -m long")
    for item in items:
        if item.get_closest_marker("long"):
            item.add_marker(skip)


def pytest_itemcollected(item):
    """The ``cli``, ``octave``, ``latex`` and ``browser`` marks, read from the test's code
    by the rule of tests/marks.py (tested in tests/test_marks.py).  A test that starts
    another program (the CLI in a subprocess, Octave, pdflatex, Chromium) is ``slow``
    too: each start costs a second or more, and the fast loop, -m "not slow", stays
    in-process."""
    from .marks import PROGRAM_MARKS, marks_of_item
    have = {m.name for m in item.iter_markers()}
    found = marks_of_item(item) | (have & PROGRAM_MARKS)
    if found & PROGRAM_MARKS:
        found.add("slow")
    for name in sorted(found - have):
        item.add_marker(name)
