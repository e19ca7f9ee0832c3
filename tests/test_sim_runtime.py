"""The compiled core's two libraries (one integrator for every model, one small
library per model) and the command's quick exit."""

import ctypes
import os
import subprocess
import sys
from pathlib import Path

import pytest

from setpoint.errors import CacheError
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


@pytest.mark.slow
def test_an_integrator_of_another_layout_is_refused(monkeypatch):
    build.runtime()                         # the real one loads and passes the check
    monkeypatch.setattr(build, "_runtime", [])
    monkeypatch.setattr(build, "RUNTIME_ABI", build.RUNTIME_ABI + 1)
    with pytest.raises(CacheError, match="not the integrator this setpoint expects"):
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


def _tiny_model(variant: int) -> str:
    # a model library written by hand: x' = -p0·x, recorded y = x (what codegen emits,
    # reduced to its interface with the integrator)
    return f"""/* tiny model, variant {variant} */
void sp_setup(double *p) {{ (void)p; }}
void sp_rhs(double t, const double *x, const double *p, const double *k, double *dx) {{
    (void)t; (void)k; dx[0] = -p[0] * x[0]; }}
void sp_record(double t, const double *x, const double *p, const double *k, double *y) {{
    (void)t; (void)p; (void)k; y[0] = x[0]; }}
int sp_nstates(void) {{ return 1; }}
int sp_nrecord(void) {{ return 1; }}
int sp_nslots(void) {{ return 1; }}
int sp_nconstants(void) {{ return 0; }}
int sp_ncontroller(void) {{ return 0; }}
"""


def test_a_hand_written_model_library_runs_on_the_integrator(tmp_path, monkeypatch):
    import numpy as np

    from setpoint.sim.core import Options, run_batch
    monkeypatch.setenv("SETPOINT_CACHE", str(tmp_path))
    lib, compiled, _ = build.load(_tiny_model(0))
    assert compiled and lib.sizes == (1, 1, 1, 0)
    t = np.linspace(0.0, 1.0, 11)
    raw = run_batch(lib, 1, 1, np.array([[1.0], [2.0]]), np.zeros((1, 1)), np.array([[1.0]]),
                    t, (), Options(rtol=1e-10, atol=1e-12))
    assert list(raw.status) == [0, 0]
    # x(t) = exp(-p t), exactly solvable
    assert np.allclose(raw.X[0, :, 0], np.exp(-t), rtol=1e-8)
    assert np.allclose(raw.Y[1, :, 0], np.exp(-2 * t), rtol=1e-8)


@pytest.mark.slow
def test_the_cache_keeps_the_most_recently_used_model_libraries(tmp_path, monkeypatch):
    monkeypatch.setenv("SETPOINT_CACHE", str(tmp_path))
    monkeypatch.setattr(build, "CACHE_ENTRIES", 2)
    integrator = tmp_path / "dopri5-0123.so"     # older than every model library
    integrator.write_bytes(b"")
    os.utime(integrator, ns=(1, 1))
    paths = []
    for variant in (1, 2):
        paths.append(build.load(_tiny_model(variant))[2])
    old = os.stat(paths[0]).st_mtime_ns - 10**9
    os.utime(paths[0], ns=(old, old))
    os.utime(paths[1], ns=(old + 1, old + 1))
    build.touch(Path(paths[0]))             # used again: now the most recent
    paths.append(build.load(_tiny_model(3))[2])
    left = sorted(p.name for p in tmp_path.glob("sim-*.so"))
    assert left == sorted(Path(p).name for p in (paths[0], paths[2]))
    assert not Path(paths[1]).with_suffix(".c").exists()     # its source went with it
    # the integrator is no model library: never pruned with them
    assert integrator.exists()


def test_the_cache_keeps_the_most_recently_used_plans(tmp_path, monkeypatch):
    from setpoint.commands import _plancache as plancache
    monkeypatch.setenv("SETPOINT_CACHE", str(tmp_path))
    monkeypatch.setattr(build, "CACHE_ENTRIES", 2)
    for i in range(3):
        plancache.save(f"sweep-{i}", {"i": i})
        entry = tmp_path / "plans" / f"sweep-{i}.json"
        os.utime(entry, ns=(10**9 * (i + 1),) * 2)
        if i == 1:
            assert plancache.load("sweep-0") == {"i": 0, "format": plancache.FORMAT}
    assert sorted(p.stem for p in (tmp_path / "plans").glob("*.json")) == ["sweep-0",
                                                                          "sweep-2"]


def test_the_quick_exit_is_taken_by_the_program_and_not_under_a_profiler(tmp_path):
    # a console script as pip writes one, reporting whether the quick exit ran
    script = tmp_path / "setpoint"
    script.write_text("import sys\nimport setpoint.cli as c\nleave = c._leave\n"
                      "def spy(code):\n    sys.stderr.write('QUICK EXIT\\n')\n    leave(code)\n"
                      "c._leave = spy\nsys.exit(c.entry())\n")
    env = _env(tmp_path / "cache")
    res = subprocess.run([sys.executable, str(script), "analyze", EXAMPLES / "tanks.toml"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "QUICK EXIT" in res.stderr, res.stderr
    # under cProfile the process ends the ordinary way, so the profile gets printed
    res = subprocess.run([sys.executable, "-m", "cProfile", "-m", "setpoint", "analyze",
                          EXAMPLES / "tanks.toml"], env=env, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert "function calls" in res.stdout and "Coupled tanks" in res.stdout
