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


def test_adversarial_families_against_the_reference():
    """400 curves over every family (the bench counts thousands): no miss beyond 1e-9
    relative plus the 64-ulp round-off floor of :func:`ref.miss_mask` (measured: 0 of
    400 here, 2 of 2,000 in `gonio bench fit`, down from 20 before the Gauss-Newton
    polish), and every reported miss would have to survive exact rational re-scoring."""
    misses, total = [], 0
    for kind in ref.ADVERSARIAL:
        for x, y, w, tm in ref.adversarial_batches(kind, 50, seed=1):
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
    assert total >= 350
    assert not misses, misses[:3]
