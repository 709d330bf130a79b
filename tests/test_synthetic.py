"""Synthetic curve families: deterministic, of the documented shapes and truths."""

from __future__ import annotations

import numpy as np
import pytest

from gonio_fit.testing import synthetic


@pytest.mark.parametrize("name", synthetic.FAMILIES)
def test_family_is_deterministic_and_read_only(name):
    a = synthetic.family(name, 50)
    b = synthetic.family(name, 50)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.values.shape == (50, a.angles_deg.size)
    assert np.all(np.isfinite(a.values))
    assert not np.array_equal(a.values, synthetic.family(name, 50, seed=1).values)
    with pytest.raises(ValueError):
        a.values[0, 0] = 0.0


@pytest.mark.parametrize("name", synthetic.FAMILIES)
def test_noise_around_the_truth_has_the_documented_sigma(name):
    cs = synthetic.family(name, 2000)
    noise = cs.values - cs.clean()
    assert abs(noise.mean()) < 0.05 * cs.noise_sigma + 0.01
    assert noise.std() == pytest.approx(cs.noise_sigma, rel=0.05)


def test_angles_and_truth_ranges():
    assert tuple(synthetic.family("realistic5", 1).angles_deg) == (15, 25, 45, 75, 110)
    assert synthetic.family("seven", 1).angles_deg.size == 7
    assert synthetic.family("three", 1).angles_deg.size == 3
    flat = synthetic.family("flat", 100)
    np.testing.assert_array_equal(flat.face, flat.flop)
    beyond = synthetic.family("apex_beyond", 100)
    assert np.all(beyond.theta_c_deg > beyond.angles_deg.max())
    apex = synthetic.family("apex_before_0", 100)
    A, B, _ = apex.truth_abc
    assert np.all(-B / (2 * A) < 0)
    real = synthetic.family("realistic5", 500)
    assert np.all((real.theta_c_deg >= 50) & (real.theta_c_deg <= 140))
    # Real metallic L* curves fall steeply: some curves lose > 50 units.
    assert np.any(real.face - real.flop > 50)


def test_bad_arguments_rejected_and_empty_allowed():
    with pytest.raises(ValueError, match="unknown family"):
        synthetic.family("wavy", 3)
    with pytest.raises(ValueError):
        synthetic.family("flat", -1)
    assert synthetic.family("flat", 0).values.shape == (0, 5)
