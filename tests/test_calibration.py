"""Seeded calibration of the uncertainty bands against simulated panels of known truth.

Truth: clamped quadratics (three families), 15/25/45/75/110 degrees x 3 replicates,
Gaussian noise of known sigma passed to the bands. The emcee 90 % band must
contain the true curve 85-95 % of the time across angles; on interior cases the
Laplace 90 % band widths must be within 20 % of emcee's.
"""

from __future__ import annotations

import numpy as np
import pytest

import gonio_fit
from gonio_fit.io.document import sample_from_fit
from gonio_fit.uncertainty import bands_for_sample, laplace_batch

SIGMA = (0.12, 0.08, 0.08)
ANGLES = np.repeat([15.0, 25.0, 45.0, 75.0, 110.0], 3)
BAND = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
LEVELS = (0.05, 0.5, 0.95)


def _panels(family: str, count: int, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        flop = rng.uniform([5.0, -20.0, -30.0], [60.0, 20.0, 30.0])
        if family == "flat":
            travel, tc = np.zeros(3), rng.uniform(30.0, 150.0, 3)
        else:
            travel = rng.uniform([20.0, 3.0, 3.0], [60.0, 15.0, 15.0]) * rng.choice([-1, 1], 3)
            travel[0] = abs(travel[0])
            tc = rng.uniform(*((40.0, 95.0) if family == "interior" else (160.0, 180.0)), 3)
        face = flop + travel
        truth = np.asarray(gonio_fit.sample(BAND, face, flop, tc))  # (3, 5)
        lab = np.asarray(gonio_fit.sample(ANGLES, face, flop, tc)).T
        lab = lab + rng.normal(0.0, SIGMA, lab.shape)
        s = sample_from_fit(name=f"{family}{i}", angles_deg=ANGLES, lab=lab,
                            fit_result=gonio_fit.fit(ANGLES, lab.T))
        out.append((truth, s))
    return out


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
