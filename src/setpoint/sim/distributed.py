"""A sweep on an existing Dask cluster (optional extra ``setpoint[dask]``).

The runs are cut into chunks; each chunk is one task that compiles (or loads
from its own disk cache) the same System and runs its slice of the batch, so
the results equal the local run's to the last bit on the same machine.
"""

from __future__ import annotations

from ..errors import SetpointError


def _chunk(kind, model, op, controller, sets, kwargs):
    from . import closed_loop_batch, simulate_batch
    if kind == "closed":
        return closed_loop_batch(op, controller, parameter_sets=sets, threads=1, **kwargs)
    return simulate_batch(model, sets, op=op, threads=1, **kwargs)


def run_on_dask(address: str, kind: str, model, op, controller, sets: list[dict], kwargs: dict,
                *, progress=None, chunks: int | None = None):
    """Trajectories in the order of ``sets``; on Ctrl-C, the finished chunks (the rest are
    None) and interrupted=True."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SetpointError("--dask needs dask.distributed",
                            hint="pip install 'setpoint[dask]'") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise SetpointError(f"cannot reach the Dask scheduler at {address}: {exc}",
                            hint="start one with `dask scheduler` and `dask worker ADDRESS`") from None
    out: list = [None] * len(sets)
    interrupted = False
    try:
        workers = max(1, sum(client.nthreads().values()))
        n = chunks or min(len(sets), 4 * workers)
        bounds = [round(i * len(sets) / n) for i in range(n + 1)]
        futures = {}
        for a, b in zip(bounds[:-1], bounds[1:]):
            if b > a:
                f = client.submit(_chunk, kind, model, op, controller, sets[a:b], kwargs,
                                  pure=False)
                futures[f] = a
        done = 0
        try:
            for fut in as_completed(list(futures)):
                a = futures[fut]
                part = fut.result()
                out[a:a + len(part)] = part
                done += len(part)
                if progress is not None:
                    progress(done, len(sets))
        except KeyboardInterrupt:
            interrupted = True
            client.cancel(list(futures))
    finally:
        client.close()
    return out, interrupted
