"""The stretched-exponential fit (gonio_fit.fit.stretched) against a dense reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from gonio_fit.fit import stretched
from gonio_fit.testing import samples

ANGLES = np.array([15.0, 25.0, 45.0, 75.0, 110.0])


def reference_rss(theta, lab, w, n_p=161, n_tau=161):
    """Dense brute force written from the formula y = flop + D exp(-(θ/τ)^p), with
    the linear (flop, D) of every channel by weighted least squares (numpy lstsq on
    the sqrt-weighted design), then Nelder-Mead from the best grid point."""
    sw = np.sqrt(w)

    def rss(p, tau):
        basis = np.exp(-((theta / tau) ** p))
        X = np.stack([np.ones_like(theta), basis], axis=1) * sw[:, None]
        coef, *_ = np.linalg.lstsq(X, lab * sw[:, None], rcond=None)
        return float(np.sum((X @ coef - lab * sw[:, None]) ** 2))

    ps = np.linspace(stretched.P_MIN, stretched.P_MAX, n_p)
    taus = np.geomspace(stretched.TAU_MIN_DEG, stretched.TAU_MAX_DEG, n_tau)
    # The grid in one go: weighted normal equations of (1, basis), solved per grid point.
    basis = np.exp(-((theta[None, None, :] / taus[None, :, None]) ** ps[:, None, None]))
    X = np.stack([np.ones_like(basis), basis], axis=-1)  # (P, T, n, 2)
    XtX = np.einsum("ptni,n,ptnj->ptij", X, w, X) + 1e-300 * np.eye(2)
    coef = np.linalg.pinv(XtX) @ np.einsum("ptni,n,nk->ptik", X, w, lab)
    grid = np.einsum("n,ptnk->pt", w, (np.einsum("ptni,ptik->ptnk", X, coef) - lab) ** 2)
    i, j = np.unravel_index(np.argmin(grid), grid.shape)

    def objective(z):
        p = np.clip(z[0], stretched.P_MIN, stretched.P_MAX)
        tau = np.exp(np.clip(z[1], np.log(stretched.TAU_MIN_DEG), np.log(stretched.TAU_MAX_DEG)))
        return rss(p, tau)

    res = minimize(objective, [ps[i], np.log(taus[j])], method="Nelder-Mead",
                   options={"xatol": 1e-9, "fatol": 1e-13, "maxiter": 800})
    return min(res.fun, grid[i, j])


def _cases():
    rng = np.random.default_rng(7)
    out = []
    for panel in samples.PANELS[:4]:
        out.append((ANGLES, panel.lab(ANGLES), np.ones(ANGLES.size)))
    # Replicates with noise and uneven weights at seven angles.
    a7 = np.repeat([15.0, 25.0, 35.0, 45.0, 60.0, 75.0, 110.0], 2)
    lab = samples.PANELS[4].lab(a7) + rng.normal(0, 0.3, (a7.size, 3))
    out.append((a7, lab, rng.uniform(0.5, 2.0, a7.size)))
    return out


@pytest.fixture(scope="module")
def fitted():
    cases = _cases()
    n = max(c[0].size for c in cases)
    theta = np.ones((len(cases), n))
    lab = np.zeros((len(cases), n, 3))
    w = np.zeros((len(cases), n))
    for i, (a, y, wi) in enumerate(cases):
        theta[i, : a.size], lab[i, : a.size], w[i, : a.size] = a, y, wi
    return cases, stretched.fit(theta, lab, weights=w)  # one batched call, padded


def test_matches_a_dense_reference(fitted):
    cases, result = fitted
    assert result.shape == (len(cases),)
    for i, (a, y, w) in enumerate(cases):
        ref = reference_rss(a, y, w)
        got = float(result.rss[i])
        # Never worse than the brute force, and the brute force cannot beat the optimum.
        assert got <= ref * (1 + 1e-7) + 1e-10, (i, got, ref)
        assert got >= ref * (1 - 1e-4) - 1e-8, (i, got, ref)
        assert result.status[i] in ("ok", "at_bound")
        assert result.gap[i] == 0.0


def test_reported_parameters_reproduce_the_rss(fitted):
    cases, result = fitted
    for i, (a, y, w) in enumerate(cases):
        r = result[i]
        # The independent form: D exp(-(θ/τ)^p) with face defined at 15°.
        D = (r.face - r.flop) / np.exp(-((15.0 / r.tau_deg) ** r.sharpness))
        model = r.flop + D * np.exp(-((a[:, None] / r.tau_deg) ** r.sharpness))
        np.testing.assert_allclose(np.sum(w[:, None] * (y - model) ** 2), r.rss, rtol=1e-9,
                                   atol=1e-12)
        np.testing.assert_allclose(r(a), model, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(r(np.array([15.0]))[0], r.face, rtol=1e-12)
        assert stretched.TAU_MIN_DEG <= r.tau_deg <= stretched.TAU_MAX_DEG


def test_ends_are_held_and_finite(fitted):
    _, result = fitted
    r = result[0]
    t = np.linspace(0, 180, 721)
    y = r(t)
    assert np.isfinite(y).all()
    np.testing.assert_array_equal(r(np.array([0.0, 5.0, 14.0])), np.repeat(r(np.array([15.0])),
                                                                           3, axis=0))
    np.testing.assert_array_equal(r(np.array([130.0, 180.0])), np.repeat(r(np.array([110.0])),
                                                                         2, axis=0))


def test_replicates_equal_weights():
    y = samples.PANELS[0].lab(ANGLES) + np.array([0.3, -0.1, 0.05])[None] * np.arange(5)[:, None]
    doubled = stretched.fit(np.concatenate([ANGLES, ANGLES[:1]]), np.concatenate([y, y[:1]]))
    weighted = stretched.fit(ANGLES, y, weights=[2.0, 1, 1, 1, 1])
    np.testing.assert_allclose(doubled.rss, weighted.rss, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(doubled.face, weighted.face, rtol=1e-7, atol=1e-7)


def test_flat_and_bad_input():
    flat = stretched.fit(ANGLES, np.tile([[40.0, 1.0, -2.0]], (5, 1)))
    assert flat.status == "flat"
    np.testing.assert_allclose(flat(np.array([20.0, 90.0])), [[40, 1, -2]] * 2)
    with pytest.raises(ValueError, match="> 0"):
        stretched.fit([0.0, 15.0, 45.0], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="3 distinct"):
        stretched.fit([15.0, 15.0, 45.0], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        stretched.fit(ANGLES, np.full((5, 3), np.nan))


def test_fitted_curves_have_no_shoulder():
    # p <= 1 (the stretched regime): every fitted channel is monotone and has one
    # curvature sign over the measured range, also with a reading left out (the
    # case where a compressed p > 1 could put a step into the gap).
    a4 = np.array([15.0, 45.0, 75.0, 110.0])
    lab = np.stack([panel.lab(a4) for panel in samples.PANELS])
    result = stretched.fit(a4, lab)
    assert np.all(result.sharpness <= 1.0)
    t = np.linspace(15.0, 110.0, 400)
    y = result(t)  # (panels, 400, 3)
    d1, d2 = np.diff(y, axis=1), np.diff(y, 2, axis=1)
    scale = np.abs(y).max() * 1e-12
    for k in range(3):
        for s in range(len(samples.PANELS)):
            assert np.all(d1[s, :, k] <= scale) or np.all(d1[s, :, k] >= -scale), (s, k)
            assert np.all(d2[s, :, k] <= scale) or np.all(d2[s, :, k] >= -scale), (s, k)
