"""--dask: a sweep on a real dask.distributed LocalCluster equals the local run."""

import pytest

distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed "
                                  "(pip install 'setpoint[dask]')")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import setpoint  # noqa: E402
from setpoint import controller as ctl  # noqa: E402
from setpoint.equilibrium import find_operating_point  # noqa: E402
from setpoint.sim import closed_loop_batch  # noqa: E402
from setpoint.sim.distributed import run_on_dask  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_dask_sweep_equals_local():
    model = setpoint.load_model(EXAMPLES / "rov.toml")
    op = find_operating_point(model)
    K = ctl.from_model(model)
    rng = np.random.default_rng(1)
    sets = [{"M": 1000 * (1 + d1), "D": 100 * (1 + d2)}
            for d1, d2 in rng.uniform(-0.2, 0.2, (24, 2))]
    kwargs = dict(t_final=30, reference=1.0, points=301)
    local = closed_loop_batch(op, K, parameter_sets=sets, **kwargs)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None, processes=True) as cluster:
        remote, interrupted = run_on_dask(cluster.scheduler_address, "closed", model, op, K,
                                          sets, kwargs)
    assert not interrupted and len(remote) == len(local)
    for a, b in zip(local, remote):
        assert a.ok and b.ok and a.parameters == b.parameters
        np.testing.assert_allclose(b.outputs["y"], a.outputs["y"], rtol=0, atol=1e-12)
