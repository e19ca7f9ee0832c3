"""Ctrl-C, a cluster that loses its workers: one line, the right exit status, and
never a half-written file or JSON document."""

import json
import os
import random
import signal
import subprocess
import sys
import time

import pytest

from setpoint import _files

from .conftest import ROOT, run_cli

SPRING = ROOT / "tests" / "plants" / "spring.toml"     # two states, no requirements


def _start(args, cwd, stdout):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.Popen([sys.executable, "-m", "setpoint", *map(str, args)], env=env,
                            cwd=cwd, stdout=stdout, stderr=subprocess.PIPE, text=True)


# ---- the library pieces

def test_write_atomic_interrupted_leaves_neither_a_half_file_nor_its_temporary(tmp_path,
                                                                                monkeypatch):
    target = tmp_path / "runs.json"
    target.write_text('{"old": true}')

    def interrupted(fd):
        raise KeyboardInterrupt
    monkeypatch.setattr(_files.os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _files.write_atomic(target, '{"new": true}', force=True)
    assert json.loads(target.read_text()) == {"old": True}
    assert os.listdir(tmp_path) == ["runs.json"]


def test_ctrl_c_during_a_deferred_write_arrives_after_it():
    # Python's own Ctrl-C handler, as in the CLI (a pytest-xdist worker ignores SIGINT)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _deferred_write_then_interrupt()
    finally:
        signal.signal(signal.SIGINT, previous)


def _deferred_write_then_interrupt():
    out = []
    with pytest.raises(KeyboardInterrupt):
        with _files.interrupts_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)                    # the signal is in; the block goes on
            out.append("whole")
    assert out == ["whole"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# ---- through the CLI

def test_ctrl_c_at_random_times_in_a_sweep_gives_valid_json_and_one_line(tmp_path):
    model = SPRING
    rng = random.Random(130)
    for i in range(3):
        out = tmp_path / f"runs{i}.json"
        with open(out, "w") as fh:
            proc = _start(["sweep", model, "--samples", "20000", "--perturb", "k=0.2",
                           "--t-final", "20", "--points", "201", "--json"], tmp_path, fh)
            time.sleep(rng.uniform(0.3, 4.0))
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=120)
        assert "Traceback" not in err, err
        assert proc.returncode in (0, 130), (proc.returncode, err)
        if proc.returncode == 130:
            assert err.rstrip().splitlines()[-1].startswith("setpoint sweep: interrupted"), err
        text = out.read_text()
        if text:                                # the document, whole, however far it got
            doc = json.loads(text)
            assert doc["finished"] == len(doc["runs"]) <= 20000
            assert doc["interrupted"] == (doc["finished"] < 20000)


def test_ctrl_c_in_a_report_leaves_no_temporary_directory(tmp_path):
    model = SPRING
    out = tmp_path / "report"
    rng = random.Random(7)
    for _ in range(2):
        proc = _start(["report", model, "-o", out], tmp_path, subprocess.DEVNULL)
        time.sleep(rng.uniform(0.5, 5.0))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert "Traceback" not in err, err
        assert proc.returncode in (0, 130), (proc.returncode, err)
        if proc.returncode == 130:
            assert err.rstrip().splitlines()[-1] == "setpoint report: interrupted", err
        assert not [n for n in os.listdir(tmp_path) if n.startswith(".report.")]
        assert _files.directory_blocker(out) is None


@pytest.fixture
def cluster_without_workers():
    distributed = pytest.importorskip("distributed")
    # tcp, not in-process: the CLI under test is another process
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_a_dask_sweep_without_workers_ends_after_the_timeout(tmp_path,
                                                            cluster_without_workers):
    t0 = time.monotonic()
    res = run_cli("sweep", SPRING, "--vary", "k=1,2,3", "--dask",
                  cluster_without_workers, "--dask-timeout", "2", "--json", cwd=tmp_path,
                  timeout=120)
    assert time.monotonic() - t0 < 60
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode == 1, res.stderr
    assert "no Dask worker for 2 s; 0 of 3 runs had finished" in res.stderr
    assert "dask worker" in res.stderr                       # the hint: what to do
    doc = json.loads(res.stdout)                             # what finished: nothing, whole
    assert doc["finished"] == 0 and doc["interrupted"] and "no Dask worker" in doc["stopped"]


@pytest.mark.slow
def test_a_dask_stream_keeps_the_chunks_finished_before_the_workers_left():
    distributed = pytest.importorskip("distributed")
    import setpoint
    from setpoint.sim import study
    from setpoint.sim.api import open_loop_plan
    from setpoint.sim.core import Options
    from setpoint.sim.distributed import DaskStream
    from setpoint.sim.plan import grid
    model = setpoint.load_model(SPRING)
    plan = open_loop_plan(model, initial={"x": 1.0})
    runs = study.one_at_a_time({"k": [1.0 + i / 10 for i in range(8)]})
    t = grid(1.0, None, 11)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        def progress(done, total):
            if done and cluster.workers:
                cluster.scale(0)                 # the last worker goes after a first chunk
        stream = DaskStream(cluster.scheduler_address, plan, runs, {}, t, Options(),
                            study.Report(False), chunk=1, progress=progress, timeout=1)
        results = list(stream)
    finished = sum(len(r.runs) for r in results)
    assert 1 <= finished < len(runs)
    assert stream.stats["stopped"] == "no Dask worker for 1 s" and stream.interrupted
