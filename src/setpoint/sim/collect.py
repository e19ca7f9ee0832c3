"""A study run chunk by chunk and collected in run order: the one loop behind the
library's ``setpoint.sweep`` and the command ``setpoint sweep``.

Neither holds a trajectory per run: the chunks keep what each run reports and the
few trajectories a figure draws (``figure_keep``: a sample spread over the study,
the failing runs up to a cap, bands of all of them), and each chunk goes to the
consumers (the command's streamed JSON and table, the library's Columns) as it
arrives.  So the memory of a study is a few chunks' plus a few numbers a run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from .study import ChunkResult, Collector, Keep, Report

# A figure draws at most this many runs of a study (spread evenly over it) and this
# many of its failing runs, over envelope and percentile bands of all of them.
OVERLAY, FAILURES = 300, 100


def figure_keep(layout, output: str | None, closed_loop: bool, mode: str, total: int) -> Keep:
    """The trajectories a study's figure draws (every run up to OVERLAY): the plant's
    states, then the output and inputs closed loop or the outputs open loop, with
    bands over every run for a grid or Monte Carlo of more than OVERLAY runs."""
    plant = tuple(layout.state_names[:layout.n_plant])
    channels = (plant + (output,) + tuple(layout.input_names) if closed_loop
                else plant + tuple(layout.outputs))
    bands = channels if mode != "one-at-a-time" and total > OVERLAY else ()
    return Keep(total, OVERLAY, FAILURES, bands)


def open_stream(plan, runs: Sequence, base: dict, t, options, report: Report, keep: Keep, *,
                threads: int | None = None, dask: str | None = None,
                dask_timeout: float = 60.0, progress=None):
    """The study's ChunkResults in run order: on the local cores, or on the Dask
    cluster at ``dask`` (its scheduler's address)."""
    if dask:
        from .distributed import DaskStream
        return DaskStream(dask, plan, runs, base, t, options, report, keep, progress=progress,
                          timeout=dask_timeout)
    from .pipeline import LocalStream
    return LocalStream(plan, runs, base, t, options, report, keep, threads=threads,
                       progress=progress)


def collect(stream, collector: Collector,
            consumers: Sequence[Callable[[ChunkResult], None]] = ()) -> Collector:
    """Take the chunks in run order into ``collector`` (counts, the kept trajectories,
    bands) and hand each to ``consumers`` as it arrives; a chunk is then dropped.
    Ctrl-C stops the runs in flight; the chunks finished by then still come."""
    from .._files import interrupts_deferred
    chunks = iter(stream)
    while True:
        try:
            res = next(chunks)
            # a chunk is taken whole or not at all: counted, written and tabled
            # alike, so a document cut by Ctrl-C still lists what it counts
            with interrupts_deferred():
                collector.add(res)
                for consume in consumers:
                    consume(res)
        except StopIteration:
            return collector
        except KeyboardInterrupt:
            stream.interrupt()


def tail(stream, collector: Collector, requested: int, t_start: float, t_ready: float,
         closed_loop: bool, reference: float | None) -> dict:
    """The sweep document's keys known once every run is in (docs/reference/json-output.md)."""
    stats = stream.stats
    # interrupted: Ctrl-C cut runs short (one that came while the last chunk was taken
    # in left nothing out)
    cut = bool(stream.interrupted) and collector.finished < requested
    doc = {"failed": collector.failed, "finished": collector.finished, "requested": requested,
           "interrupted": cut, "elapsed_s": stats.get("batch_s"),
           "prepare_s": t_ready - t_start, "total_s": time.perf_counter() - t_start,
           "backend": stats.get("backend")}
    if stats.get("retried") is not None:
        doc["retried"] = stats["retried"]
    if stats.get("stopped") is not None:
        doc["stopped"] = stats["stopped"]
    if closed_loop:
        doc["reference"] = reference
        doc["meets"] = collector.meets
    return doc
