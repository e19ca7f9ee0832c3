"""Envelope and percentile bands of many runs, accumulated chunk by chunk.

A Monte Carlo of 10⁶ runs cannot hold its trajectories, so its figure draws a
sample of them over bands computed on the fly: per time point and channel the
exact minimum and maximum (streaming), and percentiles estimated from a
fixed-bin histogram.  The bins span the first chunk's range widened by that
range on each side; a later value outside goes to the edge bin (the minimum and
maximum stay exact), so an estimate is off by at most one bin width (1/128 of
three times the first chunk's spread) as long as fewer than the percentile's
share of values fall outside.  Which chunk comes first decides the bins; the
sweep adds chunks in run order, so the bands do not depend on which thread or
worker finished first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BINS = 128
PERCENTILES = (5.0, 50.0, 95.0)


@dataclass(frozen=True)
class BandSummary:
    """What a figure draws: per channel, arrays over the time grid."""
    t: np.ndarray
    count: int                                   # runs the bands are made of
    lower: dict[str, np.ndarray]                 # minimum over runs
    upper: dict[str, np.ndarray]                 # maximum over runs
    percentiles: dict[float, dict[str, np.ndarray]]


class Bands:
    """Streaming min/max and histogram of ``channels`` (values: runs × points × channels)."""

    def __init__(self, t: np.ndarray, channels: tuple[str, ...], bins: int = BINS):
        self.t, self.channels, self.bins = np.asarray(t, float), tuple(channels), int(bins)
        self.count = 0
        self._lo = self._hi = None           # (points, channels)
        self._edge0 = self._width = None     # histogram range (points, channels)
        self._hist = None                    # (points·channels·bins,) counts

    def add(self, values: np.ndarray) -> None:
        """Add the runs of one chunk: (runs, points, channels), finite values only."""
        values = np.asarray(values, float)
        if values.shape[0] == 0:
            return
        lo, hi = values.min(axis=0), values.max(axis=0)
        if self._lo is None:
            spread = hi - lo
            # a constant channel still gets a bin width (relative to its size, or 1)
            spread = np.where(spread > 0, spread, np.maximum(np.abs(hi), 1.0) * 1e-6)
            self._edge0 = lo - spread
            self._width = 3.0 * spread / self.bins
            self._lo, self._hi = lo, hi
            self._hist = np.zeros(lo.size * self.bins, dtype=np.int64)
        else:
            np.minimum(self._lo, lo, out=self._lo)
            np.maximum(self._hi, hi, out=self._hi)
        self._hist += self._counts(values)
        self.count += values.shape[0]

    def _counts(self, values: np.ndarray) -> np.ndarray:
        k = np.floor((values - self._edge0) / self._width)
        np.clip(k, 0, self.bins - 1, out=k)
        cells = np.arange(self._lo.size).reshape(self._lo.shape) * self.bins
        flat = (k.astype(np.int64) + cells).ravel()
        return np.bincount(flat, minlength=self._hist.size)

    def summary(self) -> BandSummary | None:
        if self.count == 0:
            return None
        hist = self._hist.reshape(*self._lo.shape, self.bins)
        cum = np.cumsum(hist, axis=-1)
        pct = {}
        for q in PERCENTILES:
            target = q / 100.0 * self.count
            k = np.argmax(cum >= target, axis=-1)               # first bin reaching it
            below = np.take_along_axis(cum, k[..., None], -1)[..., 0] - \
                np.take_along_axis(hist, k[..., None], -1)[..., 0]
            inside = np.maximum(np.take_along_axis(hist, k[..., None], -1)[..., 0], 1)
            est = self._edge0 + (k + (target - below) / inside) * self._width
            est = np.clip(est, self._lo, self._hi)              # never outside the envelope
            pct[q] = {c: est[:, j] for j, c in enumerate(self.channels)}
        return BandSummary(self.t, self.count,
                           {c: self._lo[:, j].copy() for j, c in enumerate(self.channels)},
                           {c: self._hi[:, j].copy() for j, c in enumerate(self.channels)},
                           pct)
