"""Monotone piecewise cubic interpolation (PCHIP) in numpy.

Fritsch & Carlson (1980), "Monotone piecewise cubic interpolation", with the
interior slopes of Fritsch & Butland (1984) (a weighted harmonic mean of the
neighbouring secants, zero where they change sign) and the three-point end slopes
limited to keep the end cells monotone: the same curve as scipy's
``PchipInterpolator`` (tested against it to 1e-12). Written out because
``import scipy.interpolate`` costs a process about 0.8 s of CPU (measured), which
every ``gonio view`` start and every gloss lookup paid for two dozen numbers.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Pchip", "pchip_coefficients", "pchip_slopes"]


def _end_slope(h0, h1, m0, m1):
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    d = np.where(np.sign(d) != np.sign(m0), 0.0, d)
    return np.where((np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0)), 3.0 * m0, d)


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The slopes at the knots ``x`` (n,), increasing, of the PCHIP through ``y`` (n, ...)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    h = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    m = np.diff(y, axis=0) / h
    if len(x) == 2:
        return np.concatenate([m, m], axis=0)
    w1 = 2.0 * h[1:] + h[:-1]
    w2 = h[1:] + 2.0 * h[:-1]
    flat = (np.sign(m[1:]) != np.sign(m[:-1])) | (m[1:] == 0.0) | (m[:-1] == 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = (w1 + w2) / (w1 / m[:-1] + w2 / m[1:])
    inner = np.where(flat, 0.0, inner)
    first = _end_slope(h[0], h[1], m[0], m[1])[None]
    last = _end_slope(h[-1], h[-2], m[-1], m[-2])[None]
    return np.concatenate([first, inner, last], axis=0)


def pchip_coefficients(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(4, n - 1, ...) cubic coefficients per cell, highest power first, in ``t - x[i]``
    (scipy's ``PPoly.c`` layout)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    d = pchip_slopes(x, y)
    h = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    m = np.diff(y, axis=0) / h
    t = (d[:-1] + d[1:] - 2.0 * m) / h
    return np.stack([t / h, (m - d[:-1]) / h - t, d[:-1], y[:-1]])


class Pchip:
    """The PCHIP through ``y`` (n, ...) at increasing ``x`` (n,), n >= 2; called with
    angles ``t`` (k,) it gives (k, ...), the end cells extended beyond the knots."""

    def __init__(self, x: np.ndarray, y: np.ndarray) -> None:
        self.x = np.asarray(x, dtype=np.float64)
        self.c = pchip_coefficients(self.x, y)
        self.slopes = pchip_slopes(self.x, y)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        i = np.clip(np.searchsorted(self.x, t, side="right") - 1, 0, len(self.x) - 2)
        c = self.c[:, i]
        d = (t - self.x[i]).reshape(t.shape + (1,) * (c.ndim - 2))
        return ((c[0] * d + c[1]) * d + c[2]) * d + c[3]
