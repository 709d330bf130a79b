"""Seeded calibration of the uncertainty bands against simulated panels of known truth.

Truth: clamped quadratics (the three families of
:func:`gonio_fit.testing.synthetic.simulated_panels`), 15/25/45/75/110 degrees x 3
replicates, Gaussian noise of known sigma passed to the bands. The emcee 90 % band must
contain the true curve 85-95 % of the time across angles; on interior cases the
Laplace 90 % band widths must be within 20 % of emcee's.
"""

from __future__ import annotations

import numpy as np
import pytest

from gonio_fit import model
from gonio_fit.testing.synthetic import ANGLES_5, simulated_panels
from gonio_fit.uncertainty import DEFAULT_SIGMA_LAB, bands_for_sample, laplace_batch
from gonio_fit.uncertainty.levels import BAND_90, MEDIAN

SIGMA = DEFAULT_SIGMA_LAB
ANGLES = np.repeat(ANGLES_5, 3)
BAND = np.array(ANGLES_5)
LEVELS = (BAND_90[0], MEDIAN, BAND_90[1])


def _panels(family: str, count: int, seed: int):
    """(true curve at BAND (3, 5), Sample) pairs."""
    return [(model.data_points(BAND, *truth.T), s)
            for truth, s in simulated_panels(family, count, seed, sigma=SIGMA)]


def _coverage(items, method):
    hits, widths = [], []
    for truth, s in items:
        b = bands_for_sample(s, method=method, sigma=SIGMA, levels=LEVELS, band_angles_deg=BAND,
                             seed=7)
        lo, hi = b.curve[..., 0], b.curve[..., 2]
        hits.append((lo <= truth) & (truth <= hi))
        widths.append(hi - lo)
    return np.array(hits), np.array(widths)


@pytest.mark.slow
def test_emcee_90_band_covers_truth_85_to_95_percent():
    items = _panels("interior", 36, 11) + _panels("near_bound", 12, 12) + _panels("flat", 12, 13)
    hits, _ = _coverage(items, "emcee")
    by_family = {f: hits[k * 12 : (k + 1) * 12].mean() if f != "interior" else hits[:36].mean()
                 for k, f in ((0, "interior"), (3, "near_bound"), (4, "flat"))}
    print("coverage90", hits.mean(), by_family)
    assert 0.85 <= hits[:36].mean() <= 0.95  # interior family
    assert 0.85 <= hits.mean() <= 0.95  # all families, every channel and angle


@pytest.mark.slow
def test_laplace_widths_within_20_percent_of_emcee_on_interior():
    items = _panels("interior", 12, 21)
    _, w_mc = _coverage(items, "emcee")
    lab = np.stack([np.asarray(s.lab) for _, s in items])
    lap = laplace_batch(ANGLES, lab, sigma=SIGMA, levels=LEVELS, band_angles_deg=BAND)
    w_lap = lap.curve[..., 2] - lap.curve[..., 0]
    reliable = lap.reliable()
    ratio = w_lap / w_mc
    print("width ratio laplace/emcee", np.quantile(ratio[reliable], [0, 0.5, 1]),
          "reliable", reliable.mean())
    assert reliable.mean() >= 0.8
    assert np.all(np.abs(ratio[reliable] - 1.0) <= 0.2)
