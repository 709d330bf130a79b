"""The exact clamped-quadratic least-squares kernel (variable projection).

For a fixed clamp point theta_c the model

    y = flop + D * phi(theta),     phi = max(0, 1 - theta * u)^2,  u = 1 / theta_c

is linear in (flop, D), so the residual sum of squares can be minimised over
them in closed form, leaving the *profile* RSS(u). Between two consecutive
distinct angles the set of points with theta < theta_c is fixed and phi is a
quadratic polynomial in u, so with centred values y~ (weights w, W = sum w)

    s(u)  = sum w phi            (degree 2)
    Q(u)  = sum w phi y~         (degree 2)
    P(u)  = sum w phi^2 - s^2/W  (degree 4)
    RSS(u) = sum w y~^2 - Q(u)^2 / P(u).

Its stationary points solve 2 Q' P - Q P' = 0, whose degree-5 terms cancel: a
quartic. The global minimum over theta_c in (0, theta_max] is therefore the best
of: the quartic's real roots in every interval, every interval end (the data
angles and theta_max), and the constant fit. Each candidate is scored by its
explicit weighted residuals, not by the cancelling profile formula.

With one theta_c shared by L*, a*, b* (weights proportional across channels,
w_k = lambda_k w), RSS = sum_k lambda_k (Syy_k - Q_k^2 / P) and the stationary
points are the roots of S' P - S P' with S = sum_k lambda_k Q_k^2, a sextic.

Arrays are laid out with the batch axis last: points ``(n, B)``, breakpoints
``(m, B)`` (B may be 1 when shared by the batch).

One definition, generic over numpy and jax.numpy (the namespace follows the
arguments' type, :func:`gonio_fit.model.array_namespace`): numpy arrays run it
eagerly, without importing JAX (the path of one colour and small batches); traced
arguments give the compiled kernels of :mod:`gonio_fit.fit._kernels`.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from gonio_fit.fit._roots import quartic_root_candidates, sextic_root_candidates
from gonio_fit.model import (
    THETA_C_FLOOR_DEG,
    array_namespace,
    control_to_coefficients,
    evaluate,
)

if TYPE_CHECKING:
    from jax import Array

__all__ = ["STATUS_AT_BOUND", "STATUS_FLAT", "STATUS_NON_UNIQUE", "STATUS_OK",
           "fit_per_channel", "fit_shared"]

STATUS_OK, STATUS_FLAT, STATUS_NON_UNIQUE, STATUS_AT_BOUND = 0, 1, 2, 3

_EPS = float(np.finfo(np.float64).eps)
# Candidates per curve refined by Newton steps on the explicit residuals.
_POLISHED = 3
_POLISH_STEPS = 6
_GN_STEPS = 3


def _group_structure(xp, theta: Array, w: Array) -> tuple[Array, Array]:
    """Per point (sorted by angle): does it open a new distinct positive-weight angle,
    and the second distinct positive-weight angle of each curve."""
    same = theta[:, None, :] == theta[None, :, :]  # (n, n, B)
    group_w = xp.sum(xp.where(same, w[None, :, :], 0.0), axis=1)  # (n, B)
    first_of_group = xp.concatenate(
        [xp.ones_like(theta[:1], dtype=bool), theta[1:] != theta[:-1]], axis=0
    )
    new = first_of_group & (group_w > 0)
    rank = xp.cumsum(new, axis=0)
    second = xp.min(xp.where(new & (rank == 2), theta, xp.inf), axis=0)
    return new, second


def _interval_geometry(xp, bp: Array, theta_max: Array) -> tuple[Array, Array, Array]:
    """Intervals (bp_j, bp_{j+1}] of theta_c, cut at theta_max: lo, hi, valid."""
    hi_next = xp.concatenate([bp[1:], xp.broadcast_to(theta_max, bp[:1].shape)], axis=0)
    hi = xp.minimum(hi_next, theta_max)
    lo = bp
    valid = (hi > lo) & (lo < theta_max)
    return lo, hi, valid


def _basis(xp, tc: Array, theta: Array) -> Array:
    """phi = max(0, 1 - theta/theta_c)^2 at candidates tc (K, B): the model's own formula
    (:func:`gonio_fit.model.evaluate`), so a candidate is scored on exactly the curve
    that is returned (an interval end theta_c = theta_j gives phi_j = 0 exactly)."""
    s = xp.maximum(0.0, 1.0 - theta[None] / tc[:, None])  # (K, n, B)
    return s * s


def _score(xp, tc: Array, theta: Array, yc: Array, w: Array, W: Array
           ) -> tuple[Array, Array, Array]:
    """Explicit weighted LS in (flop, D) at clamp points tc (K, B).

    Returns RSS (from the explicit residuals), D and the centred flop (K, B)."""
    phi = _basis(xp, tc, theta)
    wphi = w[None] * phi
    phibar = xp.sum(wphi, axis=1) / W
    dev = phi - phibar[:, None]
    wdev = w[None] * dev
    sdd = xp.sum(wdev * dev, axis=1)
    sdy = xp.sum(wdev * yc[None], axis=1)
    ok = sdd > 0
    D = xp.where(ok, sdy / xp.where(ok, sdd, 1.0), 0.0)
    res = yc[None] - D[:, None] * dev
    rss = xp.sum(w[None] * res * res, axis=1)
    return rss, D, -D * phibar


def _centred_pieces(xp, theta: Array, lo: Array, hi: Array, active: Array, w: Array, W: Array,
                    at_lo: bool):
    """Per (interval, point): the deviation d_i = phi_i - phibar as a quadratic in the
    interval's parameter (coefficients lowest first, (3, m, n, B)), phi_i = s_i^2 on the
    active points and 0 elsewhere.

    ``at_lo=False``: s_i = alpha_i - beta_i v, u = 1/theta_c = 1/hi + v (1/lo - 1/hi);
    ``at_lo=True``: s_i = gamma_i + beta_i z, u = 1/lo - z (1/lo - 1/hi), expanded at the
    interval's low end so that an optimum a hair above a data angle (near-coincident
    angles, an isolated first reading) is a root near z = 0, resolved to full relative
    precision (gamma = 1 - theta/lo is exactly 0 for the angle at lo).
    Centring the coefficients point by point (instead of forming sum w phi^2 and
    subtracting s^2/W) keeps P = sum w d^2 free of cancellation."""
    safe_lo = xp.where(lo > 0, lo, 1.0)
    t = theta[None]  # (1, n, B)
    beta = t / safe_lo[:, None] - t / hi[:, None]
    if at_lo:
        a, b = 1.0 - t / safe_lo[:, None], beta
    else:
        a, b = 1.0 - t / hi[:, None], -beta
    zero = xp.zeros_like(a)
    c = [
        xp.where(active, a * a, zero),
        xp.where(active, 2.0 * a * b, zero),
        xp.where(active, b * b, zero),
    ]
    return xp.stack([ck - (xp.sum(w[None] * ck, axis=1) / W)[:, None] for ck in c])


def _sum_products(xp, a: Array, b: Array, wy: Array) -> Array:
    """Coefficients of sum_i wy_i a_i(v) b_i(v) for polynomials a, b (deg+1, m, n, B)."""
    out = [0.0] * (a.shape[0] + b.shape[0] - 1)
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            out[i + j] = out[i + j] + xp.sum(wy * a[i] * b[j], axis=1)
    return xp.stack(out)


def _stationary_quartic(xp, q: Array, p: Array) -> Array:
    """Coefficients of 2 Q' P - Q P' (degree-5 terms cancel)."""
    q0, q1, q2 = q
    p0, p1, p2, p3, p4 = p
    return xp.stack(
        [
            2.0 * q1 * p0 - q0 * p1,
            q1 * p1 + 4.0 * q2 * p0 - 2.0 * q0 * p2,
            3.0 * q2 * p1 - 3.0 * q0 * p3,
            2.0 * q2 * p2 - q1 * p3 - 4.0 * q0 * p4,
            q2 * p3 - 2.0 * q1 * p4,
        ]
    )


def _polymul(xp, a: Array, b: Array) -> Array:
    out = [0.0] * (a.shape[0] + b.shape[0] - 1)
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            out[i + j] = out[i + j] + a[i] * b[j]
    return xp.stack(out)


def _polyder(xp, a: Array) -> Array:
    return xp.stack([(k + 1) * a[k + 1] for k in range(a.shape[0] - 1)])


def _finish(xp, flat, D, flop_c, tc, theta, y, w, ybar, new, second, theta_max, yc, W):
    """Status, plateau rule, and the final explicit RSS from the returned curve."""
    theta_c = xp.where(flat, 0.0, tc)
    n_active = xp.sum(new & (theta < theta_c[None]), axis=0)
    plateau = (~flat) & (n_active <= 1)
    # On the one-active-angle plateau RSS does not depend on theta_c; the largest
    # theta_c there (the second distinct angle) gives the smallest |face - flop|.
    tc_plateau = xp.minimum(second, theta_max)
    _, D_pl, f_pl = _score(xp, tc_plateau[None], theta, yc, w, W)
    D = xp.where(plateau, D_pl[0], D)
    flop_c = xp.where(plateau, f_pl[0], flop_c)
    theta_c = xp.where(plateau, tc_plateau, theta_c)
    D = xp.where(flat, 0.0, D)
    flop_c = xp.where(flat, 0.0, flop_c)
    at_bound = (~flat) & (~plateau) & (theta_c >= theta_max * (1.0 - 1e-12))
    theta_c = xp.where(at_bound, theta_max, theta_c)
    status = xp.where(
        flat,
        STATUS_FLAT,
        xp.where(plateau, STATUS_NON_UNIQUE, xp.where(at_bound, STATUS_AT_BOUND, STATUS_OK)),
    )
    flop = ybar + flop_c
    face = flop + D
    model = evaluate(theta, face[None], flop[None], theta_c[None])
    r = y - model
    rss = xp.sum(w * r * r, axis=0)
    return face, flop, theta_c, rss, status


def _candidates(xp, theta, w, new, bp, theta_max, W):
    """Interval pieces shared by both kernels: the intervals (bp_j, bp_j+1], j >= 1, with
    their centred deviation polynomials (expanded at both ends) and P = sum w d^2, and
    the interval ends as clamp points."""
    lo, hi, valid = _interval_geometry(xp, bp, theta_max)
    tc_ends, valid_ends = hi, valid
    # The first interval (bp_0, bp_1] has one active angle at most: no interior
    # stationary point to look for (its plateau is handled by the interval ends).
    lo, hi, valid = lo[1:], hi[1:], valid[1:]
    active = theta[None] <= lo[:, None]  # (m - 1, n, B)
    n_distinct = xp.sum(xp.where(active, new[None], False), axis=1)  # (m - 1, B)
    pieces = []
    for at_lo in (False, True):
        dev = _centred_pieces(xp, theta, lo, hi, active, w, W, at_lo)
        pieces.append((at_lo, dev, _sum_products(xp, dev, dev, w[None])))
    return lo, hi, valid & (n_distinct >= 2), pieces, tc_ends, valid_ends


def _root_tc(xp, lo, hi, v, floor, at_lo):
    """theta_c of root candidates v (k, m, B) in [0, 1] on each interval, as (k m, B)."""
    u_lo = 1.0 / hi
    u_hi = 1.0 / xp.where(lo > 0, lo, 1.0)
    if at_lo:
        u = u_hi[None] - v * (u_hi - u_lo)[None]
    else:
        u = u_lo[None] + v * (u_hi - u_lo)[None]
    tc = xp.clip(1.0 / u, lo[None], hi[None])
    return xp.maximum(tc, floor).reshape((-1, *tc.shape[2:]))


def _polish_tc(xp, tc, lo, hi, theta, yc, w, W, steps: int = _POLISH_STEPS):
    """Newton steps on the profile's stationarity condition g = 2 Q' P - Q P' = 0 in
    theta_c itself, from explicit sums over the points (phi = (1 - theta/theta_c)^2 as
    the model evaluates it), kept inside each candidate's interval [lo, hi].

    The roots of the interval polynomials are only as accurate as their coefficients;
    this puts the best candidates on the float theta_c the explicit residuals prefer."""
    t = theta[None]
    for _ in range(steps):
        tcb = tc[:, None]
        s = 1.0 - t / tcb
        act = s > 0
        ds = t / (tcb * tcb)
        d2s = -2.0 * ds / tcb
        phi = xp.where(act, s * s, 0.0)
        dphi = xp.where(act, 2.0 * s * ds, 0.0)
        d2phi = xp.where(act, 2.0 * (ds * ds + s * d2s), 0.0)
        cen = [f - (xp.sum(w[None] * f, axis=1) / W)[:, None] for f in (phi, dphi, d2phi)]
        d0, d1, d2 = cen
        wy = w[None] * yc[None]
        Q, Q1, Q2 = (xp.sum(wy * d, axis=1) for d in cen)
        P = xp.sum(w[None] * d0 * d0, axis=1)
        P1 = 2.0 * xp.sum(w[None] * d0 * d1, axis=1)
        P2 = 2.0 * xp.sum(w[None] * (d1 * d1 + d0 * d2), axis=1)
        g = 2.0 * Q1 * P - Q * P1
        dg = 2.0 * Q2 * P + Q1 * P1 - Q * P2
        ok = xp.isfinite(g) & xp.isfinite(dg) & (dg != 0)
        step = xp.where(ok, g / xp.where(ok, dg, 1.0), 0.0)
        tc = xp.clip(tc - step, lo, hi)
    return tc


def _gauss_newton_tc(xp, tc, lo, hi, theta, yc, w, W, lam, steps: int = _GN_STEPS):
    """Gauss-Newton steps in theta_c on the explicit residuals of C channels sharing
    theta_c (variable projection, Kaufman's Jacobian), kept inside [lo, hi].

    tc, lo, hi (K, B); yc (C, n, B) centred values; lam (C, B) channel weights.
    The step is sum_k lam_k D_k sum_i w r_ki J_i / sum_k lam_k D_k^2 sum_i w J_i^2,
    with r = yc - D (phi - phibar) and J the part of dphi/dtheta_c outside span(1, phi)
    (J, not dphi, in the numerator: it is blind to the round-off part of r that lies in
    span(1, phi)). It is formed from the residuals themselves, so on data that the model
    fits exactly it converges to the float theta_c with round-off residuals, where the stationarity
    condition (a difference of large products) has lost its digits."""
    t = theta[None]
    for _ in range(steps):
        tcb = tc[:, None]
        s = 1.0 - t / tcb
        act = s > 0
        phi = xp.where(act, s * s, 0.0)
        dphi = xp.where(act, 2.0 * s * t / (tcb * tcb), 0.0)
        wphi = w[None] * phi
        dev = phi - (xp.sum(wphi, axis=1) / W)[:, None]
        ddev = dphi - (xp.sum(w[None] * dphi, axis=1) / W)[:, None]
        wdev = w[None] * dev
        sdd = xp.sum(wdev * dev, axis=1)
        okd = sdd > 0
        inv = xp.where(okd, 1.0 / xp.where(okd, sdd, 1.0), 0.0)
        J = ddev - (xp.sum(wdev * ddev, axis=1) * inv)[:, None] * dev
        sjj = xp.sum(w[None] * J * J, axis=1)
        num = 0.0
        den = 0.0
        for k in range(yc.shape[0]):
            D = xp.sum(wdev * yc[k][None], axis=1) * inv
            r = yc[k][None] - D[:, None] * dev
            num = num + lam[k][None] * D * xp.sum(w[None] * r * J, axis=1)
            den = den + lam[k][None] * D * D * sjj
        ok = xp.isfinite(num) & (den > 0) & xp.isfinite(den)
        step = xp.where(ok, num / xp.where(ok, den, 1.0), 0.0)
        tc = xp.clip(tc + step, lo, hi)
    return tc


def _smallest(xp, a: Array, k: int) -> Array:
    """Indices (k, B) of the k smallest entries of each column of ``a`` (K, B), in no
    particular order (``lax.top_k`` under JAX, ``argpartition`` for numpy)."""
    if xp is np:
        return np.argpartition(a, k - 1, axis=0)[:k] if k < a.shape[0] else np.indices(a.shape)[0]
    import jax

    return jax.lax.top_k(-a.T, k)[1].T


def _floor(xp, theta_max):
    return xp.minimum(THETA_C_FLOOR_DEG, theta_max)


def _fit_per_channel(xp, theta: Array, y: Array, w: Array, bp: Array, theta_max: Array):
    """Exact fit of independent curves. theta (n, B|1) sorted, y and w (n, B), bp (m, B|1).

    The caller rescales y and w (powers of two) so that squares cannot overflow."""
    theta = xp.broadcast_to(theta, y.shape)
    bp = xp.broadcast_to(bp, (bp.shape[0], y.shape[1]))
    W = xp.sum(w, axis=0)
    ybar = xp.sum(w * y, axis=0) / W
    yc = y - ybar[None]
    yscale = xp.max(xp.abs(xp.where(w > 0, y, 0.0)), axis=0)
    rss_flat = xp.sum(w * yc * yc, axis=0)
    new, second = _group_structure(xp, theta, w)
    floor = _floor(xp, theta_max)
    lo, hi, root_valid, pieces, tc_ends, valid_ends = _candidates(
        xp, theta, w, new, bp, theta_max, W)
    ends = xp.maximum(tc_ends, floor)
    tcs, oks, los, his = [ends], [valid_ends], [ends], [ends]
    for at_lo, dev, P in pieces:
        Q = _sum_products(xp, dev, yc[None, None], w[None])[:3]
        v = quartic_root_candidates(_stationary_quartic(xp, Q, P))  # (4, m, B)
        tcs.append(_root_tc(xp, lo, hi, v, floor, at_lo))
        oks.append(xp.broadcast_to(root_valid[None], v.shape).reshape(tcs[-1].shape))
        los.append(xp.broadcast_to(xp.maximum(lo, floor)[None], v.shape).reshape(tcs[-1].shape))
        his.append(xp.broadcast_to(xp.maximum(hi, floor)[None], v.shape).reshape(tcs[-1].shape))
    tc, ok, tlo, thi = (xp.concatenate(a, axis=0) for a in (tcs, oks, los, his))
    rss, D, flop_c = _score(xp, tc, theta, yc, w, W)
    rss = xp.where(ok, rss, xp.inf)
    # Polish the best few candidates inside their interval on the explicit residuals
    # (Newton on the stationarity condition, then Gauss-Newton), keep the originals.
    # Interval ends (and roots clipped to one) are left out: they are data angles,
    # where the basis has a hinge and neither step can move, and they would crowd the
    # few polished places with copies of one point.
    keep = min(_POLISHED, tc.shape[0])
    inside = xp.where((tc > tlo) & (tc < thi), rss, xp.inf)
    top = _smallest(xp, inside, keep)  # (keep, B)
    pick = lambda a: xp.take_along_axis(a, top, axis=0)  # noqa: E731
    tlo, thi = pick(tlo), pick(thi)
    newton = _polish_tc(xp, pick(tc), tlo, thi, theta, yc, w, W)
    gauss = _gauss_newton_tc(xp, newton, tlo, thi, theta, yc[None], w, W, xp.ones_like(W)[None])
    polished = xp.concatenate([newton, gauss])
    rss_p, D_p, flop_p = _score(xp, polished, theta, yc, w, W)
    rss_p = xp.where(xp.concatenate([pick(ok), pick(ok)]), rss_p, xp.inf)
    tc, rss, D, flop_c = (xp.concatenate(a) for a in (
        (tc, polished), (rss, rss_p), (D, D_p), (flop_c, flop_p)))
    k = xp.argmin(rss, axis=0)
    take = lambda a: xp.take_along_axis(a, k[None], axis=0)[0]  # noqa: E731
    # The constant fit wins ties (smallest |face - flop|).
    tie = 1e-12 * rss_flat + W * (16.0 * _EPS * yscale) ** 2
    flat = ~(take(rss) < rss_flat - tie)
    return _finish(xp, flat, take(D), take(flop_c), take(tc), theta, y, w, ybar, new, second,
                   theta_max, yc, W)


def _fit_shared(xp, theta: Array, y: Array, w: Array, lam: Array, bp: Array, theta_max: Array):
    """Exact fit with one theta_c for 3 channels.

    theta (n, B|1) sorted; y (3, n, B); w (n, B) the common weight pattern and lam
    (3, B) the per-channel factors (channel k is weighted lam_k * w).
    """
    nb = y.shape[-1]
    theta = xp.broadcast_to(theta, y.shape[1:])
    bp = xp.broadcast_to(bp, (bp.shape[0], nb))
    W = xp.sum(w, axis=0)
    ybar = xp.sum(w[None] * y, axis=1) / W  # (3, B)
    yc = y - ybar[:, None]
    new, second = _group_structure(xp, theta, w)
    floor = _floor(xp, theta_max)
    lo, hi, root_valid, pieces, tc_ends, valid_ends = _candidates(
        xp, theta, w, new, bp, theta_max, W)
    ends = xp.maximum(tc_ends, floor)
    tcs, oks, los, his = [ends], [valid_ends], [ends], [ends]
    for at_lo, dev, P in pieces:
        S = 0.0
        for k in range(3):
            Qk = _sum_products(xp, dev, yc[k][None, None], w[None])[:3]
            S = S + lam[k][None, None] * _polymul(xp, Qk, Qk)
        # Degree 7, the leading coefficient cancels.
        R = _polymul(xp, _polyder(xp, S), P) - _polymul(xp, S, _polyder(xp, P))
        v = sextic_root_candidates(R[:7])  # (6, m, B)
        tcs.append(_root_tc(xp, lo, hi, v, floor, at_lo))
        oks.append(xp.broadcast_to(root_valid[None], v.shape).reshape(tcs[-1].shape))
        los.append(xp.broadcast_to(xp.maximum(lo, floor)[None], v.shape).reshape(tcs[-1].shape))
        his.append(xp.broadcast_to(xp.maximum(hi, floor)[None], v.shape).reshape(tcs[-1].shape))
    tc, ok, tlo, thi = (xp.concatenate(a, axis=0) for a in (tcs, oks, los, his))

    def scores(tc, ok):
        scored = [_score(xp, tc, theta, yc[k], w, W) for k in range(3)]
        total = sum(lam[k][None] * scored[k][0] for k in range(3))
        return scored, xp.where(ok, total, xp.inf)

    scored, total = scores(tc, ok)
    # Gauss-Newton on the best few interior candidates (as in the per-channel kernel).
    keep = min(_POLISHED, tc.shape[0])
    top = _smallest(xp, xp.where((tc > tlo) & (tc < thi), total, xp.inf), keep)
    pick = lambda a: xp.take_along_axis(a, top, axis=0)  # noqa: E731
    gauss = _gauss_newton_tc(xp, pick(tc), pick(tlo), pick(thi), theta, yc, w, W, lam)
    scored_g, total_g = scores(gauss, pick(ok))
    tc = xp.concatenate([tc, gauss])
    total = xp.concatenate([total, total_g])
    scored = [tuple(xp.concatenate([a, b]) for a, b in zip(s1, s2, strict=True))
              for s1, s2 in zip(scored, scored_g, strict=True)]
    kbest = xp.argmin(total, axis=0)
    take = lambda a: xp.take_along_axis(a, kbest[None], axis=0)[0]  # noqa: E731
    tc_b = take(tc)
    rss_flat = [xp.sum(w * yc[k] ** 2, axis=0) for k in range(3)]
    total_flat = sum(lam[k] * rss_flat[k] for k in range(3))
    yscale = xp.max(xp.abs(xp.where(w[None] > 0, y, 0.0)), axis=(0, 1))
    tie = 1e-12 * total_flat + xp.sum(lam, 0) * W * (16.0 * _EPS * yscale) ** 2
    flat = ~(take(total) < total_flat - tie)
    outs = []
    for k in range(3):
        outs.append(
            _finish(xp, flat, take(scored[k][1]), take(scored[k][2]), tc_b, theta, y[k], w,
                    ybar[k], new, second, theta_max, yc[k], W)
        )
    face, flop, tc, rss, status = (xp.stack(parts) for parts in zip(*outs, strict=True))
    # A channel that is exactly constant has no travel of its own.
    ymax = xp.max(xp.abs(xp.where(w > 0, y, 0.0)), axis=1)  # (3, B)
    constant = xp.stack([rss_flat[k] <= W * (16.0 * _EPS * ymax[k]) ** 2 for k in range(3)])
    status = xp.where(constant, STATUS_FLAT, status)
    return face, flop, tc, rss, status


def _generic(kernel):
    """Return (face, flop, theta_c, A, B, C, rss, status), the coefficients computed in
    the same call (one compiled dispatch less on the JAX path). numpy input runs with
    floating-point warnings off: the kernel's ``where`` guards evaluate both sides."""

    @functools.wraps(kernel)
    def run(*args):
        xp = array_namespace(*args)
        if xp is np:
            with np.errstate(all="ignore"):
                face, flop, tc, rss, status = kernel(np, *args)
        else:
            face, flop, tc, rss, status = kernel(xp, *args)
        A, B, C = control_to_coefficients(face, flop, tc)
        return face, flop, tc, A, B, C, rss, status

    return run


fit_per_channel = _generic(_fit_per_channel)
fit_shared = _generic(_fit_shared)
