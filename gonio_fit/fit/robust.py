"""Robust (Huber / soft-L1) fit of the clamped quadratic, flagging outlying readings.

``robust_fit(angles_deg, values, *, loss="huber", sigma=None, k=3.0, ...)``
minimises sum_i rho(r_i) over the clamp control points (face, flop, theta_c),
theta_c in (0, theta_max_deg], for the clamped quadratic of Shimizu, Meyer &
Wingard, *Interactive Goniochromatic Color Design*, eqs. 1-3. It starts from the
exact least-squares fit (:func:`gonio_fit.fit`) and refines with optimistix's
Levenberg-Marquardt, jit-compiled and vmapped over the batch.

Losses (scale c = ``delta`` * sigma):

``huber``
    rho(r) = r^2/2 for |r| <= c, c (|r| - c/2) beyond (Huber 1964). ``delta =
    1.345`` gives 95 % efficiency at Gaussian noise.
``soft_l1``
    rho(r) = 2 c^2 (sqrt(1 + (r/c)^2) - 1), the smooth L1 of
    ``scipy.optimize.least_squares`` with ``f_scale = c`` (rho ~ r^2 near 0,
    ~ 2 c |r| far out).

Both are written as least-squares residuals psi(r) with psi^2 = 2 rho, odd and
smooth through r = 0 (Huber: psi = r inside, sign(r) sqrt(c (2|r| - c))
outside; soft-L1: psi = 2 r / sqrt(sqrt(1 + (r/c)^2) + 1)), so a Gauss-Newton
type solver minimises sum rho directly.

Noise scale sigma: the given ``sigma`` (instrument repeatability, scalar or of
the batch shape), else estimated: for the loss scale, the median absolute
residual of the exact fit times 1.4826 (normal consistency) times
sqrt(n / (n - 3)) (three fitted parameters); for flagging, from the robust fit's
residuals, the same MAD estimate refined to the RMS of the points within
k sigma (n_in - 3 degrees of freedom, corrected for truncating a normal at
+-k), iterated to a fixed point; the loss scale is then updated from it and
the robust fit repeated once (outliers inflate the first, exact-fit estimate).
A point is flagged as an outlier when
``|residual| > k * sigma`` (default ``k = 3``: a Gaussian reading is flagged with
probability 0.27 % when sigma is known; with sigma estimated from few residual
degrees of freedom the residuals are t-distributed and the rate is higher, e.g.
about 1 % per point for 5 angles x 3 replicates -- pass ``sigma`` when the
instrument's repeatability is known). sigma is floored at
``1e-9 * (1 + max |y|)`` so that an exactly fitting curve flags only residuals
above round-off.

Status values (numpy str array of the batch shape):

``ok``
    converged, sigma well determined.
``not_converged``
    the solver stopped at ``max_steps`` or failed; the returned curve is its last
    iterate (never worse in the robust loss than the exact start).
``few_points``
    sigma estimated from fewer than 3 residual degrees of freedom (n - 3 < 3):
    the flags are unreliable; pass ``sigma`` for such curves (e.g. 5 angles without
    replicates).
``zero_scale``
    sigma is at its floor: the inliers fit exactly.

Precedence: not_converged, few_points, zero_scale, ok. ``values`` of shape
(..., 3, n) (L*, a*, b*) are fitted channel by channel (per-channel clamp).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import ArrayLike

from gonio_fit._arrays import frozen, pad_batch, padded_size
from gonio_fit._x64 import uses_x64
from gonio_fit.fit import FitResult, fit
from gonio_fit.model import control_to_coefficients, evaluate

__all__ = ["ROBUST_STATUS_VALUES", "RobustFitResult", "robust_fit"]

ROBUST_STATUS_VALUES = ("ok", "not_converged", "few_points", "zero_scale")
_STATUS = np.array(ROBUST_STATUS_VALUES)
_MAD_TO_SIGMA = 1.482602218505602  # 1 / Phi^-1(3/4)
_N_PARAMS = 3
_SCALE_FLOOR = 1e-9
# Start theta_c strictly inside (0, theta_max) so that its logit is finite.
_EDGE = 1e-9
# Rounds of (robust fit, scale estimate) when sigma is estimated.
_ROUNDS = 2
# Gradient of the loss, relative to the loss scale, accepted as converged.
_GRAD_TOL = 1e-7


@dataclass(frozen=True)
class RobustFitResult:
    """Robust clamped-quadratic fit; arrays of the batch shape ``(...)`` except
    ``outliers`` and ``residuals`` (..., n), in the input's point order."""

    face: np.ndarray
    flop: np.ndarray
    theta_c_deg: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    #: True where |residual| > k * sigma.
    outliers: np.ndarray
    residuals: np.ndarray
    sigma: np.ndarray
    status: np.ndarray
    #: The exact least-squares fit the robust fit started from.
    start: FitResult
    loss: str = "huber"
    k: float = 3.0

    @property
    def shape(self) -> tuple[int, ...]:
        return self.face.shape


def _psi(r, c, loss: str):
    """Least-squares residual with psi^2 = 2 rho(r) (see module docstring)."""
    a = jnp.abs(r)
    if loss == "huber":
        outside = a > c
        far = jnp.sign(r) * jnp.sqrt(c * (2.0 * jnp.where(outside, a, c) - c))
        return jnp.where(outside, far, r)
    z2 = (r / c) ** 2
    return 2.0 * r / jnp.sqrt(jnp.sqrt(1.0 + z2) + 1.0)


def _curve(p, angles, theta_max):
    """The curve at solver parameters (face, flop, logit(theta_c / theta_max))."""
    tc = theta_max * jax.nn.sigmoid(p[2])
    return evaluate(angles, p[0], p[1], tc), tc


def _solve_one(angles, y, p0, c, theta_max, loss: str, max_steps: int, tol: float):
    def residuals(p, _):
        model, _tc = _curve(p, angles, theta_max)
        return _psi(model - y, c, loss)

    solver = optx.LevenbergMarquardt(rtol=tol, atol=tol)
    sol = optx.least_squares(residuals, solver, p0, max_steps=max_steps, throw=False)
    p = sol.value
    # Keep the start if the solver made the robust loss worse (it should not).
    loss_of = lambda q: jnp.sum(residuals(q, None) ** 2)  # noqa: E731
    keep = ~(loss_of(p) <= loss_of(p0))
    p = jnp.where(keep, p0, p)
    model, tc = _curve(p, angles, theta_max)
    # LM's own test (small steps in parameters and loss) can stall at round-off
    # on an already converged lane; first-order optimality is accepted as well.
    g = jax.grad(lambda q: 0.5 * loss_of(q))(p)
    travel = jnp.maximum(jnp.abs(p[0] - p[1]), c)
    stationary = jnp.max(jnp.abs(g / jnp.stack([1.0, 1.0, travel]))) <= _GRAD_TOL * c
    return p[0], p[1], tc, (sol.result == optx.RESULTS.successful) | stationary


@functools.partial(jax.jit, static_argnames=("loss", "max_steps", "tol"))
def _solve_batch(angles, y, p0, c, theta_max, *, loss: str, max_steps: int, tol: float):
    return jax.vmap(_solve_one, in_axes=(0, 0, 0, 0, None, None, None, None))(
        angles, y, p0, c, theta_max, loss, max_steps, tol
    )


def _mad_sigma(r: np.ndarray) -> np.ndarray:
    n = r.shape[-1]
    dof_factor = math.sqrt(n / (n - _N_PARAMS)) if n > _N_PARAMS else 1.0
    return _MAD_TO_SIGMA * dof_factor * np.median(np.abs(r), axis=-1)


def _inlier_sigma(r: np.ndarray, k: float, floor: np.ndarray, iterations: int = 5) -> np.ndarray:
    """Scale from the robust fit's residuals: the MAD estimate, then the RMS of the
    points within k sigma (n_in - 3 degrees of freedom), corrected for the
    truncation of a normal at +-k, iterated to a fixed point."""
    p_in = math.erf(k / math.sqrt(2.0))
    truncated_var = 1.0 - 2.0 * k * math.exp(-0.5 * k * k) / math.sqrt(2.0 * math.pi) / p_in
    sig = np.maximum(_mad_sigma(r), floor)
    for _ in range(iterations):
        inlier = np.abs(r) <= k * sig[:, None]
        dof = np.sum(inlier, axis=-1) - _N_PARAMS
        ss = np.sum(np.where(inlier, r * r, 0.0), axis=-1)
        est = np.sqrt(ss / np.where(dof > 0, dof, 1) / truncated_var)
        sig = np.maximum(np.where(dof > 0, est, sig), floor)
    return sig


@uses_x64
def robust_fit(
    angles_deg: ArrayLike,
    values: ArrayLike,
    *,
    loss: Literal["huber", "soft_l1"] = "huber",
    sigma: ArrayLike | None = None,
    k: float = 3.0,
    delta: float = 1.345,
    theta_max_deg: float = 180.0,
    max_steps: int = 256,
    tol: float = 1e-10,
) -> RobustFitResult:
    """Huber or soft-L1 fit of the clamped quadratic, started from the exact fit.

    Parameters
    ----------
    angles_deg
        (n,) or broadcastable to ``values``; any order, replicates allowed.
    values
        (..., n) curves (a (..., 3, n) L*, a*, b* stack is fitted per channel).
    loss
        ``"huber"`` or ``"soft_l1"``.
    sigma
        Noise standard deviation, scalar or of the batch shape; ``None`` estimates
        it from the residuals (median absolute deviation).
    k
        Flag points with ``|residual| > k * sigma``.
    delta
        Loss scale in units of sigma (c = delta * sigma).
    theta_max_deg
        Admissible clamp range (0, theta_max_deg], as in :func:`gonio_fit.fit`.

    Raises ``ValueError`` for what :func:`gonio_fit.fit` rejects, an unknown
    ``loss`` and non-positive ``k``, ``delta`` or ``sigma``.
    """
    if loss not in ("huber", "soft_l1"):
        raise ValueError(f"loss must be 'huber' or 'soft_l1', got {loss!r}")
    for name, v in (("k", k), ("delta", delta)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    vals = np.asarray(values, dtype=np.float64)
    start = fit(angles_deg, vals, theta_max_deg=theta_max_deg)
    theta_max = float(theta_max_deg)

    batch = vals.shape[:-1]
    n = vals.shape[-1]
    nb = math.prod(batch)
    ang = np.broadcast_to(np.asarray(angles_deg, dtype=np.float64), vals.shape).reshape(nb, n)
    y = vals.reshape(nb, n)
    face0, flop0, tc0 = (np.asarray(a, float).reshape(nb) for a in
                         (start.face, start.flop, start.theta_c_deg))
    floor = _SCALE_FLOOR * (1.0 + np.max(np.abs(y), axis=-1)) if nb else np.zeros(0)

    if sigma is None:
        sigma0 = _mad_sigma(y - evaluate(ang, face0[:, None], flop0[:, None], tc0[:, None]))
    else:
        sig = np.asarray(sigma, dtype=np.float64)
        if not np.all(np.isfinite(sig)) or np.any(sig <= 0):
            raise ValueError("sigma must be positive and finite")
        sigma0 = np.broadcast_to(sig, batch).reshape(nb).copy()
    # Exact start in the solver's parameters; a flat start (theta_c = 0) is
    # placed at the last angle, where its zero travel gives the same curve.
    tc_start = np.where(tc0 > 0, tc0, np.max(ang, axis=-1))
    x = np.clip(tc_start / theta_max, _EDGE, 1.0 - _EDGE)
    p0 = np.stack([face0, flop0, np.log(x) - np.log1p(-x)], axis=-1)

    size = padded_size(nb)

    face, flop, tc, converged = face0, flop0, tc0, np.ones(nb, bool)
    sigma1 = sigma0
    # Alternate the robust fit and the scale (Huber's proposal 2 in spirit): the
    # exact start's residuals overstate sigma when an outlier is present, and a
    # smaller loss scale lets the next round follow the inliers more closely.
    for _round in range(_ROUNDS if sigma is None else 1):
        c = delta * np.maximum(sigma1, floor)
        if nb:
            out = _solve_batch(
                *(jnp.asarray(pad_batch(a, size)) for a in (ang, y, p0, c)),
                jnp.asarray(theta_max),
                loss=loss, max_steps=int(max_steps), tol=float(tol),
            )
            face, flop, tc, converged = (np.asarray(a)[:nb] for a in out)
            x = np.clip(tc / theta_max, _EDGE, 1.0 - _EDGE)
            p0 = np.stack([face, flop, np.log(x) - np.log1p(-x)], axis=-1)
        resid = y - evaluate(ang, face[:, None], flop[:, None], tc[:, None])
        sigma1 = _inlier_sigma(resid, k, floor) if sigma is None else sigma0
    zero_scale = sigma1 <= floor
    sigma1 = np.maximum(sigma1, floor)
    outliers = np.abs(resid) > k * sigma1[:, None]

    code = np.where(zero_scale, 3, 0)
    if sigma is None and n - _N_PARAMS < 3:
        code = np.full(nb, 2)
    code = np.where(converged, code, 1)

    A, B, C = (np.asarray(q).reshape(batch) for q in control_to_coefficients(face, flop, tc))
    return RobustFitResult(
        face=frozen(face.reshape(batch)),
        flop=frozen(flop.reshape(batch)),
        theta_c_deg=frozen(tc.reshape(batch)),
        A=frozen(A),
        B=frozen(B),
        C=frozen(C),
        outliers=frozen(outliers.reshape(vals.shape)),
        residuals=frozen(resid.reshape(vals.shape)),
        sigma=frozen(sigma1.reshape(batch)),
        status=frozen(_STATUS[code].reshape(batch)),
        start=start,
        loss=loss,
        k=float(k),
    )
