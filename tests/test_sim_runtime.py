"""The compiled core's two libraries (one integrator for every model, one small
library per model) and the command's quick exit."""

import ctypes
import os
import subprocess
import sys
from pathlib import Path

import pytest

from setpoint.errors import SolverError
from setpoint.sim import build

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

pytestmark = pytest.mark.skipif(not build.backend_is_compiled(), reason="no C compiler")


def _env(cache: Path) -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT / "src"), SETPOINT_CACHE=str(cache))


def _setpoint(cache: Path, *args, **kw):
    return subprocess.run([sys.executable, "-m", "setpoint", *map(str, args)], env=_env(cache),
                          capture_output=True, text=True, timeout=300, **kw)


def test_every_model_shares_one_integrator(tmp_path):
    cache = tmp_path / "cache"
    for args in (["simulate", EXAMPLES / "rov.toml", "--closed-loop"],
                 ["simulate", EXAMPLES / "cartpole.toml"]):
        res = _setpoint(cache, *args, "--json", "--points", "11")
        assert res.returncode == 0, res.stderr
    assert len(list(cache.glob("dopri5-*.so"))) == 1
    models = sorted(cache.glob("sim-*.so"))
    assert len(models) == 2
    for path in models:
        lib = ctypes.CDLL(str(path))
        assert hasattr(lib, "sp_rhs") and hasattr(lib, "sp_nconstants")
        # the model's library holds its equations only: the integrator is not in it
        assert not hasattr(lib, "sp_batch")


def test_a_failed_command_leaves_the_integrator_compiled_and_no_temporary_files(tmp_path,
                                                                                  write_model):
    # the integrator starts compiling before the model is read; a model that fails to
    # load still gets it finished into the cache (at exit), not a half-written file
    bad = write_model('name = "x"\n[parameters]\na = 1\n[model]\nequations = ["x\' = a*q"]\n')
    cache = tmp_path / "cache"
    res = _setpoint(cache, "simulate", bad)
    assert res.returncode == 2 and "inputs" in res.stderr
    assert len(list(cache.glob("dopri5-*.so"))) == 1
    assert not [p.name for p in cache.iterdir() if p.name.startswith(".")]


def test_an_integrator_of_another_layout_is_refused(monkeypatch):
    build.runtime()                         # the real one loads and passes the check
    monkeypatch.setattr(build, "_runtime", [])
    monkeypatch.setattr(build, "RUNTIME_ABI", build.RUNTIME_ABI + 1)
    with pytest.raises(SolverError, match="not the integrator this setpoint expects"):
        build.runtime()


def test_output_cut_off_by_the_reader_exits_quietly(tmp_path):
    # `setpoint simulate ... --json | head -c 100`: the quick exit flushes what it can
    # and says nothing about the closed pipe
    proc = subprocess.Popen([sys.executable, "-m", "setpoint", "simulate",
                             str(EXAMPLES / "cartpole.toml"), "--json"],
                            env=_env(tmp_path / "cache"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    head = proc.stdout.read(100)
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=300) == 0, err
    assert head.startswith(b'{"schema": "setpoint.simulation/1"')
    assert b"Exception" not in err and b"Traceback" not in err


def test_the_quick_exit_keeps_the_exit_code_and_everything_written(tmp_path):
    res = _setpoint(tmp_path / "cache", "simulate", EXAMPLES / "cartpole.toml", "--json",
                    "--points", "2001")
    assert res.returncode == 0, res.stderr
    assert res.stdout.endswith("}\n") and len(res.stdout) > 100_000
    res = _setpoint(tmp_path / "cache", "simulate", EXAMPLES / "cartpole.toml", "--t-final",
                    "-1")
    assert res.returncode == 2
