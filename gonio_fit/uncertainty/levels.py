"""What a band reports: its quantile levels and the angles it is tabulated at.

The levels are the central 95 %, 90 % and 68 % intervals (:data:`BAND_PAIRS`, the
pairs the report draws) and the median; bands of every method, the document's
``bands.levels`` and the report use these.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BAND_68",
    "BAND_90",
    "BAND_95",
    "BAND_PAIRS",
    "DEFAULT_LEVELS",
    "MEDIAN",
    "default_band_angles",
]

#: (lower, upper) quantiles of the central 95 %, 90 % and 68 % (one-sigma) bands
BAND_95 = (0.025, 0.975)
BAND_90 = (0.05, 0.95)
BAND_68 = (0.16, 0.84)
BAND_PAIRS = (BAND_95, BAND_90, BAND_68)
MEDIAN = 0.5
DEFAULT_LEVELS = tuple(sorted({MEDIAN, *(q for pair in BAND_PAIRS for q in pair)}))


def default_band_angles(measured_deg) -> np.ndarray:
    """0 to max(110, last angle) in 2.5 degree steps, plus every measured angle."""
    measured = np.asarray(measured_deg, float)
    top = max(110.0, float(measured.max()) if measured.size else 110.0)
    grid = np.arange(0.0, top + 1e-9, 2.5)
    return np.unique(np.concatenate([grid, measured]))
