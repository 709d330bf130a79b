"""The exact kernel of :mod:`gonio_fit.fit._exact`, one curve at a time in scalar loops
compiled by numba: :func:`gonio_fit.fit.fit_one`'s fast path (issue 13: one L*, a*, b*
refit in well under 100 µs, where the array kernel's few hundred numpy calls on
five-element arrays cost milliseconds and XLA's few hundred thunks 0.7-0.9 ms).

The same algorithm, step for step and in the same order of operations (read
:mod:`._exact` for the why of each step): the candidates of every interval (its ends,
the real roots of the stationary quartic in both expansions, each interval's best point
polished by safeguarded Gauss-Newton), scored by their explicit residuals; the constant
fit's tie rule, the plateau rule, the bound rule; (face, flop) by explicit least squares.
Only the early stops differ where eager numpy stops a whole batch at once (the root
polish here stops per root set): a step that moves nothing. The tests hold this path to
the array kernel's RSS within 1e-12 on the hard-case and adversarial families
(tests/test_fit_scalar.py), as they hold the compiled JAX twin.

This module imports numba (about half a second) and compiles on first use (10-20 s):
:func:`gonio_fit.fit.load_fit_one` has a child process compile it into the user cache
(:func:`._scalar_cache.numba_cache_dir`), then imports it here and loads the
machine code (about a second); only then does ``fit_one`` take this path.
"""

from __future__ import annotations

import math
import os

import numpy as np

from gonio_fit._cache import cache_enabled
from gonio_fit.fit._exact import _POLISH_STEPS as POLISH_STEPS
from gonio_fit.fit._exact import (
    STATUS_AT_BOUND,
    STATUS_FLAT,
    STATUS_NON_UNIQUE,
    STATUS_OK,
)
from gonio_fit.fit._roots import _DROP as DROP
from gonio_fit.fit._roots import _TINY as TINY
from gonio_fit.fit._scalar_cache import numba_cache_dir
from gonio_fit.model import THETA_C_CAP_DEG as CAP
from gonio_fit.model import THETA_C_FLOOR_DEG as FLOOR


def _numba():
    if cache_enabled():
        os.environ["NUMBA_CACHE_DIR"] = str(numba_cache_dir())
    import numba

    if cache_enabled() and not numba.config.CACHE_DIR:  # numba imported before us
        numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
    return numba


_nb = _numba()
# IEEE division (inf, nan) as numpy computes it, never ZeroDivisionError.
_jit = _nb.njit(cache=cache_enabled(), error_model="numpy", nogil=True)

EPS = float(np.finfo(np.float64).eps)
ROOT_POLISH_STEPS = 4  # quartic_root_candidates' default
TWO_PI = 2.0 * math.pi


# --- roots (gonio_fit.fit._roots) ---------------------------------------------------

@_jit
def _monic_quadratic(b, c):
    disc = b * b - 4.0 * c
    sq = math.sqrt(max(disc, 0.0))
    q = -0.5 * (b + (sq if b >= 0 else -sq))
    r2 = c / q if q != 0 else 0.0
    if disc < 0:
        return -0.5 * b, -0.5 * b
    return q, r2


@_jit
def _depressed_cubic(P, Q):
    """Three candidate roots of z^3 + P z + Q, largest first (trigonometric form for
    three real roots, Cardano's otherwise)."""
    h = (0.5 * Q) * (0.5 * Q) + math.pow(P / 3.0, 3.0)
    if h <= 0:
        rr = math.sqrt(max(-P / 3.0, 0.0))
        rr3 = max(rr * rr * rr, TINY)
        phi = math.acos(min(max(-0.5 * Q / rr3, -1.0), 1.0))
        return (2.0 * rr * math.cos(phi / 3.0), 2.0 * rr * math.cos((phi - TWO_PI) / 3.0),
                2.0 * rr * math.cos((phi + TWO_PI) / 3.0))
    sgn = 1.0 if Q >= 0 else -1.0
    A = -sgn * np.cbrt(0.5 * abs(Q) + math.sqrt(max(h, 0.0)))
    Bc = -P / (3.0 * A) if A != 0 else 0.0
    z1 = A + Bc
    return z1, -0.5 * z1, -0.5 * z1


@_jit
def _monic_cubic(a2, a1, a0):
    shift = a2 / 3.0
    z0, z1, z2 = _depressed_cubic(a1 - a2 * shift,
                                  2.0 * math.pow(shift, 3.0) - shift * a1 + a0)
    return z0 - shift, z1 - shift, z2 - shift


@_jit
def _monic_quartic(b, c, d, e):
    """Ferrari, as ``_roots._monic_quartic``."""
    b4 = 0.25 * b
    p = c - 6.0 * b4 * b4
    q = d - 2.0 * b4 * c + 8.0 * math.pow(b4, 3.0)
    r = e - b4 * d + b4 * b4 * c - 3.0 * math.pow(b4, 4.0)
    a2, a1, a0 = -0.5 * p, -r, 0.5 * p * r - 0.125 * q * q
    shift = a2 / 3.0
    m = _depressed_cubic(a1 - a2 * shift, 2.0 * math.pow(shift, 3.0) - shift * a1 + a0)[0]
    m = m - shift
    m = max(m, 0.5 * p)
    for _ in range(2):
        g = ((m + a2) * m + a1) * m + a0
        dg = (3.0 * m + 2.0 * a2) * m + a1
        if abs(dg) > 1e-12 * (abs(m) * abs(m) + abs(a2 * m) + abs(a1) + TINY):
            m = m - g / dg
        m = max(m, 0.5 * p)
    s2 = max(2.0 * m - p, 0.0)
    s = math.sqrt(s2)
    if s2 > 1e-8 * max(1.0, max(abs(p), abs(m))):
        t = 0.5 * q / s
    else:
        t = (1.0 if q >= 0 else -1.0) * math.sqrt(max(m * m - r, 0.0))
    y1, y2 = _monic_quadratic(-s, m + t)
    y3, y4 = _monic_quadratic(s, m - t)
    return y1 - b4, y2 - b4, y3 - b4, y4 - b4


@_jit
def _quartic_roots(c, out):
    """Candidates in [0, 1] for the real roots in [0, 1] of c (5,), into out (4,):
    ``_roots.quartic_root_candidates`` (the degree cascade, then Newton polish)."""
    cmax = 0.0
    for k in range(5):
        cmax = max(cmax, abs(c[k]))
    scale = cmax + TINY
    n0, n1, n2, n3, n4 = c[0] / scale, c[1] / scale, c[2] / scale, c[3] / scale, c[4] / scale
    if abs(c[4]) >= DROP * scale:
        r = _monic_quartic(n3 / n4, n2 / n4, n1 / n4, n0 / n4)
        out[0], out[1], out[2], out[3] = r
    elif abs(n3) >= DROP:
        r3 = _monic_cubic(n2 / n3, n1 / n3, n0 / n3)
        out[0], out[1], out[2], out[3] = r3[0], r3[1], r3[2], 0.5
    elif abs(n2) >= DROP:
        r2 = _monic_quadratic(n1 / n2, n0 / n2)
        out[0], out[1], out[2], out[3] = r2[0], r2[1], 0.5, 0.5
    else:
        out[0] = -n0 / n1 if abs(n1) >= DROP else 0.5
        out[1], out[2], out[3] = 0.5, 0.5, 0.5
    # Newton polish on the full polynomial (``_roots.polish``), clipped to [0, 1].
    d0, d1, d2, d3 = c[1], 2.0 * c[2], 3.0 * c[3], 4.0 * c[4]
    for k in range(4):
        out[k] = min(max(out[k], 0.0), 1.0)
    for _ in range(ROOT_POLISH_STEPS):
        moved = False
        for k in range(4):
            v = out[k]
            f = (((c[4] + 0.0 * v) * v + c[3]) * v + c[2]) * v + c[1]
            f = f * v + c[0]
            df = (((d3 + 0.0 * v) * v + d2) * v + d1) * v + d0
            step = f / df if abs(df) > 1e-14 * scale else 0.0
            vn = min(max(v - step, 0.0), 1.0)
            if abs(vn - v) > 4.0 * EPS:
                moved = True
            out[k] = vn
        if not moved:
            break


# --- scoring and polish (gonio_fit.fit._exact) ---------------------------------------

@_jit
def _score(tc, theta, w, W, yc):
    """Explicit weighted LS in (flop, D) at clamp point tc: RSS, D, centred flop.
    (The basis is recomputed in each pass rather than stored: no allocation.)"""
    n = theta.size
    sphi = 0.0
    for i in range(n):
        s = max(0.0, 1.0 - theta[i] / tc)
        sphi += w[i] * (s * s)
    phibar = sphi / W
    sdd = 0.0
    sdy = 0.0
    for i in range(n):
        s = max(0.0, 1.0 - theta[i] / tc)
        dev = s * s - phibar
        wdev = w[i] * dev
        sdd += wdev * dev
        sdy += wdev * yc[i]
    D = sdy / sdd if sdd > 0 else 0.0
    rss = 0.0
    for i in range(n):
        s = max(0.0, 1.0 - theta[i] / tc)
        r = yc[i] - D * (s * s - phibar)
        rss += w[i] * r * r
    return rss, D, -D * phibar


@_jit
def _centred_and_tangent(t, tc, tc2, phibar, dphibar, proj):
    """At angle t: phi - phibar, and J, the part of dphi/dtheta_c outside span(1, phi)."""
    s = max(1.0 - t / tc, 0.0)
    dev = s * s - phibar
    return dev, (2.0 * s * t / tc2 - dphibar) - proj * dev


@_jit
def _gauss_newton_step(tc, theta, w, W, yc):
    """Explicit RSS and the variable-projection Gauss-Newton step in theta_c."""
    n = theta.size
    tc2 = tc * tc
    sphi = 0.0
    sdphi = 0.0
    for i in range(n):
        s = max(1.0 - theta[i] / tc, 0.0)
        sphi += w[i] * (s * s)
        sdphi += w[i] * (2.0 * s * theta[i] / tc2)
    phibar = sphi / W
    dphibar = sdphi / W
    sdd = 0.0
    sdj = 0.0
    for i in range(n):
        s = max(1.0 - theta[i] / tc, 0.0)
        dev = s * s - phibar
        wdev = w[i] * dev
        sdd += wdev * dev
        sdj += wdev * (2.0 * s * theta[i] / tc2 - dphibar)
    inv = 1.0 / sdd if sdd > 0 else 0.0
    proj = sdj * inv
    sjj = 0.0
    sdy = 0.0
    for i in range(n):
        dev, J = _centred_and_tangent(theta[i], tc, tc2, phibar, dphibar, proj)
        sjj += w[i] * J * J
        sdy += w[i] * dev * yc[i]
    D = sdy * inv
    sjr = 0.0
    rss = 0.0
    for i in range(n):
        dev, J = _centred_and_tangent(theta[i], tc, tc2, phibar, dphibar, proj)
        r = yc[i] - D * dev
        sjr += w[i] * J * r
        rss += w[i] * r * r
    num = D * sjr
    den = D * D * sjj
    if math.isfinite(num) and den > 0 and math.isfinite(den):
        return rss, num / den
    return rss, 0.0


@_jit
def _advance(tc, step, lo, hi):
    t = hi if step >= tc else tc * tc / (tc - step)
    return min(max(t, lo), hi)


@_jit
def _polish(tc, lo, hi, theta, w, W, yc):
    """Safeguarded Gauss-Newton in theta_c inside [lo, hi] (``_exact._polish``)."""
    rss, step = _gauss_newton_step(tc, theta, w, W, yc)
    trial = _advance(tc, step, lo, hi)
    if not abs(trial - tc) > 4.0 * EPS * abs(tc):
        return tc
    for _ in range(POLISH_STEPS):
        rss_t, step_t = _gauss_newton_step(trial, theta, w, W, yc)
        if rss_t <= rss * (1.0 + 64.0 * EPS):
            tc, rss = trial, rss_t
            trial = _advance(trial, step_t, lo, hi)
        elif trial > tc:
            trial = lo + math.sqrt((tc - lo) * (trial - lo))
        else:
            trial = tc + 0.25 * (trial - tc)
        if not abs(trial - tc) > 4.0 * EPS * abs(tc):
            break
    return tc


# --- the fit ---------------------------------------------------------------------------

@_jit
def _fit_curve(theta, w, y, bp, theta_max, out, col):
    """The exact per-channel fit of one curve: theta (n,) sorted, w (n,), y (n,) of order
    1 (the caller's power-of-two scale), bp (M,) the distinct angles. Writes face, flop,
    theta_c, rss, status into out[0:5, col]."""
    n = theta.size
    M = bp.size
    floor = min(FLOOR, theta_max)
    W = 0.0
    for i in range(n):
        W += w[i]
    # Distinct positive-weight angles (new) and the second of them.
    new = np.zeros(n, np.bool_)
    rank = 0
    second = np.inf
    for i in range(n):
        if i == 0 or theta[i] != theta[i - 1]:
            gw = 0.0
            for j in range(n):
                if theta[j] == theta[i]:
                    gw += w[j]
            if gw > 0:
                new[i] = True
                rank += 1
                if rank == 2:
                    second = theta[i]
    ybar = 0.0
    for i in range(n):
        ybar += w[i] * y[i]
    ybar /= W
    yc = np.empty(n)
    for i in range(n):
        yc[i] = y[i] - ybar
    # Intervals (bp_j, bp_j+1] cut at theta_max; their high ends are candidates.
    lo = np.empty(M)
    hi = np.empty(M)
    valid = np.empty(M, np.bool_)
    for j in range(M):
        lo[j] = bp[j]
        hi[j] = min(bp[j + 1] if j + 1 < M else theta_max, theta_max)
        valid[j] = hi[j] > lo[j] and lo[j] < theta_max
    K = M + 8 * (M - 1) + (M - 1)
    cand_tc = np.empty(K)
    cand_rss = np.empty(K)
    for j in range(M):
        cand_tc[j] = max(hi[j], floor)
        cand_rss[j] = _score(cand_tc[j], theta, w, W, yc)[0] if valid[j] else np.inf
    m = M - 1
    cdev = np.empty((3, n))
    cw = np.empty((3, n))
    coef = np.empty(5)
    roots = np.empty(4)
    Mx = np.empty((3, 3))
    for jj in range(m):
        j = jj + 1
        lo_j, hi_j = lo[j], hi[j]
        tlo, thi = max(lo_j, floor), max(hi_j, floor)
        nd = 0
        for i in range(n):
            if new[i] and theta[i] <= lo_j:
                nd += 1
        roots_ok = valid[j] and nd >= 2
        safe_lo = lo_j if lo_j > 0 else 1.0
        u_lo = 1.0 / hi_j
        u_hi = 1.0 / safe_lo
        du = u_hi - u_lo
        for e in range(2):
            # w d and P of ``_exact._pieces`` for this expansion and interval.
            for i in range(n):
                r_lo = theta[i] / safe_lo
                r_hi = theta[i] / hi_j
                beta = r_lo - r_hi
                if e == 0:
                    a, b = 1.0 - r_hi, -beta
                else:
                    a, b = 1.0 - r_lo, beta
                if theta[i] <= lo_j:
                    cdev[0, i], cdev[1, i], cdev[2, i] = a * a, 2.0 * a * b, b * b
                else:
                    cdev[0, i], cdev[1, i], cdev[2, i] = 0.0, 0.0, 0.0
            for k in range(3):
                sk = 0.0
                for i in range(n):
                    sk += w[i] * cdev[k, i]
                mean = sk / W
                for i in range(n):
                    cdev[k, i] = cdev[k, i] - mean
                    cw[k, i] = w[i] * cdev[k, i]
            for k in range(3):
                for kk in range(3):
                    s = 0.0
                    for i in range(n):
                        s += cw[k, i] * cdev[kk, i]
                    Mx[k, kk] = s
            p0, p1 = Mx[0, 0], Mx[0, 1] + Mx[1, 0]
            p2 = Mx[0, 2] + Mx[1, 1] + Mx[2, 0]
            p3, p4 = Mx[1, 2] + Mx[2, 1], Mx[2, 2]
            q0 = 0.0
            q1 = 0.0
            q2 = 0.0
            for i in range(n):
                q0 += cw[0, i] * yc[i]
                q1 += cw[1, i] * yc[i]
                q2 += cw[2, i] * yc[i]
            coef[0] = 2.0 * q1 * p0 - q0 * p1
            coef[1] = q1 * p1 + 4.0 * q2 * p0 - 2.0 * q0 * p2
            coef[2] = 3.0 * q2 * p1 - 3.0 * q0 * p3
            coef[3] = 2.0 * q2 * p2 - q1 * p3 - 4.0 * q0 * p4
            coef[4] = q2 * p3 - 2.0 * q1 * p4
            _quartic_roots(coef, roots)
            base = u_lo if e == 0 else u_hi
            step = du if e == 0 else -du
            for r in range(4):
                u = base + roots[r] * step
                tc = max(min(max(1.0 / u, lo_j), hi_j), floor)
                rss = np.inf
                if roots_ok and tc > tlo and tc < thi:
                    rss = _score(tc, theta, w, W, yc)[0]
                idx = M + r * 2 * m + e * m + jj
                cand_tc[idx] = tc
                cand_rss[idx] = rss
        # The interval's best free root (the first least over r, then e, as argmin).
        best_rss, best_tc = np.inf, 0.0
        for r in range(4):
            for e in range(2):
                idx = M + r * 2 * m + e * m + jj
                free = cand_rss[idx] if cand_tc[idx] > tlo * (1.0 + 16.0 * EPS) else np.inf
                if r + e == 0 or free < best_rss:
                    best_rss, best_tc = free, cand_tc[idx]
        hi_rss = cand_rss[j]
        from_root = best_rss < hi_rss
        start = best_tc if from_root else thi
        ok = roots_ok and math.isfinite(best_rss if from_root else hi_rss)
        idx = M + 8 * m + jj
        if ok:  # else its score is inf whatever the polish gives
            cand_tc[idx] = _polish(start, tlo, thi, theta, w, W, yc)
            cand_rss[idx] = _score(cand_tc[idx], theta, w, W, yc)[0]
        else:
            cand_tc[idx], cand_rss[idx] = start, np.inf
    k = 0
    for c in range(1, K):
        if cand_rss[c] < cand_rss[k]:
            k = c
    rss_flat = 0.0
    ymax = 0.0
    for i in range(n):
        rss_flat += w[i] * yc[i] * yc[i]
        if w[i] > 0:
            ymax = max(ymax, abs(y[i]))
    tie = 1e-12 * rss_flat + 1.0 * W * (16.0 * EPS * ymax) ** 2
    flat = not (cand_rss[k] < rss_flat - tie)
    # ``_exact._finish``: plateau and bound rules, (face, flop) by explicit LS.
    tc = cand_tc[k]
    tc_plateau = min(second, theta_max)
    rss0, D0, f0 = _score(tc, theta, w, W, yc)
    rss1, D1, f1 = _score(tc_plateau, theta, w, W, yc)
    theta_c = 0.0 if flat else tc
    plateau = False
    if not flat:
        n_active = 0
        n_seen = 0
        for i in range(n):
            if new[i] and theta[i] < theta_c:
                n_active += 1
                s = max(0.0, 1.0 - theta[i] / theta_c)
                if abs(D0) * (s * s) > 16.0 * EPS * ymax:
                    n_seen += 1
        as_good = rss1 <= rss0 * (1.0 + 64.0 * EPS)
        plateau = n_active <= 1 or (n_seen <= 1 and as_good)
    if plateau:
        theta_c = tc_plateau
    at_bound = (not flat) and (not plateau) and theta_c >= theta_max * (1.0 - 1e-12)
    if at_bound:
        theta_c = theta_max
    if flat:
        status, D, flop = STATUS_FLAT, 0.0, ybar + 0.0
    elif plateau:
        status, D, flop = STATUS_NON_UNIQUE, D1, ybar + f1
    else:
        status, D, flop = (STATUS_AT_BOUND if at_bound else STATUS_OK), D0, ybar + f0
    face = flop + D
    rss = 0.0
    tcm = min(max(theta_c, FLOOR), CAP)
    for i in range(n):
        t = 1.0 - abs(theta[i]) / tcm
        s = t if (t > 0 and theta_c > 0) else 0.0
        r = y[i] - (flop + (face - flop) * (s * s))
        rss += w[i] * r * r
    out[0, col] = face
    out[1, col] = flop
    out[2, col] = theta_c
    out[3, col] = rss
    out[4, col] = status


def fit_per_channel(theta, y, w, bp, theta_max):
    """``_exact.fit_per_channel``'s contract (theta (n, B|1), y (n, B), w (n, B|1), bp
    (m, B|1), theta_max), one curve at a time through the compiled kernel: how the tests
    run ``fit``'s every check on this path."""
    from gonio_fit.model import control_to_coefficients

    nb = y.shape[1]
    cols = lambda a: np.ascontiguousarray(np.broadcast_to(a, (a.shape[0], nb)).T)  # noqa: E731
    theta, y, w, bp = cols(theta), cols(y), cols(w), cols(bp)
    out = np.empty((5, nb))
    tm = float(theta_max)
    for b in range(nb):
        _fit_curve(theta[b], w[b], y[b], bp[b], tm, out, b)
    face, flop, tc, rss = out[:4]
    A, B, C = control_to_coefficients(face, flop, tc)
    return face, flop, tc, A, B, C, rss, out[4].astype(np.int64)


@_jit
def _pow2(a):
    """A power of two within a factor 2 of a > 0, 1 for 0 (``fit._pow2``)."""
    _, e = math.frexp(a if a > 0 else 1.0)
    return math.ldexp(1.0, e - 1)


@_jit
def fit_one(angles, lab, theta_max):
    """``gonio_fit.fit_one`` on angles (n,) and lab (3, n): (ok, out (8, 3) = face, flop,
    theta_c, A, B, C, rss, status per channel). ok is False for input the array path
    must judge (non-finite values or angles, a negative angle, a bad theta_max, fewer
    than three distinct angles): the caller then takes that path, which names the
    problem."""
    n = angles.size
    out = np.empty((8, 3))
    if not (0 < theta_max < np.inf):
        return False, out
    for i in range(n):
        if not (math.isfinite(angles[i]) and angles[i] >= 0):
            return False, out
        for c in range(3):
            if not math.isfinite(lab[c, i]):
                return False, out
    # Stable sort of the angles (insertion: a handful of them).
    order = np.arange(n)
    for i in range(1, n):
        k = order[i]
        j = i - 1
        while j >= 0 and angles[order[j]] > angles[k]:
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = k
    theta = np.empty(n)
    for i in range(n):
        theta[i] = angles[order[i]]
    m = 0
    for i in range(n):
        if i == 0 or theta[i] != theta[i - 1]:
            m += 1
    if m < 3:
        return False, out
    bp = np.empty(m)  # the distinct angles (an exact-size array: one _fit_curve type)
    m = 0
    for i in range(n):
        if i == 0 or theta[i] != theta[i - 1]:
            bp[m] = theta[i]
            m += 1
    w = np.ones(n)
    y = np.empty(n)
    for c in range(3):
        ymax = 0.0
        for i in range(n):
            ymax = max(ymax, abs(lab[c, order[i]]))
        ys = _pow2(ymax)
        for i in range(n):
            y[i] = lab[c, order[i]] / ys
        _fit_curve(theta, w, y, bp, theta_max, out, c)
        face, flop, tc = out[0, c], out[1, c], out[2, c]
        rss, status = out[3, c], out[4, c]
        # ``model.control_to_coefficients`` on the scaled values, then scaled back.
        if tc <= 0:
            A, B, C = 0.0, 0.0, flop
        else:
            tcc = min(max(tc, FLOOR), CAP)
            travel = face - flop
            A, B, C = travel / tcc / tcc, -2.0 * travel / tcc, face
        out[0, c], out[1, c], out[2, c] = face * ys, flop * ys, tc
        out[3, c], out[4, c], out[5, c] = A * ys, B * ys, C * ys
        out[6, c], out[7, c] = rss * ys * ys, status
    return True, out


def warm() -> None:
    """Compile (or load from the cache) the one signature ``gonio_fit.fit_one`` calls."""
    fit_one(np.array([15.0, 45.0, 110.0]), np.ones((3, 3)), 180.0)
