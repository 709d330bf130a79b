"""An independent reference for the exact fitter, and adversarial curve families.

Shares no code with the root-based kernel (:mod:`gonio_fit.fit._exact`): numpy only,
written to be simple rather than fast. Used by the tests (global optimality) and by
``gonio bench fit`` (its miss count), so that a miss is counted against something
that is not the code under test.

Reference minimum (:func:`reference_fit`): for every curve, a dense set of
candidate clamp points theta_c -- uniform in theta_c, uniform in 1/theta_c, every
positive-weight data angle and that angle times (1 +- eps) for eps from 1e-12 to
1e-2, and theta_max -- each scored by a weighted linear least-squares fit of
(flop, face - flop) on the basis phi = max(0, 1 - theta/theta_c)^2 (the model's own
formula) and its *explicit* residuals; then a vectorised golden-section refinement
between the neighbours of the best few candidates. The admissible set is the
model's: THETA_C_FLOOR_DEG <= theta_c <= theta_max, plus the constant fit.

Confirmed misses can be re-scored in exact rational arithmetic
(:func:`exact_rss`, :func:`exact_profile_rss`, with :class:`fractions.Fraction`).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

__all__ = [
    "ADVERSARIAL",
    "adversarial_batches",
    "curve_rss",
    "exact_profile_rss",
    "exact_rss",
    "miss_mask",
    "reference_fit",
]

THETA_C_FLOOR_DEG = 1e-9  # the model's floor (gonio_fit.model.THETA_C_FLOOR_DEG)
_EPS = np.finfo(float).eps
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def _pow2(a: np.ndarray) -> np.ndarray:
    """A power of two within a factor 2 of |a| (1 where a is 0 or not finite): dividing
    by it is exact."""
    a = np.abs(a)
    _, e = np.frexp(np.where((a > 0) & np.isfinite(a), a, 1.0))
    return np.ldexp(1.0, e - 1)


def _profile(tc: np.ndarray, x: np.ndarray, yc: np.ndarray, w: np.ndarray):
    """RSS, D and centred flop at candidates tc (B, K); x, yc, w (B, n); W = sum w = 1."""
    s = np.maximum(0.0, 1.0 - x[:, None, :] / tc[..., None])
    phi = s * s  # (B, K, n)
    pbar = np.einsum("bkn,bn->bk", phi, w)
    d = phi - pbar[..., None]
    sdd = np.einsum("bkn,bkn,bn->bk", d, d, w)
    sdy = np.einsum("bkn,bn,bn->bk", d, yc, w)
    ok = sdd > 0
    D = np.where(ok, sdy / np.where(ok, sdd, 1.0), 0.0)
    r = yc[:, None, :] - D[..., None] * d
    rss = np.einsum("bkn,bkn,bn->bk", r, r, w)
    return rss, D, -D * pbar


def reference_fit(x, y, w, theta_max: float, *, grid: int = 600, refine: int = 6,
                  chunk: int = 64):
    """Reference optimum of each curve: (rss, face, flop, theta_c) arrays of shape (B,).

    ``x``, ``y``, ``w``: (B, n) (``x`` may be (n,)). theta_c = 0 denotes the constant
    fit. RSS is in the input's units."""
    y = np.atleast_2d(np.asarray(y, float))
    x = np.broadcast_to(np.asarray(x, float), y.shape)
    w = np.broadcast_to(np.asarray(w, float), y.shape)
    outs = [
        _reference_chunk(x[i:i + chunk], y[i:i + chunk], w[i:i + chunk], float(theta_max),
                         grid, refine)
        for i in range(0, y.shape[0], chunk)
    ]
    return tuple(np.concatenate(parts) for parts in zip(*outs, strict=True))


def _reference_chunk(x, y, w, theta_max, grid, refine):
    B, n = y.shape
    # Exact power-of-two rescaling of values and weights, then centring.
    wscale = _pow2(w.max(axis=1))
    ws = w / wscale[:, None]
    W = ws.sum(axis=1)
    ws = ws / W[:, None]  # sums to 1 (not exact; RSS scaled back by the same W)
    pos = ws > 0
    yscale = _pow2(np.max(np.where(pos, np.abs(y), 0.0), axis=1))
    ys = y / yscale[:, None]
    ybar = np.sum(ws * ys, axis=1)
    yc = ys - ybar[:, None]

    lo = THETA_C_FLOOR_DEG
    base_lin = np.linspace(lo, theta_max, grid)
    base_inv = 1.0 / np.linspace(1.0 / theta_max, 1.0 / max(lo, 1e-6 * theta_max), grid)
    eps = np.array([0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-2])
    near = x[:, :, None] * np.concatenate([1.0 + eps, 1.0 - eps[1:]])[None, None, :]
    near = np.where(pos[:, :, None], near, theta_max).reshape(B, -1)
    # The positive-weight angles' scale: a grid between them, too.
    xpos = np.where(pos & (x > 0), x, np.nan)
    xmin = np.nan_to_num(np.nanmin(xpos, axis=1), nan=theta_max)
    local = xmin[:, None] * np.geomspace(1e-3, 1e3, grid)[None]
    tc = np.concatenate(
        [np.broadcast_to(base_lin, (B, grid)), np.broadcast_to(base_inv, (B, grid)), near,
         local, np.full((B, 1), theta_max)], axis=1)
    tc = np.clip(tc, lo, theta_max)
    tc = np.sort(tc, axis=1)
    rss, _, _ = _profile(tc, x, yc, ws)

    # Golden-section refinement between the neighbours of the best few candidates.
    K = tc.shape[1]
    best_k = np.argsort(rss, axis=1)[:, :refine]
    a = np.take_along_axis(tc, np.maximum(best_k - 1, 0), axis=1)
    b = np.take_along_axis(tc, np.minimum(best_k + 1, K - 1), axis=1)
    c = b - _GOLDEN * (b - a)
    d = a + _GOLDEN * (b - a)
    fc = _profile(c, x, yc, ws)[0]
    fd = _profile(d, x, yc, ws)[0]
    for _ in range(80):
        left = fc < fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        new_c = b - _GOLDEN * (b - a)
        new_d = a + _GOLDEN * (b - a)
        c2 = np.where(left, new_c, d)
        d2 = np.where(left, c, new_d)
        probe = np.where(left, c2, d2)
        fp = _profile(probe, x, yc, ws)[0]
        fc, fd = np.where(left, fp, fd), np.where(left, fc, fp)
        c, d = c2, d2
    tc_all = np.concatenate([tc, c, d], axis=1)
    rss_all, D_all, fl_all = _profile(tc_all, x, yc, ws)
    k = np.argmin(rss_all, axis=1)[:, None]
    best = np.take_along_axis(rss_all, k, 1)[:, 0]
    tc_b = np.take_along_axis(tc_all, k, 1)[:, 0]
    D_b = np.take_along_axis(D_all, k, 1)[:, 0]
    fl_b = np.take_along_axis(fl_all, k, 1)[:, 0]
    rss_flat = np.sum(ws * yc * yc, axis=1)
    flat = ~(best < rss_flat)
    best = np.where(flat, rss_flat, best)
    flop = np.where(flat, ybar, ybar + fl_b) * yscale
    face = np.where(flat, ybar, ybar + fl_b + D_b) * yscale
    tc_b = np.where(flat, 0.0, tc_b)
    rss = best * yscale * yscale * wscale * W  # yscale**2 may overflow where rss does not
    return rss, face, flop, tc_b


def curve_rss(x, y, w, face, flop, theta_c) -> np.ndarray:
    """Weighted RSS of the curve (face, flop, theta_c) as :func:`gonio_fit.model.evaluate`
    defines it, computed rescaled so that huge finite values do not overflow early."""
    y = np.atleast_2d(np.asarray(y, float))
    x = np.broadcast_to(np.asarray(x, float), y.shape)
    w = np.broadcast_to(np.asarray(w, float), y.shape)
    face, flop, tc = (np.asarray(v, float).reshape(-1) for v in (face, flop, theta_c))
    constant = tc <= 0
    tcs = np.clip(np.where(constant, 1.0, tc), THETA_C_FLOOR_DEG, 1e12)
    s = np.maximum(0.0, 1.0 - np.abs(x) / tcs[:, None])
    with np.errstate(over="ignore", invalid="ignore"):
        scale = _pow2(np.maximum(np.max(np.abs(y), axis=1), np.abs(face), ))
        scale = np.maximum(scale, _pow2(np.abs(flop)))
        model = np.where(constant[:, None], (flop / scale)[:, None],
                         (flop / scale)[:, None]
                         + ((face / scale) - (flop / scale))[:, None] * s * s)
        r = y / scale[:, None] - model
        # scale * scale, not scale**2: 2**1024 overflows where the RSS does not.
        return np.sum(w * r * r, axis=1) * scale * scale


def miss_mask(rss_fit, rss_ref, x, y, w, ref_face, ref_flop, ref_tc, *, rtol: float = 1e-9):
    """Misses: the fitter's explicit RSS above the reference's by more than ``rtol``
    relative plus the round-off floor of float64.

    The floor is what moving every fitted value by 64 ulp does to the RSS:
    delta = 64 eps (max|y| + |face - flop| (1 + c)) per point, with c = max_i 2 s_i theta_i /
    theta_c the curve's sensitivity to a relative change of theta_c (huge when theta_c is
    a hair above a data angle with an enormous face - flop), so the floor is
    sum(w) delta^2 + 2 sqrt(sum(w) RSS) delta."""
    y = np.atleast_2d(np.asarray(y, float))
    x = np.broadcast_to(np.asarray(x, float), y.shape)
    w = np.broadcast_to(np.asarray(w, float), y.shape)
    pos = w > 0
    ymax = np.max(np.where(pos, np.abs(y), 0.0), axis=1)
    tc = np.asarray(ref_tc, float)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        s = np.maximum(0.0, 1.0 - x / np.where(tc > 0, tc, np.inf)[:, None])
        travel = np.abs(np.asarray(ref_face, float) - np.asarray(ref_flop, float))
        cond = np.max(np.where(pos, 2.0 * s * x, 0.0), axis=1) / np.where(tc > 0, tc, 1.0)
        delta = 64 * _EPS * (ymax + np.nan_to_num(travel * (1.0 + cond)))
        W = np.sum(w, axis=1)
        floor = W * delta**2 + 2.0 * np.sqrt(W * np.maximum(rss_ref, 0.0)) * delta
        return ~(rss_fit <= rss_ref * (1 + rtol) + floor)


# --- exact rational re-scoring --------------------------------------------------------


def exact_rss(x, y, w, face, flop, theta_c) -> Fraction:
    """The curve's weighted RSS in exact rational arithmetic (one curve).

    Uses the model's clamping of theta_c to the floor; the float inputs are exact
    rationals."""
    F = Fraction
    face, flop, tc = F(float(face)), F(float(flop)), F(float(theta_c))
    total = F(0)
    for xi, yi, wi in zip(x, y, w, strict=True):
        if tc <= 0:
            m = flop
        else:
            tcc = max(tc, F(THETA_C_FLOOR_DEG))
            s = max(F(0), 1 - F(float(abs(xi))) / tcc)
            m = flop + (face - flop) * s * s
        r = F(float(yi)) - m
        total += F(float(wi)) * r * r
    return total


def exact_profile_rss(x, y, w, theta_c) -> Fraction:
    """Minimum over (flop, D) of the weighted RSS at a fixed theta_c, exactly."""
    F = Fraction
    tc = F(float(theta_c))
    phi = [max(F(0), 1 - F(float(xi)) / tc) ** 2 for xi in x]
    ws = [F(float(wi)) for wi in w]
    ys = [F(float(yi)) for yi in y]
    W = sum(ws)
    pb = sum(wi * p for wi, p in zip(ws, phi, strict=True)) / W
    yb = sum(wi * yi for wi, yi in zip(ws, ys, strict=True)) / W
    sdd = sum(wi * (p - pb) ** 2 for wi, p in zip(ws, phi, strict=True))
    sdy = sum(wi * (p - pb) * (yi - yb) for wi, p, yi in zip(ws, phi, ys, strict=True))
    D = sdy / sdd if sdd else F(0)
    return sum(wi * (yi - yb - D * (p - pb)) ** 2 for wi, p, yi in zip(ws, phi, ys, strict=True))


# --- adversarial families -------------------------------------------------------------

ADVERSARIAL = (
    "isolated_first", "near_coincident", "zero_weights", "zero_first", "weight_spread",
    "magnitudes", "theta_max", "tiny_angles", "huge_values", "mixed",
)


def _curve(rng, x, theta_max):
    tc = rng.uniform(0.05, 1.5) * max(theta_max, x.max())
    face = rng.normal(0, 50)
    flop = rng.normal(0, 50)
    s = np.maximum(0.0, 1.0 - x / tc)
    return flop + (face - flop) * s * s


def _angles(rng, n, top):
    x = np.sort(rng.uniform(0, top, n))
    if rng.random() < 0.2:
        x[0] = 0.0
    return x


def _one(kind, rng, n, theta_max):
    """One curve of a family: (x, y, w)."""
    top = theta_max * rng.choice([0.3, 0.8, 1.0, 1.5])
    x = _angles(rng, n, top)
    w = np.ones(n)
    y = _curve(rng, x, theta_max)
    noise = rng.choice([0.0, 1e-9, 1e-4, 0.05, 1.0])
    y = y + noise * rng.normal(size=n)
    if kind == "isolated_first":
        level = rng.normal(0, 30)
        y = level + rng.choice([1e-12, 1e-8, 1e-5, 1e-2]) * rng.normal(size=n)
        y[0] = level + rng.normal(0, 30)
        if rng.random() < 0.5:
            x[0] = rng.uniform(0, 0.05) * x[1]
    elif kind == "near_coincident":
        i = rng.integers(0, n - 1)
        x[i + 1] = x[i] * (1 + 10.0 ** rng.uniform(-15, -3)) if x[i] > 0 else 1e-9
        x = np.sort(x)
        if rng.random() < 0.5:
            y = _curve(rng, x, theta_max) + noise * rng.normal(size=n)
    elif kind == "zero_weights":
        k = rng.integers(1, n - 2) if n > 3 else 0
        w[rng.choice(n, k, replace=False)] = 0.0
    elif kind == "zero_first":
        w[: rng.integers(1, n - 2) if n > 3 else 0] = 0.0
        if rng.random() < 0.5:  # a one-point plateau after the zero-weight angles
            first = int(np.argmax(w > 0))
            y[first + 1:] = y[-1] + rng.choice([0.0, 1e-10, 1e-3]) * rng.normal(size=n - first - 1)
        y[w == 0] = rng.normal(0, 1e3, int(np.sum(w == 0)))
    elif kind == "weight_spread":
        w = 10.0 ** rng.uniform(-6, 6, n)
    elif kind == "magnitudes":
        y = y * 10.0 ** rng.uniform(-8, 8) + rng.choice([0.0, 1.0]) * 10.0 ** rng.uniform(-8, 8)
    elif kind == "theta_max":
        pass  # theta_max is drawn per batch from 20..500
    elif kind == "tiny_angles":
        x = np.sort(10.0 ** rng.uniform(-12, -8, n))
        tc = x[rng.integers(0, n)] * rng.uniform(0.5, 3)
        s = np.maximum(0.0, 1.0 - x / tc)
        y = 10 + 40 * s * s + noise * rng.normal(size=n)
    elif kind == "huge_values":
        y = y * 10.0 ** rng.uniform(130, 152)
    elif kind == "mixed":
        for sub in rng.choice(ADVERSARIAL[:-1], 2, replace=False):
            x, y, w = _mix(sub, rng, x, y, w, n, theta_max)
    return x, y, w


def _mix(kind, rng, x, y, w, n, theta_max):
    if kind in ("zero_weights", "zero_first"):
        w = w.copy()
        w[: rng.integers(1, n - 2) if n > 3 else 0] = 0.0
    elif kind == "weight_spread":
        w = w * 10.0 ** rng.uniform(-6, 6, n)
    elif kind == "magnitudes":
        y = y * 10.0 ** rng.uniform(-8, 8)
    elif kind == "near_coincident":
        i = rng.integers(0, n - 1)
        x = x.copy()
        x[i + 1] = x[i] * (1 + 10.0 ** rng.uniform(-15, -3)) if x[i] > 0 else 1e-9
        x = np.sort(x)
    elif kind == "isolated_first":
        y = y.copy()
        y[1:] = y[-1] + 1e-6 * rng.normal(size=n - 1)
    return x, y, w


def _valid(x, w):
    u = np.unique(x[w > 0])
    return u.size >= 3


def adversarial_batches(kind: str, count: int, seed: int = 0):
    """Batches (x (B, n), y (B, n), w (B, n), theta_max) of one family, ``count`` curves in
    all; n from 3 to 8 and theta_max from 20 to 500 vary between batches."""
    rng = np.random.default_rng([seed, ADVERSARIAL.index(kind)])
    combos = [(n, tm) for n in (3, 4, 5, 7, 8) for tm in (20.0, 90.0, 180.0, 500.0)]
    per = max(1, count // len(combos))
    out = []
    left = count
    for n, tm in combos:
        if left <= 0:
            break
        m = min(per, left)
        xs, ys, ws = [], [], []
        while len(xs) < m:
            x, y, w = _one(kind, rng, n, tm)
            if _valid(x, w) and np.all(np.isfinite(y)):
                xs.append(x)
                ys.append(y)
                ws.append(w)
        out.append((np.array(xs), np.array(ys), np.array(ws), tm))
        left -= m
    return out
