"""An independent brute-force minimiser of the clamped-quadratic RSS (test reference).

Dense search over theta_c (uniform in theta_c and in 1/theta_c, plus every data
angle), a closed-form weighted line fit in (flop, D) at each, then a bounded
scalar refinement around the best few grid points. Slow and simple on purpose:
it shares no code with gonio_fit's root-based solver.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar


def _profile(theta_c: float, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> tuple[float, float, float]:
    phi = np.maximum(0.0, 1.0 - x / theta_c) ** 2
    W = w.sum()
    pb = (w * phi).sum() / W
    yb = (w * y).sum() / W
    d = phi - pb
    sdd = (w * d * d).sum()
    D = (w * d * (y - yb)).sum() / sdd if sdd > 1e-300 else 0.0
    flop = yb - D * pb
    r = y - flop - D * phi
    return float((w * r * r).sum()), float(flop), float(D)


def brute_force_rss(x, y, w=None, theta_max: float = 180.0, grid: int = 4000) -> float:
    """Minimum RSS over theta_c in (0, theta_max] and the constant fit."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    w = np.ones_like(y) if w is None else np.asarray(w, float)
    W = w.sum()
    yb = (w * y).sum() / W
    best = float((w * (y - yb) ** 2).sum())
    lo = max(1e-6, 0.5 * np.min(x[x > 0]) if np.any(x > 0) else 1e-6)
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
    vals = np.array([_profile(t, x, y, w)[0] for t in grid_tc])
    best = min(best, float(vals.min()))
    for i in np.argsort(vals)[:12]:
        a = grid_tc[max(i - 1, 0)]
        b = grid_tc[min(i + 1, len(grid_tc) - 1)]
        if b <= a:
            continue
        res = minimize_scalar(
            lambda t: _profile(t, x, y, w)[0], bounds=(a, b), method="bounded",
            options={"xatol": 1e-13 * b, "maxiter": 500},
        )
        best = min(best, float(res.fun))
    return best
