"""The one read-only-array helper: every matrix a frozen result holds goes through it."""

from __future__ import annotations

import numpy as np


def read_only(a, shape: tuple[int, ...] | None = None, *, copy: bool = True) -> np.ndarray:
    """A float copy of ``a`` (reshaped to ``shape`` when given) that cannot be written:
    a frozen dataclass holding it then really is immutable.  ``copy=False``: a read-only
    view of ``a`` when it already is a float array (results that share one batch)."""
    arr = np.array(a, dtype=float) if copy else np.asarray(a, dtype=float).view()
    if shape is not None:
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr
