"""Candidate real roots of low-degree polynomials on [0, 1], batched and jittable.

Used by the exact fitter: the stationary points of the profile RSS on one interval
are the real roots of a quartic (per-channel clamp) or a sextic (shared clamp).
What matters there is that no real root in [0, 1] is missed; spurious candidates
only cost an extra evaluation. So every solver returns *all* roots' real parts
(a near-real complex pair still lands next to the double root it approximates),
polishes them with Newton steps on the original polynomial and clips to [0, 1].

Coefficients are given lowest degree first, ``c[k]`` multiplying ``v**k``, with
any batch shape after the leading coefficient axis.

Generic over numpy and jax.numpy (the namespace follows the coefficients' type, as in
:mod:`gonio_fit.model`): one definition serves the numpy path of small fits, which
never imports JAX, and the compiled kernels of large batches. The few control-flow
constructs (a branch taken when the whole batch agrees) go through :func:`switch`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from gonio_fit.model import array_namespace

if TYPE_CHECKING:
    from jax import Array

__all__ = [
    "amax", "polish", "polyval", "quartic_root_candidates", "sextic_root_candidates",
    "stack", "switch",
]

# Below this (relative to the largest coefficient) the leading coefficient is
# dropped and the polynomial solved one degree lower; the Newton polish on the
# full polynomial then recovers the roots that move by O(_DROP).
_DROP = 1e-3
_TINY = 1e-300
_EPS = float(np.finfo(np.float64).eps)


def switch(xp, index, branches, *args):
    """``branches[index](*args)``: ``jax.lax.switch`` under JAX (``index`` may be traced),
    a plain call for numpy (only the branch taken is evaluated in both)."""
    if xp is np:
        return branches[int(index)](*args)
    import jax

    return jax.lax.switch(index, branches, *args)


def stack(xp, arrays) -> Array:
    """``xp.stack(arrays)``; for numpy ``np.array`` of the list (the same array, without
    np.stack's Python-level checks, which cost more than the copy on one colour)."""
    return np.array(arrays) if xp is np else xp.stack(arrays)


def amax(xp, a: Array, axis) -> Array:
    """``xp.max(a, axis)``; numpy's ufunc reduction directly (see :func:`stack`)."""
    return np.maximum.reduce(a, axis) if xp is np else xp.max(a, axis=axis)


def _coef_max(xp, c: Array) -> Array:
    """max |c_k| over the coefficient axis."""
    return amax(xp, xp.abs(c), 0)


def polyval(c: Array, v: Array) -> Array:
    """Horner; ``c`` has shape (d + 1, ...), ``v`` broadcasts against c[0]."""
    out = c[-1] + 0.0 * v
    for k in range(c.shape[0] - 2, -1, -1):
        out = out * v + c[k]
    return out


def _newton(xp, c: Array, dc: Array, scale: Array, v: Array) -> Array:
    """One Newton step on the polynomial ``c`` (derivative ``dc``), clipped to [0, 1]."""
    f = polyval(c, v)
    df = polyval(dc, v)
    ok = xp.abs(df) > 1e-14 * scale
    step = xp.where(ok, f / xp.where(ok, df, 1.0), 0.0)
    return xp.minimum(xp.maximum(v - step, 0.0), 1.0)


def polish(c: Array, v: Array, steps: int) -> Array:
    """Newton steps on the polynomial ``c``, clipped to [0, 1]; ``v``: (k, ...).

    Eager numpy stops once no root moves by more than round-off (the compiled kernel
    takes every step)."""
    xp = array_namespace(c, v)
    d = c.shape[0] - 1
    dc = stack(xp, [(k + 1) * c[k + 1] for k in range(d)])[:, None]
    c = c[:, None]
    scale = _coef_max(xp, c) + _TINY
    v = xp.minimum(xp.maximum(v, 0.0), 1.0)
    for _ in range(steps):
        vn = _newton(xp, c, dc, scale, v)
        if xp is np and not np.any(np.abs(vn - v) > 4.0 * _EPS):
            return vn
        v = vn
    return v


def _monic_quadratic(xp, b: Array, c: Array) -> tuple[Array, Array]:
    """Roots (real parts) of x^2 + b x + c, without cancellation."""
    disc = b * b - 4.0 * c
    sq = xp.sqrt(xp.maximum(disc, 0.0))
    q = -0.5 * (b + xp.where(b >= 0, sq, -sq))
    r1 = q
    r2 = xp.where(q != 0, c / xp.where(q != 0, q, 1.0), 0.0)
    cplx = disc < 0
    return xp.where(cplx, -0.5 * b, r1), xp.where(cplx, -0.5 * b, r2)


def _trig_roots(xp, P: Array, Q: Array) -> tuple[Array, Array, Array]:
    """Three real roots of z^3 + P z + Q (trigonometric form), largest first."""
    rr = xp.sqrt(xp.maximum(-P / 3.0, 0.0))
    rr3 = xp.maximum(rr * rr * rr, _TINY)
    phi = xp.arccos(xp.minimum(xp.maximum(-0.5 * Q / rr3, -1.0), 1.0))  # clip
    t0 = 2.0 * rr * xp.cos(phi / 3.0)
    t1 = 2.0 * rr * xp.cos((phi - 2.0 * math.pi) / 3.0)
    t2 = 2.0 * rr * xp.cos((phi + 2.0 * math.pi) / 3.0)
    return t0, t1, t2


def _cardano_roots(xp, P: Array, Q: Array, h: Array) -> tuple[Array, Array, Array]:
    """The real root of z^3 + P z + Q (one real root), in the form that does not
    cancel, and the real part of the complex pair."""
    sgn = xp.where(Q >= 0, 1.0, -1.0)
    A = -sgn * xp.cbrt(0.5 * xp.abs(Q) + xp.sqrt(xp.maximum(h, 0.0)))
    Bc = xp.where(A != 0, -P / (3.0 * xp.where(A != 0, A, 1.0)), 0.0)
    z1 = A + Bc
    return z1, -0.5 * z1, -0.5 * z1


def _depressed_cubic(xp, P: Array, Q: Array) -> tuple[Array, Array, Array, Array]:
    """z^3 + P z + Q = 0: three candidate roots (largest first) and the real-root flag.

    Both closed forms cost transcendental functions; when a whole batch falls on
    one side (three real roots or one), only that form is evaluated."""
    h = (0.5 * Q) ** 2 + (P / 3.0) ** 3
    three_real = h <= 0

    def mixed(P, Q, h):
        t = _trig_roots(xp, P, Q)
        z = _cardano_roots(xp, P, Q, h)
        return tuple(xp.where(three_real, a, b) for a, b in zip(t, z, strict=True))

    branch = xp.where(xp.all(three_real), 0, xp.where(xp.any(three_real), 2, 1))
    roots = switch(
        xp, branch,
        [lambda P, Q, h: _trig_roots(xp, P, Q), lambda P, Q, h: _cardano_roots(xp, P, Q, h),
         mixed],
        P, Q, h,
    )
    return (*roots, three_real)


def _monic_cubic(xp, a2: Array, a1: Array, a0: Array) -> tuple[Array, Array, Array]:
    """All three roots (real parts) of x^3 + a2 x^2 + a1 x + a0."""
    shift = a2 / 3.0
    P = a1 - a2 * shift
    Q = 2.0 * shift**3 - shift * a1 + a0
    z0, z1, z2, _ = _depressed_cubic(xp, P, Q)
    return z0 - shift, z1 - shift, z2 - shift


def _monic_quartic(xp, b: Array, c: Array, d: Array, e: Array) -> tuple[Array, ...]:
    """All four roots (real parts) of x^4 + b x^3 + c x^2 + d x + e (Ferrari)."""
    b4 = 0.25 * b
    p = c - 6.0 * b4 * b4
    q = d - 2.0 * b4 * c + 8.0 * b4**3
    r = e - b4 * d + b4 * b4 * c - 3.0 * b4**4
    # Largest root m of the resolvent m^3 - (p/2) m^2 - r m + (p r / 2 - q^2 / 8).
    a2, a1, a0 = -0.5 * p, -r, 0.5 * p * r - 0.125 * q * q
    shift = a2 / 3.0
    m, _, _, _ = _depressed_cubic(xp, a1 - a2 * shift, 2.0 * shift**3 - shift * a1 + a0)
    m = m - shift
    m = xp.maximum(m, 0.5 * p)  # the largest root is never below p/2
    for _ in range(2):
        g = ((m + a2) * m + a1) * m + a0
        dg = (3.0 * m + 2.0 * a2) * m + a1
        ok = xp.abs(dg) > 1e-12 * (xp.abs(m) ** 2 + xp.abs(a2 * m) + xp.abs(a1) + _TINY)
        m = xp.where(ok, m - g / xp.where(ok, dg, 1.0), m)
        m = xp.maximum(m, 0.5 * p)
    s2 = xp.maximum(2.0 * m - p, 0.0)
    s = xp.sqrt(s2)
    big = s2 > 1e-8 * xp.maximum(1.0, xp.maximum(xp.abs(p), xp.abs(m)))
    t_div = 0.5 * q / xp.where(big, s, 1.0)
    t_sqrt = xp.where(q >= 0, 1.0, -1.0) * xp.sqrt(xp.maximum(m * m - r, 0.0))
    t = xp.where(big, t_div, t_sqrt)
    y1, y2 = _monic_quadratic(xp, -s, m + t)
    y3, y4 = _monic_quadratic(xp, s, m - t)
    return y1 - b4, y2 - b4, y3 - b4, y4 - b4


def _cascade(xp, c: Array) -> Array:
    """Root candidates (4, ...) of the polynomial c (5, ...) of degree <= 4."""
    scale = _coef_max(xp, c) + _TINY
    n = c / scale
    lead4 = xp.abs(n[4]) >= _DROP
    lead3 = xp.abs(n[3]) >= _DROP
    lead2 = xp.abs(n[2]) >= _DROP
    lead1 = xp.abs(n[1]) >= _DROP

    d4 = xp.where(lead4, n[4], 1.0)
    q4 = _monic_quartic(xp, n[3] / d4, n[2] / d4, n[1] / d4, n[0] / d4)
    d3 = xp.where(lead3, n[3], 1.0)
    q3 = _monic_cubic(xp, n[2] / d3, n[1] / d3, n[0] / d3)
    d2 = xp.where(lead2, n[2], 1.0)
    q2 = _monic_quadratic(xp, n[1] / d2, n[0] / d2)
    d1 = xp.where(lead1, n[1], 1.0)
    lin = xp.where(lead1, -n[0] / d1, 0.5)

    mid = xp.full_like(lin, 0.5)
    cubic = (q3[0], q3[1], q3[2], mid)
    quad = (q2[0], q2[1], mid, mid)
    line = (lin, mid, mid, mid)
    out = []
    for k in range(4):
        v = xp.where(lead2, quad[k], line[k])
        v = xp.where(lead3, cubic[k], v)
        v = xp.where(lead4, q4[k], v)
        out.append(v)
    return stack(xp, out)


def _quartic_only(xp, c: Array) -> Array:
    """The cascade's result when every leading coefficient is kept (the common case)."""
    n = c / (_coef_max(xp, c) + _TINY)
    return stack(xp, _monic_quartic(xp, n[3] / n[4], n[2] / n[4], n[1] / n[4], n[0] / n[4]))


def quartic_root_candidates(c: Array, polish_steps: int = 4) -> Array:
    """Candidates (4, ...) in [0, 1] for the real roots in [0, 1] of ``c`` (5, ...).

    The lower-degree solvers of the cascade are evaluated only when some lane of the
    batch needs them (a branch on the whole array): in a tile of ordinary curves
    they would cost as much as the quartic itself."""
    xp = array_namespace(c)
    lead4 = xp.abs(c[4]) >= _DROP * (_coef_max(xp, c) + _TINY)
    if xp is np:  # eager: the cascade on the lanes that need it only
        roots = _quartic_only(np, c)
        if not lead4.all():
            roots[:, ~lead4] = _cascade(np, c[:, ~lead4])
    else:
        roots = switch(xp, xp.where(xp.all(lead4), 0, 1),
                       [lambda c: _quartic_only(xp, c), lambda c: _cascade(xp, c)], c)
    return polish(c, roots, polish_steps)


def _companion(xp, coef: Array, deg: int) -> Array:
    """Companion matrices (N, deg, deg) of the polynomials coef (N, >= deg + 1)."""
    lead = coef[:, deg]
    safe = xp.where(lead != 0, lead, 1.0)
    shift = xp.concatenate([xp.zeros((1, deg - 1)), xp.eye(deg - 1)], axis=0)  # (deg, deg-1)
    shift = xp.broadcast_to(shift, (coef.shape[0], deg, deg - 1))
    last = (-coef[:, :deg] / safe[:, None])[:, :, None]
    return xp.concatenate([shift, last], axis=2)


def sextic_root_candidates(c: Array, polish_steps: int = 3) -> Array:
    """Candidates (6, ...) in [0, 1] for the real roots of ``c`` (7, ...), degree <= 6.

    Companion-matrix eigenvalues (LAPACK). A vanishing leading coefficient is handled
    by the same drop-and-polish rule as the quartic.
    """
    xp = array_namespace(c)
    scale = xp.max(xp.abs(c), axis=0) + _TINY
    n = c / scale
    batch = n.shape[1:]
    nb = xp.moveaxis(n, 0, -1).reshape(-1, 7)
    # Degree actually used: drop leading coefficients below _DROP (down to 4, then
    # the quartic cascade takes over).
    lead6 = xp.abs(nb[:, 6]) >= _DROP
    lead5 = xp.abs(nb[:, 5]) >= _DROP
    r6 = xp.real(xp.linalg.eigvals(_companion(xp, nb, 6)))
    r5 = xp.real(xp.linalg.eigvals(_companion(xp, nb, 5)))
    r5 = xp.concatenate([r5, xp.full_like(r5[:, :1], 0.5)], axis=1)
    r4 = xp.moveaxis(_cascade(xp, xp.moveaxis(nb[:, :5], -1, 0)), 0, -1)
    r4 = xp.concatenate([r4, xp.full_like(r4[:, :2], 0.5)], axis=1)
    roots = xp.where(lead6[:, None], r6, xp.where(lead5[:, None], r5, r4))
    roots = xp.moveaxis(roots, -1, 0).reshape((6, *batch))
    return polish(c, roots, polish_steps)
