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

import importlib

#: Each public name and the submodule defining it (loaded on first use).
_LAZY = {
    "Bands": "bands", "bands_for_sample": "bands", "bands_for_samples": "bands",
    "laplace_bands": "bands",
    "LAPLACE_FLAGS": "laplace", "LaplaceBatch": "laplace", "laplace_batch": "laplace",
    "BAND_PAIRS": "levels", "DEFAULT_LEVELS": "levels", "default_band_angles": "levels",
    "DEFAULT_SIGMA_LAB": "noise", "NoiseModel": "noise", "noise_model": "noise",
    "sigma_from_replicates": "noise",
    "corner_figure": "plot",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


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
