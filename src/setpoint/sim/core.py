"""Run a compiled System on a batch: C threads, a stop flag, a progress counter.

ctypes releases the GIL during the call, so the batch is split into one
contiguous slice per core and each slice runs in its own thread.  The main
thread waits in short intervals: it feeds a progress callback from the
counters the C loop increments, and on Ctrl-C it raises the stop flag, so
the runs already finished are kept and the interrupted ones say so.
"""

from __future__ import annotations

import ctypes
import os
import threading
from dataclasses import dataclass

import numpy as np

from .. import ranges

STATUS = {
    0: "ok",
    1: "the right-hand side became NaN or Inf (e.g. the square root of a negative "
       "number, a division by zero, or a state outside the model's domain)",
    2: "blow-up: a state exceeded the bound {blowup:g} in magnitude",
    3: "the step size fell below the resolution of t (a singularity or a "
       "finite-time blow-up)",
    4: "too many steps ({maxsteps:d}); the problem may be stiff or the tolerances too tight",
    5: "interrupted",
    6: "the initial state is not finite",
    -1: "not run (interrupted before it started)",
}


@dataclass
class Options:
    rtol: float = 1e-6
    atol: float = 1e-9
    hmax: float = 0.0          # 0: the whole interval
    blowup: float = 1e12
    maxsteps: int = 5_000_000

    def __post_init__(self) -> None:
        ranges.RTOL.check(self.rtol)
        ranges.ATOL.check(self.atol)

    def array(self) -> np.ndarray:
        return np.array([self.rtol, self.atol, self.hmax, self.blowup, float(self.maxsteps)])

    def message(self, code: int) -> str:
        return STATUS.get(code, f"status {code}").format(blowup=self.blowup,
                                                         maxsteps=self.maxsteps)


@dataclass
class RawBatch:
    X: np.ndarray        # (nrun, npts, n)
    Y: np.ndarray        # (nrun, npts, ny + nu)
    status: np.ndarray   # (nrun,) int
    tfail: np.ndarray    # (nrun,)
    nout: np.ndarray     # (nrun,) grid points reached
    interrupted: bool = False


def _ptr(a: np.ndarray, offset: int = 0, kind=ctypes.c_double):
    return ctypes.cast(ctypes.c_void_p(int(a.ctypes.data) + int(offset) * a.itemsize),
                       ctypes.POINTER(kind))


def default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:       # not on Linux
        return max(1, os.cpu_count() or 1)


def run_batch(lib, n: int, ny: int, P: np.ndarray, K: np.ndarray, X0: np.ndarray,
              t: np.ndarray, breakpoints, options: Options, *, threads: int | None = None,
              progress=None, stop: np.ndarray | None = None,
              done: np.ndarray | None = None) -> RawBatch:
    """``stop``: a caller's flag (np.intc, one element) that ends the batch when set,
    shared by the batches of a chunked study; ``done``: a counter per thread (np.intc)
    the runs increment as they finish."""
    P = np.ascontiguousarray(P, float)
    nrun = P.shape[0]
    ranges.check_optional(ranges.THREADS, threads)
    K = np.ascontiguousarray(np.atleast_2d(K), float)
    X0 = np.ascontiguousarray(np.atleast_2d(X0), float)
    if K.size == 0:
        K = np.zeros((1, 1))
    kstride = K.shape[1] if K.shape[0] == nrun and nrun > 1 else 0
    xstride = X0.shape[1] if X0.shape[0] == nrun and nrun > 1 else 0
    t = np.ascontiguousarray(t, float)
    npts = t.size
    # one ascending row of breakpoint times per run, or one row for all (padded with
    # inf: the integrator stops at the first time past the horizon)
    bps = np.atleast_2d(np.asarray(breakpoints, float))
    nbrk = bps.shape[1] if bps.size else 0
    bstride = nbrk if bps.shape[0] == nrun and nrun > 1 else 0
    bps = np.ascontiguousarray(bps if nbrk else np.full((1, 1), np.inf))
    opt = options.array()
    # Rows past a run's nout are never read (trajectory.from_raw slices them off), so
    # no NaN fill: 72 MB of it cost ~15 ms on a 1000-run Monte Carlo.
    X = np.empty((nrun, npts, n))
    Y = np.empty((nrun, npts, max(ny, 1)))
    status = np.full(nrun, -1, dtype=np.intc)
    tfail = np.full(nrun, np.nan)
    nout = np.zeros(nrun, dtype=np.intc)
    if stop is None:
        stop = np.zeros(1, dtype=np.intc)
    threads = max(1, min(threads or default_threads(), nrun))
    if done is None or done.size < threads:
        done = np.zeros(threads, dtype=np.intc)
    bounds = np.linspace(0, nrun, threads + 1).astype(int)

    def work(j: int) -> None:
        a, b = bounds[j], bounds[j + 1]
        if b <= a:
            return
        lib.batch(int(b - a), _ptr(P, a * P.shape[1]), P.shape[1],
                     _ptr(K, a * kstride), kstride, _ptr(X0, a * xstride), xstride,
                     npts, _ptr(t), _ptr(bps, a * bstride), nbrk, bstride, _ptr(opt),
                     _ptr(X, a * npts * n), _ptr(Y, a * npts * Y.shape[2]),
                     _ptr(status, a, ctypes.c_int), _ptr(tfail, a), _ptr(nout, a, ctypes.c_int),
                     _ptr(stop, 0, ctypes.c_int), _ptr(done, j, ctypes.c_int))

    interrupted = False
    if threads == 1 and progress is None:
        try:
            work(0)
        except KeyboardInterrupt:      # arrives only after the C call returns
            interrupted = True
    else:
        pool = [threading.Thread(target=work, args=(j,), daemon=True) for j in range(threads)]
        for th in pool:
            th.start()
        try:
            while any(th.is_alive() for th in pool):
                for th in pool:
                    th.join(0.05)
                if progress is not None:
                    progress(int(done.sum()), nrun)
        except KeyboardInterrupt:
            interrupted = True
            stop[0] = 1
            for th in pool:
                th.join()
        if progress is not None:
            progress(int(done.sum()), nrun)
    return RawBatch(X, Y[:, :, :ny], status, tfail, nout, interrupted)
