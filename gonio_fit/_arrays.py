"""Small array helpers shared by the core."""

from __future__ import annotations

import numpy as np

__all__ = ["frozen"]


def frozen(a) -> np.ndarray:
    """``a`` as a read-only numpy array (results are immutable, like equinox modules)."""
    a = np.asarray(a)
    a.setflags(write=False)
    return a
