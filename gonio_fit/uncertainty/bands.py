"""Posterior bands of samples: the :class:`Bands` result, one sample, many samples.

:func:`bands_for_sample` runs the Laplace path (:mod:`~gonio_fit.uncertainty.laplace`)
and, for ``method="emcee"`` or a Laplace channel that is flagged, the emcee path
(:mod:`~gonio_fit.uncertainty.mcmc`), with the noise model and priors of
:mod:`~gonio_fit.uncertainty.noise`. :func:`bands_for_samples` does that for many
samples, in this process or on a Dask cluster (:mod:`~gonio_fit.uncertainty.cluster`),
with the same result for the same seed; :func:`laplace_bands` is the batched
Laplace path alone (flags only, no fallback), for many samples at once.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from gonio_fit import model
from gonio_fit._x64 import uses_x64
from gonio_fit.fit import fit as _fit
from gonio_fit.uncertainty.laplace import laplace_batch
from gonio_fit.uncertainty.levels import DEFAULT_LEVELS, default_band_angles
from gonio_fit.uncertainty.mcmc import (
    ESS_TARGET,
    MAX_STEPS,
    MIN_STEPS,
    N_WALKERS,
    _Block,
    _run_emcee,
)
from gonio_fit.uncertainty.noise import (
    CHANNELS,
    LOG_SIGMA_PRIOR_SD,
    SIGMA_FLOOR,
    noise_model,
    prior_scale,
    sample_data,
)

__all__ = ["PARAMS", "Bands", "bands_for_sample", "bands_for_samples", "laplace_bands"]

PARAMS = ("face", "flop", "theta_c_deg")
METHODS = ("emcee", "laplace")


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


@uses_x64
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
    keep_draws: bool = True,
) -> Bands:
    """Bands of one :class:`gonio_fit.io.document.Sample`.

    ``method``: ``"emcee"`` (:mod:`~gonio_fit.uncertainty.mcmc`) or ``"laplace"``
    (:mod:`~gonio_fit.uncertainty.laplace`; falls back to emcee per unreliable
    channel). ``sigma``: None (replicates, else the default), three floats, or
    ``"fit"`` (:func:`~gonio_fit.uncertainty.noise.noise_model`). ``band_angles_deg``
    default: :func:`default_band_angles` of the fitted angles. Deterministic for a
    given ``seed``. ``keep_draws=False``: no draws kept (S = 0; bands, intervals and
    diagnostics unchanged): they are 288 kB a sample, which a run over an archive of
    100,000 samples could not hold.
    """
    if method not in METHODS:
        raise ValueError(f"method must be 'emcee' or 'laplace', got {method!r}")
    t0 = time.perf_counter()
    angles, lab, theta_max, clamp = sample_data(sample)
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
    mu, scale = prior_scale(y, np.ones_like(y))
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
        # (C, S, M) curves of the draws
        curves = np.moveaxis(model.evaluate(band, *(cp[..., j, None] for j in range(3))), 1, 0)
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
        draws=draws9.reshape(-1, 9) if keep_draws else np.empty((0, 9)),
        diagnostics=diagnostics,
    )


def bands_for_samples(
    samples: Sequence,
    *,
    method: str = "emcee",
    seed: int = 0,
    scheduler=None,
    progress: Callable[[int, int], None] | None = None,
    **options,
) -> list[Bands]:
    """:func:`bands_for_sample` of every sample, here or on a Dask cluster.

    Sample ``i`` gets ``seed + i`` (its own seed, whichever worker runs it), so the
    result is the same as ``[bands_for_sample(s, method=method, seed=seed + i,
    **options) for i, s in enumerate(samples)]`` for every ``scheduler``:

    - ``None``: one after the other in this process;
    - ``"local"``: a ``distributed.LocalCluster`` on this machine, one single-threaded
      worker process per core;
    - an address (``"tcp://host:8786"``): that Dask scheduler's workers (gonio-fit
      installed on them);
    - a connected ``distributed.Client``: its cluster (the client stays open).

    On a cluster a worker lost mid-run costs only the samples it was computing:
    results are fetched as they finish and Dask reruns the lost tasks elsewhere.
    ``progress(done, total)`` is called after each sample (in completion order).
    ``options``: the other keywords of :func:`bands_for_sample`.
    """
    if method not in METHODS:
        raise ValueError(f"method must be 'emcee' or 'laplace', got {method!r}")
    samples = list(samples)
    seeds = [seed + i for i in range(len(samples))]
    if scheduler is not None:
        from gonio_fit.uncertainty.cluster import map_bands

        return map_bands(bands_for_sample, samples, seeds, scheduler=scheduler,
                         progress=progress, method=method, **options)
    out = []
    for i, (s, sd) in enumerate(zip(samples, seeds, strict=True)):
        out.append(bands_for_sample(s, method=method, seed=sd, **options))
        if progress is not None:
            progress(i + 1, len(samples))
    return out


@uses_x64
def laplace_bands(
    samples,
    *,
    sigma=None,
    levels: Sequence[float] | None = None,
    band_angles_deg=None,
) -> list[Bands]:
    """Laplace bands of many samples in one batched call (flags only, no emcee fallback).

    Samples are padded to a common length with weight 0; per-channel clamp for all
    (a shared-clamp sample is treated per channel here; use :func:`bands_for_sample`
    for its exact shared treatment). ``band_angles_deg`` default: the union grid.
    """
    data = [sample_data(s) for s in samples]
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
