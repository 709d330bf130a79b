"""The virtual ASTM D523 glossmeter and the GU <-> lobe maps."""

from __future__ import annotations

import numpy as np
import pytest

from gonio_fit import gloss


def test_black_glass_fresnel_values_of_the_standard():
    cos = np.cos(np.radians([20.0, 60.0, 85.0]))
    f = gloss.fresnel(cos, gloss.GLASS_INDEX)
    assert np.allclose(f, [0.0491, 0.1001, 0.619], atol=6e-4)


def test_smooth_coat_reads_about_89_gu():
    assert 88.9 < gloss.gu_max() < 89.4
    assert abs(gloss.gu_max() - gloss.GU_MAX) < 0.01
    # The mirror limit: 100 * F_coat(60) / F_glass(60), to 0.1 GU.
    c = np.cos(np.radians(60.0))
    mirror = 100 * gloss.fresnel(c) / gloss.fresnel(c, gloss.GLASS_INDEX)
    assert abs(gloss.measure(1e6) - mirror) < 0.1


def test_table_is_monotone_up_to_the_peak():
    exponents, readings = gloss.gloss_table()
    peak = int(np.argmax(readings))
    assert exponents[peak] <= gloss.exponent_max() <= exponents[peak + 1]
    assert np.all(np.diff(readings[: peak + 1]) > 0)
    assert readings[0] < 1.0  # exponent 1 reads well below 1 GU
    assert gloss.gu_max() >= readings.max()


def test_bundled_table_equals_generator_output():
    """The bundled file is what generate_table makes (a subset of rows recomputed;
    regenerate with python -m gonio_fit.gloss)."""
    import json

    doc = json.loads(gloss.bundled_table_path().read_text("utf-8"))
    assert doc["parameters"] == gloss._table_parameters()
    assert np.array_equal(doc["log2_exponent"], gloss.table_grid())
    for i in range(0, len(doc["log2_exponent"]), 37):
        row = gloss.table_row(doc["log2_exponent"][i])
        for g in gloss.GEOMETRIES:
            assert doc[f"gloss_{g}"][i] == pytest.approx(row[g], rel=1e-12, abs=1e-12)
    peak_x, peak_g = doc["peak"]["log2_exponent"], doc["peak"]["gloss_60"]
    assert gloss.measure(2.0**peak_x) == pytest.approx(peak_g, rel=1e-12)
    for dx in (-0.02, 0.02):  # it is the maximum
        assert gloss.measure(2.0 ** (peak_x + dx)) < peak_g


def test_stale_table_is_refused(monkeypatch, tmp_path):
    import json

    doc = json.loads(gloss.bundled_table_path().read_text("utf-8"))
    doc["parameters"]["panel_nodes"] = 5
    stale = gloss.write_table(tmp_path / "gloss_table.json", doc)
    monkeypatch.setattr(gloss, "bundled_table_path", lambda: stale)
    gloss.reading_table.cache_clear()
    try:
        with pytest.raises(ValueError, match="regenerate"):
            gloss.reading_table()
    finally:
        monkeypatch.undo()
        gloss.reading_table.cache_clear()
    with pytest.raises(ValueError):
        gloss.table_from_document({**doc, "version": 99})


def test_pchip_equals_scipy():
    from scipy.interpolate import PchipInterpolator

    rng = np.random.default_rng(3)
    x = np.cumsum(rng.uniform(0.1, 1.0, 12))
    y = np.concatenate([np.cumsum(rng.uniform(0, 2, 6)), rng.normal(0, 1, 6)])
    curve = gloss._Curve.make(x, y)
    at = rng.uniform(x[0], x[-1], 50)
    assert np.allclose([curve(v) for v in at], PchipInterpolator(x, y)(at), atol=1e-12)
    rising = gloss._Curve.make(x, np.cumsum(rng.uniform(0.1, 2, 12)))
    for target in np.linspace(rising.y[0], rising.y[-1], 17):
        assert rising(rising.inverse(target)) == pytest.approx(target, abs=1e-10)


def test_lobe_from_gu_is_a_table_lookup(monkeypatch):
    """No quadrature on the slider's path: the exact integral is never called."""

    def forbidden(*args):
        raise AssertionError("lobe_from_gu evaluated the aperture integral")

    monkeypatch.setattr(gloss, "_measure_unit", forbidden)
    for gu in (0.0, 0.2, 12.345, 60.0, 88.9, 95.0):
        gloss.lobe_from_gu(gu)


def test_round_trip_over_1_to_89_gu():
    gus = np.linspace(1.0, 89.0, 45) + 0.013  # off the table's knots
    errors = []
    for gu in gus:
        lobe = gloss.lobe_from_gu(gu)
        assert 0 < lobe.weight <= 1.0 and not lobe.clamped
        assert lobe.gloss_60 == pytest.approx(gu, abs=1e-9)
        errors.append(gloss.measure(lobe.exponent, lobe.weight, 60) - gu)
    assert np.abs(errors).max() < 0.5
    assert np.abs(errors).max() < 1e-3  # what the table actually achieves (4e-5 GU)


@pytest.mark.parametrize("gu", [0.3, 7.7, 50.0, 88.5])
def test_interpolated_readings_match_exact_measure(gu):
    lobe = gloss.lobe_from_gu(gu)
    for g, value in ((20, lobe.gloss_20), (60, lobe.gloss_60), (85, lobe.gloss_85)):
        assert value == pytest.approx(gloss.measure(lobe.exponent, lobe.weight, g), abs=1e-3)


def test_map_is_monotone():
    gus = np.concatenate([[0.0, 0.1, 0.3], np.linspace(1, 89, 12), [89.1, 95.0, 100.0]])
    lobes = [gloss.lobe_from_gu(g) for g in gus]
    exponents = np.array([lobe.exponent for lobe in lobes])
    weights = np.array([lobe.weight for lobe in lobes])
    readings = np.array([lobe.gloss_60 for lobe in lobes])
    assert np.all(np.diff(exponents) >= 0) and np.all(np.diff(weights) >= 0)
    assert np.all(np.diff(readings) >= -1e-9)
    assert np.all(np.diff(readings[:-2]) > 0)


def test_zero_gloss_has_no_first_surface_and_high_values_clamp():
    assert gloss.lobe_from_gu(0.0).weight == 0.0
    high = gloss.lobe_from_gu(95.0)
    assert high.clamped and high.weight == 1.0
    assert high.gloss_60 == pytest.approx(gloss.gu_max())


def test_reading_is_linear_in_weight_and_geometries_ordered():
    assert gloss.measure(200.0, 0.25) == pytest.approx(0.25 * gloss.measure(200.0, 1.0))
    # A hazy lobe reads lowest at 20° (narrow receptor), as real coatings do.
    lobe = gloss.lobe_from_gu(60.0)
    assert lobe.gloss_20 < lobe.gloss_60


def test_quadrature_converged(monkeypatch):
    for n in (3.0, 300.0, 30000.0):
        coarse = gloss._measure_unit.__wrapped__(n, 60)
        monkeypatch.setattr(gloss, "_SOURCE_NODES", 8)
        monkeypatch.setattr(gloss, "_PANEL_NODES", 8)
        fine = gloss._measure_unit.__wrapped__(n, 60)
        monkeypatch.undo()
        assert abs(coarse - fine) < 1e-3


def test_bad_inputs_raise():
    with pytest.raises(ValueError):
        gloss.lobe_from_gu(-1.0)
    with pytest.raises(ValueError):
        gloss.measure(10.0, 1.5)
    with pytest.raises(ValueError):
        gloss.measure(10.0, 1.0, geometry=45)
