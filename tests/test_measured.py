"""The measured curve and the residual layer (gonio_fit.measured)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gonio_fit.io import document
from gonio_fit.io.errors import InputError
from gonio_fit.measured import (
    RESIDUAL_LAYER_KEY,
    MeasuredCurve,
    ResidualLayer,
    combine_replicates,
    measured_curve,
    predict,
    residual_layer,
)
from gonio_fit.testing import samples as panels

DENSE = np.linspace(0.0, 180.0, 3601)


def bundled_library() -> list[document.Sample]:
    """The generator's panels as measured samples (replicate readings at the
    non-negative angles), with hand-set clamped control points -- no fitting here:
    any compact curve will do for what is tested."""
    out = []
    for panel in panels.PANELS:
        rs = [r for r in panels.readings() if r.name == panel.name and r.aspecular_deg >= 0]
        lab = np.array([r.lab for r in rs])
        face, flop = panel.lab(np.array([0.0, 110.0]))
        channels = {c: document.ChannelFit(face=float(face[k]), flop=float(flop[k]),
                                           theta_c_deg=120.0, A=0.0, B=0.0, C=0.0, rss=0.0,
                                           status="ok")
                    for k, c in enumerate(document.CHANNELS)}
        out.append(document.Sample(
            name=panel.name, source="test", illumination_deg=45.0, illuminant="D65",
            observer="10", angles_deg=tuple(r.aspecular_deg for r in rs),
            lab=tuple(map(tuple, lab)), excluded_angles_deg=(), clamp="per-channel",
            channels=channels, fit_rms_delta_e00=None, extra={"kind": "measured"}))
    return out


def _weighted_means(angles, lab, w):
    """Replicate means written out by hand (the reference)."""
    out = {}
    for a in sorted(set(angles.tolist())):
        m = angles == a
        if w[m].sum() > 0:
            out[a] = (w[m, None] * lab[m]).sum(axis=0) / w[m].sum()
    return np.array(list(out)), np.array(list(out.values()))


def _random_readings(rng, n_angles=6, reps=3):
    angles = np.sort(rng.choice(np.arange(10.0, 121.0, 5.0), n_angles, replace=False))
    truth = np.stack([90 * np.exp(-angles / 30) + 5, 10 * np.sin(angles / 20),
                      rng.normal(0, 10, angles.size)], axis=1)
    a = np.repeat(angles, reps)
    lab = np.repeat(truth, reps, axis=0) + rng.normal(0, 0.5, (a.size, 3))
    w = rng.uniform(0.2, 2.0, a.size)
    return a, lab, w


def test_combine_replicates_is_the_weighted_mean():
    rng = np.random.default_rng(1)
    a, lab, w = _random_readings(rng)
    w[:3] = 0.0  # one angle with no weight at all is dropped
    got_a, got = combine_replicates(a, lab, w)
    ref_a, ref = _weighted_means(a, lab, w)
    np.testing.assert_array_equal(got_a, ref_a)
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_exact_at_the_readings_and_finite_on_0_180(seed):
    rng = np.random.default_rng(seed)
    a, lab, w = _random_readings(rng)
    ends = rng.normal(0, 50, (2, 3))
    curve = MeasuredCurve.from_readings(a, lab, weights=w, ends_lab=ends)
    ref_a, ref = _weighted_means(a, lab, w)
    np.testing.assert_allclose(curve(ref_a), ref, rtol=1e-12, atol=1e-10)
    dense = curve(DENSE)
    assert dense.shape == (DENSE.size, 3)
    assert np.isfinite(dense).all()
    # Blends into the compact model's ends: its values at 0° and 180°.
    np.testing.assert_allclose(curve(np.array([0.0, 180.0])), ends, atol=1e-10)


@pytest.mark.parametrize("seed", range(6))
def test_monotone_and_bounded_between_readings(seed):
    rng = np.random.default_rng(100 + seed)
    a, lab, w = _random_readings(rng)
    ends = rng.normal(0, 50, (2, 3))
    curve = MeasuredCurve.from_readings(a, lab, weights=w, ends_lab=ends)
    nodes = np.concatenate([[0.0], curve.angles_deg, [180.0]])
    values = np.concatenate([ends[:1], curve.lab, ends[1:]])
    for lo, hi, ylo, yhi in zip(nodes[:-1], nodes[1:], values[:-1], values[1:], strict=True):
        t = np.linspace(lo, hi, 201)
        y = curve(t)
        for k in range(3):
            step = np.diff(y[:, k]) * np.sign(yhi[k] - ylo[k])
            # Monotone on every interval, in the direction of its two readings ...
            assert np.all(step >= -1e-9 * (1 + abs(yhi[k] - ylo[k])))
            # ... so it never overshoots them (outside the range: never past the model end).
            assert y[:, k].min() >= min(ylo[k], yhi[k]) - 1e-9
            assert y[:, k].max() <= max(ylo[k], yhi[k]) + 1e-9


def test_monotone_readings_give_a_monotone_curve():
    angles = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
    lab = np.stack([[61, 40, 19, 7, 4], [-3, -2, -1, 0, 0.5], [-30, -25, -20, -12, -9]],
                   axis=1).astype(float)
    curve = MeasuredCurve.from_readings(angles, lab, ends_lab=[[98, -4, -33], [3, 1, -8]])
    t = np.linspace(15, 110, 2000)
    d = np.diff(curve(t), axis=0)
    assert np.all(d[:, 0] <= 1e-12) and np.all(d[:, 1] >= -1e-12) and np.all(d[:, 2] >= -1e-12)


def test_hard_cases_stay_finite():
    # Nearly coincident angles, a step, a single reading, angles outside 0..180 asked for.
    curve = MeasuredCurve.from_readings([15.0, 15.000001, 45.0], [[80, 0, 0], [20, 1, 1],
                                        [20, 1, 1]], ends_lab=[[200, 0, 0], [0, 0, 0]])
    assert np.isfinite(curve(DENSE)).all()
    one = MeasuredCurve.from_readings([45.0, 45.0], [[50, 1, 2], [52, 1, 2]],
                                      ends_lab=[[60, 0, 0], [40, 0, 0]])
    np.testing.assert_allclose(one(np.array([45.0])), [[51, 1, 2]])
    assert np.isfinite(one(DENSE)).all()
    # Negative angles mirror (the model is even); beyond 180° the 180° value is held.
    np.testing.assert_allclose(curve(np.array([-30.0, 200.0])), curve(np.array([30.0, 180.0])))
    with pytest.raises(ValueError):
        MeasuredCurve.from_readings([15.0, np.nan], [[1, 2, 3], [1, 2, 3]],
                                    ends_lab=np.zeros((2, 3)))


def test_measured_curve_of_the_bundled_panels():
    for s in bundled_library():
        curve = measured_curve(s)
        ref_a, ref = _weighted_means(np.array(s.angles_deg), np.array(s.lab),
                                     np.ones(len(s.angles_deg)))
        np.testing.assert_allclose(curve(ref_a), ref, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(curve(np.array([0.0, 180.0])),
                                   s.evaluate(np.array([0.0, 180.0])), atol=1e-9)
        assert np.isfinite(curve(DENSE)).all()


def test_weights_from_the_document_extra():
    s = bundled_library()[0]
    w = np.linspace(0.5, 2.0, len(s.angles_deg))
    weighted = dataclasses.replace(s, extra={**s.extra, "weights": w.tolist()})
    ref_a, ref = _weighted_means(np.array(s.angles_deg), np.array(s.lab), w)
    np.testing.assert_allclose(measured_curve(weighted)(ref_a), ref, rtol=1e-12)


# ------------------------------------------------------------------ residual layer


def _moved(sample, face_shift=5.0, travel_scale=1.2):
    cp = sample.control_points()
    cp[:, 0] += face_shift
    cp[:, 2] *= travel_scale
    from gonio_fit.model import evaluate

    return lambda t: np.asarray(evaluate(np.asarray(t)[..., None], cp[:, 0], cp[:, 1], cp[:, 2]))


def test_residual_layer_renders_exactly_through_the_readings():
    for s in bundled_library():
        layer = residual_layer(s)
        ref_a, ref = _weighted_means(np.array(s.angles_deg), np.array(s.lab),
                                     np.ones(len(s.angles_deg)))
        np.testing.assert_allclose(layer.apply(ref_a, s.evaluate(ref_a)), ref, atol=1e-9)
        # Zero at the ends: the bare model there.
        np.testing.assert_allclose(layer(np.array([0.0, 180.0])), 0.0, atol=1e-12)
        assert np.isfinite(layer(DENSE)).all()


def test_residual_shape_rides_on_moved_handles_and_fades():
    s = bundled_library()[2]
    layer = residual_layer(s)
    model = _moved(s)
    t = np.linspace(0, 180, 181)
    design = layer.apply(t, model(t))
    # The curve moved with the handles, and carries the same residual shape.
    np.testing.assert_allclose(design - model(t), layer(t), atol=1e-12)
    assert np.abs(design - layer.apply(t, s.evaluate(t))).max() > 1.0
    half = layer.with_fade(0.5)
    np.testing.assert_allclose(half(t), 0.5 * layer(t), atol=1e-12)
    np.testing.assert_allclose(layer.with_fade(0.0).apply(t, model(t)), model(t), atol=0)
    with pytest.raises(ValueError):
        layer.with_fade(1.5)


def test_residual_layer_round_trips_through_a_saved_design():
    s = bundled_library()[3]
    layer = residual_layer(s, fade=0.75)
    saved = dataclasses.replace(s, extra={**s.extra, "kind": "designed",
                                          RESIDUAL_LAYER_KEY: layer.to_json()})
    loaded = document.loads(document.dumps([saved]))[0]
    back = ResidualLayer.from_json(loaded.extra[RESIDUAL_LAYER_KEY])
    np.testing.assert_array_equal(back.angles_deg, layer.angles_deg)
    np.testing.assert_array_equal(back.residual_lab, layer.residual_lab)
    assert back.fade == 0.75
    np.testing.assert_array_equal(back(DENSE), layer(DENSE))
    # The exported control points stay the paper's.
    assert loaded.channels == s.channels


@pytest.mark.parametrize("data, key", [
    ([], "extra.residual_layer"),
    ({"angles_deg": [15, 45], "fade": 1.0}, "extra.residual_layer.residual_lab"),
    ({"angles_deg": [15, 45], "residual_lab": [[1, 2, 3]], "fade": 1.0}, "extra.residual_layer"),
    ({"angles_deg": [45, 15], "residual_lab": [[1, 2, 3], [1, 2, 3]], "fade": 1}, "extra"),
    ({"angles_deg": [15, 45], "residual_lab": [[1, 2, 3], [1, 2, 3]], "fade": "x"}, "extra"),
    ({"angles_deg": [15, 45], "residual_lab": [[1, 2, 3], [1, 2, 3]], "fade": 2}, "extra"),
])
def test_residual_layer_bad_data_names_the_key(data, key):
    with pytest.raises(InputError) as info:
        ResidualLayer.from_json(data, file="design.json")
    assert str(info.value).startswith("design.json [")
    assert key in str(info.value)


def test_predict_picks_measured_for_measured_and_clamped_for_designs():
    s = bundled_library()[0]
    design = dataclasses.replace(s, extra={"kind": "designed"})
    angles = [20.0, 30.0]
    (m1, lab1), (m2, lab2) = predict([s, design], angles)
    assert (m1, m2) == ("measured", "clamped")
    np.testing.assert_allclose(lab1, measured_curve(s)(np.array(angles)))
    np.testing.assert_allclose(lab2, s.evaluate(np.array(angles)))
    with pytest.raises(ValueError, match="design without readings"):
        predict([design], angles, "measured")
