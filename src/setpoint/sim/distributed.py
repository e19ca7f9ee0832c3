"""A sweep on an existing Dask cluster (optional extra ``setpoint[dask]``).

The runs go in chunks, one task each.  What travels to a worker is plain data:
the batch plan (numbers and expression trees, setpoint.sim.plan), the model's
generated C source, the chunk's runs and the time grid; what comes back is the
chunk's ChunkResult (what its runs report, and the few trajectories a figure
keeps).  Each worker process compiles the source once (or loads it from its
own disk cache, $SETPOINT_CACHE) and keeps the loaded library for every later
chunk, so the results equal the local run's to the last bit on the same
machine and compiler.  A worker that dies loses only the chunks it held: the
scheduler gives them to another worker, and the sweep reports how many chunks
were run again.  See docs/dask-cluster.md.
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections.abc import Iterator

from ..errors import SetpointError
from .study import ChunkResult, Keep, Report, chunks, run_chunk

_plans: dict[str, object] = {}            # in each worker process: source hash → plan
_compile_lock = threading.Lock()


def _worker_plan(plan_doc: dict, source: str):
    """The plan bound to this worker's own compiled library (compiled on first use)."""
    key = hashlib.sha256(source.encode()).hexdigest()
    with _compile_lock:
        plan = _plans.get(key)
        if plan is None:
            from . import build
            from .plan import BatchPlan
            build.load(source)          # compiled (or checked from the worker's cache)
            plan = BatchPlan.from_json({**plan_doc, "library": build.library_name(source)}
                                       ).load()
            _plans[key] = plan
    return plan


def _run_on_worker(plan_doc, source, start, block, base, t, options, report, keep):
    return run_chunk(_worker_plan(plan_doc, source), start, block, base, t, options, report,
                     keep)


def _suspicious(dask_scheduler=None, keys=()):
    """On the scheduler: how many times each task's worker died while it ran."""
    tasks = dask_scheduler.tasks
    return {k: tasks[k].suspicious for k in keys if k in tasks}


def connect(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise SetpointError("--dask needs dask.distributed",
                            hint="pip install 'setpoint[dask]'") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise SetpointError(f"cannot reach the Dask scheduler at {address}: {exc}",
                            hint="start one with `dask scheduler` and `dask worker ADDRESS`"
                            ) from None


class DaskStream:
    """The ChunkResults of ``runs`` computed on the cluster at ``address``, in run
    order (LocalStream's interface).  At most ``window`` chunks are submitted
    ahead of the first one not yet taken, so neither the workers' memory nor
    this process's waiting results grow with the number of runs."""

    def __init__(self, address: str, plan, runs, base: dict, t, options, report: Report,
                 keep: Keep = Keep(), *, progress=None, chunk: int | None = None,
                 retries: int = 2):
        self.address, self.plan, self.runs, self.base, self.t = address, plan, runs, base, t
        self.options, self.report, self.keep, self.progress = options, report, keep, progress
        self.chunk, self.retries, self.total = chunk, retries, len(runs)
        self.interrupted = False
        self.stats: dict = {}

    def interrupt(self) -> None:
        self.interrupted = True

    def __iter__(self) -> Iterator[ChunkResult]:
        from .pipeline import chunk_size
        client = connect(self.address)
        start = time.perf_counter()
        retried = 0
        try:
            slots = max(1, sum(client.nthreads().values()))
            lay = self.plan.layout
            size = self.chunk or chunk_size(
                self.total, 4 * slots, len(self.t) * (lay.n + max(lay.n_record, 1)) * 8)
            # the same few kB with every chunk (scattered once, they would be lost
            # with the worker holding them)
            shared = (self.plan.to_json(), self.plan.c_source(), self.base, self.t,
                      self.options, self.report, self.keep)
            for res in self._ordered(client, chunks(self.runs, size), shared, 4 * slots):
                retried += res.retried
                yield res
        finally:
            client.close()
            self.stats = {"batch_s": time.perf_counter() - start, "backend": "dask",
                          "interrupted": self.interrupted, "retried": retried}

    def _ordered(self, client, source, shared, window: int) -> Iterator[ChunkResult]:
        from distributed import as_completed
        plan_doc, src, base, t, options, report, keep = shared
        pending, ready = {}, {}          # future → chunk number; chunk number → result
        nxt = submitted = done = 0
        queue = as_completed()

        def submit():
            nonlocal submitted
            while not self.interrupted and submitted < nxt + window:
                item = next(source, None)
                if item is None:
                    return
                start, block = item
                fut = client.submit(_run_on_worker, plan_doc, src, start, block, base, t,
                                    options, report, keep, retries=self.retries, pure=False)
                pending[fut] = submitted
                submitted += 1
                queue.add(fut)

        submit()
        try:
            for batch in queue.batches():
                lost = client.run_on_scheduler(_suspicious, keys=[f.key for f in batch])
                for fut in batch:
                    res = fut.result()
                    res.retried = int(lost.get(fut.key, 0))
                    ready[pending.pop(fut)] = res
                    done += len(res.runs)
                if self.progress is not None:
                    self.progress(done, self.total)
                while nxt in ready:
                    yield ready.pop(nxt)
                    nxt += 1
                submit()
                if self.interrupted:
                    break
        except KeyboardInterrupt:
            self.interrupted = True
        if self.interrupted:
            client.cancel(list(pending))
            while nxt in ready:                     # what finished in order is kept
                yield ready.pop(nxt)
                nxt += 1
