"""scripts/setup.sh, the README's first set-up command, on the machines it must handle:
a Python without ensurepip (Debian's python3 without python3-venv), a Python that is too
old, no interpreter at all. The venv creation itself is exercised by scripts/test.sh
(CI runs the suite from it) and by hand in a debootstrapped Debian 12 (README)."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT


def _run_setup(tmp_path: Path, python: str, uid: str = "1000") -> subprocess.CompletedProcess:
    """setup.sh with `id -u` answering ``uid`` (a fake id on the PATH) and the
    environment in tmp_path, so nothing is created in the checkout."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    fake_id = bin_dir / "id"
    fake_id.write_text(f"#!/bin/sh\necho {uid}\n")
    fake_id.chmod(0o755)
    env = dict(os.environ, PYTHON=python, SETPOINT_VENV=str(tmp_path / "venv"),
               PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    return subprocess.run(["sh", str(ROOT / "scripts" / "setup.sh")], env=env,
                          capture_output=True, text=True, timeout=60)


def _fake_python(tmp_path: Path, shadow: str) -> str:
    """An interpreter whose stdlib module ``shadow`` cannot be imported."""
    lib = tmp_path / "shadow"
    lib.mkdir()
    (lib / f"{shadow}.py").write_text("raise ImportError('not shipped here')\n")
    wrapper = tmp_path / "python3-without-ensurepip"
    wrapper.write_text(f"#!/bin/sh\nPYTHONPATH={lib} exec {sys.executable} \"$@\"\n")
    wrapper.chmod(0o755)
    return str(wrapper)


@pytest.mark.slow
def test_setup_without_ensurepip_and_not_root_prints_the_apt_line(tmp_path):
    r = _run_setup(tmp_path, _fake_python(tmp_path, "ensurepip"))
    assert r.returncode == 1
    minor = sys.version_info[1]
    assert f"sudo apt-get install python3.{minor}-venv" in r.stderr
    assert not (tmp_path / "venv").exists()


def test_setup_refuses_a_python_older_than_3_11(tmp_path):
    old = tmp_path / "python3.9"
    old.write_text("#!/bin/sh\n"
                   "case \"$2\" in *version_info\\ \\<*) exit 1;; *) echo 3.9.2;; esac\n")
    old.chmod(0o755)
    r = _run_setup(tmp_path, str(old))
    assert r.returncode == 1
    assert "needs Python >= 3.11" in r.stderr and "3.9.2" in r.stderr


def test_setup_names_a_missing_interpreter(tmp_path):
    r = _run_setup(tmp_path, "python3-no-such-interpreter")
    assert r.returncode == 1
    assert "no 'python3-no-such-interpreter' on the PATH" in r.stderr


def test_test_script_never_calls_a_bare_python():
    """Debian has no `python` command: scripts/test.sh and .ci/report-checks.sh run
    pytest with the environment's interpreter (or $PYTHON / python3)."""
    for script in ("scripts/test.sh", ".ci/report-checks.sh"):
        lines = [ln for ln in (ROOT / script).read_text().splitlines()
                 if ln.strip() and not ln.lstrip().startswith("#")]
        assert not [ln for ln in lines if re.search(r"(^|[\s;&|(])python\s", ln)], script
        assert any("-m pytest" in ln and "$" in ln.split("-m pytest")[0] for ln in lines), script
