"""Property tests of the exact fit (hypothesis)."""

from __future__ import annotations

import numpy as np
from brute import brute_force_rss
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gonio_fit
from gonio_fit._x64 import uses_x64
from gonio_fit.fit import _reference as ref
from gonio_fit.model import evaluate as _evaluate

evaluate = uses_x64(_evaluate)  # the curve in float64, as the fitter sees it

ANGLES = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

values = st.lists(
    st.floats(-20, 120, allow_nan=False, allow_infinity=False), min_size=5, max_size=5
).map(np.array)


@SETTINGS
@given(
    face=st.floats(0, 120),
    flop=st.floats(0, 120),
    tc=st.floats(26.0, 175.0),
)
def test_exact_clamped_data_is_recovered(face, flop, tc):
    y = np.array(evaluate(ANGLES, face, flop, tc))
    r = gonio_fit.fit(ANGLES, y)
    scale = max(1.0, abs(face), abs(flop))
    assert r.rss <= 1e-18 * scale**2 * 5
    fitted = np.array(evaluate(ANGLES, r.face, r.flop, r.theta_c_deg))
    np.testing.assert_allclose(fitted, y, atol=1e-8 * scale)
    if abs(face - flop) > 1e-3 * scale:
        assert abs(float(r.theta_c_deg) - tc) < 1e-6 * tc


@settings(max_examples=15, deadline=None)
@given(y=values)
def test_never_above_brute_force(y):
    r = gonio_fit.fit(ANGLES, y)
    best = brute_force_rss(ANGLES, y, grid=1500)
    assert r.rss <= best * (1 + 1e-9) + 1e-9


@SETTINGS
@given(y=values, perm=st.permutations(range(5)))
def test_invariant_under_permutation(y, perm):
    perm = np.array(perm)
    a = gonio_fit.fit(ANGLES, y)
    b = gonio_fit.fit(ANGLES[perm], y[perm])
    assert abs(a.rss - b.rss) <= 1e-9 * max(a.rss, 1e-9)
    np.testing.assert_allclose(
        np.array(evaluate(ANGLES, a.face, a.flop, a.theta_c_deg)),
        np.array(evaluate(ANGLES, b.face, b.flop, b.theta_c_deg)),
        atol=1e-6 * (1 + np.abs(y).max()),
    )


@SETTINGS
@given(y=values, shift=st.floats(-50, 50))
def test_shift_moves_face_and_flop(y, shift):
    a = gonio_fit.fit(ANGLES, y)
    b = gonio_fit.fit(ANGLES, y + shift)
    tol = 1e-7 * (1 + np.abs(y).max() + abs(shift))
    assert abs(float(b.rss) - float(a.rss)) <= 1e-7 * (1 + float(a.rss)) * (1 + np.abs(y).max())
    if a.status == b.status == "ok":
        assert abs(float(b.face) - float(a.face) - shift) <= tol * 1e3
        assert abs(float(b.flop) - float(a.flop) - shift) <= tol * 1e3


weighted = st.sets(st.integers(0, 4), min_size=3, max_size=5).map(sorted)


@SETTINGS
@given(
    y=st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=5, max_size=5).map(np.array),
    w=st.lists(st.floats(0, 10), min_size=5, max_size=5).map(np.array),
    keep=weighted,
)
def test_finite_output_for_finite_input(y, w, keep):
    # Any three angles carry weight (the zero-weight first angle included); 0 elsewhere
    # is reachable too.
    w[keep] = np.maximum(w[keep], 0.1)
    r = gonio_fit.fit(ANGLES, y, weights=w)
    for a in (r.face, r.flop, r.theta_c_deg, r.A, r.B, r.C, r.rss):
        assert np.isfinite(a).all()
    assert r.status in gonio_fit.STATUS_VALUES


@settings(max_examples=25, deadline=None)
@given(y=values, w=st.lists(st.sampled_from([0.0, 1e-6, 1.0, 1e6]), min_size=5, max_size=5)
       .map(np.array), keep=weighted)
def test_never_above_reference_with_zero_weights(y, w, keep):
    w[keep] = np.where(w[keep] > 0, w[keep], 1.0)
    r = gonio_fit.fit(ANGLES, y, weights=w)
    rss, face, flop, tc = ref.reference_fit(ANGLES, y[None], w[None], 180.0)
    mine = ref.curve_rss(ANGLES, y[None], w[None], r.face, r.flop, r.theta_c_deg)
    # Within 1e-6 relative of the independent reference (the bench counts 1e-9 misses).
    assert not ref.miss_mask(mine, rss, ANGLES, y[None], w[None], face, flop, tc, rtol=1e-6)[0]


@SETTINGS
@given(y=values)
def test_float32_input_documented_accuracy(y):
    y32 = y.astype(np.float32)
    a = gonio_fit.fit(ANGLES.astype(np.float32), y32)
    b = gonio_fit.fit(ANGLES, y32.astype(np.float64))
    # float32 input is upcast exactly: identical to fitting the same numbers in float64.
    np.testing.assert_array_equal(a.rss, b.rss)
    np.testing.assert_array_equal(a.face, b.face)
