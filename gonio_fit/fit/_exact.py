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
explicit weighted residuals, not by the cancelling profile formula; then every
interval's best point is polished by safeguarded Gauss-Newton steps on those
residuals (where the model fits the data to round-off, the quartic's coefficients --
differences of large products -- carry no digits, the explicit residuals do).

With one theta_c shared by L*, a*, b* (weights proportional across channels,
w_k = lambda_k w), RSS = sum_k lambda_k (Syy_k - Q_k^2 / P) and the stationary
points are the roots of S' P - S P' with S = sum_k lambda_k Q_k^2, a sextic.

Arrays are laid out with the batch axis last: points ``(n, B)``, breakpoints
``(m, B)``. Angles, weights and breakpoints may have width 1 (shared by the
batch): everything that depends on them alone -- the intervals, the interval
polynomials P and the basis at the interval ends, :class:`Geometry` -- is then
computed once for the whole batch (:func:`geometry`; :func:`gonio_fit.fit.fit_one`
keeps it for the angles it saw last).

One definition, generic over numpy and jax.numpy (the namespace follows the
arguments' type, :func:`gonio_fit.model.array_namespace`): numpy arrays run it
eagerly, without importing JAX (the path of one colour and small batches); traced
arguments give the compiled kernels of :mod:`gonio_fit.fit._kernels`. Eager numpy
also skips work that cannot change the result: only the roots strictly inside their
interval are scored in wide batches (the others sit on an interval end, which is a
candidate of its own), and the polish loop stops once no step moves theta_c.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from gonio_fit.fit._roots import amax, quartic_root_candidates, sextic_root_candidates, stack
from gonio_fit.model import (
    THETA_C_FLOOR_DEG,
    array_namespace,
    control_to_coefficients,
    evaluate,
)

if TYPE_CHECKING:
    from jax import Array

__all__ = ["STATUS_AT_BOUND", "STATUS_FLAT", "STATUS_NON_UNIQUE", "STATUS_OK",
           "Geometry", "fit_per_channel", "fit_per_channel_values", "fit_shared", "geometry"]

STATUS_OK, STATUS_FLAT, STATUS_NON_UNIQUE, STATUS_AT_BOUND = 0, 1, 2, 3

_EPS = float(np.finfo(np.float64).eps)
# Safeguarded Gauss-Newton steps per polished candidate (the numpy path stops early
# once no step moves theta_c).
_POLISH_STEPS = 8
# Eager numpy scores only the roots strictly inside their interval from this batch
# width on (gathering them costs more than it saves on a few curves).
_COMPACT_MIN = 64


def _sum(xp, a: Array, axis) -> Array:
    """``sum`` over ``axis``; numpy's ufunc reduction directly (its Python wrapper costs
    more than the sum on the few-element arrays of one colour)."""
    return np.add.reduce(a, axis) if xp is np else xp.sum(a, axis=axis)


def _clip(xp, a: Array, lo, hi) -> Array:
    """``clip`` as min(max(a, lo), hi) (what np.clip and jnp.clip compute), without
    numpy's Python wrapper."""
    return xp.minimum(xp.maximum(a, lo), hi)


def _group_structure(xp, theta: Array, w: Array) -> tuple[Array, Array]:
    """Per point (sorted by angle): does it open a new distinct positive-weight angle,
    and the second distinct positive-weight angle of each curve."""
    same = theta[:, None, :] == theta[None, :, :]  # (n, n, B)
    group_w = _sum(xp, xp.where(same, w[None, :, :], 0.0), 1)  # (n, B)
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


class _Basis(NamedTuple):
    """The basis at clamp points (K, B), centred: what scoring needs besides the values."""

    phibar: Array  # (K, B) weighted mean of phi
    dev: Array  # (K, n, B) phi - phibar
    wdev: Array  # (K, n, B) w * dev
    sdd: Array  # (K, B) sum w dev^2


def _centred_basis(xp, tc: Array, theta: Array, w: Array, W: Array) -> _Basis:
    phi = _basis(xp, tc, theta)
    phibar = _sum(xp, w[None] * phi, 1) / W
    dev = phi - phibar[:, None]
    wdev = w[None] * dev
    return _Basis(phibar, dev, wdev, _sum(xp, wdev * dev, 1))


def _score_basis(xp, b: _Basis, yc: Array, w: Array) -> tuple[Array, Array, Array]:
    """Explicit weighted LS in (flop, D) on a centred basis: RSS from the explicit
    residuals, D and the centred flop (K, B)."""
    sdy = _sum(xp, b.wdev * yc[None], 1)
    ok = b.sdd > 0
    D = xp.where(ok, sdy / xp.where(ok, b.sdd, 1.0), 0.0)
    res = yc[None] - D[:, None] * b.dev
    rss = _sum(xp, w[None] * res * res, 1)
    return rss, D, -D * b.phibar


def _score(xp, tc: Array, theta: Array, yc: Array, w: Array, W: Array
           ) -> tuple[Array, Array, Array]:
    """Explicit weighted LS in (flop, D) at clamp points tc (K, B).

    Returns RSS (from the explicit residuals), D and the centred flop (K, B)."""
    return _score_basis(xp, _centred_basis(xp, tc, theta, w, W), yc, w)


def _score_inside(xp, tc: Array, inside: Array, theta: Array, yc: Array, w: Array, W: Array,
                  lam: Array) -> Array:
    """Explicit RSS sum_k lam_k rss_k at candidates tc (K, B) shared by the channels of yc
    (C, n, B), inf where not ``inside``.

    Eager numpy on a wide batch scores only the ``inside`` entries (gathered, then put
    back): the same numbers as scoring everything, on a fraction of the work."""
    nb = tc.shape[-1]
    if xp is np and nb >= _COMPACT_MIN:
        k, b = np.nonzero(inside)
        gather = lambda a: a if a.shape[-1] == 1 else a[..., b]  # noqa: E731
        basis = _centred_basis(np, tc[k, b][None], gather(theta), gather(w), gather(W))
        total = 0.0
        for c in range(yc.shape[0]):
            total = total + gather(lam[c]) * _score_basis(np, basis, yc[c][:, b], gather(w))[0][0]
        out = np.full(tc.shape, np.inf)
        out[k, b] = total
        return out
    basis = _centred_basis(xp, tc, theta, w, W)
    total = 0.0
    for c in range(yc.shape[0]):
        total = total + lam[c][None] * _score_basis(xp, basis, yc[c], w)[0]
    return xp.where(inside, total, xp.inf)  # where, not a product: a lam_k may be 0


def _pieces(xp, theta: Array, lo: Array, hi: Array, active: Array, w: Array, W: Array):
    """Per (expansion, interval, point): w d_i and the coefficients of P = sum w d^2.

    d_i = phi_i - phibar is a quadratic in the interval's parameter (coefficients lowest
    first), phi_i = s_i^2 on the active points and 0 elsewhere, in two expansions:

    0: s_i = alpha_i - beta_i v, u = 1/theta_c = 1/hi + v (1/lo - 1/hi);
    1: s_i = gamma_i + beta_i z, u = 1/lo - z (1/lo - 1/hi), expanded at the interval's
    low end so that an optimum a hair above a data angle (near-coincident angles, an
    isolated first reading) is a root near z = 0, resolved to full relative precision
    (gamma = 1 - theta/lo is exactly 0 for the angle at lo).

    Returns w d (3, 2, m, n, B) and P (5, 2, m, B). Centring the coefficients point by
    point (instead of forming sum w phi^2 and subtracting s^2/W) keeps P free of
    cancellation."""
    safe_lo = xp.where(lo > 0, lo, 1.0)
    t = theta[None]  # (1, n, B)
    r_lo = t / safe_lo[:, None]
    r_hi = t / hi[:, None]
    beta = r_lo - r_hi
    a = xp.stack([1.0 - r_hi, 1.0 - r_lo])  # (2, m, n, B)
    b = xp.stack([-beta, beta])
    c = xp.where(active, xp.stack([a * a, 2.0 * a * b, b * b]), 0.0)  # (3, 2, m, n, B)
    dev = c - (_sum(xp, w * c, 3) / W)[:, :, :, None]
    wdev = w * dev
    # M_ij = sum w d_i d_j; P_k = sum over i + j = k (in this order: the sums of the
    # products' polynomial).
    M = _sum(xp, wdev[:, None] * dev[None], 4)  # (3, 3, 2, m, B)
    P = xp.stack([M[0, 0], M[0, 1] + M[1, 0], M[0, 2] + M[1, 1] + M[2, 0],
                  M[1, 2] + M[2, 1], M[2, 2]])
    return wdev, P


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


class Geometry(NamedTuple):
    """What the fit needs from the angles, weights and breakpoints alone (width G: 1 when
    shared by the batch, else B). m intervals (bp_j, bp_j+1], j >= 1, carry roots."""

    theta: Array  # (n, G) sorted angles
    w: Array  # (n, G) weights
    W: Array  # (G,) sum of weights
    new: Array  # (n, G) opens a distinct positive-weight angle
    second: Array  # (G,) second distinct positive-weight angle
    ends: Array  # (m + 1, G) interval ends as clamp points
    ends_ok: Array  # (m + 1, G)
    ends_basis: _Basis  # the centred basis at the ends
    lo: Array  # (m, G) root intervals
    hi: Array
    tlo: Array  # (m, G) lo and hi held at the model's floor
    thi: Array
    roots_ok: Array  # (m, G) intervals with two active distinct angles
    u_base: Array  # (2, m, G) 1/theta_c at each expansion's origin
    u_step: Array  # (2, m, G) and its change per unit of the expansion's parameter
    wdev: Array  # (3, 2, m, n, G) w d of :func:`_pieces`
    P: Array  # (5, 2, m, G)


def _floor(xp, theta_max):
    return xp.minimum(THETA_C_FLOOR_DEG, theta_max)


def _geometry(xp, theta: Array, w: Array, bp: Array, theta_max: Array) -> Geometry:
    g = max(theta.shape[-1], w.shape[-1], bp.shape[-1])
    theta = xp.broadcast_to(theta, (theta.shape[0], g))
    w = xp.broadcast_to(w, (w.shape[0], g))
    bp = xp.broadcast_to(bp, (bp.shape[0], g))
    W = _sum(xp, w, 0)
    new, second = _group_structure(xp, theta, w)
    floor = _floor(xp, theta_max)
    lo, hi, valid = _interval_geometry(xp, bp, theta_max)
    ends = xp.maximum(hi, floor)
    ends_basis = _centred_basis(xp, ends, theta, w, W)
    # The first interval (bp_0, bp_1] has one active angle at most: no interior
    # stationary point to look for (its plateau is handled by the interval ends).
    lo, hi, ends_ok, valid = lo[1:], hi[1:], valid, valid[1:]
    active = theta[None] <= lo[:, None]  # (m, n, G)
    n_distinct = _sum(xp, active & new[None], 1)
    wdev, P = _pieces(xp, theta, lo, hi, active, w, W)
    u_lo = 1.0 / hi
    u_hi = 1.0 / xp.where(lo > 0, lo, 1.0)
    du = u_hi - u_lo
    return Geometry(
        theta=theta, w=w, W=W, new=new, second=second, ends=ends, ends_ok=ends_ok,
        ends_basis=ends_basis, lo=lo, hi=hi, tlo=xp.maximum(lo, floor),
        thi=xp.maximum(hi, floor), roots_ok=valid & (n_distinct >= 2),
        u_base=xp.stack([u_lo, u_hi]), u_step=xp.stack([du, -du]), wdev=wdev, P=P,
    )


def _root_tc(xp, g: Geometry, v: Array, theta_max) -> Array:
    """theta_c (k, 2, m, B) of root candidates v in [0, 1] of each expansion, held in
    their interval and at the floor."""
    u = g.u_base + v * g.u_step
    return xp.maximum(_clip(xp, 1.0 / u, g.lo, g.hi), _floor(xp, theta_max))


def _take(xp, a: Array, k: Array) -> Array:
    """a[k_b, b] for each column b: a (K, B|1), k (B,)."""
    if xp is np:
        return a[k, 0] if a.shape[-1] == 1 else a[k, np.arange(k.shape[0])]
    return xp.take_along_axis(xp.broadcast_to(a, (a.shape[0], k.shape[0])), k[None], axis=0)[0]


def _gauss_newton_step(xp, tc, theta, yc, w, W, lam):
    """The explicit RSS sum_k lam_k sum_i w r_ki^2 and the Gauss-Newton step in theta_c
    at clamp points tc (K, B) for C channels sharing theta_c (variable projection,
    Kaufman's Jacobian); yc (C, n, B) centred values, lam (C, B) channel weights.

    The step is sum_k lam_k D_k sum_i w r_ki J_i / sum_k lam_k D_k^2 sum_i w J_i^2,
    with r = yc - D (phi - phibar) and J the part of dphi/dtheta_c outside span(1, phi)
    (J, not dphi, in the numerator: it is blind to the round-off part of r that lies in
    span(1, phi)). Both come from the residuals themselves, so they keep their digits
    on data that the model fits to round-off, where the stationarity condition (a
    difference of large products) has lost them."""
    t = theta[None]
    tcb = tc[:, None]
    s = xp.maximum(1.0 - t / tcb, 0.0)  # 0 on the plateau: phi and dphi vanish there
    phi = s * s
    dphi = 2.0 * s * t / (tcb * tcb)
    dev = phi - (_sum(xp, w[None] * phi, 1) / W)[:, None]
    ddev = dphi - (_sum(xp, w[None] * dphi, 1) / W)[:, None]
    wdev = w[None] * dev
    sdd = _sum(xp, wdev * dev, 1)
    okd = sdd > 0
    inv = xp.where(okd, 1.0 / xp.where(okd, sdd, 1.0), 0.0)
    J = ddev - (_sum(xp, wdev * ddev, 1) * inv)[:, None] * dev
    wJ = w[None] * J
    sjj = _sum(xp, wJ * J, 1)
    num = den = rss = 0.0
    for k in range(yc.shape[0]):
        D = _sum(xp, wdev * yc[k][None], 1) * inv
        r = yc[k][None] - D[:, None] * dev
        num = num + lam[k][None] * D * _sum(xp, wJ * r, 1)
        den = den + lam[k][None] * D * D * sjj
        rss = rss + lam[k][None] * _sum(xp, w[None] * r * r, 1)
    ok = xp.isfinite(num) & (den > 0) & xp.isfinite(den)
    return rss, xp.where(ok, num / xp.where(ok, den, 1.0), 0.0)


def _advance(xp, tc, step, lo, hi):
    """theta_c after the Gauss-Newton step ``step`` (in theta_c) taken in u = 1/theta_c:
    theta_c^2 / (theta_c - step), held in [lo, hi]. The basis is a quadratic in u
    (phi = (1 - theta u)^2), so the linearisation holds much further in u: a step down
    from a large theta_c no longer overshoots below the optimum by a factor."""
    up_to_inf = step >= tc
    t = tc * tc / xp.where(up_to_inf, 1.0, tc - step)
    return _clip(xp, xp.where(up_to_inf, hi, t), lo, hi)


def _polish_step(xp, tc, trial, rss, lo, hi, theta, yc, w, W, lam):
    """One step of :func:`_polish`: try ``trial``, keep it where the RSS allows, and
    choose the next try."""
    rss_t, step_t = _gauss_newton_step(xp, trial, theta, yc, w, W, lam)
    # A step that is not worse beyond round-off is taken: in a valley flat to
    # round-off the steps still lead to the stationary point (on every path).
    better = rss_t <= rss * (1.0 + 64.0 * _EPS)
    back = xp.where(trial > tc, lo + xp.sqrt((tc - lo) * (trial - lo)),
                    tc + 0.25 * (trial - tc))
    tc_next = xp.where(better, trial, tc)
    trial = xp.where(better, _advance(xp, trial, step_t, lo, hi), back)
    return tc_next, trial, xp.where(better, rss_t, rss)


def _moving(tc, trial) -> np.ndarray:
    """Eager numpy: the lanes whose next try moves theta_c by more than round-off."""
    return np.abs(trial - tc) > 4.0 * _EPS * np.abs(tc)


def _polish(xp, tc, lo, hi, theta, yc, w, W, lam, steps: int = _POLISH_STEPS):
    """Safeguarded Gauss-Newton in theta_c on the explicit residuals, kept inside
    [lo, hi] (K, B): a step is taken only where it does not raise the explicit RSS
    (beyond round-off); else the next try lies between the point and the refused one.
    The result is never worse than the start.

    A step up from just above the interval's low end overshoots by a factor: there the
    newly active angle's term grows as (theta_c - lo)^2, so Gauss-Newton acts like
    Newton's method for a square root started far below it (the optimum of an isolated
    first reading). The try after a refused step up is therefore the geometric mean of
    the two distances from lo, which lands next to the optimum; a refused step down is
    cut by 4.

    The compiled kernel takes every step on every lane; eager numpy carries on with
    the lanes that still move only (gathered as (1, lanes))."""
    rss, step = _gauss_newton_step(xp, tc, theta, yc, w, W, lam)
    trial = _advance(xp, tc, step, lo, hi)
    if xp is not np:
        for _ in range(steps):
            tc, trial, rss = _polish_step(xp, tc, trial, rss, lo, hi, theta, yc, w, W, lam)
        return tc
    out = tc.copy()
    k, b = np.nonzero(_moving(tc, trial))
    lanes = [a[k, b][None] for a in (tc, trial, rss, lo, hi)]
    # Angles, weights and channel factors may be shared by the batch (width 1).
    pick = lambda a, i: a[..., i] if a.shape[-1] > 1 else a  # noqa: E731
    pts = [pick(a, b) for a in (theta, w, W, lam)] + [yc[..., b]]
    for _ in range(steps):
        if not k.size:
            break
        tc_l, trial_l, rss_l, lo_l, hi_l = lanes
        th_l, w_l, W_l, lam_l, yc_l = pts
        tc_l, trial_l, rss_l = _polish_step(np, tc_l, trial_l, rss_l, lo_l, hi_l, th_l, yc_l,
                                            w_l, W_l, lam_l)
        out[k, b] = tc_l[0]
        go = _moving(tc_l, trial_l)[0]
        if not go.all():
            k, b = k[go], b[go]
            tc_l, trial_l, rss_l, lo_l, hi_l = (a[:, go] for a in (tc_l, trial_l, rss_l, lo_l,
                                                                    hi_l))
            th_l, w_l, W_l, lam_l = (pick(a, go) for a in (th_l, w_l, W_l, lam_l))
            yc_l = yc_l[..., go]
        lanes = [tc_l, trial_l, rss_l, lo_l, hi_l]
        pts = [th_l, w_l, W_l, lam_l, yc_l]
    return out


def _finish(xp, flat: Array, tc: Array, g: Geometry, y: Array, yc: Array, ybar: Array,
            lam: Array, theta_max):
    """Status, plateau rule, (face, flop) by explicit LS and the explicit RSS of the
    returned curves; channels (C, ...) share theta_c: y, yc (C, n, B), ybar (C, B)."""
    theta, w = g.theta, g.w
    # On the one-active-angle plateau RSS does not depend on theta_c; the largest
    # theta_c there (the second distinct angle) gives the smallest |face - flop|.
    tc_plateau = xp.minimum(g.second, theta_max) + 0.0 * tc
    basis = _centred_basis(xp, stack(xp, [tc, tc_plateau]), theta, w, g.W)
    scored = [_score_basis(xp, basis, yc[c], w) for c in range(y.shape[0])]
    fits = [f[1:] for f in scored]
    theta_c = xp.where(flat, 0.0, tc)
    # theta_c a few ulp above a data angle is that angle's plateau when the angle's term
    # D phi is below round-off of the values and the plateau fits as well (to
    # round-off): whichever of the two candidates the arithmetic of a path preferred.
    s = xp.maximum(0.0, 1.0 - theta / theta_c[None])
    ymax = amax(xp, xp.abs(xp.where(w > 0, y, 0.0)), 1)  # (C, B)
    seen = False
    total = 0.0
    for c, (rss, D, _) in enumerate(scored):
        seen = seen | (xp.abs(D[0])[None] * (s * s) > 16.0 * _EPS * ymax[c][None])
        total = total + lam[c][None] * rss
    active = g.new & (theta < theta_c[None])
    as_good = total[1] <= total[0] * (1.0 + 64.0 * _EPS)
    plateau = (~flat) & ((_sum(xp, active, 0) <= 1)
                         | ((_sum(xp, active & seen, 0) <= 1) & as_good))
    theta_c = xp.where(plateau, tc_plateau, theta_c)
    at_bound = (~flat) & (~plateau) & (theta_c >= theta_max * (1.0 - 1e-12))
    theta_c = xp.where(at_bound, theta_max, theta_c)
    status = xp.where(
        flat,
        STATUS_FLAT,
        xp.where(plateau, STATUS_NON_UNIQUE, xp.where(at_bound, STATUS_AT_BOUND, STATUS_OK)),
    )
    row = xp.where(plateau, 1, 0)
    D = stack(xp, [xp.where(flat, 0.0, _take(xp, D, row)) for D, _ in fits])
    flop = ybar + stack(xp, [xp.where(flat, 0.0, _take(xp, f, row)) for _, f in fits])
    face = flop + D
    model = evaluate(theta, face[:, None], flop[:, None], theta_c[None, None])
    r = y - model
    rss = _sum(xp, w * r * r, 1)
    return face, flop, xp.broadcast_to(theta_c, face.shape), rss, status


def _pick_polished(xp, g: Geometry, rss_e, rss_r, tc_r):
    """Where to polish: in every root interval, its best interior root (rss_r (k, 2, m,
    B) is inf elsewhere) or its high end, whichever scores better. Returns tc,
    validity, lo, hi (m, B).

    Every interval gets its descent (not only the few best candidates overall): where
    the data are fitted to round-off the roots carry no digits and the RSS is flat
    across whole intervals, and the best start may be any of them. A root within a few
    ulp of its interval's low end is not a start: there the newly active angle's basis
    has derivative 0 and no step can begin."""
    m, nb = g.lo.shape[0], tc_r.shape[-1]
    free = xp.where(tc_r > g.tlo * (1.0 + 16.0 * _EPS), rss_r, xp.inf).reshape(-1, m, nb)
    k = xp.argmin(free, axis=0)[None]
    if xp is np:  # the same entries, without take_along_axis's Python-level indexing
        root_rss = np.minimum.reduce(free, 0)  # (m, B)
        flat_k = k.reshape(-1) * (m * nb) + np.arange(m * nb)
        root_tc = tc_r.reshape(-1)[flat_k].reshape(m, nb)
    else:
        root_rss = xp.take_along_axis(free, k, axis=0)[0]  # (m, B)
        root_tc = xp.take_along_axis(tc_r.reshape(-1, m, nb), k, axis=0)[0]
    hi_rss = rss_e[1:]
    from_root = root_rss < hi_rss
    tc = xp.where(from_root, root_tc, g.thi)
    ok = g.roots_ok & xp.isfinite(xp.where(from_root, root_rss, hi_rss))
    return tc, ok, g.tlo + 0.0 * tc, g.thi + 0.0 * tc


def _fit_values(xp, g: Geometry, y: Array, lam: Array, theta_max, roots):
    """The exact fit of channels y (C, n, B) sharing theta_c, channel c weighted
    lam_c w, on a :class:`Geometry`; ``roots(Q)`` gives the candidates (k, 2, m, B)
    from the channels' Q coefficients (3, 2, m, B) each."""
    theta, w, W = g.theta, g.w, g.W
    nb = y.shape[-1]
    ybar = _sum(xp, w * y, 1) / W  # (C, B)
    yc = y - ybar[:, None]
    rss_e = 0.0
    Q = []
    for c in range(y.shape[0]):
        rss_e = rss_e + lam[c][None] * _score_basis(xp, g.ends_basis, yc[c], w)[0]
        Q.append(_sum(xp, g.wdev * yc[c][None, None, None], 3))  # (3, 2, m, B)
    rss_e = xp.where(g.ends_ok, rss_e, xp.inf)
    tc_r = _root_tc(xp, g, roots(Q), theta_max)
    # Roots held at an interval end are that end, a candidate already.
    inside = g.roots_ok & (tc_r > g.tlo) & (tc_r < g.thi)
    rss_r = _score_inside(xp, tc_r.reshape(-1, nb), inside.reshape(-1, nb), theta, yc, w, W,
                          lam).reshape(tc_r.shape)
    # Polish every interval's best point on the explicit residuals.
    tc_p, ok_p, tlo, thi = _pick_polished(xp, g, rss_e, rss_r, tc_r)
    polished = _polish(xp, tc_p, tlo, thi, theta, yc, w, W, lam)
    rss_p = _score_inside(xp, polished, ok_p, theta, yc, w, W, lam)
    ends = xp.broadcast_to(g.ends, rss_e.shape)
    tc = xp.concatenate([ends, tc_r.reshape(-1, nb), polished])
    rss = xp.concatenate([rss_e, rss_r.reshape(-1, nb), rss_p])
    k = xp.argmin(rss, axis=0)
    rss_flat = _sum(xp, lam * _sum(xp, w * yc * yc, 1), 0)
    # The constant fit wins ties (smallest |face - flop|).
    yscale = amax(xp, xp.abs(xp.where(w > 0, y, 0.0)), (0, 1))
    tie = 1e-12 * rss_flat + _sum(xp, lam, 0) * W * (16.0 * _EPS * yscale) ** 2
    flat = ~(_take(xp, rss, k) < rss_flat - tie)
    return _finish(xp, flat, _take(xp, tc, k), g, y, yc, ybar, lam, theta_max)


def _quartic_roots(xp, g: Geometry, Q: list) -> Array:
    (q,) = Q
    return quartic_root_candidates(_stationary_quartic(xp, q, g.P))  # (4, 2, m, B)


def _fit_per_channel_values(xp, g: Geometry, y: Array, theta_max):
    """Exact fit of independent curves y (n, B) on a :class:`Geometry`."""
    out = _fit_values(xp, g, y[None], xp.ones_like(g.W)[None], theta_max,
                      functools.partial(_quartic_roots, xp, g))
    face, flop, tc, rss, status = out
    return face[0], flop[0], tc[0], rss[0], status


def _fit_per_channel(xp, theta: Array, y: Array, w: Array, bp: Array, theta_max: Array):
    """Exact fit of independent curves. theta (n, B|1) sorted, y (n, B), w (n, B|1),
    bp (m, B|1).

    The caller rescales y and w (powers of two) so that squares cannot overflow."""
    return _fit_per_channel_values(xp, _geometry(xp, theta, w, bp, theta_max), y, theta_max)


def _fit_shared(xp, theta: Array, y: Array, w: Array, lam: Array, bp: Array, theta_max: Array):
    """Exact fit with one theta_c for 3 channels.

    theta (n, B|1) sorted; y (3, n, B); w (n, B|1) the common weight pattern and lam
    (3, B) the per-channel factors (channel k is weighted lam_k * w).
    """
    g = _geometry(xp, theta, w, bp, theta_max)

    def roots(Q):
        S = 0.0
        for c in range(3):
            S = S + lam[c][None, None, None] * _polymul(xp, Q[c], Q[c])
        # Degree 7, the leading coefficient cancels.
        R = _polymul(xp, _polyder(xp, S), g.P) - _polymul(xp, S, _polyder(xp, g.P))
        return sextic_root_candidates(R[:7])  # (6, 2, m, B)

    face, flop, tc, rss, status = _fit_values(xp, g, y, lam, theta_max, roots)
    # A channel that is exactly constant has no travel of its own.
    w, W = g.w, g.W
    yc = y - (_sum(xp, w * y, 1) / W)[:, None]
    ymax = amax(xp, xp.abs(xp.where(w > 0, y, 0.0)), 1)  # (3, B)
    constant = _sum(xp, w * yc * yc, 1) <= W * (16.0 * _EPS * ymax) ** 2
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


def geometry(theta: np.ndarray, w: np.ndarray, bp: np.ndarray, theta_max) -> Geometry:
    """:class:`Geometry` of numpy angles, weights and breakpoints (see
    :func:`fit_per_channel_values`)."""
    with np.errstate(all="ignore"):
        return _geometry(np, theta, w, bp, np.asarray(theta_max))


def fit_per_channel_values(g: Geometry, y: np.ndarray, theta_max):
    """:func:`fit_per_channel` on a :class:`Geometry` made by :func:`geometry` (numpy):
    the same fit, without recomputing what depends on the angles alone."""
    with np.errstate(all="ignore"):
        face, flop, tc, rss, status = _fit_per_channel_values(np, g, y, np.asarray(theta_max))
    A, B, C = control_to_coefficients(face, flop, tc)
    return face, flop, tc, A, B, C, rss, status
