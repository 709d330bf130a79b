"""Clamp-point derivatives: how the exact fit moves when the measurements move.

The fitted control points p = (face, flop, theta_c) of one channel minimise

    F(p; y, w) = sum_i w_i (y_i - m(theta_i; p))^2,
    m(theta; p) = flop + (face - flop) max(0, 1 - theta / theta_c)^2

(Shimizu, Meyer & Wingard, section 2.1: :func:`gonio_fit.model.evaluate`).
At an interior optimum the gradient g = dF/dp vanishes, so by the implicit
function theorem (e.g. Nocedal & Wright, *Numerical Optimization*, sec. A.2)

    dp/dy = -H^-1 d g/dy,    dp/dw = -H^-1 d g/dw,    H = d^2 F / dp^2,

with H the full Hessian (including the residual term, not Gauss-Newton) and the
mixed second derivatives taken by JAX. :func:`clamp_derivatives` evaluates this at
the exact optimum returned by :func:`gonio_fit.fit`, batched over curves.

Status of each curve's derivative (``DERIVATIVE_STATUS``):

``ok``
    interior optimum, theta_c not on a data angle: the exact derivative of the
    fitted (face, flop, theta_c) (checked against central differences to 1e-6).
``kink``
    theta_c coincides with a data angle (relative 1e-9): the set of points with
    theta < theta_c changes there. m is C^1 in theta_c but its second derivative
    jumps at that point, so H has two one-sided values differing by a term
    proportional to that point's residual. The derivative returned uses the
    average of the two; each one-sided derivative is exact only for perturbations
    that move theta_c to its side.
``at_bound``
    theta_c = theta_max: the constraint is active, theta_c is held fixed
    (d theta_c = 0) and face, flop move as the linear least-squares solution at
    that theta_c. Exact as long as the optimum stays on the bound.
``non_unique``
    the fitter's plateau rule (theta_c = second distinct angle, see
    :mod:`gonio_fit.fit`): theta_c held at that rule's value, face and flop from the
    linear solution there. The derivative of the returned rule, not of a unique
    minimiser.
``flat``
    the constant fit: face = flop = weighted mean, theta_c = 0 (the model's "no
    travel"). d face = d flop = w_i / W dy_i, (y_i - mean)/W dw_i; d theta_c = 0.
``singular``
    H is not positive definite after Jacobi scaling (condition > 1e12), e.g. a
    near-flat channel whose theta_c is barely determined. The minimum-norm
    (pseudo-inverse) solution is returned; finite, but not to be trusted.

Every status gives finite numbers. :func:`objective_hessian` and
:func:`gonio_fit.model.jacobian` (dm/dp at any angles) are the pieces the Laplace
uncertainty path in :mod:`gonio_fit.uncertainty.laplace` uses. JAX runs in
float64 inside these functions (:mod:`gonio_fit._x64`), whatever the caller's
JAX mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from gonio_fit import model
from gonio_fit._arrays import pad_batch, padded_size
from gonio_fit._x64 import uses_x64
from gonio_fit.fit import FitResult
from gonio_fit.fit import fit as _fit

__all__ = [
    "DERIVATIVE_STATUS",
    "KINK_RTOL",
    "ClampDerivatives",
    "clamp_derivatives",
    "objective_hessian",
]

DERIVATIVE_STATUS = ("ok", "kink", "at_bound", "non_unique", "flat", "singular")
#: theta_c closer than this (relative) to a positive-weight data angle is a kink.
KINK_RTOL = 1e-9
_COND_MAX = 1e12


@dataclass(frozen=True)
class ClampDerivatives:
    """Derivatives of the fitted control points; batch shape (...) of the input.

    ``d_values[..., j, i]`` = d p_j / d y_i and ``d_weights[..., j, i]`` = d p_j / d w_i
    with p = (face, flop, theta_c_deg) and i over the points in the caller's order.
    ``status`` is a numpy str array (see :data:`DERIVATIVE_STATUS`).
    """

    d_values: np.ndarray
    d_weights: np.ndarray
    status: np.ndarray
    fit: FitResult


def _objective(p, y, w, theta):
    r = y - model.evaluate(theta, p[0], p[1], p[2])
    return jnp.sum(w * r * r)


def _hessian_one(p, y, w, theta):
    """Full Hessian of F, the average of the two one-sided values at a kink.

    ``jax.hessian`` through :func:`gonio_fit.model.evaluate` takes a point exactly on
    theta_c on the clamped side (s = 0, see the model's docstring). The other side
    differs there only in d^2 m / d theta_c^2 = 2 (face - flop) theta^2 / theta_c^4
    (m = flop and dm/dp are the same on both sides), so half of that side's extra
    term -2 w r d^2 m / d theta_c^2 is added."""
    H = jax.hessian(_objective)(p, y, w, theta)
    face, flop, tc = p[0], p[1], p[2]
    tie = (1.0 - theta / tc) == 0.0
    extra = -2.0 * w * (y - flop) * (face - flop) * theta**2 / tc**4
    return H.at[2, 2].add(jnp.sum(jnp.where(tie, extra, 0.0)))


def _ift_one(p, y, w, theta, fixed_tc):
    H = _hessian_one(p, y, w, theta)
    grad_p = jax.grad(_objective, argnums=0)
    M_y = jax.jacfwd(grad_p, argnums=1)(p, y, w, theta)  # (3, n)
    M_w = jax.jacfwd(grad_p, argnums=2)(p, y, w, theta)
    # theta_c held fixed (bound, plateau rule): drop its row and column.
    keep = jnp.array([1.0, 1.0, 0.0])
    keep = jnp.where(fixed_tc, keep, 1.0)
    H = H * keep[:, None] * keep[None, :] + jnp.diag(1.0 - keep)
    M_y = M_y * keep[:, None]
    M_w = M_w * keep[:, None]
    # Jacobi scaling so that the conditioning test does not depend on units.
    d = jnp.sqrt(jnp.where(jnp.diag(H) > 0, jnp.diag(H), 1.0))
    Hs = H / d[:, None] / d[None, :]
    evals, evecs = jnp.linalg.eigh(Hs)
    singular = (evals[0] <= evals[-1] / _COND_MAX) | ~jnp.all(jnp.isfinite(evals))
    safe = jnp.where(evals > evals[-1] / _COND_MAX, evals, jnp.inf)
    inv_s = (evecs / safe[None, :]) @ evecs.T  # pseudo-inverse when singular
    inv = inv_s / d[:, None] / d[None, :]
    return -inv @ M_y, -inv @ M_w, singular


_ift_vmapped = jax.jit(jax.vmap(_ift_one, in_axes=(0, 0, 0, 0, 0)))
_hessian_vmapped = jax.jit(jax.vmap(_hessian_one, in_axes=(0, 0, 0, 0)))


def _padded(kernel, *args):
    """Call a vmapped kernel with the batch padded (:func:`gonio_fit._arrays.padded_size`)."""
    nb = args[0].shape[0]
    size = padded_size(nb)
    out = kernel(*(pad_batch(a, size) for a in args))
    if isinstance(out, tuple):
        return tuple(np.asarray(o)[:nb] for o in out)
    return np.asarray(out)[:nb]


def _ift_batch(*args):
    return _padded(_ift_vmapped, *args)


def _hessian_batch(*args):
    return _padded(_hessian_vmapped, *args)


def _flatten(angles_deg, values, weights):
    vals = np.asarray(values, dtype=np.float64)
    angles = np.broadcast_to(np.asarray(angles_deg, dtype=np.float64), vals.shape)
    w = np.ones_like(vals) if weights is None else np.asarray(weights, dtype=np.float64)
    w = np.broadcast_to(w, vals.shape)
    n = vals.shape[-1]
    return (
        np.ascontiguousarray(angles.reshape(-1, n)),
        np.ascontiguousarray(vals.reshape(-1, n)),
        np.ascontiguousarray(w.reshape(-1, n)),
        vals.shape[:-1],
    )


@uses_x64
def clamp_derivatives(
    angles_deg: ArrayLike,
    values: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    theta_max_deg: float = 180.0,
    fit_result: FitResult | None = None,
) -> ClampDerivatives:
    """Derivatives of the exact per-channel fit's (face, flop, theta_c) wrt values and weights.

    ``values`` (..., n) with ``angles_deg`` broadcastable to it, as for
    :func:`gonio_fit.fit` (per-channel clamp). ``fit_result`` may be passed to
    skip the refit; it must be the fit of exactly these inputs.
    """
    if fit_result is None:
        fit_result = _fit(angles_deg, values, weights=weights, theta_max_deg=theta_max_deg)
    if fit_result.clamp != "per-channel":
        raise ValueError("clamp_derivatives differentiates the per-channel fit")
    theta, y, w, lead = _flatten(angles_deg, values, weights)
    nb, n = y.shape
    face = np.asarray(fit_result.face, float).reshape(nb)
    flop = np.asarray(fit_result.flop, float).reshape(nb)
    tc = np.asarray(fit_result.theta_c_deg, float).reshape(nb)
    fstatus = np.asarray(fit_result.status).reshape(nb)

    flat = fstatus == "flat"
    fixed = (fstatus == "at_bound") | (fstatus == "non_unique")
    tc_safe = np.where(flat | (tc <= 0), 1.0, tc)
    p = np.stack([face, flop, tc_safe], axis=-1)
    dy, dw, singular = (np.asarray(a) for a in _ift_batch(p, y, w, theta, fixed))

    # The constant fit: mean and its derivatives, theta_c does not move.
    W = w.sum(axis=-1, keepdims=True)
    mean = (w * y).sum(axis=-1, keepdims=True) / W
    flat_dy = np.zeros((nb, 3, n))
    flat_dy[:, 0] = flat_dy[:, 1] = w / W
    flat_dw = np.zeros((nb, 3, n))
    flat_dw[:, 0] = flat_dw[:, 1] = (y - mean) / W
    dy = np.where(flat[:, None, None], flat_dy, dy)
    dw = np.where(flat[:, None, None], flat_dw, dw)

    near = np.abs(theta - tc_safe[:, None]) <= KINK_RTOL * tc_safe[:, None]
    kink = np.any(near & (w > 0), axis=-1)
    status = np.full(nb, "ok", dtype="<U10")
    status[kink] = "kink"
    status[singular & ~fixed] = "singular"
    status[fstatus == "at_bound"] = "at_bound"
    status[fstatus == "non_unique"] = "non_unique"
    status[flat] = "flat"
    dy = np.nan_to_num(dy, nan=0.0, posinf=0.0, neginf=0.0)
    dw = np.nan_to_num(dw, nan=0.0, posinf=0.0, neginf=0.0)
    return ClampDerivatives(
        d_values=dy.reshape(*lead, 3, n),
        d_weights=dw.reshape(*lead, 3, n),
        status=status.reshape(lead),
        fit=fit_result,
    )


@uses_x64
def objective_hessian(
    angles_deg: ArrayLike,
    values: ArrayLike,
    face: ArrayLike,
    flop: ArrayLike,
    theta_c_deg: ArrayLike,
    *,
    weights: ArrayLike | None = None,
) -> np.ndarray:
    """Full Hessian of F = sum w (y - m)^2 wrt (face, flop, theta_c_deg): (..., 3, 3).

    ``values`` (..., n); the control points have the batch shape (...). At a kink
    the average of the two one-sided Hessians. theta_c <= 0 is evaluated at 1.
    """
    theta, y, w, lead = _flatten(angles_deg, values, weights)
    nb = y.shape[0]
    tc = np.asarray(np.broadcast_to(theta_c_deg, lead), float).reshape(nb)
    p = np.stack(
        [
            np.asarray(np.broadcast_to(face, lead), float).reshape(nb),
            np.asarray(np.broadcast_to(flop, lead), float).reshape(nb),
            np.where(tc > 0, tc, 1.0),
        ],
        axis=-1,
    )
    return np.asarray(_hessian_batch(p, y, w, theta)).reshape(*lead, 3, 3)
