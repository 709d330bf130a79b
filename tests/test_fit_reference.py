"""The exact fitter against the independent dense-grid reference (gonio_fit.fit._reference,
numpy only, no code shared with the kernel), on the issue's reproducers and on the
adversarial families, with confirmed misses re-scored in exact rational arithmetic."""

from __future__ import annotations

import numpy as np
import pytest

import gonio_fit
from gonio_fit.fit import _reference as ref
from gonio_fit.model import THETA_C_FLOOR_DEG


def _explicit(x, y, w, r):
    return ref.curve_rss(x, y, w, r.face, r.flop, r.theta_c_deg)


def test_weight_zero_lowest_angle_is_not_garbage():
    x = np.array([10, 15, 25, 35, 45, 75, 110.0])
    y = np.array([20, 60, 20, 20, 20, 20, 20.0])
    w = np.array([0, 1, 1, 1, 1, 1, 1.0])
    r = gonio_fit.fit(x, y, weights=w)
    # A one-point plateau: theta_c in (15, 25] all fit exactly; the largest is returned.
    assert r.status == "non_unique" and r.theta_c_deg == 25.0
    assert abs(r.face) < 1e3 and r.flop == pytest.approx(20.0)
    explicit = _explicit(x, y, w, r)[0]
    assert explicit < 1e-20 and r.rss < 1e-20
    assert float(ref.exact_rss(x, y, w, r.face, r.flop, r.theta_c_deg)) < 1e-20


def test_optimum_just_above_second_angle():
    x = np.array([0.3271466696981478, 50.283455848911835, 73.6890092551214, 100.61679314684757])
    y = np.array([-0.4750489367427838, -0.18794372572374662, -0.18793992266635806,
                  -0.1879394140608188])
    r = gonio_fit.fit(x, y)
    assert r.status == "ok"
    exact = ref.exact_rss(x, y, np.ones(4), r.face, r.flop, r.theta_c_deg)
    # 1.293e-13 is reached at theta_c = 50.472 (the fitter used to stop at 1.110e-11).
    assert float(exact) <= float(ref.exact_profile_rss(x, y, np.ones(4), 50.472)) * (1 + 1e-9)
    assert r.theta_c_deg == pytest.approx(50.472, abs=0.01)


def test_theta_c_never_below_the_model_floor():
    x = np.array([1e-12, 3e-12, 5e-10, 8e-10])
    y = np.array([10.0, 5.0, 1.0, 1.0])
    r = gonio_fit.fit(x, y)
    assert r.theta_c_deg >= THETA_C_FLOOR_DEG
    # evaluate() reproduces the fitted curve: the reported RSS is the curve's RSS.
    explicit = ref.curve_rss(x, y, np.ones(4), r.face, r.flop, r.theta_c_deg)[0]
    assert r.rss == pytest.approx(explicit, rel=1e-12, abs=1e-24)


@pytest.mark.parametrize("scale", [2.0**-600, 2.0**520, 2.0**1000])
def test_huge_and_tiny_values_are_rescaled_exactly(scale):
    x = np.array([15, 25, 45, 75, 110.0])
    y = np.array([61, 40, 19, 7, 4.0])
    a = gonio_fit.fit(x, y)
    b = gonio_fit.fit(x, y * scale)
    assert b.status == a.status == "ok"
    assert b.face == a.face * scale and b.flop == a.flop * scale
    assert b.theta_c_deg == a.theta_c_deg
    with np.errstate(over="ignore", under="ignore"):
        assert b.rss == a.rss * scale * scale  # inf only when the RSS exceeds float64


def test_weights_rescaled_exactly():
    x = np.array([15, 25, 45, 75, 110.0])
    y = np.array([61, 40, 19, 7, 4.0])
    w = np.array([1e-6, 3.0, 1e6, 0.5, 2.0])
    a = gonio_fit.fit(x, y, weights=w)
    b = gonio_fit.fit(x, y, weights=w * 2.0**40)
    assert b.theta_c_deg == a.theta_c_deg and b.face == a.face
    assert b.rss == a.rss * 2.0**40


# Misses found by `gonio bench fit` and the 20,000-curve runs of the adversarial families
# (seeds 0-2), each fixed since: (angles, values, weights, theta_max).
FOUND = {
    # Exact data, two angles 1.3e-10 apart: the RSS is flat to round-off over the last
    # interval, the quartic's roots carry no digits (3e-20 instead of 5e-29).
    "near_coincident_flat": (
        [0.7653493588936819, 3.4785247442264655, 3.478524744693984],
        [64.88800834877989, 115.7499249242365, 115.74992493208988], [1, 1, 1], 20.0),
    "near_coincident_far": (
        [0.03165849340110993, 0.9087382639202302, 0.9087382653830931],
        [41.35889804763042, 35.89414334611651, 35.894143338345906], [1, 1, 1], 20.0),
    "coincident_at_zero": (
        [0.0, 1e-09, 81.06847493451428],
        [-71.62972304163246, -71.6297230412922, -51.54445432572963], [1, 1, 1], 500.0),
    "plateau_then_exact": (
        [0.0, 13.816802860972796, 13.816802863936184],
        [-81.55261073196799, -44.46621194739828, -44.46621194571354], [1, 1, 1], 20.0),
    # An isolated first reading with 1e-10 noise on the plateau: the optimum lies a
    # hair above the second angle (1.08x, 1.006x before).
    "isolated_first_magnitudes": (
        [4.34729360986541, 150.3853423365082, 198.07205089819013, 261.7682311171074,
         465.23704105438094],
        [296280.8800285844, 279623.32694463193, 279623.3269446586, 279623.326944554,
         279623.32694401976], [1, 1, 1, 1, 1], 500.0),
    "isolated_first": (
        [2.080055216171511, 98.08526621414966, 109.85882653528239, 172.07173068623288],
        [-38.57092814099356, 11.526544888809795, 11.526544896500532, 11.526544887711541],
        [1, 1, 1, 1], 180.0),
    # A one-point plateau after a zero weight; the exact fit needs the third angle active
    # by 2e-6 relative (the plateau's 4.3e-20 instead of 0).
    "zero_first_plateau": (
        [2.3110933107861666, 2.9971468405721104, 13.194631887565587, 22.59372430067723],
        [-105.02116451692825, 18.463848116074825, -50.348064373818666, -50.34806437411206],
        [0, 1, 1, 1], 90.0),
    # Values near 1e154: the reference's own scoring overflowed (s**2 at s = 2**512).
    "huge_values": (
        [2.5877924835041775, 3.551469706804057, 8.659383171121354, 17.091280030168182,
         17.323362548677576, 21.229284808370103, 24.815796946730174],
        [9.664780756747292e+153, 8.34198766660442e+153, 5.713669116017945e+153,
         5.7136763470595794e+153, 5.713669779133404e+153, 5.713652805325629e+153,
         5.713665641030239e+153], [1] * 7, 20.0),
}


@pytest.mark.parametrize("name", FOUND)
def test_found_misses_stay_fixed(name):
    x, y, w = (np.asarray(v, float) for v in FOUND[name][:3])
    tm = FOUND[name][3]
    r = gonio_fit.fit(x, y, weights=w, theta_max_deg=tm)
    ref_rss, face, flop, tc = ref.reference_fit(x, y[None], w[None], tm)
    mine = _explicit(x, y[None], w[None], r)
    assert np.isfinite(mine).all()
    assert not ref.miss_mask(mine, ref_rss, x, y[None], w[None], face, flop, tc)[0], (
        r.theta_c_deg, mine, tc, ref_rss)


def test_adversarial_families_against_the_reference():
    """2,000 curves over every family (200 each; the bench counts as many, seed 0): no
    miss beyond 1e-9 relative plus the 64-ulp round-off floor of :func:`ref.miss_mask`
    (measured 0 of 2,000 here and 0 of 20,000 per seed for seeds 0-2, from 2 of 2,000
    in `gonio bench fit` before the safeguarded polish), and every reported miss would
    have to survive exact rational re-scoring."""
    misses, total = [], 0
    for kind in ref.ADVERSARIAL:
        for x, y, w, tm in ref.adversarial_batches(kind, 200, seed=1):
            r = gonio_fit.fit(x, y, weights=w, theta_max_deg=tm)
            assert np.isfinite(r.face).all() and np.isfinite(r.theta_c_deg).all()
            assert np.all(r.theta_c_deg[r.status != "flat"] >= THETA_C_FLOOR_DEG)
            ref_rss, face, flop, tc = ref.reference_fit(x, y, w, tm)
            mine = _explicit(x, y, w, r)
            miss = ref.miss_mask(mine, ref_rss, x, y, w, face, flop, tc)
            total += len(y)
            for i in np.flatnonzero(miss):
                # Confirm in exact arithmetic: the reference's curve really is better.
                fe = ref.exact_rss(x[i], y[i], w[i], r.face[i], r.flop[i], r.theta_c_deg[i])
                re_ = ref.exact_rss(x[i], y[i], w[i], face[i], flop[i], tc[i])
                if fe > re_:
                    misses.append((kind, x[i].tolist(), y[i].tolist(), w[i].tolist(), tm))
    assert total >= 1900
    assert not misses, misses[:3]
