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
    assert exponents[peak - 1] <= gloss.exponent_max() <= exponents[min(peak + 1, 32)]
    assert np.all(np.diff(readings[: peak + 1]) > 0)
    assert readings[0] < 1.0  # exponent 1 reads well below 1 GU


@pytest.mark.parametrize("gu", [1.0, 3.0, 10.0, 25.0, 45.0, 60.0, 75.0, 85.0, 88.0, 89.0])
def test_round_trip_gu_lobe_gu_within_half_a_gu(gu):
    lobe = gloss.lobe_from_gu(gu)
    assert 0 < lobe.weight <= 1.0 and not lobe.clamped
    assert abs(gloss.measure(lobe.exponent, lobe.weight, 60) - gu) < 0.5
    assert abs(lobe.gloss_60 - gu) < 0.5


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
