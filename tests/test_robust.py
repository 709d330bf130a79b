"""Robust fit: a planted outlier is flagged and the refit is close to the clean truth.

All curves here have 5 angles x 3 replicates (15 points), the bundled sample
layout, so that the compiled solver is shared between tests.
"""

from __future__ import annotations

import numpy as np
import pytest

import gonio_fit
from gonio_fit.fit.robust import ROBUST_STATUS_VALUES, RobustFitResult, robust_fit

ANGLES = np.repeat([15.0, 25.0, 45.0, 75.0, 110.0], 3)
TRUTH = (90.0, 5.0, 100.0)  # face, flop, theta_c: a steep metallic L*
SIGMA = 0.12
OUTLIER = 4.0  # about 33 sigma


def clamped(angles, face, flop, tc):
    s = np.maximum(0.0, 1.0 - np.asarray(angles) / tc)
    return flop + (face - flop) * s * s


CLEAN = clamped(ANGLES, *TRUTH)


def noisy(seed: int, shape=()):
    rng = np.random.default_rng(seed)
    return CLEAN + rng.normal(0.0, SIGMA, (*shape, ANGLES.size))


@pytest.mark.parametrize("loss", ["huber", "soft_l1"])
def test_planted_outlier_is_the_flagged_point_and_refit_is_close_to_clean(loss):
    y = noisy(1)
    planted = 4  # second replicate at 25 degrees
    y_bad = y.copy()
    y_bad[planted] += OUTLIER
    res = robust_fit(ANGLES, y_bad, loss=loss, sigma=SIGMA)
    assert np.flatnonzero(res.outliers).tolist() == [planted]
    assert res.status == "ok"

    # The exact least-squares fit of the data without the planted point.
    keep = (np.arange(ANGLES.size) != planted).astype(float)
    clean_fit = gonio_fit.fit(ANGLES, y_bad, weights=keep)
    got = np.array([res.face, res.flop, res.theta_c_deg])
    ref = np.array([clean_fit.face, clean_fit.flop, clean_fit.theta_c_deg])
    start = np.array([res.start.face, res.start.flop, res.start.theta_c_deg])
    # Least squares is dragged by the outlier; the robust refit is not.
    assert abs(start[0] - ref[0]) > 0.5
    assert np.all(np.abs(got - ref) < [0.2, 0.05, 0.3]), (got, ref)
    assert np.all(np.abs(got - TRUTH) < [0.3, 0.1, 0.5]), (got, TRUTH)
    assert np.all(np.abs(got - ref) < np.abs(start - ref))
    # The residuals are those of the returned curve.
    np.testing.assert_allclose(
        res.residuals, y_bad - clamped(ANGLES, res.face, res.flop, res.theta_c_deg), atol=1e-12
    )


def test_planted_outliers_flagged_with_estimated_sigma_over_a_batch():
    rng = np.random.default_rng(7)
    y = noisy(2, (64,))
    planted = rng.integers(0, ANGLES.size, 64)
    sign = rng.choice([-1.0, 1.0], 64)
    y[np.arange(64), planted] += sign * OUTLIER
    res = robust_fit(ANGLES, y)
    assert res.outliers.shape == (64, ANGLES.size)
    assert np.all(res.outliers[np.arange(64), planted])
    others = res.outliers.copy()
    others[np.arange(64), planted] = False
    # Estimated sigma on 15 - 3 - 1 degrees of freedom: a few false alarms are
    # expected (t-distributed residuals; P(|t_11| > 3) is 1.2 %).
    assert others.mean() < 0.025
    # With the noise level given, false alarms are at the Gaussian rate (0.27 %).
    known = robust_fit(ANGLES, y, sigma=SIGMA)
    assert np.all(known.outliers[np.arange(64), planted])
    assert known.outliers.sum() - 64 <= 0.01 * others.size
    # Sigma is estimated near the true noise level, not inflated by the outlier.
    assert 0.8 * SIGMA < np.median(res.sigma) < 1.2 * SIGMA
    # Robust refit is closer to the clean truth than least squares, on average.
    err_robust = np.abs(res.face - TRUTH[0])
    err_ls = np.abs(res.start.face - TRUTH[0])
    assert np.mean(err_robust) < 0.5 * np.mean(err_ls)
    assert set(np.unique(res.status)) <= set(ROBUST_STATUS_VALUES)


def test_clean_data_has_no_flags():
    # Noise bounded by 2 sigma: no reading is beyond k = 3 sigma of the truth.
    rng = np.random.default_rng(3)
    y = CLEAN + np.clip(rng.normal(0.0, SIGMA, (64, ANGLES.size)), -2 * SIGMA, 2 * SIGMA)
    with_sigma = robust_fit(ANGLES, y, sigma=SIGMA)
    assert not with_sigma.outliers.any()
    assert np.all(with_sigma.status == "ok")
    estimated = robust_fit(ANGLES, y, loss="huber")
    assert estimated.outliers.mean() < 0.01
    # Without outliers the robust fit stays near the least-squares optimum.
    np.testing.assert_allclose(with_sigma.face, with_sigma.start.face, atol=0.3)
    np.testing.assert_allclose(with_sigma.theta_c_deg, with_sigma.start.theta_c_deg, atol=1.0)


def test_exact_data_flags_only_the_planted_point_with_zero_scale():
    y = np.stack([CLEAN, CLEAN.copy(), CLEAN, CLEAN])
    y[1, 9] -= 1.0
    res = robust_fit(ANGLES, y)
    assert not res.outliers[[0, 2, 3]].any()
    assert np.flatnonzero(res.outliers[1]).tolist() == [9]
    assert res.status[0] == "zero_scale"
    # Least squares spreads the 1.0 error; the robust fit nearly ignores it.
    assert abs(res.start.face[1] - TRUTH[0]) > 0.05
    assert abs(res.face[1] - TRUTH[0]) < 0.02
    assert abs(res.theta_c_deg[1] - TRUTH[2]) < 0.05


def test_batch_shapes_and_immutability():
    y = noisy(4, (2, 2))
    res = robust_fit(ANGLES, y, sigma=np.full((2, 2), SIGMA))
    assert isinstance(res, RobustFitResult)
    for name in ("face", "flop", "theta_c_deg", "A", "B", "C", "sigma", "status"):
        assert getattr(res, name).shape == (2, 2), name
    assert res.outliers.shape == (2, 2, ANGLES.size)
    assert res.residuals.shape == (2, 2, ANGLES.size)
    assert res.shape == (2, 2)
    with pytest.raises(ValueError):
        res.face[0, 0] = 1.0
    with pytest.raises(AttributeError):
        res.k = 2.0  # type: ignore[misc]
    # Coefficients agree with the control points (paper eq. 3).
    A, B, C = gonio_fit.control_to_coefficients(res.face, res.flop, res.theta_c_deg)
    np.testing.assert_allclose(res.A, A)
    np.testing.assert_allclose(res.C, C)
    # Each curve of the batch equals its own single-curve fit.
    one = robust_fit(ANGLES, y[1, 0], sigma=SIGMA)
    np.testing.assert_allclose(one.face, res.face[1, 0], rtol=1e-9)
    np.testing.assert_allclose(one.theta_c_deg, res.theta_c_deg[1, 0], rtol=1e-9)


def test_few_points_status_without_sigma():
    angles = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
    y = clamped(angles, *TRUTH) + np.array([0.1, -0.05, 0.02, 0.07, -0.1])
    assert robust_fit(angles, y).status == "few_points"
    assert robust_fit(angles, y, sigma=SIGMA).status == "ok"


def test_bad_arguments():
    y = noisy(5)
    with pytest.raises(ValueError, match="loss"):
        robust_fit(ANGLES, y, loss="cauchy")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="k must"):
        robust_fit(ANGLES, y, k=0.0)
    with pytest.raises(ValueError, match="sigma"):
        robust_fit(ANGLES, y, sigma=-1.0)
    with pytest.raises(ValueError, match="negative"):
        robust_fit(-ANGLES, y)
