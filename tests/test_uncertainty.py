"""Uncertainty bands: noise model, contract of Bands.to_document, emcee vs Laplace."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import gonio_fit
from gonio_fit.io.document import sample_from_fit
from gonio_fit.testing import samples as panels
from gonio_fit.uncertainty import (
    DEFAULT_LEVELS,
    DEFAULT_SIGMA_LAB,
    bands_for_sample,
    corner_figure,
    default_band_angles,
    laplace_bands,
    noise_model,
)
from gonio_fit.uncertainty.mcmc import _Block

ANGLES = np.repeat([15.0, 25.0, 45.0, 75.0, 110.0], 3)


def _sample(panel=0, seed=0, clamp="per-channel", sigma=panels.SIGMA_LAB):
    rng = np.random.default_rng(seed)
    lab = panels.PANELS[panel].lab(ANGLES) + rng.normal(0, sigma, (len(ANGLES), 3))
    vals = lab.T if clamp == "per-channel" else lab.T
    res = gonio_fit.fit(ANGLES, vals, clamp=clamp)
    return sample_from_fit(name=panels.PANELS[panel].name, angles_deg=ANGLES, lab=lab,
                           fit_result=res)


def test_noise_model_sources():
    lab = np.array([[1.0, 2.0, 3.0], [1.2, 2.0, 3.4], [5.0, 1.0, 0.0], [5.0, 1.0, 0.2],
                    [7.0, 7.0, 7.0]])
    angles = [10.0, 10.0, 20.0, 20.0, 30.0]
    nm = noise_model(angles, lab)
    assert nm.source == "replicates" and nm.dof == 2
    # pooled SD of L*: deviations +-0.1 at 10 deg, none at 20 -> sqrt(0.02 / 2 dof)
    assert np.isclose(nm.sigma[0], np.sqrt(0.02 / 2))
    assert nm.sigma[1] == 0.01  # exactly repeated -> the floor
    assert noise_model([1.0, 2.0, 3.0], lab[:3]).sigma == DEFAULT_SIGMA_LAB
    assert noise_model(angles, lab, (0.2, 0.1, 0.1)).source == "user"
    assert noise_model(angles, lab, "fit").fit
    with pytest.raises(ValueError):
        noise_model(angles, lab, (0.2, -1.0, 0.1))
    with pytest.raises(ValueError):
        noise_model(angles, lab, "loud")


def test_default_band_angles_cover_zero_to_110_and_measured():
    a = default_band_angles([15.0, 25.0, 47.3, 110.0])
    assert a[0] == 0.0 and a[-1] == 110.0 and 47.3 in a and np.all(np.diff(a) > 0)


def test_emcee_bands_document_contract_and_determinism():
    s = _sample()
    b = bands_for_sample(s, method="emcee", seed=3)
    doc = b.to_document()
    json.dumps(doc, allow_nan=False)
    bands = doc["bands"]
    assert bands["levels"] == list(DEFAULT_LEVELS)
    M, K = len(bands["angles_deg"]), len(DEFAULT_LEVELS)
    for c in "Lab":
        assert np.shape(bands[c]) == (M, K)
        assert np.all(np.diff(np.array(bands[c]), axis=1) >= 0)  # quantiles ordered
        for p in ("face", "flop", "theta_c_deg"):
            assert len(doc["intervals"][c][p]) == K
        ch = doc["band_diagnostics"]["channels"][c]
        assert set(ch["tau"]) and ch["ess"] >= 1000 and 0 < ch["acceptance_fraction"] < 1
        assert ch["status"] == "ok" and ch["n_steps"] >= 50 * max(ch["tau"].values())
    assert doc["band_diagnostics"]["sigma_source"] == "replicates"
    # The same seed gives the same bands; without the draws (what `gonio fit --bands`
    # keeps unless it plots corners) nothing else changes.
    again = bands_for_sample(s, method="emcee", seed=3, keep_draws=False)
    assert np.array_equal(again.curve, b.curve)
    assert np.array_equal(again.intervals, b.intervals)
    assert b.draws.shape[0] >= 1000 and again.draws.shape == (0, 9)
    # The median curve passes near the exact fit.
    fitted = s.evaluate(b.angles_deg).T
    assert np.max(np.abs(b.curve[..., 3] - fitted)) < 0.1


def test_laplace_matches_emcee_on_an_interior_sample():
    s = _sample(seed=4)
    lap = bands_for_sample(s, method="laplace", sigma=panels.SIGMA_LAB)
    mc = bands_for_sample(s, method="emcee", sigma=panels.SIGMA_LAB)
    laplace_used = [c for c, d in lap.diagnostics["channels"].items() if d["method"] == "laplace"]
    assert laplace_used  # the interior channels use the Laplace path itself
    for c in laplace_used:
        k = "Lab".index(c)
        w_lap = lap.curve[k, :, 5] - lap.curve[k, :, 1]
        w_mc = mc.curve[k, :, 5] - mc.curve[k, :, 1]
        assert np.all(np.abs(w_lap / w_mc - 1) < 0.2)


def test_laplace_falls_back_to_emcee_for_a_flat_channel():
    angles = np.repeat([15.0, 25.0, 45.0, 75.0, 110.0], 2)
    rng = np.random.default_rng(1)
    lab = np.stack([80 * np.maximum(0, 1 - angles / 70) ** 2 + 10, np.full(10, 3.0),
                    -20 + 10 * np.maximum(0, 1 - angles / 60) ** 2], -1)
    lab = lab + rng.normal(0, 0.05, lab.shape)
    lab[:, 1] = 3.0  # exactly flat a*
    s = sample_from_fit(name="flat-a", angles_deg=angles, lab=lab,
                        fit_result=gonio_fit.fit(angles, lab.T))
    assert s.channels["a"].status == "flat"
    b = bands_for_sample(s, method="laplace")
    d = b.diagnostics["channels"]["a"]
    assert d["method"] == "emcee" and "flat" in d["fallback_reason"]
    assert np.all(np.isfinite(b.curve))
    json.dumps(b.to_document(), allow_nan=False)


def test_numpy_and_jax_log_prob_agree():
    rng = np.random.default_rng(2)
    for fit_sigma, C in ((False, 1), (True, 3)):
        block = _Block(
            channels=tuple(range(C)), theta=ANGLES, y=rng.normal(size=(C, len(ANGLES))),
            sigma=np.full(C, 0.1), fit_sigma=fit_sigma, mu=np.zeros(C), scale=np.full(C, 50.0),
            theta_max=180.0, sigma_hat=np.full(C, 0.1), ls_sd=0.2,
        )
        P = rng.normal(size=(16, block.ndim))
        P[:, 2 * C] = rng.uniform(-10, 200, 16)  # some outside (0, 180]
        if fit_sigma:
            P[:, 2 * C + 1 :] = np.log(0.1) + 0.1 * rng.normal(size=(16, C))
        a, b = block.log_prob(P), block.jax_log_prob()(P)
        assert np.array_equal(np.isinf(a), np.isinf(b))
        assert np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=1e-12)


def test_sigma_fit_recovers_the_noise_level():
    rng = np.random.default_rng(8)
    angles = np.repeat([15.0, 25.0, 45.0, 75.0, 110.0], 6)
    # Truth from the model itself (the panel generator's curves are not clamped
    # quadratics, and their lack of fit would count as noise).
    clean = np.asarray(gonio_fit.data_points(angles, [70.0, 5.0, -20.0], [10.0, 15.0, -28.0],
                                        [65.0, 80.0, 55.0])).T
    lab = clean + rng.normal(0, (0.3, 0.2, 0.2), (len(angles), 3))
    s = sample_from_fit(name="x", angles_deg=angles, lab=lab,
                        fit_result=gonio_fit.fit(angles, lab.T))
    b = bands_for_sample(s, method="emcee", sigma="fit")
    med = [b.diagnostics["channels"][c]["sigma_posterior_median"] for c in "Lab"]
    assert np.allclose(med, (0.3, 0.2, 0.2), rtol=0.3)
    assert all(f"{c}.log_sigma" in b.diagnostics["channels"][c]["tau"] for c in "Lab")


def test_shared_clamp_sample_has_one_theta_c_posterior():
    s = _sample(panel=3, clamp="shared")
    b = bands_for_sample(s, method="emcee", band_angles_deg=[15.0, 45.0])
    assert np.allclose(b.intervals[0, 2], b.intervals[1, 2])
    assert np.allclose(b.intervals[0, 2], b.intervals[2, 2])
    assert b.curve.shape == (3, 2, len(DEFAULT_LEVELS))


def test_batched_laplace_matches_single_and_is_finite():
    many = [_sample(panel=p, seed=p) for p in range(7)]
    out = laplace_bands(many, band_angles_deg=[0.0, 15.0, 45.0, 110.0])
    assert len(out) == 7
    for b in out:
        assert np.all(np.isfinite(b.curve))
        json.dumps(b.to_document(), allow_nan=False)
    single = bands_for_sample(many[0], method="laplace", band_angles_deg=[0.0, 15.0, 45.0, 110.0])
    for c, d in single.diagnostics["channels"].items():
        if d["method"] == "laplace":
            k = "Lab".index(c)
            assert np.allclose(single.curve[k], out[0].curve[k], rtol=1e-9)


def test_corner_figure_draws_three_corners():
    b = laplace_bands([_sample()], band_angles_deg=[15.0])[0]
    fig = corner_figure(b, "Blue Metallic")
    # corner.corner makes a full 3 x 3 grid per channel and hides the upper triangle:
    # 27 axes, of which the 18 of the three corners are drawn.
    assert len(fig.subfigs) == 3 and all(len(sub.axes) == 9 for sub in fig.subfigs)
    assert sum(ax.get_frame_on() for sub in fig.subfigs for ax in sub.axes) == 18


def test_bench_bands_quick_smoke(monkeypatch):
    from gonio_fit.cli import bench_bands
    from gonio_fit.cli.main import app

    original = bench_bands.run_bench

    def tiny(quick, seed=0):
        assert quick
        return original(quick, seed, per_family=1, ref_steps=120, lengths=(60,), reps=2)

    monkeypatch.setattr(bench_bands, "run_bench", tiny)
    res = CliRunner().invoke(app, ["bench", "bands", "--quick", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    assert doc["schema"] == "gonio-fit.bench-bands" and doc["version"] == 1
    assert {r["method"].split(" ")[0] for r in doc["rows"]} == {"emcee", "laplace"}
