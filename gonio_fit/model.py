"""The clamped-quadratic colour curve of one CIELAB channel, in its three forms.

Shimizu, Meyer & Wingard, *Interactive Goniochromatic Color Design*, section 2.1
(after Westlund & Meyer 2001): each of L*, a*, b* is a quadratic of the aspecular
angle theta that stops at its apex,

    q(theta) = A theta^2 + B theta + C,        theta_c = -B / (2 A)         (eqs. 1-2)
    y(theta) = q(min(theta, theta_c))

with control points face = y(0), flop = y(theta_c) and travel theta_c (eq. 3):

    C = face,  A = (face - flop) / theta_c^2,  B = -2 A theta_c.

Equivalently, for theta <= theta_c,  y = flop + (face - flop) (1 - theta/theta_c)^2,
which is the form evaluated here (it does not cancel when face ~ flop).

Forms
-----
- coefficients ``(A, B, C)``
- control points ``(face, flop, theta_c_deg)``
- data points: the curve at given angles (:func:`data_points`)

Every function is generic over numpy and jax.numpy (array-API style): numpy
arrays and Python numbers give numpy results, JAX arrays (and tracers, inside
``jax.jit``/``grad``/``vmap``) give JAX results, so this one formula serves the
float64 numpy paths (emcee log-probabilities, bands, synthetic data) and the
jitted kernels alike. Importing this module does not import JAX. Every function
broadcasts over any batch shape and returns finite values for finite input.
Where the paper's formulas divide by zero:

- ``theta_c <= 0`` means the curve is constant for theta >= 0: y = q(theta_c) =
  flop. Control points with ``theta_c <= 0`` therefore describe the constant
  ``flop`` (their ``face`` is not used); :func:`coefficients_to_control` returns
  ``face = flop`` and ``theta_c = 0`` for such curves (A = 0 and B = 0 too).
- ``A = 0, B != 0`` (a straight line, apex at infinity) and apexes farther than
  :data:`THETA_C_CAP_DEG` are moved to that cap, keeping face and the initial slope
  B. On 0..180 deg this changes the curve by at most |B| 180^2 / (2 cap), about
  1e-10 of its range.
- ``0 < theta_c < THETA_C_FLOOR_DEG`` is raised to the floor so that A stays finite
  (such a curve is a step at 0 either way).

The hinge ``max(0, 1 - theta/theta_c)`` is written as a ``where`` so that its
derivative at theta = theta_c is the clamped side's (zero), in JAX as in any
hand derivation (:mod:`gonio_fit.fit.derivatives` adds the other side at a kink).

Angles are in degrees throughout.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:  # jaxtyping's Array is jax.Array: importing it would import JAX
    from jaxtyping import Array, ArrayLike, Float

__all__ = [
    "THETA_C_CAP_DEG",
    "THETA_C_FLOOR_DEG",
    "array_namespace",
    "Coefficients",
    "ControlPoints",
    "coefficients_to_control",
    "control_to_coefficients",
    "evaluate",
    "evaluate_coefficients",
    "jacobian",
    "data_points",
]

THETA_C_CAP_DEG = 1e12
THETA_C_FLOOR_DEG = 1e-9


class Coefficients(NamedTuple):
    """q(theta) = A theta^2 + B theta + C, theta in degrees (paper eq. 1)."""

    A: Float[Array, "..."]
    B: Float[Array, "..."]
    C: Float[Array, "..."]


class ControlPoints(NamedTuple):
    """face = y(0), flop = y(theta_c), travel theta_c in degrees (paper eq. 3)."""

    face: Float[Array, "..."]
    flop: Float[Array, "..."]
    theta_c_deg: Float[Array, "..."]


_NUMPY_INPUT = (np.ndarray, np.generic, float, int)


def array_namespace(*values):
    """jax.numpy when any value is a JAX array or tracer, else numpy.

    JAX is only looked up in ``sys.modules``: a JAX array cannot exist unless JAX
    was imported, so numpy callers never import it. (numpy input is recognised
    first, by type: the check runs on every call of the emcee log-probability.)"""
    if all(isinstance(v, _NUMPY_INPUT) for v in values):
        return np
    jax = sys.modules.get("jax")
    if jax is not None and any(isinstance(v, jax.Array) for v in values):
        import jax.numpy as jnp

        return jnp
    return np


def _floats(*values):
    """The namespace and the values as floating arrays (integers -> default float)."""
    xp = array_namespace(*values)
    out = []
    for v in values:
        v = xp.asarray(v)
        out.append(v if v.dtype.kind in "fc" else v.astype(xp.result_type(float)))
    return xp, out


def _hinge(xp, theta, theta_c):
    """s = max(0, 1 - |theta|/theta_c), 0 for the constant curves (theta_c <= 0), and
    the theta_c used (held in [floor, cap], module docstring).

    With s = 0 the curve is flop and its derivatives are those of the constant, so
    no branch is needed after it. ``where`` rather than ``maximum`` fixes the
    derivative at the clamp to the clamped side's."""
    tc = xp.minimum(xp.maximum(theta_c, THETA_C_FLOOR_DEG), THETA_C_CAP_DEG)
    t = 1.0 - xp.abs(theta) / tc
    return xp.where((t > 0) & (theta_c > 0), t, 0.0), tc


def control_to_coefficients(
    face: ArrayLike, flop: ArrayLike, theta_c_deg: ArrayLike
) -> Coefficients:
    """Paper eq. 3. ``theta_c <= 0`` gives the constant ``flop``."""
    xp, values = _floats(face, flop, theta_c_deg)
    face, flop, theta_c = xp.broadcast_arrays(*values)
    constant = theta_c <= 0
    tc = xp.clip(xp.where(constant, 1.0, theta_c), THETA_C_FLOOR_DEG, THETA_C_CAP_DEG)
    travel = face - flop
    A = xp.where(constant, 0.0, travel / tc / tc)
    B = xp.where(constant, 0.0, -2.0 * travel / tc)
    C = xp.where(constant, flop, face)
    return Coefficients(A, B, C)


def coefficients_to_control(A: ArrayLike, B: ArrayLike, C: ArrayLike) -> ControlPoints:
    """Paper eq. 2 with the conventions of the module docstring."""
    xp, values = _floats(A, B, C)
    A, B, C = xp.broadcast_arrays(*values)
    # Apex side: -B/(2A) > 0 exactly when A and B have opposite signs.
    rising_apex = (A * B) < 0
    # |theta_c| = |B| / (2|A|) beyond the cap, tested without dividing.
    beyond_cap = xp.abs(B) >= 2.0 * xp.abs(A) * THETA_C_CAP_DEG
    safe_A = xp.where(A == 0, 1.0, A)
    theta_apex = -B / (2.0 * safe_A)

    # Positive apex within the cap: the ordinary case.
    theta_c = xp.where(beyond_cap, THETA_C_CAP_DEG, theta_apex)
    # Straight line or far apex: keep face and slope B, apex at the cap.
    flop_far = C + 0.5 * B * THETA_C_CAP_DEG
    flop_near = C + 0.5 * B * theta_apex  # q(theta_c) = C - B^2/(4A) = C + B theta_c / 2
    flop_pos = xp.where(beyond_cap, flop_far, flop_near)

    # Apex at or before 0 (or a constant): y = q(theta_apex) for all theta >= 0.
    theta_neg = xp.where(beyond_cap, -THETA_C_CAP_DEG, theta_apex)
    q_neg = C + theta_neg * (B + A * theta_neg)
    constant_value = xp.where((A == 0) & (B == 0), C, q_neg)
    # A line whose apex is "before 0" (A == 0, B != 0) is a line, not a constant.
    line = (A == 0) & (B != 0)
    positive = rising_apex | line
    face = xp.where(positive, C, constant_value)
    flop = xp.where(positive, flop_pos, constant_value)
    theta_c = xp.where(positive, theta_c, 0.0)
    return ControlPoints(face, flop, theta_c)


def evaluate(
    theta_deg: ArrayLike, face: ArrayLike, flop: ArrayLike, theta_c_deg: ArrayLike
) -> Array:
    """y(theta) from control points, elementwise with broadcasting.

    ``flop + (face - flop) * max(0, 1 - theta/theta_c)^2``; constant ``flop`` when
    ``theta_c <= 0``. Negative theta is mirrored (the curve is even in theta).
    """
    xp, (theta, face, flop, theta_c) = _floats(theta_deg, face, flop, theta_c_deg)
    s, _ = _hinge(xp, theta, theta_c)
    return flop + (face - flop) * (s * s)


def jacobian(
    theta_deg: ArrayLike, face: ArrayLike, flop: ArrayLike, theta_c_deg: ArrayLike
) -> Float[Array, "... 3"]:
    """dy(theta)/d(face, flop, theta_c_deg), shape (broadcast shape, 3).

    With s = max(0, 1 - |theta|/theta_c): d/dface = s^2, d/dflop = 1 - s^2,
    d/dtheta_c = 2 (face - flop) s |theta| / theta_c^2, all continuous at theta =
    theta_c. For theta_c <= 0 (the constant flop) only flop matters.
    """
    xp, (theta, face, flop, theta_c) = _floats(theta_deg, face, flop, theta_c_deg)
    s, tc = _hinge(xp, theta, theta_c)
    s2 = s * s
    d_tc = 2.0 * (face - flop) * s * xp.abs(theta) / (tc * tc)
    return xp.stack(xp.broadcast_arrays(s2, 1.0 - s2, d_tc), axis=-1)


def evaluate_coefficients(theta_deg: ArrayLike, A: ArrayLike, B: ArrayLike, C: ArrayLike) -> Array:
    """y(theta) = q(min(theta, theta_c)) from coefficients (paper eq. 2)."""
    return evaluate(theta_deg, *coefficients_to_control(A, B, C))


def data_points(
    angles_deg: Float[ArrayLike, " n"],
    face: Float[ArrayLike, "..."],
    flop: Float[ArrayLike, "..."],
    theta_c_deg: Float[ArrayLike, "..."],
) -> Float[Array, "... n"]:
    """Data points: the curve(s) of batch shape ``(...)`` sampled at ``angles_deg``."""
    _, (angles, face, flop, theta_c) = _floats(angles_deg, face, flop, theta_c_deg)
    return evaluate(angles, face[..., None], flop[..., None], theta_c[..., None])
