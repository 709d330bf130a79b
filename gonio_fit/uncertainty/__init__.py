"""Uncertainty bands of the clamped-quadratic fit: emcee posterior and a fast Laplace path.

Model and noise
---------------
Each channel c (L*, a*, b*) is ``y = m(theta; face, flop, theta_c) + e`` with
independent Gaussian e of standard deviation sigma_c (the model of
:mod:`gonio_fit.derivatives`, Shimizu, Meyer & Wingard section 2.1). sigma comes
from (:func:`noise_model`):

- ``sigma=None``: the pooled within-angle standard deviation of the replicate
  readings when the sample repeats an angle (dof = readings - distinct angles),
  floored at :data:`SIGMA_FLOOR` (the 0.01 display resolution of the instruments);
  otherwise the default repeatability :data:`DEFAULT_SIGMA_LAB`.
- ``sigma=(sL, sa, sb)``: the user's instrument repeatability.
- ``sigma="fit"``: log sigma_c is sampled as a parameter with the weak prior
  Normal(log sigma_0, :data:`LOG_SIGMA_PRIOR_SD`), sigma_0 from replicates or the
  default. (The Laplace path then plugs in sigma_c^2 = RSS_c / (n - 3).)

:data:`DEFAULT_SIGMA_LAB` = (0.12, 0.08, 0.08) is a typical short-term
repeatability of re-placed readings of effect panels on handheld multi-angle
instruments (flake sparkle and placement make it several times the white-tile
figure in instrument data sheets); it is also what the bundled sample generator
(:mod:`gonio_fit.testing.samples`) uses. Pass your instrument's figure when you know it.

Priors (documented, deliberately weak)
--------------------------------------
- theta_c: uniform on (0, theta_max] (theta_max from ``sample.extra
  ["theta_max_deg"]``, default 180, as in :func:`gonio_fit.fit`).
- face and flop: independent Normal(mean of the channel's data, s_c) with
  s_c = max(:data:`PRIOR_RANGE_FACTOR` x the channel's data range,
  :data:`PRIOR_SCALE_MIN`). This is broad wherever the data determine the curve;
  it matters only where they cannot -- face when theta_c may lie below the second
  measured angle (flat channels), where an improper flat prior would make the
  posterior improper. Such channels get wide face intervals and bands below the
  first angle, and are flagged.

emcee path
----------
``emcee.EnsembleSampler(vectorize=True)`` (Foreman-Mackey et al. 2013), one
ensemble per channel (per-channel clamp: the channels are independent a
posteriori) or one for all three (shared clamp), 32 walkers, seeded. Moves: a
mixture (0.7 / 0.3) of an independence Metropolis-Hastings move whose proposal is
nearly the posterior (:class:`_CollapsedProposal`: theta_c from its marginal
posterior tabulated on a grid, (face, flop) from their exact conditional Gaussian;
exact MH ratio) and the affine-invariant stretch move (Goodman & Weare 2010).
Walkers start around the exact fit (drawn from that proposal). The stretch move
alone has an integrated autocorrelation time tau of ~30 steps here; the mixture
has tau ~ 1.5-2.5, also on flat and near-bound channels. Burn-in = 2 max tau,
thinning = max(1, min tau / 2) (emcee documentation, "Autocorrelation
analysis"). The chain (>= 120 steps) is extended in chunks of 60 until it is longer
than 50 tau (emcee's criterion for a reliable tau) and the effective sample size
n_walkers (N - burn) / tau reaches 1000, or 4000 steps; status ``short_chain`` /
``low_ess`` otherwise.

The log-probability is numpy-vectorised. Measured side by side in one run of
``gonio bench bands --quick`` (shared 2-core machine): 0.20 s per sample (three
channels) with the numpy log-prob against 0.48 s with the jitted JAX one
(``log_prob="jax"``): emcee calls it twice per step on 16 walkers, and JAX's
dispatch costs more than the arithmetic.

Laplace path
------------
Gaussian at the exact optimum, covariance the inverse of the full Hessian of the
negative log posterior (:func:`gonio_fit.derivatives.objective_hessian`, plus the
prior curvature on face and flop); bands by the delta method with
:func:`gonio_fit.derivatives.model_jacobian`; theta_c quantiles from the normal
truncated to (0, theta_max]. Batched over samples (:func:`laplace_batch`). Flags
per channel (:data:`LAPLACE_FLAGS`): ``flat``, ``non_unique``, ``near_bound``
(theta_c + 2 sd > theta_max), ``below_first_angle`` (theta_c - 2 sd below the first
angle, where face loses its data), ``weak_theta_c`` (sd / theta_c > 0.25),
``singular`` and, flag only, ``near_data_angle`` (a data angle within one sd of
theta_c: the curvature changes there, mildly). :func:`bands_for_sample` with
``method="laplace"`` falls back to emcee for a channel with any flag but
``near_data_angle``; :func:`laplace_batch` only flags.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from functools import partial
from typing import Any

import emcee
import jax
import jax.numpy as jnp
import numpy as np
from scipy.special import ndtr, ndtri

from gonio_fit.fit import FitResult
from gonio_fit.fit import fit as _fit
from gonio_fit.fit.derivatives import objective_hessian

__all__ = [
    "DEFAULT_LEVELS",
    "DEFAULT_SIGMA_LAB",
    "LAPLACE_FLAGS",
    "Bands",
    "LaplaceBatch",
    "NoiseModel",
    "bands_for_sample",
    "bands_for_samples",
    "corner_figure",
    "default_band_angles",
    "laplace_batch",
    "noise_model",
    "sigma_from_replicates",
]

CHANNELS = ("L", "a", "b")
PARAMS = ("face", "flop", "theta_c_deg")
DEFAULT_LEVELS = (0.025, 0.05, 0.16, 0.5, 0.84, 0.95, 0.975)
DEFAULT_SIGMA_LAB = (0.12, 0.08, 0.08)
SIGMA_FLOOR = 0.01
LOG_SIGMA_PRIOR_SD = 1.0
PRIOR_RANGE_FACTOR = 10.0
PRIOR_SCALE_MIN = 1.0
DEFAULT_THETA_MAX = 180.0
LAPLACE_FLAGS = (
    "flat", "non_unique", "near_bound", "below_first_angle", "weak_theta_c", "singular",
    "near_data_angle",
)
_FLAG_ONLY = frozenset({"near_data_angle"})
_WEAK_TC_REL = 0.25

# emcee defaults: sized so that an interior sample (three channels) takes < 0.5 s
# with ESS >= 1000 (gonio bench bands).
N_WALKERS = 32
MIN_STEPS = 120
CHUNK_STEPS = 60
MAX_STEPS = 4000
ESS_TARGET = 1000
_T_INFLATE = 1.1
_INDEP_WEIGHT = 0.7


# --------------------------------------------------------------------------- noise


@dataclasses.dataclass(frozen=True)
class NoiseModel:
    """sigma per channel (L*, a*, b*); ``source``: replicates | user | default | fit."""

    sigma: tuple[float, float, float]
    source: str
    dof: int | None = None
    fit: bool = False


def sigma_from_replicates(angles_deg, lab) -> tuple[np.ndarray, int] | None:
    """Pooled within-angle SD per channel and its dof, or None without replicates."""
    angles = np.asarray(angles_deg, float)
    lab = np.asarray(lab, float).reshape(len(angles), -1)
    uniq, inverse = np.unique(angles, return_inverse=True)
    dof = len(angles) - len(uniq)
    if dof < 1:
        return None
    means = np.zeros((len(uniq), lab.shape[1]))
    np.add.at(means, inverse, lab)
    means /= np.bincount(inverse)[:, None]
    ss = np.sum((lab - means[inverse]) ** 2, axis=0)
    return np.maximum(np.sqrt(ss / dof), SIGMA_FLOOR), dof


def noise_model(angles_deg, lab, sigma=None) -> NoiseModel:
    """Resolve the ``sigma`` argument of :func:`bands_for_sample` (see module docstring)."""
    rep = sigma_from_replicates(angles_deg, lab)
    if sigma is None or (isinstance(sigma, str) and sigma == "fit"):
        if rep is not None:
            base, source, dof = tuple(float(s) for s in rep[0]), "replicates", rep[1]
        else:
            base, source, dof = DEFAULT_SIGMA_LAB, "default", None
        if sigma is None:
            return NoiseModel(base, source, dof, False)
        return NoiseModel(base, "fit", dof, True)
    if isinstance(sigma, str):
        raise ValueError(f"sigma must be None, 'fit' or three numbers, got {sigma!r}")
    vals = tuple(float(s) for s in sigma)
    if len(vals) != 3 or not all(math.isfinite(s) and s > 0 for s in vals):
        raise ValueError(f"sigma must be three positive numbers (L*, a*, b*), got {sigma!r}")
    return NoiseModel(vals, "user", None, False)


def default_band_angles(measured_deg) -> np.ndarray:
    """0 to max(110, last angle) in 2.5 degree steps, plus every measured angle."""
    measured = np.asarray(measured_deg, float)
    top = max(110.0, float(measured.max()) if measured.size else 110.0)
    grid = np.arange(0.0, top + 1e-9, 2.5)
    return np.unique(np.concatenate([grid, measured]))


# --------------------------------------------------------------------------- blocks


@dataclasses.dataclass
class _Block:
    """One sampled parameter block: C channels; tc per channel (C=1) or shared (C=3).

    Parameter vector: face (C), flop (C), theta_c (1), [log sigma (C)].
    """

    channels: tuple[int, ...]
    theta: np.ndarray  # (n,)
    y: np.ndarray  # (C, n)
    sigma: np.ndarray  # (C,) fixed sigma, or sigma_0 of the log-sigma prior
    fit_sigma: bool
    mu: np.ndarray  # (C,)
    scale: np.ndarray  # (C,)
    theta_max: float
    sigma_hat: np.ndarray  # (C,) sigma the proposal conditions on
    ls_sd: float  # proposal sd of log sigma (when sampled)

    @property
    def C(self) -> int:
        return len(self.channels)

    @property
    def ndim(self) -> int:
        return 2 * self.C + 1 + (self.C if self.fit_sigma else 0)

    @property
    def names(self) -> list[str]:
        ch = [CHANNELS[c] for c in self.channels]
        out = [f"{c}.face" for c in ch] + [f"{c}.flop" for c in ch]
        out.append("theta_c_deg" if self.C > 1 else f"{ch[0]}.theta_c_deg")
        if self.fit_sigma:
            out += [f"{c}.log_sigma" for c in ch]
        return out

    def log_prob(self, P: np.ndarray) -> np.ndarray:
        """Vectorised log posterior (up to a constant) of walkers P (W, ndim)."""
        C = self.C
        face, flop, tc = P[:, :C], P[:, C : 2 * C], P[:, 2 * C]
        ok = (tc > 0) & (tc <= self.theta_max)
        tcs = np.where(tc > 0, tc, 1.0)
        s = np.maximum(0.0, 1.0 - self.theta[None, :] / tcs[:, None])[:, None, :]
        m = flop[..., None] + (face - flop)[..., None] * (s * s)
        r = self.y[None] - m
        rss = np.sum(r * r, axis=-1)  # (W, C)
        z_face = (face - self.mu) / self.scale
        z_flop = (flop - self.mu) / self.scale
        lp = -0.5 * np.sum(z_face * z_face + z_flop * z_flop, axis=1)
        if self.fit_sigma:
            ls = P[:, 2 * C + 1 :]
            ls0 = np.log(self.sigma)
            ok &= np.all(np.abs(ls - ls0) < 20.0, axis=1)
            ls = np.where(ok[:, None], ls, ls0)
            n = self.theta.shape[0]
            lp += np.sum(-0.5 * rss * np.exp(-2.0 * ls) - n * ls, axis=1)
            lp += -0.5 * np.sum(((ls - ls0) / LOG_SIGMA_PRIOR_SD) ** 2, axis=1)
        else:
            lp += -0.5 * np.sum(rss / self.sigma**2, axis=1)
        return np.where(ok, lp, -np.inf)

    def jax_log_prob(self):
        """The same log posterior with a jitted JAX kernel (for the speed comparison).

        The kernel is compiled once per (walkers, C, n, fit_sigma) shape; data are
        arguments, so a new block does not recompile."""
        args = tuple(jnp.asarray(a) for a in (self.theta, self.y, self.mu, self.scale,
                                               self.sigma))
        tmax = jnp.asarray(self.theta_max)

        def call(P):
            return np.asarray(_jax_log_prob(jnp.asarray(P), *args, tmax, self.fit_sigma))

        return call

    def control_points(self, P: np.ndarray) -> np.ndarray:
        """(W, C, 3) face, flop, theta_c per channel."""
        C = self.C
        tc = np.repeat(P[:, 2 * C : 2 * C + 1], C, axis=1)
        return np.stack([P[:, :C], P[:, C : 2 * C], tc], axis=-1)


@partial(jax.jit, static_argnames=("fit_sigma",))
def _jax_log_prob(P, theta, y, mu, scale, sigma, theta_max, fit_sigma: bool):
    """JAX twin of :meth:`_Block.log_prob`."""
    C = y.shape[0]
    n = theta.shape[0]
    face, flop, tc = P[:, :C], P[:, C : 2 * C], P[:, 2 * C]
    ok = (tc > 0) & (tc <= theta_max)
    tcs = jnp.where(tc > 0, tc, 1.0)
    s = jnp.maximum(0.0, 1.0 - theta[None, :] / tcs[:, None])[:, None, :]
    m = flop[..., None] + (face - flop)[..., None] * (s * s)
    rss = jnp.sum((y[None] - m) ** 2, axis=-1)
    lp = -0.5 * jnp.sum(((face - mu) / scale) ** 2 + ((flop - mu) / scale) ** 2, axis=1)
    if fit_sigma:
        ls = P[:, 2 * C + 1 :]
        ls0 = jnp.log(sigma)
        ok &= jnp.all(jnp.abs(ls - ls0) < 20.0, axis=1)
        ls = jnp.where(ok[:, None], ls, ls0)
        lp += jnp.sum(-0.5 * rss * jnp.exp(-2.0 * ls) - n * ls, axis=1)
        lp += -0.5 * jnp.sum(((ls - ls0) / LOG_SIGMA_PRIOR_SD) ** 2, axis=1)
    else:
        lp += -0.5 * jnp.sum(rss / sigma**2, axis=1)
    return jnp.where(ok, lp, -jnp.inf)


# --------------------------------------------------------------------------- Laplace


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


def _layout_matrix(shared: bool) -> np.ndarray:
    """M (9, d): per-channel control points (face, flop, tc of L, a, b) from block ones."""
    if not shared:
        return np.eye(9)
    M = np.zeros((9, 7))
    for c in range(3):
        M[3 * c + 0, c] = 1.0
        M[3 * c + 1, 3 + c] = 1.0
        M[3 * c + 2, 6] = 1.0
    return M


def _prior_scale(y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """mu, s of the face/flop priors from data y (..., n) with weights w (..., n)."""
    W = np.sum(w, axis=-1)
    mu = np.sum(w * y, axis=-1) / W
    big = np.where(w > 0, y, -np.inf).max(axis=-1)
    small = np.where(w > 0, y, np.inf).min(axis=-1)
    return mu, np.maximum(PRIOR_RANGE_FACTOR * (big - small), PRIOR_SCALE_MIN)


def _truncnorm_quantiles(mean, sd, lo, hi, levels):
    """Quantiles of Normal(mean, sd) truncated to (lo, hi]; mean, sd (...), levels (K,)."""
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
    mu, scale = _prior_scale(y, np.broadcast_to(w[:, None, :], y.shape))
    H[..., 0, 0] += 1.0 / scale**2
    H[..., 1, 1] += 1.0 / scale**2
    flat = status == "flat"
    # Flat channels: their theta_c has no curvature; keep the algebra finite and
    # replace their moments by the constant model below.
    H[..., 2, 2] = np.where(flat, 1.0, H[..., 2, 2])
    H9 = np.zeros((B, 9, 9))
    for c in range(3):
        H9[:, 3 * c : 3 * c + 3, 3 * c : 3 * c + 3] = H[:, c]
    M = _layout_matrix(shared)
    if shared:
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
    # dm/dp at the band angles (the numpy twin of derivatives.model_jacobian, which
    # would compile once per band-angle shape), and the fitted curve itself.
    tcs = np.where(tc > 0, tc, 1.0)[..., None]
    sb = np.maximum(0.0, 1.0 - band[None, None, :] / tcs)
    const = (tc <= 0)[..., None]
    J = np.stack([
        np.where(const, 0.0, sb * sb),
        np.where(const, 1.0, 1.0 - sb * sb),
        np.where(const, 0.0, 2.0 * (face - flop)[..., None] * sb * band / tcs**2),
    ], axis=-1)  # (B, 3, M, 3)
    cov_c = np.stack([cov9[:, 3 * c : 3 * c + 3, 3 * c : 3 * c + 3] for c in range(3)], axis=1)
    curve_var = np.einsum("bcmi,bcij,bcmj->bcm", J, cov_c, J)
    curve_sd = np.sqrt(np.maximum(curve_var, 0.0))
    centre = np.where(const, flop[..., None], flop[..., None] + (face - flop)[..., None] * sb * sb)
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


# --------------------------------------------------------------------------- emcee


class _CollapsedProposal:
    """Independence proposal that is nearly the posterior itself.

    For fixed theta_c the model is linear in (face, flop) with Gaussian priors, so
    (face, flop) | theta_c, sigma is Gaussian in closed form and theta_c's marginal
    posterior is known up to a constant (the collapsed, "variable projection" view
    of :mod:`gonio_fit._exact`). The proposal draws theta_c from that marginal,
    tabulated piecewise-constant on a grid over (0, theta_max] (dense around the
    Laplace mode), then (face, flop) from the conditional Gaussian (covariance
    inflated by :data:`_T_INFLATE`), then log sigma from a Gaussian when it is
    sampled. Its density is exact, so the MH ratio is exact; it only has to be
    close to the posterior for the chain to mix in a few steps.
    """

    def __init__(self, block: _Block, tc_hint: tuple[float, float] | None):
        self.block = block
        tmax = block.theta_max
        grid = [np.linspace(0.0, tmax, 1201)]
        if tc_hint is not None and math.isfinite(tc_hint[1]) and tc_hint[1] > 0:
            centre, sd = tc_hint
            grid.append(np.clip(np.linspace(centre - 8 * sd, centre + 8 * sd, 401), 0.0, tmax))
        # Data angles are where the marginal's curvature changes.
        grid.append(np.clip(block.theta, 0.0, tmax))
        edges = np.unique(np.concatenate(grid))
        self.edges = edges
        width = np.diff(edges)
        keep = width > 1e-12 * tmax
        self.lo, self.width = edges[:-1][keep], width[keep]
        mid = self.lo + 0.5 * self.width
        logml = self._conditional(mid, block.sigma_hat)[-1].sum(axis=-1)
        logp = logml + np.log(self.width)
        p = np.exp(logp - logp.max())
        # A little uniform mass keeps every cell reachable (heavier tails than the target).
        p = 0.97 * p / p.sum() + 0.03 * self.width / self.width.sum()
        self.p = p / p.sum()
        self.log_density = np.log(self.p / self.width)

    def _conditional(self, tc: np.ndarray, sigma: np.ndarray):
        """Per theta_c (K,): conditional mean (m1, m2) and precision (l11, l12, l22) of
        (face, flop) given theta_c and sigma (C,), and the log marginal of theta_c;
        every array (K, C)."""
        b = self.block
        s = np.maximum(0.0, 1.0 - b.theta[None, :] / np.where(tc > 0, tc, 1.0)[:, None])
        x1 = s * s
        x0 = 1.0 - x1
        inv_s2 = 1.0 / sigma**2  # (C,)
        inv_p2 = 1.0 / b.scale**2
        l11 = np.sum(x1 * x1, axis=1)[:, None] * inv_s2 + inv_p2
        l12 = np.sum(x1 * x0, axis=1)[:, None] * inv_s2
        l22 = np.sum(x0 * x0, axis=1)[:, None] * inv_s2 + inv_p2
        r1 = (x1 @ b.y.T) * inv_s2 + b.mu * inv_p2
        r2 = (x0 @ b.y.T) * inv_s2 + b.mu * inv_p2
        det = l11 * l22 - l12 * l12
        m1 = (l22 * r1 - l12 * r2) / det
        m2 = (l11 * r2 - l12 * r1) / det
        yy = np.sum(b.y * b.y, axis=1) * inv_s2 + 2.0 * b.mu**2 * inv_p2
        logml = -0.5 * (yy - (m1 * r1 + m2 * r2)) - 0.5 * np.log(det)
        return m1, m2, l11, l12, l22, det, logml

    def _log_q(self, x: np.ndarray) -> np.ndarray:
        b, C = self.block, self.block.C
        tc = x[:, 2 * C]
        cell = np.clip(np.searchsorted(self.lo, tc, side="right") - 1, 0, len(self.lo) - 1)
        m1, m2, l11, l12, l22, det, _ = self._conditional(tc, b.sigma_hat)
        d1, d2 = x[:, :C] - m1, x[:, C : 2 * C] - m2
        # Gaussian with covariance inflate^2 * precision^-1 (constants cancel in the ratio).
        quad = (l11 * d1 * d1 + 2.0 * l12 * d1 * d2 + l22 * d2 * d2) / _T_INFLATE**2
        out = self.log_density[cell] - 0.5 * np.sum(quad - np.log(det), axis=1)
        if b.fit_sigma:
            z = (x[:, 2 * C + 1 :] - np.log(b.sigma_hat)) / (_T_INFLATE * b.ls_sd)
            out = out - 0.5 * np.sum(z * z, axis=1)
        return out

    def draw(self, random, k: int) -> np.ndarray:
        b, C = self.block, self.block.C
        cell = random.choice(len(self.p), size=k, p=self.p)
        tc = self.lo[cell] + random.uniform(0.0, 1.0, k) * self.width[cell]
        tc = np.clip(tc, 1e-12 * b.theta_max, b.theta_max)
        m1, m2, l11, l12, l22, det, _ = self._conditional(tc, b.sigma_hat)
        # Cholesky factor of the 2 x 2 covariance [[l22, -l12], [-l12, l11]] / det.
        c11 = np.sqrt(l22 / det)
        c21 = -l12 / det / c11
        c22 = np.sqrt(np.maximum(l11 / det - c21 * c21, 0.0))
        z1, z2 = random.standard_normal((k, C)), random.standard_normal((k, C))
        parts = [m1 + _T_INFLATE * c11 * z1, m2 + _T_INFLATE * (c21 * z1 + c22 * z2), tc[:, None]]
        if b.fit_sigma:
            z = random.standard_normal((k, C))
            parts.append(np.log(b.sigma_hat) + _T_INFLATE * b.ls_sd * z)
        return np.concatenate(parts, axis=1)

    def move(self) -> emcee.moves.MHMove:
        def propose(x0, random):
            x = self.draw(random, len(x0))
            return x, self._log_q(x0) - self._log_q(x)

        return emcee.moves.MHMove(propose)


@dataclasses.dataclass(frozen=True)
class _ChainResult:
    draws: np.ndarray  # (S, ndim) after burn-in and thinning
    tau: np.ndarray
    acceptance: float
    ess: float
    n_steps: int
    burn: int
    thin: int
    status: str
    seconds: float


def _run_emcee(
    block: _Block,
    *,
    seed: int,
    n_walkers: int = N_WALKERS,
    min_steps: int = MIN_STEPS,
    max_steps: int = MAX_STEPS,
    ess_target: float = ESS_TARGET,
    log_prob: str = "numpy",
    tc_hint: tuple[float, float] | None = None,
) -> _ChainResult:
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    fn = block.log_prob if log_prob == "numpy" else block.jax_log_prob()
    ndim = block.ndim
    proposal = _CollapsedProposal(block, tc_hint)
    # Walkers start around the exact fit: drawn from the proposal, which is centred
    # on it (theta_c's marginal peaks at the exact optimum's neighbourhood).
    p0 = proposal.draw(rng, n_walkers)
    moves = [(proposal.move(), _INDEP_WEIGHT), (emcee.moves.StretchMove(), 1.0 - _INDEP_WEIGHT)]
    sampler = emcee.EnsembleSampler(n_walkers, ndim, fn, vectorize=True, moves=moves)
    sampler.random_state = np.random.RandomState(rng.integers(2**31)).get_state()
    sampler.run_mcmc(p0, min_steps)
    while True:
        chain = sampler.get_chain()
        steps = chain.shape[0]
        tau = np.maximum(emcee.autocorr.integrated_time(chain, tol=0), 1.0)
        burn = min(int(math.ceil(2.0 * tau.max())), steps // 2)
        ess = n_walkers * (steps - burn) / tau.max()
        long_enough = steps >= 50.0 * tau.max()
        if (long_enough and ess >= ess_target) or steps >= max_steps:
            break
        sampler.run_mcmc(None, CHUNK_STEPS)
    thin = max(1, int(0.5 * tau.min()))
    draws = sampler.get_chain(discard=burn, thin=thin, flat=True)
    status = "ok" if long_enough else "short_chain"
    if status == "ok" and ess < ess_target:
        status = "low_ess"
    return _ChainResult(
        draws=draws, tau=tau, acceptance=float(np.mean(sampler.acceptance_fraction)),
        ess=float(ess), n_steps=steps, burn=burn, thin=thin, status=status,
        seconds=time.perf_counter() - t0,
    )


# --------------------------------------------------------------------------- Bands


@dataclasses.dataclass(frozen=True)
class Bands:
    """Posterior bands of one sample.

    ``curve`` (3, M, K): quantiles of L*, a*, b* (axis 0) at ``angles_deg`` (M,) for
    ``levels`` (K,). ``intervals`` (3, 3, K): channel, (face, flop, theta_c_deg),
    level. ``draws`` (S, 9): posterior draws of the control points (face, flop,
    theta_c of L, a, b in that order; Laplace: draws of its Gaussian, theta_c
    clipped to (0, theta_max]). ``diagnostics``: JSON-safe dict.
    """

    method: str
    levels: np.ndarray
    angles_deg: np.ndarray
    curve: np.ndarray
    intervals: np.ndarray
    draws: np.ndarray
    diagnostics: dict[str, Any]

    def to_document(self) -> dict[str, Any]:
        """``{"bands": ..., "intervals": ..., "band_diagnostics": ...}`` for a sample."""
        if not (np.all(np.isfinite(self.curve)) and np.all(np.isfinite(self.intervals))):
            raise ValueError("bands contain non-finite values")
        bands: dict[str, Any] = {
            "levels": [float(v) for v in self.levels],
            "angles_deg": [float(v) for v in self.angles_deg],
        }
        intervals: dict[str, Any] = {}
        for c, name in enumerate(CHANNELS):
            bands[name] = [[float(v) for v in row] for row in self.curve[c]]
            intervals[name] = {
                p: [float(v) for v in self.intervals[c, j]] for j, p in enumerate(PARAMS)
            }
        return {
            "bands": bands,
            "intervals": intervals,
            "band_diagnostics": _json_safe(self.diagnostics),
        }


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(float(x)) else None
    return x


def _sample_data(sample) -> tuple[np.ndarray, np.ndarray, float, str]:
    """Fitted points of a Sample: angles (n,), lab (n, 3), theta_max, clamp."""
    angles = np.asarray(sample.angles_deg, float)
    lab = np.asarray(sample.lab, float).reshape(len(angles), 3)
    keep = angles >= 0
    excluded = np.asarray(sample.excluded_angles_deg, float)
    if excluded.size:
        keep &= ~np.any(np.abs(angles[:, None] - excluded[None, :]) < 1e-9, axis=1)
    theta_max = float(sample.extra.get("theta_max_deg", DEFAULT_THETA_MAX))
    clamp = "shared" if sample.clamp == "shared" else "per-channel"
    return angles[keep], lab[keep], theta_max, clamp


def _curves_from_draws(cp: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """cp (S, 3, 3) control points -> (3, S, M) curves."""
    face, flop, tc = (cp[..., j][..., None] for j in range(3))
    tcs = np.where(tc > 0, tc, 1.0)
    s = np.maximum(0.0, 1.0 - angles / tcs)
    y = flop + (face - flop) * s * s
    return np.moveaxis(np.where(tc > 0, y, flop + 0.0 * y), 1, 0)


def bands_for_sample(
    sample,
    *,
    method: str = "emcee",
    sigma=None,
    levels: Sequence[float] | None = None,
    band_angles_deg=None,
    seed: int = 0,
    log_prob: str = "numpy",
    n_walkers: int = N_WALKERS,
    min_steps: int = MIN_STEPS,
    max_steps: int = MAX_STEPS,
    ess_target: float = ESS_TARGET,
) -> Bands:
    """Bands of one :class:`gonio_fit.document.Sample` (see the module docstring).

    ``method``: ``"emcee"`` or ``"laplace"`` (falls back to emcee per unreliable
    channel). ``sigma``: None (replicates, else the default), three floats, or
    ``"fit"``. ``band_angles_deg`` default: :func:`default_band_angles` of the
    fitted angles. Deterministic for a given ``seed``.
    """
    if method not in ("emcee", "laplace"):
        raise ValueError(f"method must be 'emcee' or 'laplace', got {method!r}")
    t0 = time.perf_counter()
    angles, lab, theta_max, clamp = _sample_data(sample)
    if len(np.unique(angles)) < 3:
        raise ValueError(
            f"sample {sample.name!r} has fewer than 3 distinct usable angles; no bands"
        )
    noise = noise_model(angles, lab, sigma)
    lv = np.asarray(DEFAULT_LEVELS if levels is None else levels, float)
    if np.any((lv <= 0) | (lv >= 1)):
        raise ValueError("levels must lie strictly between 0 and 1")
    band = default_band_angles(angles) if band_angles_deg is None else np.asarray(
        band_angles_deg, float
    )
    shared = clamp == "shared"
    sigma0 = np.asarray(noise.sigma, float)
    sigma_used = sigma0.copy()
    n = len(angles)
    if noise.fit:
        # Laplace plug-in: sigma^2 = RSS / (n - 3) of the unweighted exact fit.
        res0 = _fit(angles, lab.T, theta_max_deg=theta_max)
        sigma_used = np.maximum(np.sqrt(np.asarray(res0.rss) / max(n - 3, 1)), SIGMA_FLOOR)
    lap = laplace_batch(angles, lab[None], sigma=sigma_used, clamp=clamp, levels=lv,
                        band_angles_deg=band, theta_max_deg=theta_max)
    reliable = lap.reliable()[0]
    y = lab.T
    mu, scale = _prior_scale(y, np.ones_like(y))
    groups = [(0, 1, 2)] if shared else [(0,), (1,), (2,)]

    curve = np.array(lap.curve[0])
    intervals = np.array(lap.intervals[0])
    channel_diag: dict[str, Any] = {}
    rng = np.random.default_rng(seed)
    lap_draws = rng.multivariate_normal(lap.mean[0].reshape(9), lap.cov9[0], size=4000,
                                        method="eigh").reshape(-1, 3, 3)
    lap_draws[..., 2] = np.clip(lap_draws[..., 2], 0.0, theta_max)
    draws9 = lap_draws.copy()
    seeds = np.random.SeedSequence(seed).generate_state(len(groups))
    for gi, chans in enumerate(groups):
        idx = list(chans)
        use_emcee = method == "emcee" or not all(reliable[c] for c in idx)
        lap_flags = sorted({f for c in idx for f in lap.flags[0][c]})
        if not use_emcee:
            for c in idx:
                channel_diag[CHANNELS[c]] = {
                    "method": "laplace", "status": "ok", "laplace_flags": list(lap.flags[0][c]),
                }
            continue
        # Block coordinates: face (C), flop (C), tc (1) [, log sigma (C)].
        C = len(idx)
        c0 = idx[0]
        tc_hat = float(lap.mean[0, c0, 2])
        tc_sd = float(np.sqrt(max(lap.cov9[0, 3 * c0 + 2, 3 * c0 + 2], 0.0)))
        tc_hint = (tc_hat, tc_sd) if tc_hat > 0 and tc_sd > 0 else None
        block = _Block(
            channels=chans, theta=angles, y=y[idx], sigma=sigma0[idx], fit_sigma=noise.fit,
            mu=mu[idx], scale=scale[idx], theta_max=theta_max, sigma_hat=sigma_used[idx],
            ls_sd=float(1.0 / math.sqrt(2.0 * n + 1.0 / LOG_SIGMA_PRIOR_SD**2)),
        )
        chain = _run_emcee(block, seed=int(seeds[gi]), n_walkers=n_walkers, min_steps=min_steps,
                           max_steps=max_steps, ess_target=ess_target, log_prob=log_prob,
                           tc_hint=tc_hint)
        cp = block.control_points(chain.draws)  # (S, C, 3)
        curves = _curves_from_draws(cp, band)  # (C, S, M)
        for k, c in enumerate(idx):
            curve[c] = np.quantile(curves[k], lv, axis=0).T
            intervals[c] = np.quantile(cp[:, k, :], lv, axis=0).T
            take = rng.choice(len(cp), size=len(draws9), replace=len(cp) < len(draws9))
            draws9[:, c, :] = cp[take, k, :]
            diag = {
                "method": "emcee",
                "status": chain.status,
                "tau": dict(zip(block.names, chain.tau.tolist(), strict=True)),
                "acceptance_fraction": chain.acceptance,
                "ess": chain.ess,
                "n_walkers": n_walkers,
                "n_steps": chain.n_steps,
                "burn": chain.burn,
                "thin": chain.thin,
                "n_draws": len(chain.draws),
                "seconds": chain.seconds,
                "laplace_flags": list(lap.flags[0][c]),
            }
            if method == "laplace":
                diag["fallback_reason"] = lap_flags
            if noise.fit:
                diag["sigma_posterior_median"] = float(
                    np.median(np.exp(chain.draws[:, 2 * C + 1 + k]))
                )
            channel_diag[CHANNELS[c]] = diag
    worst = "ok"
    for d in channel_diag.values():
        if d["status"] != "ok":
            worst = d["status"]
    diagnostics = {
        "method": method,
        "status": worst,
        "clamp": clamp,
        "seed": seed,
        "sigma": dict(zip(CHANNELS, [float(s) for s in sigma_used], strict=True)),
        "sigma_source": noise.source,
        "sigma_dof": noise.dof,
        "theta_max_deg": theta_max,
        "priors": {
            "theta_c_deg": f"uniform(0, {theta_max:g}]",
            "face_flop": {
                CHANNELS[c]: {"mean": float(mu[c]), "sd": float(scale[c])} for c in range(3)
            },
            "log_sigma_sd": LOG_SIGMA_PRIOR_SD if noise.fit else None,
        },
        "channels": channel_diag,
        "seconds": time.perf_counter() - t0,
    }
    return Bands(
        method=method, levels=lv, angles_deg=band, curve=curve, intervals=intervals,
        draws=draws9.reshape(-1, 9), diagnostics=diagnostics,
    )


def bands_for_samples(
    samples,
    *,
    sigma=None,
    levels: Sequence[float] | None = None,
    band_angles_deg=None,
) -> list[Bands]:
    """Laplace bands of many samples in one batched call (flags only, no fallback).

    Samples are padded to a common length with weight 0; per-channel clamp for all
    (a shared-clamp sample is treated per channel here; use :func:`bands_for_sample`
    for its exact shared treatment). ``band_angles_deg`` default: the union grid.
    """
    data = [_sample_data(s) for s in samples]
    if not data:
        return []
    theta_max = {d[2] for d in data}
    if len(theta_max) != 1:
        raise ValueError("samples with different theta_max_deg cannot be batched")
    tmax = theta_max.pop()
    n = max(len(d[0]) for d in data)
    B = len(data)
    angles = np.zeros((B, n))
    lab = np.zeros((B, n, 3))
    w = np.zeros((B, n))
    sig = np.zeros((B, 3))
    sources = []
    for b, (a, lb, _, _) in enumerate(data):
        k = len(a)
        angles[b, :k], lab[b, :k], w[b, :k] = a, lb, 1.0
        angles[b, k:], lab[b, k:] = a[0], lb[0]
        noise = noise_model(a, lb, sigma)
        if noise.fit:
            raise ValueError("sigma='fit' is not available on the batched Laplace path")
        sig[b] = noise.sigma
        sources.append(noise.source)
    lv = np.asarray(DEFAULT_LEVELS if levels is None else levels, float)
    band = default_band_angles(np.concatenate([d[0] for d in data])) if band_angles_deg is None \
        else np.asarray(band_angles_deg, float)
    lap = laplace_batch(angles, lab, sigma=sig, weights=w, levels=lv, band_angles_deg=band,
                        theta_max_deg=tmax)
    out = []
    rng = np.random.default_rng(0)
    for b in range(B):
        draws = rng.multivariate_normal(lap.mean[b].reshape(9), lap.cov9[b], size=2000,
                                        method="eigh")
        draws[:, 2::3] = np.clip(draws[:, 2::3], 0.0, tmax)
        ch = {CHANNELS[c]: {"method": "laplace", "status": "ok" if lap.reliable()[b, c]
                            else "unreliable", "laplace_flags": list(lap.flags[b][c])}
              for c in range(3)}
        diag = {"method": "laplace", "status": "ok" if lap.reliable()[b].all() else "unreliable",
                "clamp": "per-channel", "sigma": dict(zip(CHANNELS, sig[b].tolist(), strict=True)),
                "sigma_source": sources[b], "theta_max_deg": tmax, "channels": ch}
        out.append(Bands(method="laplace", levels=lv, angles_deg=band, curve=lap.curve[b],
                         intervals=lap.intervals[b], draws=draws, diagnostics=diag))
    return out


def corner_figure(bands: Bands, title: str = ""):
    """Corner plot of the control-point draws, one 3 x 3 corner per channel.

    Returns a :class:`matplotlib.figure.Figure` (matplotlib's object API only, no
    pyplot state).
    """
    from matplotlib.figure import Figure

    draws = np.asarray(bands.draws).reshape(-1, 3, 3)
    fig = Figure(figsize=(13.5, 4.8), layout="constrained")
    grid = fig.add_gridspec(3, 11, width_ratios=[1, 1, 1, 0.25, 1, 1, 1, 0.25, 1, 1, 1])
    labels = ("face", "flop", "θc (°)")
    for c, name in enumerate(("L*", "a*", "b*")):
        x0 = 4 * c
        for i in range(3):
            for j in range(i + 1):
                ax = fig.add_subplot(grid[i, x0 + j])
                xi, xj = draws[:, c, i], draws[:, c, j]
                if i == j:
                    ax.hist(xi, bins=40, color="0.35", histtype="stepfilled")
                    ax.set_yticks([])
                    if i == 0:
                        ax.set_title(f"{name} {labels[i]}", fontsize=8)
                else:
                    ax.plot(xj, xi, ",", color="0.2", alpha=0.3, rasterized=True)
                ax.tick_params(labelsize=6)
                if i == 2:
                    ax.set_xlabel(labels[j], fontsize=7)
                if j == 0 and i > 0:
                    ax.set_ylabel(labels[i], fontsize=7)
    if title:
        fig.suptitle(f"{title} ({bands.method})", fontsize=10)
    return fig
