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
were run again.  A cluster with no worker left would hold the chunks forever:
after ``timeout`` seconds without one the stream ends with what finished and
says why (``stats["stopped"]``).  See docs/dask-cluster.md.
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections.abc import Iterator

from .. import ranges
from ..errors import ModelError, SetpointError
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


CONNECT_TIMEOUT_S = 5.0
SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")
_ADDRESS_HINT = "give the scheduler's address as printed by `dask scheduler`, e.g. " \
                "tcp://127.0.0.1:8786"


def check_address(address: str) -> str:
    """``address`` if it has the shape of a scheduler address ([scheme://]host:port)."""
    text = str(address).strip()
    scheme, sep, rest = text.rpartition("://")
    if not text or (sep and scheme not in SCHEMES):
        raise ModelError(f"{address!r} is not a Dask scheduler address"
                         + (f" (unknown scheme {scheme!r})" if sep and scheme else ""),
                         hint=_ADDRESS_HINT)
    if scheme == "inproc":
        return text
    host, colon, port = rest.rpartition(":")
    if not colon or not host.strip("[]") or not port.isdigit() or not 0 < int(port) < 65536:
        raise ModelError(f"{address!r} is not a Dask scheduler address: it needs a host and "
                         "a port (1-65535)", hint=_ADDRESS_HINT)
    return text


def connect(address: str):
    check_address(address)
    try:
        from distributed import Client
    except ImportError:
        raise SetpointError("--dask needs dask.distributed",
                            hint="pip install 'setpoint[dask]'") from None
    try:
        return Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError) as exc:
        raise SetpointError(f"cannot reach the Dask scheduler at {address}: {exc}",
                            hint="start one with `dask scheduler` and `dask worker ADDRESS`, "
                                 "or check the address and the network") from None
    except Exception as exc:     # noqa: BLE001 - whatever answered there spoke no Dask
        raise SetpointError(f"no Dask scheduler at {address}: what answered there does not "
                            f"speak Dask's protocol ({type(exc).__name__})",
                            hint=_ADDRESS_HINT) from None


def _workers(client) -> int:
    try:
        return sum(client.nthreads().values())
    except Exception:            # noqa: BLE001 - the scheduler itself is gone: no worker either
        return 0


def _lost_workers(client, keys) -> dict:
    """How often each task's worker died under it ({} once the scheduler is gone: the
    stream then ends on its timeout, with what finished)."""
    try:
        return client.run_on_scheduler(_suspicious, keys=keys)
    except Exception:            # noqa: BLE001 - a lost scheduler is the timeout's to report
        return {}


def _result(fut):
    """A finished chunk's result, or None when it went with a worker that left (the
    scheduler then runs the chunk again; waiting for it here would block)."""
    try:
        return fut.result(timeout=5)
    except TimeoutError:
        return None


class DaskStream:
    """The ChunkResults of ``runs`` computed on the cluster at ``address``, in run
    order (LocalStream's interface).  At most ``window`` chunks are submitted
    ahead of the first one not yet taken, so neither the workers' memory nor
    this process's waiting results grow with the number of runs."""

    def __init__(self, address: str, plan, runs, base: dict, t, options, report: Report,
                 keep: Keep = Keep(), *, progress=None, chunk: int | None = None,
                 retries: int = 2, timeout: float = 60.0):
        self.address, self.plan, self.runs, self.base, self.t = address, plan, runs, base, t
        self.options, self.report, self.keep, self.progress = options, report, keep, progress
        self.chunk, self.retries, self.total = chunk, retries, len(runs)
        self.timeout = ranges.DASK_TIMEOUT.check(timeout)
        check_address(address)
        self.interrupted = False
        self.stopped: str | None = None     # why the stream ended early, if it did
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
                          "interrupted": self.interrupted, "retried": retried,
                          "stopped": self.stopped}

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
            for batch in self._batches(client, queue):
                lost = _lost_workers(client, [f.key for f in batch])
                for fut in batch:
                    res = _result(fut)
                    if res is None:         # its result left with its worker: wait again
                        queue.add(fut)
                        continue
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

    def _batches(self, client, queue):
        """The finished futures as they come, until there are none pending, or until no
        worker has been there for ``self.timeout`` seconds (then self.stopped says so)."""
        last_seen = time.monotonic()
        while not queue.is_empty():
            if queue.has_ready():
                yield queue.next_batch(block=False)
                last_seen = time.monotonic()
                continue
            now = time.monotonic()
            if _workers(client):
                last_seen = now
            elif now - last_seen > self.timeout:
                self.stopped = f"no Dask worker for {self.timeout:g} s"
                self.interrupted = True
                return
            time.sleep(0.25)
