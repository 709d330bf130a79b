"""Clamp-point derivatives against central finite differences of the exact fit."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import gonio_fit
from gonio_fit._x64 import x64
from gonio_fit.fit.derivatives import clamp_derivatives, objective_hessian
from gonio_fit.model import evaluate
from gonio_fit.model import jacobian as model_jacobian

ANGLES = np.array([15.0, 25.0, 45.0, 75.0, 110.0, 15.0, 45.0, 75.0])


def _fd(angles, y, w, which, h_rel=1e-4, theta_max=180.0):
    out = np.zeros((3, len(y)))
    for i in range(len(y)):
        h = h_rel * (1.0 if which == "y" else w[i])
        cps = []
        for sign in (1.0, -1.0):
            yy, ww = y.copy(), w.copy()
            (yy if which == "y" else ww)[i] += sign * h
            r = gonio_fit.fit(angles, yy, weights=ww, theta_max_deg=theta_max)
            cps.append(np.array([r.face, r.flop, r.theta_c_deg]))
        out[:, i] = (cps[0] - cps[1]) / (2 * h)
    return out


def _rel_err(a, b):
    scale = np.max(np.abs(b), axis=1, keepdims=True)
    return np.max(np.abs(a - b) / np.where(scale > 0, scale, 1.0))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_interior_matches_central_differences(seed):
    rng = np.random.default_rng(seed)
    face, flop, tc = rng.uniform(40, 90), rng.uniform(2, 30), rng.uniform(50, 100)
    y = np.asarray(evaluate(ANGLES, face, flop, tc)) + rng.normal(0, 0.3, ANGLES.shape)
    w = rng.uniform(0.5, 2.0, ANGLES.shape)
    d = clamp_derivatives(ANGLES, y, weights=w)
    assert d.status == "ok"
    assert _rel_err(d.d_values, _fd(ANGLES, y, w, "y")) < 1e-6
    assert _rel_err(d.d_weights, _fd(ANGLES, y, w, "w")) < 1e-6
    # Shifting every value shifts face and flop one for one.
    assert np.allclose(d.d_values.sum(axis=-1), [1.0, 1.0, 0.0], atol=1e-9)


def test_batched_equals_single():
    rng = np.random.default_rng(5)
    y = 20 + 30 * np.maximum(0, 1 - ANGLES / rng.uniform(50, 90, (2, 3, 1))) ** 2
    y = y + rng.normal(0, 0.2, y.shape)
    d = clamp_derivatives(ANGLES, y)
    assert d.d_values.shape == (2, 3, 3, len(ANGLES)) and d.status.shape == (2, 3)
    one = clamp_derivatives(ANGLES, y[1, 2])
    assert np.allclose(d.d_values[1, 2], one.d_values, rtol=1e-10, atol=1e-12)


def test_at_bound_holds_theta_c_and_matches_fd():
    y = np.asarray(evaluate(ANGLES, 60.0, 10.0, 400.0))  # wants theta_c beyond the bound
    y = y + np.random.default_rng(3).normal(0, 0.1, y.shape)
    w = np.ones_like(y)
    d = clamp_derivatives(ANGLES, y, theta_max_deg=120.0)
    assert d.status == "at_bound"
    assert np.all(d.d_values[2] == 0)
    assert _rel_err(d.d_values, _fd(ANGLES, y, w, "y", theta_max=120.0)) < 1e-6


def test_flat_channel_is_the_weighted_mean():
    y = np.full(ANGLES.shape, 25.0)
    w = np.arange(1.0, len(ANGLES) + 1)
    d = clamp_derivatives(ANGLES, y, weights=w)
    assert d.status == "flat"
    assert np.allclose(d.d_values[0], w / w.sum()) and np.allclose(d.d_values[1], w / w.sum())
    assert np.all(d.d_values[2] == 0) and np.all(np.isfinite(d.d_weights))


def test_non_unique_plateau_is_flagged_and_finite():
    angles = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
    y = np.array([10.0, 0.0, 0.0, 0.0, 0.0])
    r = gonio_fit.fit(angles, y)
    assert r.status == "non_unique"
    d = clamp_derivatives(angles, y)
    assert d.status == "non_unique"
    assert np.all(np.isfinite(d.d_values)) and np.all(d.d_values[2] == 0)


def test_kink_on_a_data_angle_is_flagged_and_finite():
    y = np.asarray(evaluate(ANGLES, 50.0, 10.0, 45.0))  # exact data, theta_c at 45
    d = clamp_derivatives(ANGLES, y)
    assert abs(float(d.fit.theta_c_deg) - 45.0) < 1e-7
    assert d.status == "kink"
    assert np.all(np.isfinite(d.d_values)) and np.all(np.isfinite(d.d_weights))


def test_model_jacobian_matches_autodiff():
    theta = np.array([0.0, 10.0, 30.0, 59.0, 61.0, 100.0])
    p = np.array([70.0, 20.0, 60.0])
    J = np.asarray(model_jacobian(theta, *p))
    with x64():
        auto = np.asarray(jax.jacfwd(lambda q: evaluate(theta, q[0], q[1], q[2]))(p))
    assert np.allclose(J, auto, rtol=1e-12, atol=1e-12)
    flat = np.asarray(model_jacobian(theta, 5.0, 5.0, 0.0))
    assert np.all(flat == [0.0, 1.0, 0.0])


def test_objective_hessian_matches_finite_differences_of_gradient():
    rng = np.random.default_rng(9)
    y = np.asarray(evaluate(ANGLES, 60.0, 12.0, 70.0)) + rng.normal(0, 0.3, ANGLES.shape)
    p = np.array([61.0, 11.5, 68.0])
    H = objective_hessian(ANGLES, y, *p)
    fd = np.stack([(_grad(y, p + h) - _grad(y, p - h)) / 2e-5 for h in np.eye(3) * 1e-5], -1)
    assert np.allclose(H, fd, rtol=1e-6, atol=1e-6 * np.abs(H).max())


def test_objective_hessian_at_a_kink_is_the_mean_of_the_one_sided_ones():
    rng = np.random.default_rng(10)
    y = np.asarray(evaluate(ANGLES, 60.0, 12.0, 45.0)) + rng.normal(0, 0.3, ANGLES.shape)
    p = np.array([60.5, 11.8, 45.0])  # theta_c exactly on the 45 degree readings
    H = objective_hessian(ANGLES, y, *p)
    h = np.array([0.0, 0.0, 1e-6])
    right = (_grad(y, p + h) - _grad(y, p)) / 1e-6
    left = (_grad(y, p) - _grad(y, p - h)) / 1e-6
    assert abs(right[2] - left[2]) > 200 * 1e-4 * abs(right[2])  # a real kink
    assert np.isclose(H[2, 2], 0.5 * (right[2] + left[2]), rtol=1e-4)


def _grad(y, q):
    """Gradient of sum (y - m)^2, written out by hand (independent of the model module)."""
    s = np.maximum(0, 1 - ANGLES / q[2])
    r = y - (q[1] + (q[0] - q[1]) * s * s)
    J = np.stack([s * s, 1 - s * s, 2 * (q[0] - q[1]) * s * ANGLES / q[2] ** 2], -1)
    return -2 * J.T @ r
