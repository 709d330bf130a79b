"""The Laplace path: a Gaussian at the exact optimum, batched over samples.

Covariance: the inverse of the full Hessian of the negative log posterior
(:func:`gonio_fit.fit.derivatives.objective_hessian`, plus the prior curvature on
face and flop of :mod:`gonio_fit.uncertainty.noise`); bands by the delta method
with :func:`gonio_fit.model.jacobian`; theta_c quantiles from the normal
truncated to (0, theta_max]. Batched over samples (:func:`laplace_batch`). Flags
per channel (:data:`LAPLACE_FLAGS`): ``flat``, ``non_unique``, ``near_bound``
(theta_c + 2 sd > theta_max), ``below_first_angle`` (theta_c - 2 sd below the first
angle, where face loses its data), ``weak_theta_c`` (sd / theta_c > 0.25),
``singular`` and, flag only, ``near_data_angle`` (a data angle within one sd of
theta_c: the curvature changes there, mildly).
:func:`gonio_fit.uncertainty.bands_for_sample` with ``method="laplace"`` falls back
to emcee for a channel with any flag but ``near_data_angle``; :func:`laplace_batch`
only flags.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from gonio_fit import model
from gonio_fit._x64 import uses_x64
from gonio_fit.fit import FitResult
from gonio_fit.fit import fit as _fit
from gonio_fit.fit.derivatives import objective_hessian
from gonio_fit.uncertainty.levels import DEFAULT_LEVELS, default_band_angles
from gonio_fit.uncertainty.noise import DEFAULT_THETA_MAX, prior_scale

__all__ = ["LAPLACE_FLAGS", "LaplaceBatch", "laplace_batch"]

LAPLACE_FLAGS = (
    "flat", "non_unique", "near_bound", "below_first_angle", "weak_theta_c", "singular",
    "near_data_angle",
)
_FLAG_ONLY = frozenset({"near_data_angle"})
_WEAK_TC_REL = 0.25


@dataclasses.dataclass(frozen=True)
class LaplaceBatch:
    """Laplace bands of B samples (per-channel or shared clamp).

    ``curve`` (B, 3, M, K) quantiles at ``angles_deg`` (M,) and ``levels`` (K,);
    ``intervals`` (B, 3, 3, K) (channel, face/flop/theta_c, level); ``mean`` (B, 3, 3)
    control points; ``cov9`` (B, 9, 9) covariance of (face, flop, theta_c) of L, a,
    b in that order; ``flags`` (B, 3) tuples of :data:`LAPLACE_FLAGS`.
    """

    levels: np.ndarray
    angles_deg: np.ndarray
    curve: np.ndarray
    curve_sd: np.ndarray
    intervals: np.ndarray
    mean: np.ndarray
    cov9: np.ndarray
    sigma: np.ndarray
    flags: tuple[tuple[tuple[str, ...], ...], ...]
    fit: FitResult

    def reliable(self) -> np.ndarray:
        """(B, 3) bool: no flag other than ``near_data_angle``."""
        return np.array([[not (set(f) - _FLAG_ONLY) for f in row] for row in self.flags])


def _layout_matrix() -> np.ndarray:
    """M (9, 7): per-channel control points (face, flop, tc of L, a, b) from the shared
    clamp's (face of L, a, b; flop of L, a, b; tc)."""
    M = np.zeros((9, 7))
    for c in range(3):
        M[3 * c + 0, c] = 1.0
        M[3 * c + 1, 3 + c] = 1.0
        M[3 * c + 2, 6] = 1.0
    return M


def _truncnorm_quantiles(mean, sd, lo, hi, levels):
    """Quantiles of Normal(mean, sd) truncated to (lo, hi]; mean, sd (...), levels (K,)."""
    from scipy.special import ndtr, ndtri

    sd = np.maximum(sd, 1e-300)
    a, b = ndtr((lo - mean) / sd), ndtr((hi - mean) / sd)
    span = np.maximum(b - a, 1e-300)
    u = np.clip(a[..., None] + levels * span[..., None], 1e-300, 1 - 1e-16)
    q = mean[..., None] + sd[..., None] * ndtri(u)
    return np.clip(q, lo, hi)


def _inv_psd(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of stacked symmetric matrices (..., d, d) after Jacobi scaling, and a flag
    where they are not positive definite (condition > 1e12): pseudo-inverse there."""
    d = np.sqrt(np.abs(np.einsum("...ii->...i", H)))
    d = np.where(d > 0, d, 1.0)
    Hs = H / d[..., :, None] / d[..., None, :]
    evals, evecs = np.linalg.eigh(Hs)
    top = evals[..., -1:]
    singular = ~(evals[..., 0] > 1e-12 * top[..., 0])
    safe = np.where(evals > 1e-12 * top, evals, np.inf)
    inv = np.einsum("...ij,...j,...kj->...ik", evecs, 1.0 / safe, evecs)
    return inv / d[..., :, None] / d[..., None, :], singular


@uses_x64
def laplace_batch(
    angles_deg,
    lab,
    *,
    sigma,
    weights=None,
    clamp: str = "per-channel",
    levels: Sequence[float] | None = None,
    band_angles_deg=None,
    theta_max_deg: float = DEFAULT_THETA_MAX,
) -> LaplaceBatch:
    """Laplace bands of B samples at once.

    ``angles_deg`` (n,) or (B, n); ``lab`` (B, n, 3); ``weights`` (B, n) >= 0 (0 pads
    ragged samples); ``sigma`` (3,) or (B, 3). ``band_angles_deg`` (M,) (default
    :func:`default_band_angles` of all angles).
    """
    from scipy.special import ndtri  # (scipy.special takes most of a second to import)

    lab = np.asarray(lab, float)
    if lab.ndim != 3 or lab.shape[-1] != 3:
        raise ValueError(f"lab must have shape (B, n, 3), got {lab.shape}")
    B, n, _ = lab.shape
    angles = np.broadcast_to(np.asarray(angles_deg, float), (B, n))
    w = np.ones((B, n)) if weights is None else np.broadcast_to(np.asarray(weights, float), (B, n))
    sig = np.broadcast_to(np.asarray(sigma, float), (B, 3))
    lv = np.asarray(DEFAULT_LEVELS if levels is None else levels, float)
    band = default_band_angles(angles[w > 0]) if band_angles_deg is None else np.asarray(
        band_angles_deg, float
    )
    shared = clamp == "shared"
    y = np.swapaxes(lab, 1, 2)  # (B, 3, n)
    wk = w[:, None, :] / sig[..., None] ** 2  # (B, 3, n) = 1 / sigma^2 per point
    res = _fit(angles[:, None, :] if not shared else angles, y, weights=wk, clamp=clamp,
               theta_max_deg=theta_max_deg)
    face, flop, tc = (np.asarray(a) for a in (res.face, res.flop, res.theta_c_deg))
    status = np.asarray(res.status)
    ang3 = np.broadcast_to(angles[:, None, :], y.shape)
    # Negative log likelihood = F / 2 with F = sum (y - m)^2 / sigma^2.
    H = 0.5 * objective_hessian(ang3, y, face, flop, tc, weights=wk)  # (B, 3, 3, 3)
    mu, scale = prior_scale(y, np.broadcast_to(w[:, None, :], y.shape))
    H[..., 0, 0] += 1.0 / scale**2
    H[..., 1, 1] += 1.0 / scale**2
    flat = status == "flat"
    # Flat channels: their theta_c has no curvature; keep the algebra finite and
    # replace their moments by the constant model below.
    H[..., 2, 2] = np.where(flat, 1.0, H[..., 2, 2])
    if shared:
        M = _layout_matrix()
        H9 = np.zeros((B, 9, 9))
        for c in range(3):
            H9[:, 3 * c : 3 * c + 3, 3 * c : 3 * c + 3] = H[:, c]
        cov_b, singular_b = _inv_psd(np.einsum("ia,zij,jc->zac", M, H9, M))
        cov9 = np.einsum("ia,zab,jb->zij", M, cov_b, M)
        singular = np.repeat(singular_b[:, None], 3, axis=1)
    else:
        cov_c, singular = _inv_psd(H)  # (B, 3, 3, 3), (B, 3)
        cov9 = np.zeros((B, 9, 9))
        for c in range(3):
            cov9[:, 3 * c : 3 * c + 3, 3 * c : 3 * c + 3] = cov_c[:, c]

    # Constant model for flat channels: flop = face = weighted mean.
    prec = np.sum(wk, axis=-1)  # (B, 3)
    for c in range(3):
        if not np.any(flat[:, c]):
            continue
        sl = slice(3 * c, 3 * c + 3)
        block = np.zeros((B, 3, 3))
        block[:, :2, :2] = 1.0 / prec[:, c, None, None]
        cov9[:, sl, :] = np.where(flat[:, c, None, None], 0.0, cov9[:, sl, :])
        cov9[:, :, sl] = np.where(flat[:, c, None, None], 0.0, cov9[:, :, sl])
        cov9[:, sl, sl] = np.where(flat[:, c, None, None], block, cov9[:, sl, sl])

    var9 = np.einsum("bii->bi", cov9).reshape(B, 3, 3)
    sd = np.sqrt(np.maximum(var9, 0.0))
    # dm/dp at the band angles and the fitted curve itself.
    fitted = (face[..., None], flop[..., None], tc[..., None])
    J = model.jacobian(band, *fitted)  # (B, 3, M, 3)
    cov_c = np.stack([cov9[:, 3 * c : 3 * c + 3, 3 * c : 3 * c + 3] for c in range(3)], axis=1)
    curve_var = np.einsum("bcmi,bcij,bcmj->bcm", J, cov_c, J)
    curve_sd = np.sqrt(np.maximum(curve_var, 0.0))
    centre = model.evaluate(band, *fitted)
    z = ndtri(lv)
    curve = centre[..., None] + curve_sd[..., None] * z
    intervals = np.empty((B, 3, 3, len(lv)))
    intervals[:, :, 0] = face[..., None] + sd[..., 0, None] * z
    intervals[:, :, 1] = flop[..., None] + sd[..., 1, None] * z
    intervals[:, :, 2] = _truncnorm_quantiles(tc, sd[..., 2], 0.0, theta_max_deg, lv)
    # Flat: theta_c is not determined at all -- its prior, uniform on (0, theta_max].
    intervals[:, :, 2] = np.where(flat[..., None], lv * theta_max_deg, intervals[:, :, 2])

    first = np.where(w > 0, angles, np.inf).min(axis=-1)  # (B,)
    dist = np.min(np.where(w[:, None, :] > 0, np.abs(ang3 - tc[..., None]), np.inf), axis=-1)
    sd_tc = sd[..., 2]
    flags = []
    for b in range(B):
        row = []
        for c in range(3):
            f = []
            st = status[b, c]
            if st == "flat":
                f.append("flat")
            else:
                if st == "non_unique":
                    f.append("non_unique")
                if st == "at_bound" or tc[b, c] + 2 * sd_tc[b, c] > theta_max_deg:
                    f.append("near_bound")
                if tc[b, c] - 2 * sd_tc[b, c] < first[b]:
                    f.append("below_first_angle")
                if sd_tc[b, c] > _WEAK_TC_REL * tc[b, c]:
                    f.append("weak_theta_c")
                if singular[b, c] or not np.all(np.isfinite(cov9[b])):
                    f.append("singular")
                if dist[b, c] < sd_tc[b, c]:
                    f.append("near_data_angle")
            row.append(tuple(f))
        flags.append(tuple(row))
    cp = np.stack([face, flop, tc], axis=-1)
    return LaplaceBatch(
        levels=lv, angles_deg=band, curve=np.nan_to_num(curve), curve_sd=np.nan_to_num(curve_sd),
        intervals=np.nan_to_num(intervals), mean=cp, cov9=np.nan_to_num(cov9), sigma=sig.copy(),
        flags=tuple(flags), fit=res,
    )

