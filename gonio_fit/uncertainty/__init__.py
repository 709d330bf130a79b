"""Uncertainty bands of the clamped-quadratic fit: emcee posterior and a fast Laplace path.

The layers, one module each:

- :mod:`~gonio_fit.uncertainty.noise` -- the noise model (sigma from replicates, the
  user or the default instrument repeatability, or sampled) and the priors;
- :mod:`~gonio_fit.uncertainty.levels` -- the band quantile levels and angles;
- :mod:`~gonio_fit.uncertainty.laplace` -- Gaussian at the exact optimum, batched,
  with reliability flags;
- :mod:`~gonio_fit.uncertainty.mcmc` -- emcee with a nearly-exact collapsed proposal;
- :mod:`~gonio_fit.uncertainty.bands` -- :class:`Bands` of one sample or many
  (:func:`bands_for_sample`, :func:`bands_for_samples`, :func:`laplace_bands`);
- :mod:`~gonio_fit.uncertainty.cluster` -- many samples' bands on Dask distributed;
- :mod:`~gonio_fit.uncertainty.plot` -- the corner plot.

JAX runs in float64 inside these functions (:mod:`gonio_fit._x64`), whatever the
caller's JAX mode. The names load on first use: the noise model and the levels
need no JAX, and importing JAX costs a process seconds.
"""

from gonio_fit._lazy import lazy_attribute

#: Each public name and the module defining it (loaded on first use).
_LAZY = {
    name: f"gonio_fit.uncertainty.{module}"
    for module, names in {
        "bands": ("Bands", "bands_for_sample", "bands_for_samples", "laplace_bands"),
        "laplace": ("LAPLACE_FLAGS", "LaplaceBatch", "laplace_batch"),
        "levels": ("BAND_PAIRS", "DEFAULT_LEVELS", "default_band_angles"),
        "noise": ("DEFAULT_SIGMA_LAB", "NoiseModel", "noise_model", "sigma_from_replicates"),
        "plot": ("corner_figure",),
    }.items()
    for name in names
}


def __getattr__(name: str):
    return lazy_attribute(globals(), _LAZY, name)


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "BAND_PAIRS",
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
    "laplace_bands",
    "laplace_batch",
    "noise_model",
    "sigma_from_replicates",
]
