"""gonio_fit.colorimetry against colour-science."""

from __future__ import annotations

import colour as cs
import jax
import numpy as np
import pytest

from gonio_fit import colorimetry as colour

RNG = np.random.default_rng(6)
LAB = np.column_stack([RNG.uniform(0, 130, 200), RNG.uniform(-90, 90, 200),
                       RNG.uniform(-90, 90, 200)])
LAB[:5, 0] = [0.0, 1.0, 5.0, 8.0, 100.0]  # the linear segment near black, and white


@pytest.mark.parametrize("illuminant,observer", [("D65", "10"), ("D65", "2"), ("D50", "2"),
                                                 ("A", "10"), ("F11", "10")])
@pytest.mark.parametrize("display,space", [("srgb", "sRGB"), ("p3", "Display P3")])
def test_lab_to_display_linear_matches_colour_science(illuminant, observer, display, space):
    white = colour.white_xyz(illuminant, observer)
    xy = cs.XYZ_to_xy(white)
    ref = cs.XYZ_to_RGB(cs.Lab_to_XYZ(LAB, xy), space, illuminant=xy,
                        chromatic_adaptation_transform="Bradford")
    got = np.asarray(colour.lab_to_display_linear(LAB, illuminant, observer, display))
    assert np.allclose(got, ref, rtol=1e-12, atol=1e-12)
    back = np.asarray(colour.linear_to_lab(got, illuminant, observer, display))
    assert np.allclose(back, LAB, atol=1e-9)


def test_whites_match_colour_science_tables():
    # ASTM E308 whites agree with colour-science's CIE tables to table rounding.
    for (ill, obs), xyz in colour.WHITES_XYZ.items():
        name = {"2": "CIE 1931 2 Degree Standard Observer",
                "10": "CIE 1964 10 Degree Standard Observer"}[obs]
        xy = cs.CCS_ILLUMINANTS[name][ill.replace("F", "FL")]
        assert np.allclose(cs.XYZ_to_xy(np.array(xyz)), xy, atol=2e-4), (ill, obs)


def test_lab_xyz_round_trip_and_reference():
    white = colour.white_xyz("D65", "10")
    xyz = np.asarray(colour.lab_to_xyz(LAB, white))
    assert np.allclose(xyz, cs.Lab_to_XYZ(LAB, cs.XYZ_to_xy(white)), rtol=1e-12, atol=1e-14)
    assert np.allclose(np.asarray(colour.xyz_to_lab(xyz, white)), LAB, atol=1e-9)


def test_bradford_matrix_matches_colour_science():
    src, dst = colour.white_xyz("D65", "10"), colour.white_xyz("D50", "2")
    ref = cs.adaptation.matrix_chromatic_adaptation_VonKries(src, dst, transform="Bradford")
    assert np.allclose(colour.bradford_matrix(src, dst), ref, atol=1e-12)
    assert np.allclose(colour.bradford_matrix(src, dst) @ src, dst, atol=1e-12)


def test_srgb_encoding_matches_colour_science_and_clips():
    x = np.linspace(-0.2, 1.3, 301)
    ref = cs.cctf_encoding(np.clip(x, 0, 1), function="sRGB")
    assert np.allclose(np.asarray(colour.srgb_encode(x)), ref, atol=1e-12)
    v = np.linspace(0, 1, 101)
    assert np.allclose(np.asarray(colour.srgb_decode(colour.srgb_encode(v))), v, atol=1e-12)


def test_conversion_is_jittable():
    f = jax.jit(lambda lab: colour.lab_to_display_linear(lab, "D65", "10", "srgb"))
    assert np.allclose(np.asarray(f(LAB)), np.asarray(colour.lab_to_display_linear(LAB)))


def test_metallic_face_above_100_stays_above_one():
    rgb = np.asarray(colour.lab_to_display_linear([115.0, 0.0, 0.0]))
    assert np.all(rgb > 1.3)


def test_tone_map_identity_below_knee_then_monotone_below_one():
    x = np.linspace(0, colour.TONE_KNEE, 50)
    assert np.array_equal(np.asarray(colour.tone_map(x)), x)
    y = np.asarray(colour.tone_map(np.linspace(0, 50, 5001)))
    assert np.all(np.diff(y) >= 0) and y.max() < 1.0 + 1e-12 and y[-1] > 0.999
    eps = 1e-6  # C1 at the knee
    k = colour.TONE_KNEE
    slope = (float(colour.tone_map(k + eps)) - float(colour.tone_map(k))) / eps
    assert abs(slope - 1.0) < 1e-4
    assert float(colour.tone_map(-0.5)) == 0.0


def test_unknown_white_or_display_raises():
    with pytest.raises(ValueError):
        colour.white_xyz("D93", "10")
    with pytest.raises(ValueError):
        colour.display_matrix("D65", "10", "adobe")
