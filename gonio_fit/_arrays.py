"""Small array helpers shared by the core."""

from __future__ import annotations

import numpy as np

__all__ = ["frozen", "pad_batch", "padded_size"]


def frozen(a) -> np.ndarray:
    """``a`` as a read-only numpy array (results are immutable, like equinox modules)."""
    a = np.asarray(a)
    a.setflags(write=False)
    return a


def padded_size(n: int, minimum: int = 4, maximum: int | None = None) -> int:
    """The batch size a kernel is called with for ``n`` items: the next power of two
    (at least ``minimum``, at most ``maximum``), so that XLA compiles a handful of
    shapes rather than one per batch size."""
    size = max(minimum, 1 << max(n - 1, 0).bit_length())
    return size if maximum is None else min(size, maximum)


def pad_batch(a, size: int, axis: int = 0) -> np.ndarray:
    """``a`` padded to ``size`` along ``axis`` with copies of its first item (a valid
    input wherever the real ones are; the caller drops the padded results)."""
    a = np.asarray(a)
    missing = size - a.shape[axis]
    if missing <= 0:
        return a
    fill = np.repeat(np.take(a, [0], axis=axis), missing, axis=axis)
    return np.concatenate([a, fill], axis=axis)
