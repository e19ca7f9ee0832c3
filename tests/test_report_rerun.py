"""A report directory that setpoint wrote (it carries a manifest of its files and
their hashes) is replaced as a whole on the next run; a directory holding anything
else still needs --force, and the error names the file that blocks.  A run killed
with SIGKILL leaves the previous report whole, and the next run works."""

import json
import os
import random
import subprocess
import sys
import time

import pytest

from setpoint._files import MANIFEST, directory_blocker

from .conftest import ROOT, run_cli

SPRING = ROOT / "tests" / "plants" / "spring.toml"     # two states, no requirements


def _report(model, out, *extra):
    return run_cli("report", model, "-o", out, *extra, cwd=out.parent, timeout=300)


def _manifest(out) -> dict:
    return json.loads((out / MANIFEST).read_text())["files"]


def _leftovers(parent, out) -> list[str]:
    """Temporary directories beside the report and temporary files in it."""
    beside = [n for n in os.listdir(parent) if n.startswith(f".{out.name}.")]
    inside = [str(p) for p in out.rglob("*.tmp")] if out.exists() else []
    return beside + inside


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A report setpoint wrote, and the model it came from."""
    root = tmp_path_factory.mktemp("rerun")
    model = SPRING
    out = root / "spring-report"
    res = _report(model, out)
    assert res.returncode == 0, res.stderr
    return model, out


def test_the_report_carries_a_manifest_of_every_file(written):
    _, out = written
    files = _manifest(out)
    on_disk = sorted(p.relative_to(out).as_posix() for p in out.rglob("*")
                     if p.is_file() and p.name != MANIFEST)
    assert sorted(files) == on_disk and "report.html" in files
    assert directory_blocker(out) is None


def test_a_rerun_replaces_the_report_setpoint_wrote(written):
    model, out = written
    before = (out / "report.html").stat().st_ino
    res = _report(model, out)
    assert res.returncode == 0, res.stderr
    assert (out / "report.html").stat().st_ino != before         # a new file, swapped in
    assert directory_blocker(out) is None and not _leftovers(out.parent, out)


def test_a_file_the_user_added_blocks_and_the_error_names_it(written):
    model, out = written
    notes = out / "figures" / "my-notes.txt"
    notes.write_text("mine")
    try:
        res = _report(model, out)
        assert res.returncode == 2 and "Traceback" not in res.stderr
        assert f"{notes}: already exists, and setpoint did not write it" in res.stderr
        assert "--force" in res.stderr and "move it out" in res.stderr
        assert notes.read_text() == "mine"
    finally:
        notes.unlink()


def test_an_edited_report_file_blocks(written):
    model, out = written
    md = out / "report.md"
    text = md.read_text()
    md.write_text(text + "\nmy own conclusion\n")
    try:
        res = _report(model, out)
        assert res.returncode == 2
        assert f"{md}: changed since setpoint wrote it" in res.stderr and "--force" in res.stderr
        assert md.read_text().endswith("my own conclusion\n")
    finally:
        md.write_text(text)


def test_a_directory_without_manifest_blocks(tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    (out / "report.html").write_text("an older report")
    model = SPRING
    res = _report(model, out)
    assert res.returncode == 2
    assert f"{out / 'report.html'}: already exists, and {out} has no {MANIFEST}" in res.stderr


def test_force_writes_into_a_directory_with_user_files_and_keeps_them(tmp_path):
    out = tmp_path / "mixed"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "report.md").write_text("stale")
    model = SPRING
    res = _report(model, out, "--force")
    assert res.returncode == 0, res.stderr
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "report.md").read_text() != "stale" and "report.md" in _manifest(out)
    # the user's file still blocks a rerun without --force
    again = _report(model, out)
    assert again.returncode == 2 and "notes.txt" in again.stderr


def test_kill_9_mid_report_leaves_the_previous_report_and_the_rerun_works(tmp_path):
    model = SPRING
    out = tmp_path / "report"
    assert _report(model, out).returncode == 0
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    rng = random.Random(10)
    hits = 0
    # the first kill at a random time (any stage), the others once the writing has begun
    for at in (rng.uniform(0.5, 3.0), 120, 120):
        previous = _manifest(out)
        stale = set(os.listdir(tmp_path))              # a killed run's temporary directory
        proc = subprocess.Popen([sys.executable, "-m", "setpoint", "report", str(model), "-o",
                                 str(out)], env=env, cwd=tmp_path, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < at:
            if any(n.startswith(f".{out.name}.setpoint-tmp-")
                   for n in set(os.listdir(tmp_path)) - stale):
                time.sleep(rng.uniform(0, 0.02))
                hits += 1
                break
            time.sleep(0.002)
        proc.kill()
        proc.wait()
        # the previous report, or (when the run had finished) the new one: whole either way
        assert directory_blocker(out) is None
        files = _manifest(out)
        assert sorted(files) == sorted(previous)
        assert all((out / rel).is_file() for rel in files)
    assert hits, "no kill landed while the report was being written"
    res = _report(model, out)
    assert res.returncode == 0, res.stderr
    assert not _leftovers(tmp_path, out)             # the killed runs' temporaries are gone


@pytest.mark.slow
def test_the_readme_main_command_twice(tmp_path):
    """README: `setpoint report examples/rov.toml -o rov-report`, and the user's retry."""
    for _ in range(2):
        res = run_cli("report", ROOT / "examples" / "rov.toml", "-o", "rov-report",
                      cwd=tmp_path)
        assert res.returncode == 0, res.stderr
    assert directory_blocker(tmp_path / "rov-report") is None


def test_the_working_directory_as_the_report_directory_twice(tmp_path):
    """-o . cannot be renamed under the running process: its files are replaced one by
    one, and the rerun still works."""
    for _ in range(2):
        res = run_cli("report", SPRING, "-o", ".", cwd=tmp_path)
        assert res.returncode == 0, res.stderr
    assert directory_blocker(tmp_path) is None and "report.html" in _manifest(tmp_path)
    assert not [n for n in os.listdir(tmp_path.parent) if ".setpoint-tmp-" in n]
