"""The fitters a lab would reach for today, for ``gonio bench fit`` to compare against.

All three fit one channel curve per row of ``values`` (N, n) at shared
``angles_deg`` (n,). The two local solvers fit the clamped quadratic of Shimizu,
Meyer & Wingard (eqs. 1-3) in control-point form (face, flop, theta_c), kept in
the same admissible set as :func:`gonio_fit.fit` (0 < theta_c <= theta_max), from
the data-driven start :func:`initial_guess`:

- :func:`fit_lm`: optimistix Levenberg-Marquardt, ``jax.jit(jax.vmap(...))`` over
  the batch; theta_c = theta_max * sigmoid(z) keeps it admissible.
- :func:`fit_scipy`: ``scipy.optimize.least_squares`` (trust-region reflective
  with the bound on theta_c, finite-difference Jacobian), one curve at a time.
- :func:`fit_polyfit`: ``numpy.polyfit`` of an *unclamped* quadratic -- fast and
  vectorised, but the wrong model (its apex is not a clamp).

These are reference implementations for the benchmark, not part of the public
API. All evaluate the curve with :func:`gonio_fit.model.evaluate`; JAX runs in
float64 inside them (:mod:`gonio_fit._x64`).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from scipy.optimize import least_squares

from gonio_fit._x64 import uses_x64
from gonio_fit.model import evaluate

__all__ = [
    "ControlFit",
    "clamped_sse",
    "fit_lm",
    "fit_polyfit",
    "fit_scipy",
    "initial_guess",
    "lm_batch",
    "polyfit_sse",
]

#: Tolerances of the local solvers (relative and absolute, on parameters and cost).
TOL = 1e-10
MAX_STEPS = 256


class ControlFit(NamedTuple):
    """Control points (N,) from a local solver; ``converged`` as the solver reports it."""

    face: np.ndarray
    flop: np.ndarray
    theta_c_deg: np.ndarray
    converged: np.ndarray


def initial_guess(angles_deg, values, theta_max_deg: float = 180.0):
    """The start a lab would use: face = the reading at the smallest angle, flop =
    the reading at the largest, theta_c = the largest angle (where the data end)."""
    ang = np.asarray(angles_deg, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64)
    first, last = int(np.argmin(ang)), int(np.argmax(ang))
    face0 = vals[..., first]
    flop0 = vals[..., last]
    tc0 = np.full(face0.shape, min(float(ang[last]), 0.999 * theta_max_deg))
    return face0, flop0, tc0


def clamped_sse(angles_deg, values, face, flop, theta_c_deg) -> np.ndarray:
    """Residual sum of squares of clamped curves (N,) against ``values`` (N, n),
    evaluated explicitly; theta_c <= 0 is the constant ``flop``."""
    ang = np.asarray(angles_deg, dtype=np.float64)
    face, flop, tc = (np.asarray(v, dtype=np.float64)[..., None] for v in (face, flop, theta_c_deg))
    r = np.asarray(values, dtype=np.float64) - evaluate(ang, face, flop, tc)
    return np.sum(r * r, axis=-1)


# --- optimistix Levenberg-Marquardt --------------------------------------------------


def _lm_residuals(p, args):
    angles, y, theta_max = args
    return evaluate(angles, p[0], p[1], theta_max * jax.nn.sigmoid(p[2])) - y


def _lm_one(angles, y, p0, theta_max):
    solver = optx.LevenbergMarquardt(rtol=TOL, atol=TOL)
    sol = optx.least_squares(
        _lm_residuals, solver, p0, args=(angles, y, theta_max), max_steps=MAX_STEPS, throw=False
    )
    p = sol.value
    return p[0], p[1], theta_max * jax.nn.sigmoid(p[2]), sol.result == optx.RESULTS.successful


@jax.jit
def lm_batch(angles, values, p0, theta_max):
    """jit + vmap of one LM solve per row: angles (n,), values (N, n), p0 (N, 3)."""
    return jax.vmap(_lm_one, in_axes=(None, 0, 0, None))(angles, values, p0, theta_max)


def lm_start(angles_deg, values, theta_max_deg: float = 180.0) -> np.ndarray:
    """:func:`initial_guess` in LM's parameters (face, flop, logit(theta_c/theta_max))."""
    face0, flop0, tc0 = initial_guess(angles_deg, values, theta_max_deg)
    x = tc0 / theta_max_deg
    return np.stack([face0, flop0, np.log(x / (1.0 - x))], axis=-1)


@uses_x64
def fit_lm(angles_deg, values, theta_max_deg: float = 180.0) -> ControlFit:
    """optimistix Levenberg-Marquardt of every row of ``values`` (N, n)."""
    p0 = lm_start(angles_deg, values, theta_max_deg)
    out = lm_batch(*(jnp.asarray(a, dtype=jnp.float64) for a in (angles_deg, values, p0)),
                   jnp.asarray(float(theta_max_deg)))
    face, flop, tc, ok = (np.asarray(a) for a in jax.block_until_ready(out))
    return ControlFit(face, flop, tc, ok)


# --- scipy.optimize.least_squares ----------------------------------------------------


def fit_scipy(angles_deg, values, theta_max_deg: float = 180.0) -> ControlFit:
    """scipy least_squares (trf, bound theta_c in (0, theta_max]) one row at a time."""
    ang = np.asarray(angles_deg, dtype=np.float64)
    vals = np.atleast_2d(np.asarray(values, dtype=np.float64))
    face0, flop0, tc0 = initial_guess(ang, vals, theta_max_deg)
    lower = np.array([-np.inf, -np.inf, 1e-6])
    upper = np.array([np.inf, np.inf, float(theta_max_deg)])
    out = np.empty((vals.shape[0], 3))
    ok = np.empty(vals.shape[0], dtype=bool)

    def residuals(p, y):
        return evaluate(ang, p[0], p[1], p[2]) - y

    for i, y in enumerate(vals):
        res = least_squares(
            residuals,
            np.array([face0[i], flop0[i], tc0[i]]),
            bounds=(lower, upper),
            method="trf",
            xtol=TOL,
            ftol=TOL,
            args=(y,),
        )
        out[i] = res.x
        ok[i] = res.status > 0
    return ControlFit(out[:, 0], out[:, 1], out[:, 2], ok)


# --- numpy.polyfit (unclamped) -------------------------------------------------------


def fit_polyfit(angles_deg, values) -> np.ndarray:
    """Unclamped quadratic per row: coefficients (N, 3) as (A, B, C), one vectorised
    ``numpy.polyfit`` call for the whole batch."""
    ang = np.asarray(angles_deg, dtype=np.float64)
    vals = np.atleast_2d(np.asarray(values, dtype=np.float64))
    return np.polyfit(ang, vals.T, 2).T


def polyfit_sse(angles_deg, values, coefficients) -> np.ndarray:
    """SSE (N,) of unclamped quadratics ``coefficients`` (N, 3) against the data."""
    ang = np.asarray(angles_deg, dtype=np.float64)
    c = np.asarray(coefficients, dtype=np.float64)
    model = c[:, :1] * ang**2 + c[:, 1:2] * ang + c[:, 2:3]
    r = np.atleast_2d(np.asarray(values, dtype=np.float64)) - model
    return np.sum(r * r, axis=-1)
