"""An independent brute-force minimiser of the clamped-quadratic RSS (test reference).

Dense search over theta_c (uniform in theta_c and in 1/theta_c, plus every data
angle), a closed-form weighted line fit in (flop, D) at each, then a bounded
scalar refinement around the best few grid points. Slow and simple on purpose:
it shares no code with gonio_fit's root-based solver.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar


def _profile_many(theta_c: np.ndarray, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """RSS of the best (flop, D) at each theta_c; y may be (k, n) channels summed."""
    phi = np.maximum(0.0, 1.0 - x[None, :] / np.asarray(theta_c, float)[:, None]) ** 2  # (g, n)
    W = w.sum()
    pb = phi @ w / W
    d = phi - pb[:, None]
    sdd = (d * d) @ w
    y2 = np.atleast_2d(y)
    total = np.zeros(len(phi))
    for yk in y2:
        yb = (w * yk).sum() / W
        yc = yk - yb
        sdy = (d * yc[None]) @ w
        D = np.where(sdd > 1e-300, sdy / np.where(sdd > 1e-300, sdd, 1.0), 0.0)
        r = yc[None] - D[:, None] * d
        total += (r * r) @ w
    return total


def brute_force_rss(x, y, w=None, theta_max: float = 180.0, grid: int = 4000) -> float:
    """Minimum RSS over theta_c in (0, theta_max] and the constant fit.

    ``y`` (n,) for one curve or (k, n) for k channels sharing theta_c (summed RSS)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    w = np.ones(x.shape) if w is None else np.asarray(w, float)
    W = w.sum()
    y2 = np.atleast_2d(y)
    best = float(sum((w * (yk - (w * yk).sum() / W) ** 2).sum() for yk in y2))
    xp = x[(x > 0) & (w > 0)]
    lo = max(1e-6, 0.5 * xp.min()) if xp.size else 1e-6
    grid_tc = np.unique(
        np.concatenate(
            [
                np.linspace(lo, theta_max, grid),
                1.0 / np.linspace(1.0 / theta_max, 1.0 / lo, grid),
                x[(x > 0) & (x <= theta_max)],
                [theta_max],
            ]
        )
    )
    vals = _profile_many(grid_tc, x, y, w)
    best = min(best, float(vals.min()))
    for i in np.argsort(vals)[:12]:
        a = grid_tc[max(i - 1, 0)]
        b = grid_tc[min(i + 1, len(grid_tc) - 1)]
        if b <= a:
            continue
        res = minimize_scalar(
            lambda t: float(_profile_many(np.array([t]), x, y, w)[0]),
            bounds=(a, b),
            method="bounded",
            options={"xatol": 1e-13 * b, "maxiter": 500},
        )
        best = min(best, float(res.fun))
    return best
