"""Sweeps and Monte Carlo in chunks: the same numbers as run by run, memory flat in
the number of runs, the JSON written as the runs finish."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import setpoint
from setpoint.sim import api, study
from setpoint.sim.bands import Bands
from setpoint.sim.core import Options
from setpoint.response import meets, step_figures
from setpoint.sim.pipeline import LocalStream
from setpoint.sim.plan import grid

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
LAG = ('name = "lag"\n[parameters]\na = 1\n[model]\ninputs = ["u"]\n'
       'equations = ["x\' = -a*x + u"]\noutputs = ["y = x"]\n'
       '[simulation]\nt_final = 5\ninitial = { x = 1 }\n')


@pytest.fixture(scope="module")
def rov(rov_closed_loop):
    return rov_closed_loop


@pytest.mark.parametrize("distribution", ["uniform", "normal"])
def test_monte_carlo_samples_do_not_depend_on_the_block_size(distribution, monkeypatch):
    """The samples are drawn block by block; NumPy fills an array in order, so they
    are those of one draw of every sample at once (the values before chunking)."""
    nominal, perturb = {"M": 1000.0, "D": 100.0}, {"M": 0.2, "D": 0.1}
    rng = np.random.default_rng(7)
    draw = rng.uniform(-1, 1, (50, 2)) if distribution == "uniform" else \
        rng.standard_normal((50, 2))
    expected = [{"M": 1000.0 * (1 + d[0] * 0.2), "D": 100.0 * (1 + d[1] * 0.1)} for d in draw]
    monkeypatch.setattr(study.MonteCarlo, "BLOCK", 7)
    mc = study.monte_carlo(nominal, perturb, 50, 7, distribution)
    assert len(mc) == 50 and [r.parameters for r in mc] == expected
    assert mc[49].label == "sample 50" and mc[3].parameters == expected[3]


@pytest.mark.slow
def test_chunked_summaries_equal_the_run_by_run_figures(rov):
    """200 ROV closed-loop samples in chunks of 23 on 2 threads: every figure is
    exactly setpoint.response.step_figures of that run's trajectory from BatchPlan.run (the
    path every sweep took before chunking), "settled" with the input F at rest too,
    and so are final and max |x|."""
    plan, report = rov
    runs = study.monte_carlo({"M": 1000.0, "D": 100.0}, {"M": 0.2, "D": 0.2}, 200, 3)
    t = grid(30.0, None, 1001)
    docs = [d for res in LocalStream(plan, runs, {}, t, Options(), report, threads=2, chunk=23)
            for d in res.docs()]
    trajs = plan.run([r.parameters for r in runs], t, Options(), references=[1.0] * 200)
    assert len(docs) == 200 and report.input == "F"
    for d, tr in zip(docs, trajs):
        f = step_figures(tr.t, tr.outputs["y"] - report.ybar, tr.inputs["F"] - report.ubar,
                         amplitude=1.0, band=0.05)
        for k in study.FIGURES:
            assert d[k] == getattr(f, k), k
        assert d["meets"] == meets(f, report.requirements)
        assert d["final"] == {k: v[-1] for k, v in tr.states.items()}
        assert d["max_abs"] == {k: float(np.abs(v).max()) for k, v in tr.states.items()}


def test_failed_runs_keep_their_message_and_time(tmp_path):
    """x' = a·x² from x = 1 blows up at t = 1/a for a > 0 (by hand); the other runs
    end cleanly; a chunk reports both, and keeps the failing one's trajectory."""
    m = tmp_path / "blow.toml"
    m.write_text('name = "blow"\n[parameters]\na = 1\n[model]\ninputs = ["u"]\n'
                 'equations = ["x\' = a*x^2 + u"]\noutputs = ["y = x"]\n')
    model = setpoint.load_model(m)
    plan = api.open_loop_plan(model, initial={"x": 1.0}, inputs={"u": 0.0})
    runs = study.one_at_a_time({"a": [1.0, -1.0, 0.2]})
    keep = study.Keep(3, 0, 5)
    (res,) = LocalStream(plan, runs, {}, grid(3.0, None, 301), Options(), study.Report(False),
                         keep, threads=1)
    docs = list(res.docs())
    assert [d["ok"] for d in docs] == [False, True, True]
    assert docs[0]["failed_at"] == pytest.approx(1.0, abs=1e-3)
    assert docs[0]["t_end"] <= docs[0]["failed_at"] and docs[0]["message"] != "ok"
    assert docs[1]["final"]["x"] == pytest.approx(1 / (1 + 3.0), rel=1e-5)   # 1/(1 − a·t)
    assert [i for i, _, _ in res.kept] == [0] and not res.kept[0][2].ok


def test_keep_spreads_the_overlay_evenly_and_keeps_all_of_a_small_study():
    k = study.Keep(total=1000, overlay=10)
    assert [i for i in range(1000) if k.overlaid(i)] == list(range(0, 1000, 100))
    assert all(study.Keep(total=8, overlay=10).overlaid(i) for i in range(8))
    assert not study.Keep(total=8).overlaid(0)


def test_bands_envelope_is_exact_and_percentiles_within_a_bin():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 5)
    values = rng.normal(size=(4000, 5, 2)) * np.array([1.0, 10.0])
    b = Bands(t, ("p", "q"))
    for chunk in np.array_split(values, 9):
        b.add(chunk)
    s = b.summary()
    assert s.count == 4000
    np.testing.assert_array_equal(s.lower["q"], values[:, :, 1].min(axis=0))
    np.testing.assert_array_equal(s.upper["p"], values[:, :, 0].max(axis=0))
    for q, per in s.percentiles.items():
        for j, c in enumerate(("p", "q")):
            exact = np.percentile(values[:, :, j], q, axis=0)
            width = 3 * (values[:445, :, j].max(0) - values[:445, :, j].min(0)) / 128
            assert np.all(np.abs(per[c] - exact) <= width), (q, c)


def test_sweep_json_is_streamed_the_same_document(tmp_path):
    """The streamed document parses to the keys of setpoint.sweep/1 in their order."""
    res = subprocess.run([sys.executable, "-m", "setpoint", "sweep", EXAMPLES / "rov.toml",
                          "--closed-loop", "--samples", "30", "--perturb", "M=0.2", "--json"],
                         capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, PYTHONPATH=str(ROOT / "src")))
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert list(doc) == ["schema", "model", "time_unit", "mode", "closed_loop", "runs", "failed",
                         "finished", "requested", "interrupted", "elapsed_s", "prepare_s",
                         "total_s", "backend", "reference", "meets"]
    assert doc["finished"] == len(doc["runs"]) == 30
    assert doc["meets"] == sum(r["meets"] for r in doc["runs"])


# VmHWM, the process's own high-water mark: getrusage's ru_maxrss would also count the
# parent's memory at the fork (Linux keeps the pre-exec figure), pytest's here.
_PEAK = ("import re, sys\n"
         "from setpoint.cli import main\n"
         "sys.stdout = open('/dev/null', 'w')\n"
         "code = main(sys.argv[1:])\n"
         "hwm = re.search(r'VmHWM:\\s*(\\d+)', open('/proc/self/status').read()).group(1)\n"
         "sys.stderr.write('PEAK_KB=%s\\n' % hwm)\n"
         "sys.exit(code)\n")


def _peak_kb(model: Path, samples: int, tmp_path: Path) -> int:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), SETPOINT_CACHE=str(tmp_path / "c"))
    res = subprocess.run([sys.executable, "-c", _PEAK, "sweep", str(model), "--samples",
                          str(samples), "--perturb", "a=0.5", "--points", "201", "--threads",
                          "1", "--json"],
                         capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stderr
    return int(res.stderr.rsplit("PEAK_KB=", 1)[1].split()[0])


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads Linux's VmHWM")
@pytest.mark.slow
def test_sweep_memory_does_not_grow_with_the_number_of_samples(tmp_path):
    """Peak resident memory above a 10-sample sweep's, for 4000 and 40000 samples of a
    one-state model (201 points: 5 kB of trajectory a run) on one thread.  Holding
    every run (before chunking) grew ~10× with the samples (2000 → 20000: 17 → 160
    MB); chunked, the growth is the chunks in flight (at most three of 1024 runs on
    one thread, reached by both)."""
    m = tmp_path / "lag.toml"
    m.write_text(LAG)
    _peak_kb(m, 10, tmp_path)            # compiles and stores the plan: the rest run warm
    base = _peak_kb(m, 10, tmp_path)
    small = _peak_kb(m, 4000, tmp_path) - base
    large = _peak_kb(m, 40000, tmp_path) - base
    assert large < 1.5 * max(small, 0) + 8 * 1024, (base, small, large)


def _cli(*args, cwd=None):
    path = os.pathsep.join([str(ROOT / "src"), *filter(None, [os.environ.get("PYTHONPATH")])])
    return subprocess.run([sys.executable, "-m", "setpoint", *map(str, args)],
                          capture_output=True, text=True, timeout=300, cwd=cwd,
                          env=dict(os.environ, PYTHONPATH=path))


def test_sweep_out_csv_holds_the_json_runs_row_by_row(tmp_path):
    import csv
    out = tmp_path / "runs.csv"
    args = ("sweep", EXAMPLES / "rov.toml", "--closed-loop", "--samples", "25", "--perturb",
            "M=0.2", "--perturb", "D=0.1", "--out", out, "--json")
    res = _cli(*args)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    rows = list(csv.DictReader(out.open(newline="")))
    assert len(rows) == 25 and list(rows[0])[:5] == ["index", "label", "parameters.M",
                                                     "parameters.D", "ok"]
    for row, run in zip(rows, doc["runs"]):
        assert float(row["parameters.M"]) == run["parameters"]["M"]   # repr: exact
        assert float(row["settling_time"]) == run["settling_time"]
        assert row["meets"] == str(run["meets"]) and row["message"] == ""
        assert float(row["max_abs.theta'"]) == run["max_abs"]["theta'"]
    again = _cli(*args)
    assert again.returncode == 2 and "--force" in again.stderr
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_sweep_out_parquet(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "runs.parquet"
    res = _cli("sweep", EXAMPLES / "cartpole.toml", "--out", out)
    assert res.returncode == 0, res.stderr
    table = pq.read_table(out).to_pydict()
    assert len(table["index"]) == 12 and table["ok"] == [True] * 12
    assert {k for k in table if k.startswith("parameters.")} == {
        "parameters.m", "parameters.l", "parameters.M", "parameters.F"}


def test_plan_arrays_shared_row_equals_run_by_run(rov, tmp_path):
    """A batch whose runs override the same plain numbers fills P from one row;
    every row equals the one the run gets alone (BatchPlan._row), closed loop and
    open loop, and a derived parameter that uses an overridden one takes the run-by-
    run path (b = 2·a follows a)."""
    plan, _ = rov
    sets = [{"M": 900.0 + i, "D": 95.0 + 0.5 * i} for i in range(5)]
    refs = [1.0, 2.0, 0.5, 1.0, -1.0]
    P, K, X0, B = plan.arrays(sets, refs)
    for r, s in enumerate(sets):
        np.testing.assert_array_equal(P[r], plan.arrays([s], [refs[r]])[0][0])
    m = tmp_path / "derived.toml"
    m.write_text('name = "derived"\n[parameters]\na = 1\nb = "2*a"\nc = 3\n[model]\n'
                 'inputs = ["u"]\nequations = ["x\' = -a*x - b*x^3 + c*u"]\n'
                 'outputs = ["y = x"]\n')
    open_plan = api.open_loop_plan(setpoint.load_model(m), initial={"x": 1.0},
                                   inputs={"u": 0.5})
    for sets in ([{"a": 1.0 + i} for i in range(4)], [{"c": 2.0 + i} for i in range(4)],
                 [{"u": 0.1 * i} for i in range(4)]):
        P, _, X0, _ = open_plan.arrays(sets)
        for r, s in enumerate(sets):
            P1, _, X01, _ = open_plan.arrays([s])
            np.testing.assert_array_equal(P[r], P1[0])
            np.testing.assert_array_equal(X0[r], X01[0])


def _library_peak(model, samples: int) -> tuple[int, "setpoint.results.Sweep"]:
    import tracemalloc
    tracemalloc.start()
    try:
        sw = setpoint.sweep(model, samples=samples, perturb={"a": 0.5}, points=201, threads=1)
        return tracemalloc.get_traced_memory()[1], sw
    finally:
        tracemalloc.stop()


@pytest.mark.slow
def test_the_library_sweep_keeps_a_few_numbers_a_run_not_its_trajectory():
    """setpoint.sweep runs in chunks as the command does: between 4,000 and 16,000
    samples of a one-state model (201 points: ~5 kB of trajectory a run) the peak of
    Python's allocations grows by the per-run columns (~60 bytes a run) and the
    chunks in flight at the peak's moment (up to ~6 MB, 300 bytes a run here), not by
    trajectories; the figure's trajectories stay at the cap (300 drawn + failures).
    Holding every run (before) grew by about 5 kB a run."""
    from setpoint.modelfile import model_from_text
    model = model_from_text(LAG)
    setpoint.sweep(model, samples=10, perturb={"a": 0.5}, points=201)    # compiled once
    small, sw_small = _library_peak(model, 4000)
    large, sw = _library_peak(model, 16000)
    per_run = (large - small) / 12000
    assert per_run < 1000, (small, large, per_run)
    assert len(sw.trajectories) <= 300 + 100 and len(sw.columns) == 16000
    assert sw.array("x").shape == (len(sw.trajectories), 201)
    assert sw.bands is not None and sw.bands.count == int(sw.ok.sum())
    cols, table = sw.table()
    assert cols == ["a", "ok"] and table.shape == (16000, 2)
    assert len(sw_small.trajectories) == 300


def test_the_library_and_the_command_give_the_same_runs(tmp_path):
    """The command is a thin layer over the library's loop (setpoint.sim.collect): the
    same study gives the same "runs" entries."""
    m = tmp_path / "lag.toml"
    m.write_text(LAG)
    res = _cli("sweep", m, "--samples", "40", "--perturb", "a=0.5", "--json")
    assert res.returncode == 0, res.stderr
    cli_doc = json.loads(res.stdout)
    lib_doc = setpoint.sweep(setpoint.load_model(m), samples=40, perturb={"a": 0.5}).to_json()
    assert lib_doc["runs"] == cli_doc["runs"]
    timing = {"elapsed_s", "prepare_s", "total_s"}
    assert ({k: v for k, v in lib_doc.items() if k not in timing}
            == {k: v for k, v in cli_doc.items() if k not in timing})


def test_a_study_run_has_settled_only_when_its_input_has_stopped_moving(rov):
    """Three closed-loop runs read by the study as by setpoint.response.step_figures:
    both at rest (settled); the output in the band but the input F still swinging by a
    tenth of its peak, twice the 5 % band (not settled: the scalar definition's
    input_settled); the output settling late (not settled).  Without the input the
    second run would count as settled."""
    from dataclasses import replace
    from setpoint.sim.core import RawBatch
    plan, report = rov
    lay, t = plan.layout, np.linspace(0.0, 30.0, 301)
    step = 1.0 - np.exp(-t)
    dy = np.stack([step, step, 1.0 - np.exp(-t / 20)])
    du = np.stack([5 * np.exp(-t), 5 * np.exp(-t) + 0.5 * np.sin(t), 5 * np.exp(-t)])
    Y = np.zeros((3, t.size, lay.n_record))
    record = list(lay.outputs) + list(lay.input_names)
    Y[:, :, record.index(report.output)] = report.ybar + dy
    Y[:, :, record.index(report.input)] = report.ubar + du
    raw = RawBatch(np.zeros((3, t.size, lay.n)), Y, np.zeros(3, np.intc), np.full(3, np.nan),
                   np.full(3, t.size))
    runs = [study.Run({}, "sample", f"sample {i}") for i in range(3)]
    band = report.requirements.settling_band

    def settled(rep):
        res = study.summarize(lay, t, raw, 0, runs, [{}] * 3, {}, Options(), rep, study.Keep())
        return res.figures["settled"].tolist()
    scalar = [step_figures(t, dy[r], du[r], amplitude=1.0, band=band).settled for r in range(3)]
    assert settled(report) == scalar == [True, False, False]
    assert settled(replace(report, input=None))[1] is True
