"""A study's chunks on the local cores, streamed back in run order.

Each thread takes the next chunk, runs it on the compiled core alone (ctypes
releases the GIL) and reduces it to what it reports (study.run_chunk); the
caller gets the ChunkResults in run order as they are ready.  No thread waits
for another: a thread slowed down by some other process on its core just
takes fewer chunks, where one batch cut into a slice per core waits for its
slowest slice; and the chunks shrink toward the end of the study (guided
self-scheduling, study.chunks), so the last ones finish together.  At most two chunks per thread are in flight or waiting to be
consumed, so the memory is a few chunks' whatever the number of runs.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import numpy as np

from .. import ranges
from . import core
from .study import ChunkResult, Keep, Report, chunks, run_chunk

# The arrays of one chunk (trajectories of every run in it): big enough that a
# chunk's fixed costs vanish, small enough that a few per thread stay well under
# the 500 MB a 10⁶-run study may use.
CHUNK_BYTES = 16 * 2**20
MAX_CHUNK = 1024


def chunk_size(total: int, threads: int, per_run_bytes: int) -> int:
    """Runs per chunk: ~CHUNK_BYTES of trajectories, and every thread busy on a
    small study."""
    size = max(16, min(MAX_CHUNK, CHUNK_BYTES // max(per_run_bytes, 1)))
    share = -(-total // max(threads, 1))
    return max(1, min(size, share))


class LocalStream:
    """Iterate for the ChunkResults of ``runs`` in run order; ``interrupt`` (or
    Ctrl-C while waiting) stops the runs in flight and the chunks not started."""

    def __init__(self, plan, runs, base: dict, t: np.ndarray, options: core.Options,
                 report: Report, keep: Keep = Keep(), *, threads: int | None = None,
                 chunk: int | None = None, progress=None):
        self.plan, self.runs, self.base, self.t = plan, runs, base, t
        self.options, self.report, self.keep, self.progress = options, report, keep, progress
        self.total = len(runs)
        ranges.check_optional(ranges.THREADS, threads)
        self.threads = max(1, min(threads or core.default_threads(), self.total or 1))
        lay = plan.layout
        per_run = len(t) * (lay.n + max(lay.n_record, 1)) * 8
        self.chunk = chunk or chunk_size(self.total, self.threads, per_run)
        self.interrupted = False
        self.stats: dict = {}
        self._stop = np.zeros(1, dtype=np.intc)
        self._done = [np.zeros(1, dtype=np.intc) for _ in range(self.threads)]

    def interrupt(self) -> None:
        self.interrupted = True
        self._stop[0] = 1

    def __iter__(self) -> Iterator[ChunkResult]:
        self.plan.load()                  # compile (or load) once, before the threads
        # blocks shrinking toward the end: no thread is left holding a large last one
        source = enumerate(chunks(self.runs, self.chunk, workers=self.threads,
                                  smallest=min(16, self.chunk)))
        lock, ready = threading.Lock(), threading.Condition()
        slots = threading.Semaphore(2 * self.threads)
        results: dict[int, ChunkResult] = {}
        errors: list[BaseException] = []

        def work(j: int) -> None:
            while not self._stop[0]:
                if not slots.acquire(timeout=0.1):
                    continue
                with lock:
                    item = next(source, None)
                if item is None:
                    slots.release()
                    return
                k, (start, block) = item
                try:
                    res = run_chunk(self.plan, start, block, self.base, self.t, self.options,
                                    self.report, self.keep, stop=self._stop, done=self._done[j])
                except BaseException as exc:      # re-raised in the caller's thread
                    errors.append(exc)
                    self._stop[0] = 1
                    res = None
                with ready:
                    results[k] = res
                    ready.notify_all()

        pool = [threading.Thread(target=work, args=(j,), daemon=True)
                for j in range(self.threads)]
        start = time.perf_counter()
        for th in pool:
            th.start()
        try:
            yield from self._ordered(pool, results, ready, slots, errors)
        finally:
            self._stop[0] = 1             # a caller that stops reading ends the threads
            for th in pool:
                th.join()
            self.stats = {"batch_s": time.perf_counter() - start,
                          "backend": "c" if self.plan.library else "scipy",
                          "interrupted": self.interrupted, "chunks": self.chunk}

    def _ordered(self, pool, results, ready, slots, errors) -> Iterator[ChunkResult]:
        k = 0
        while True:
            try:
                with ready:
                    while k not in results and any(th.is_alive() for th in pool):
                        ready.wait(0.1)
                        self._report_progress()
                    res = results.pop(k, None)
            except KeyboardInterrupt:
                self.interrupt()          # the runs in flight stop; their chunks come back
                continue
            if errors:
                raise errors[0]
            if res is None:               # no thread will bring chunk k: the end
                self._report_progress()
                return
            slots.release()
            k += 1
            yield res

    def _report_progress(self) -> None:
        if self.progress is not None:
            self.progress(int(sum(int(d[0]) for d in self._done)), self.total)
