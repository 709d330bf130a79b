"""The exact fitter: hard cases with exact expected properties, and global optimality
against an independent brute-force search (tests/brute.py)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from brute import brute_force_rss

import gonio_fit
from gonio_fit._x64 import x64
from gonio_fit.model import evaluate

ANGLES = np.array([15.0, 25.0, 45.0, 75.0, 110.0])


def clamped(angles, face, flop, tc):
    with x64():  # the curve in float64, as the fitter sees it
        return np.array(evaluate(np.asarray(angles, float), face, flop, tc))


def rel_excess(rss, best):
    return (rss - best) / max(best, 1e-12)


def family(kind: str, n: int, seed: int):
    """Fixed-seed curve families: (angles, values (n, k))."""
    rng = np.random.default_rng(seed)
    angles = ANGLES
    face = rng.uniform(10, 100, n)
    flop = rng.uniform(0, 60, n)
    tc = rng.uniform(20, 170, n)
    noise = rng.choice([0.0, 0.05, 0.5, 3.0], n)
    if kind == "flat":
        flop = face.copy()
    elif kind == "apex_before_0":
        tc = rng.uniform(-60, -1, n)
    elif kind == "apex_beyond_last":
        tc = rng.uniform(115, 400, n)
    elif kind == "three_angles":
        angles = np.array([15.0, 45.0, 110.0])
    elif kind == "seven_angles":
        angles = np.array([10.0, 15.0, 25.0, 45.0, 60.0, 75.0, 110.0])
    y = clamped(angles[None], face[:, None], flop[:, None], tc[:, None])
    y = y + noise[:, None] * rng.normal(size=y.shape)
    return angles, y


FAMILIES = [
    "realistic", "flat", "apex_before_0", "apex_beyond_last", "three_angles", "seven_angles"
]


@pytest.mark.parametrize("kind", FAMILIES)
def test_never_worse_than_brute_force(kind):
    angles, y = family(kind, 15, seed=FAMILIES.index(kind))
    r = gonio_fit.fit(angles, y)
    for i in range(len(y)):
        best = brute_force_rss(angles, y[i])
        assert r.rss[i] <= best * (1 + 1e-9) + 1e-12, (kind, i, r.rss[i], best)


def test_shared_clamp_never_worse_than_brute_force():
    rng = np.random.default_rng(11)
    y = np.stack([family("realistic", 15, seed=20 + k)[1] for k in range(3)], axis=1)
    y += rng.normal(0, 0.3, y.shape)
    r = gonio_fit.fit(ANGLES, y, clamp="shared")
    assert r.shape == (15, 3)
    assert np.all(r.theta_c_deg == r.theta_c_deg[:, :1])
    for i in range(len(y)):
        best = brute_force_rss(ANGLES, y[i])
        assert r.rss[i].sum() <= best * (1 + 1e-9) + 1e-12
    # Shared can never beat per-channel, and BIC is reported for both.
    per = gonio_fit.fit(ANGLES, y)
    assert np.all(r.rss.sum(-1) >= per.rss.sum(-1) * (1 - 1e-12))
    assert r.bic_shared.shape == (15,) and r.bic_per_channel.shape == (15,)


def test_rss_is_explicit_residual_sum():
    angles, y = family("realistic", 50, seed=5)
    r = gonio_fit.fit(angles, y)
    model = clamped(angles[None], r.face[:, None], r.flop[:, None], r.theta_c_deg[:, None])
    np.testing.assert_allclose(r.rss, ((y - model) ** 2).sum(-1), rtol=1e-12, atol=1e-20)


def test_exact_clamped_data_recovered():
    face, flop, tc = 92.1, 5.65, 71.7
    r = gonio_fit.fit(ANGLES, clamped(ANGLES, face, flop, tc))
    assert r.status == "ok"
    np.testing.assert_allclose([r.face, r.flop, r.theta_c_deg], [face, flop, tc], rtol=1e-9)
    assert r.rss < 1e-20


def test_blue_metallic_example():
    # L* of a blue metallic at 15, 25, 45, 75, 110 deg (the example).
    r = gonio_fit.fit(ANGLES, [61, 40, 19, 7, 4])
    assert r.status == "ok"
    assert 85 < r.face < 100 and 0 < r.flop < 8 and 60 < r.theta_c_deg < 80
    assert r.rss == pytest.approx(brute_force_rss(ANGLES, np.array([61, 40, 19, 7, 4.0])), rel=1e-9)


def test_flat_channel():
    r = gonio_fit.fit(ANGLES, np.full(5, 42.5))
    assert r.status == "flat"
    assert r.face == r.flop == pytest.approx(42.5, abs=1e-12)
    assert r.rss == pytest.approx(0.0, abs=1e-20)


def test_near_flat_channel_is_finite_and_optimal():
    y = 30.0 + 1e-9 * np.array([1.0, -2.0, 0.5, 3.0, -1.0])
    r = gonio_fit.fit(ANGLES, y)
    assert np.isfinite([r.face, r.flop, r.theta_c_deg, r.A, r.B, r.C]).all()
    assert r.rss <= brute_force_rss(ANGLES, y) * (1 + 1e-9) + 1e-30


def test_apex_before_zero_is_constant():
    # theta_c <= 0 describes the constant flop: data that rises is best fitted flat
    # or with its apex inside the admissible range, never with a NaN.
    y = clamped(ANGLES, 40.0, 30.0, -20.0)
    r = gonio_fit.fit(ANGLES, y)
    assert r.status == "flat"
    assert r.flop == pytest.approx(30.0)


def test_apex_beyond_last_angle():
    y = clamped(ANGLES, 80.0, 10.0, 160.0)
    r = gonio_fit.fit(ANGLES, y)
    assert r.status == "ok"
    np.testing.assert_allclose([r.face, r.flop, r.theta_c_deg], [80.0, 10.0, 160.0], rtol=1e-8)


def test_apex_beyond_bound_reports_at_bound():
    y = clamped(ANGLES, 80.0, 10.0, 400.0)
    r = gonio_fit.fit(ANGLES, y)
    assert r.status == "at_bound"
    assert r.theta_c_deg == 180.0
    assert r.rss <= brute_force_rss(ANGLES, y) * (1 + 1e-9)


def test_straight_line_goes_to_bound():
    y = 50.0 - 0.2 * ANGLES
    r = gonio_fit.fit(ANGLES, y)
    assert r.status == "at_bound"
    assert r.rss <= brute_force_rss(ANGLES, y) * (1 + 1e-9) + 1e-12


def test_exactly_three_angles_exact_fit():
    angles = np.array([15.0, 45.0, 110.0])
    y = clamped(angles, 70.0, 12.0, 90.0)
    r = gonio_fit.fit(angles, y)
    assert r.rss < 1e-18
    np.testing.assert_allclose(clamped(angles, r.face, r.flop, r.theta_c_deg), y, atol=1e-9)


def test_replicates_in_shuffled_order():
    rng = np.random.default_rng(2)
    angles = np.repeat(ANGLES, 3)
    y = clamped(angles, 90.0, 8.0, 70.0) + rng.normal(0, 0.2, angles.size)
    order = rng.permutation(angles.size)
    a = gonio_fit.fit(angles, y)
    b = gonio_fit.fit(angles[order], y[order])
    np.testing.assert_allclose([a.face, a.flop, a.theta_c_deg, a.rss],
                               [b.face, b.flop, b.theta_c_deg, b.rss], rtol=1e-10)
    assert a.rss <= brute_force_rss(angles, y) * (1 + 1e-9)


def test_tiny_travel_near_L100():
    # Cancellation: face and flop differ by 1e-6 near 100.
    y = clamped(ANGLES, 100.0 + 1e-6, 100.0, 60.0)
    r = gonio_fit.fit(ANGLES, y)
    np.testing.assert_allclose(r.face - r.flop, 1e-6, rtol=1e-4)
    assert r.theta_c_deg == pytest.approx(60.0, rel=1e-4)


def test_one_active_point_plateau_is_non_unique():
    # Only the first angle differs: any theta_c in (15, 25] fits exactly.
    y = np.array([60.0, 20.0, 20.0, 20.0, 20.0])
    r = gonio_fit.fit(ANGLES, y)
    assert r.status == "non_unique"
    assert r.theta_c_deg == 25.0  # the largest theta_c: smallest |face - flop|
    assert r.rss < 1e-20
    assert r.flop == pytest.approx(20.0)


def test_weight_zero_ignores_points_and_pads_ragged_batches():
    y = clamped(ANGLES, 90.0, 8.0, 70.0)
    y_bad = y.copy()
    y_bad[2] = 1e6
    w = np.array([1, 1, 0, 1, 1.0])
    a = gonio_fit.fit(ANGLES, y_bad, weights=w)
    b = gonio_fit.fit(np.delete(ANGLES, 2), np.delete(y, 2))
    np.testing.assert_allclose([a.face, a.flop, a.theta_c_deg], [b.face, b.flop, b.theta_c_deg],
                               rtol=1e-9)


def test_outlier_does_not_break_optimality():
    y = clamped(ANGLES, 90.0, 8.0, 70.0)
    y[3] += 25.0
    r = gonio_fit.fit(ANGLES, y)
    assert r.rss <= brute_force_rss(ANGLES, y) * (1 + 1e-9)


def test_batch_shapes_and_per_curve_angles():
    angles, y = family("realistic", 12, seed=9)
    r = gonio_fit.fit(angles, y.reshape(3, 4, 5))
    assert r.shape == (3, 4) and r.status.shape == (3, 4)
    per_curve = np.broadcast_to(angles, y.shape)
    r2 = gonio_fit.fit(per_curve, y)
    np.testing.assert_allclose(r2.rss, r.rss.ravel(), rtol=1e-12, atol=1e-18)
    assert isinstance(r[1, 2].face, np.ndarray)


def test_result_is_immutable():
    r = gonio_fit.fit(ANGLES, [61, 40, 19, 7, 4])
    with pytest.raises((AttributeError, TypeError)):
        r.face = 1.0
    with pytest.raises(ValueError):
        r.rss[...] = 0


@pytest.mark.parametrize(
    ("angles", "values", "message"),
    [
        ([15, 25], [1, 2], "at least 3"),
        ([15, 15, 25, 25], [1, 2, 3, 4], "at least 3"),
        ([-15, 15, 25, 45], [1, 2, 3, 4], "negative"),
        ([15, 25, 45], [1, np.nan, 3], "NaN"),
        ([15, 25, np.inf], [1, 2, 3], "NaN or inf"),
        ([15, 25, 45], [1, 2], "values have"),
    ],
)
def test_bad_input_raises(angles, values, message):
    with pytest.raises(ValueError, match=message):
        gonio_fit.fit(angles, values)


def test_shared_needs_three_channels_and_proportional_weights():
    with pytest.raises(ValueError, match="3, n"):
        gonio_fit.fit(ANGLES, np.ones((2, 5)), clamp="shared")
    w = np.ones((3, 5))
    w[1, 2] = 2.0
    with pytest.raises(ValueError, match="proportional"):
        gonio_fit.fit(ANGLES, np.ones((3, 5)), weights=w, clamp="shared")


def test_float32_input_is_upcast():
    y = clamped(ANGLES, 90.0, 8.0, 70.0).astype(np.float32)
    r = gonio_fit.fit(ANGLES.astype(np.float32), y)
    assert r.face.dtype == np.float64
    ref = gonio_fit.fit(ANGLES, y.astype(np.float64))
    assert r.rss == ref.rss


def test_fit_one_matches_fit(monkeypatch):
    """The numpy path of fit_one is fit itself, bit for bit (its compiled path is held
    to it in test_fit_scalar)."""
    monkeypatch.setattr(importlib.import_module("gonio_fit.fit"), "_fit_one_compiled", None)
    angles, y = family("realistic", 3, seed=4)
    a = gonio_fit.fit_one(angles, y)
    b = gonio_fit.fit(angles, y)
    np.testing.assert_array_equal(a.face, b.face)
    np.testing.assert_array_equal(a.theta_c_deg, b.theta_c_deg)
    np.testing.assert_array_equal(a.status, b.status)


def test_large_batch_crosses_chunks():
    angles, y = family("realistic", 20000, seed=8)
    r = gonio_fit.fit(angles, y)
    idx = np.array([0, 1, 8191, 8192, 16383, 16384, 19999])
    sub = gonio_fit.fit(angles, y[idx])
    np.testing.assert_allclose(r.rss[idx], sub.rss, rtol=1e-9, atol=1e-20)
    np.testing.assert_allclose(r.theta_c_deg[idx], sub.theta_c_deg, rtol=1e-9)
    assert np.isfinite(r.face).all() and np.isfinite(r.theta_c_deg).all()
