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
- data points: values sampled at angles (:func:`sample`)

Every function broadcasts over any batch shape, is jittable, and returns finite
values for finite input. Where the paper's formulas divide by zero:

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

Angles are in degrees throughout.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

__all__ = [
    "THETA_C_CAP_DEG",
    "THETA_C_FLOOR_DEG",
    "Coefficients",
    "ControlPoints",
    "coefficients_to_control",
    "control_to_coefficients",
    "evaluate",
    "evaluate_coefficients",
    "sample",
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


def _float(x: ArrayLike) -> Array:
    x = jnp.asarray(x)
    return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(jnp.result_type(float))


def control_to_coefficients(
    face: ArrayLike, flop: ArrayLike, theta_c_deg: ArrayLike
) -> Coefficients:
    """Paper eq. 3. ``theta_c <= 0`` gives the constant ``flop``."""
    face, flop, theta_c = jnp.broadcast_arrays(_float(face), _float(flop), _float(theta_c_deg))
    constant = theta_c <= 0
    tc = jnp.clip(jnp.where(constant, 1.0, theta_c), THETA_C_FLOOR_DEG, THETA_C_CAP_DEG)
    travel = face - flop
    A = jnp.where(constant, 0.0, travel / tc / tc)
    B = jnp.where(constant, 0.0, -2.0 * travel / tc)
    C = jnp.where(constant, flop, face)
    return Coefficients(A, B, C)


def coefficients_to_control(A: ArrayLike, B: ArrayLike, C: ArrayLike) -> ControlPoints:
    """Paper eq. 2 with the conventions of the module docstring."""
    A, B, C = jnp.broadcast_arrays(_float(A), _float(B), _float(C))
    # Apex side: -B/(2A) > 0 exactly when A and B have opposite signs.
    rising_apex = (A * B) < 0
    # |theta_c| = |B| / (2|A|) beyond the cap, tested without dividing.
    beyond_cap = jnp.abs(B) >= 2.0 * jnp.abs(A) * THETA_C_CAP_DEG
    safe_A = jnp.where(A == 0, 1.0, A)
    theta_apex = -B / (2.0 * safe_A)

    # Positive apex within the cap: the ordinary case.
    theta_c = jnp.where(beyond_cap, THETA_C_CAP_DEG, theta_apex)
    # Straight line or far apex: keep face and slope B, apex at the cap.
    flop_far = C + 0.5 * B * THETA_C_CAP_DEG
    flop_near = C + 0.5 * B * theta_apex  # q(theta_c) = C - B^2/(4A) = C + B theta_c / 2
    flop_pos = jnp.where(beyond_cap, flop_far, flop_near)

    # Apex at or before 0 (or a constant): y = q(theta_apex) for all theta >= 0.
    theta_neg = jnp.where(beyond_cap, -THETA_C_CAP_DEG, theta_apex)
    q_neg = C + theta_neg * (B + A * theta_neg)
    constant_value = jnp.where((A == 0) & (B == 0), C, q_neg)
    # A line whose apex is "before 0" (A == 0, B != 0) is a line, not a constant.
    line = (A == 0) & (B != 0)
    positive = rising_apex | line
    face = jnp.where(positive, C, constant_value)
    flop = jnp.where(positive, flop_pos, constant_value)
    theta_c = jnp.where(positive, theta_c, 0.0)
    return ControlPoints(face, flop, theta_c)


def evaluate(
    theta_deg: ArrayLike, face: ArrayLike, flop: ArrayLike, theta_c_deg: ArrayLike
) -> Array:
    """y(theta) from control points, elementwise with broadcasting.

    ``flop + (face - flop) * max(0, 1 - theta/theta_c)^2``; constant ``flop`` when
    ``theta_c <= 0``. Negative theta is mirrored (the curve is even in theta).
    """
    theta, face, flop, theta_c = (_float(v) for v in (theta_deg, face, flop, theta_c_deg))
    constant = theta_c <= 0
    tc = jnp.clip(jnp.where(constant, 1.0, theta_c), THETA_C_FLOOR_DEG, THETA_C_CAP_DEG)
    s = jnp.maximum(0.0, 1.0 - jnp.abs(theta) / tc)
    return jnp.where(constant, flop + 0.0 * face, flop + (face - flop) * s * s)


def evaluate_coefficients(theta_deg: ArrayLike, A: ArrayLike, B: ArrayLike, C: ArrayLike) -> Array:
    """y(theta) = q(min(theta, theta_c)) from coefficients (paper eq. 2)."""
    return evaluate(theta_deg, *coefficients_to_control(A, B, C))


def sample(
    angles_deg: Float[ArrayLike, " n"],
    face: Float[ArrayLike, "..."],
    flop: Float[ArrayLike, "..."],
    theta_c_deg: Float[ArrayLike, "..."],
) -> Float[Array, "... n"]:
    """Data points: the curve(s) of batch shape ``(...)`` sampled at ``angles_deg``."""
    angles = _float(angles_deg)
    return evaluate(
        angles,
        _float(face)[..., None],
        _float(flop)[..., None],
        _float(theta_c_deg)[..., None],
    )
