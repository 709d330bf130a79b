"""The noise model and the priors of the band computations.

Each channel c (L*, a*, b*) is ``y = m(theta; face, flop, theta_c) + e``
(:func:`gonio_fit.model.evaluate`, Shimizu, Meyer & Wingard section 2.1) with
independent Gaussian e of standard deviation sigma_c. sigma comes from
(:func:`noise_model`):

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
figure in instrument data sheets); the sample generators
(:mod:`gonio_fit.testing.samples`, :mod:`gonio_fit.testing.synthetic`) use it too.
Pass your instrument's figure when you know it.

Priors (documented, deliberately weak)
--------------------------------------
- theta_c: uniform on (0, theta_max] (theta_max from ``sample.extra
  ["theta_max_deg"]``, default :data:`DEFAULT_THETA_MAX`, as in :func:`gonio_fit.fit`).
- face and flop: independent Normal(mean of the channel's data, s_c) with
  s_c = max(:data:`PRIOR_RANGE_FACTOR` x the channel's data range,
  :data:`PRIOR_SCALE_MIN`) (:func:`prior_scale`). This is broad wherever the data
  determine the curve; it matters only where they cannot -- face when theta_c may
  lie below the second measured angle (flat channels), where an improper flat
  prior would make the posterior improper. Such channels get wide face intervals
  and bands below the first angle, and are flagged.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "CHANNELS",
    "DEFAULT_SIGMA_LAB",
    "DEFAULT_THETA_MAX",
    "NoiseModel",
    "noise_model",
    "prior_scale",
    "sample_data",
    "sigma_from_replicates",
]

CHANNELS = ("L", "a", "b")
DEFAULT_SIGMA_LAB = (0.12, 0.08, 0.08)
SIGMA_FLOOR = 0.01
LOG_SIGMA_PRIOR_SD = 1.0
PRIOR_RANGE_FACTOR = 10.0
PRIOR_SCALE_MIN = 1.0
DEFAULT_THETA_MAX = 180.0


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


def prior_scale(y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """mu, s of the face/flop priors from data y (..., n) with weights w (..., n)."""
    W = np.sum(w, axis=-1)
    mu = np.sum(w * y, axis=-1) / W
    big = np.where(w > 0, y, -np.inf).max(axis=-1)
    small = np.where(w > 0, y, np.inf).min(axis=-1)
    return mu, np.maximum(PRIOR_RANGE_FACTOR * (big - small), PRIOR_SCALE_MIN)


def sample_data(sample) -> tuple[np.ndarray, np.ndarray, float, str]:
    """The fitted points of a :class:`gonio_fit.io.document.Sample`: angles (n,),
    lab (n, 3), theta_max and clamp ("per-channel" or "shared")."""
    angles = np.asarray(sample.angles_deg, float)
    lab = np.asarray(sample.lab, float).reshape(len(angles), 3)
    keep = angles >= 0
    excluded = np.asarray(sample.excluded_angles_deg, float)
    if excluded.size:
        keep &= ~np.any(np.abs(angles[:, None] - excluded[None, :]) < 1e-9, axis=1)
    theta_max = float(sample.extra.get("theta_max_deg", DEFAULT_THETA_MAX))
    clamp = "shared" if sample.clamp == "shared" else "per-channel"
    return angles[keep], lab[keep], theta_max, clamp
