"""gonio_fit.colorimetry against colour-science (the independent reference)."""

from __future__ import annotations

import os
import subprocess
import sys

import colour as cs
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from colour.colorimetry import SPECTRAL_SHAPE_ASTME308

from gonio_fit import colorimetry as colour
from gonio_fit._x64 import x64

RNG = np.random.default_rng(6)
LAB = np.column_stack([RNG.uniform(0, 130, 200), RNG.uniform(-90, 90, 200),
                       RNG.uniform(-90, 90, 200)])
LAB[:5, 0] = [0.0, 1.0, 5.0, 8.0, 100.0]  # the linear segment near black, and white

PAIRS = [("D65", "10"), ("D65", "2"), ("D50", "2"), ("A", "10"), ("F11", "10"),
         ("LED-B3", "2"), ("ISO 7589 Studio Tungsten", "10")]


@pytest.mark.parametrize("illuminant,observer", PAIRS)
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


@pytest.mark.parametrize("illuminant,observer", PAIRS)
def test_white_is_the_perfect_diffuser_as_the_readers_integrate_it(illuminant, observer):
    # Independent: colour-science's sd_to_XYZ of the unit reflectance (ASTM E308 method).
    name = colour.parse_illuminant(illuminant)
    cmfs = cs.MSDS_CMFS[colour.OBSERVERS[observer]].copy().align(SPECTRAL_SHAPE_ASTME308)
    sd = cs.SDS_ILLUMINANTS[name].copy().align(SPECTRAL_SHAPE_ASTME308)
    xyz = cs.sd_to_XYZ(cs.sd_ones(SPECTRAL_SHAPE_ASTME308), cmfs, sd)
    # D65's white is the published one: the integration to the digits given.
    tight = (name, observer) not in colour.STANDARD_WHITES
    np.testing.assert_allclose(colour.white_xyz(illuminant, observer), xyz / xyz[1],
                               rtol=1e-12 if tight else 0, atol=0 if tight else 1e-5)


def test_standard_constants_are_colour_sciences():
    # The display matrices from the standards' constants, against colour-science's
    # colourspaces and von Kries adaptation: the same numbers (same operations).
    for ill, obs in PAIRS:
        white = colour.white_xyz(ill, obs)
        for display, space in (("srgb", "sRGB"), ("p3", "Display P3")):
            s = cs.RGB_COLOURSPACES[space]
            cat = cs.adaptation.matrix_chromatic_adaptation_VonKries(
                white, cs.xy_to_XYZ(s.whitepoint), transform="Bradford")
            ref = np.asarray(s.matrix_XYZ_to_RGB) @ cat
            np.testing.assert_allclose(colour.display_matrix(ill, obs, display), ref,
                                       rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(colour._BRADFORD, cs.adaptation.CAT_BRADFORD)
    # the CIE names parsed without colour-science's list are its names
    assert set(colour.STANDARD_ILLUMINANTS) <= set(cs.SDS_ILLUMINANTS)
    names = colour._illuminant_names()
    for key, name in colour._standard_names().items():
        assert names[key] == name


def test_d65_needs_no_colour_science(tmp_path):
    # A fresh install (empty cache): D65 data's names, whites, display matrices and
    # gamut flags import no colour-science and write nothing to the cache.
    code = ("import sys, numpy as np\n"
            "from gonio_fit import colorimetry as c\n"
            "for obs in ('2', '10'):\n"
            "    ill = c.parse_illuminant('d65'); c.parse_observer(obs)\n"
            "    for d in c.DISPLAYS:\n"
            "        c.in_display_gamut(np.array([50.0, 20.0, 30.0]), ill, obs, d)\n"
            "        c.linear_to_lab(np.array([0.2, 0.3, 0.4]), ill, obs, d)\n"
            "print('colour' in sys.modules)\n")
    cache = tmp_path / "cache"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "GONIO_FIT_CACHE": str(cache)}, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["False"]
    assert not any(cache.rglob("*.npy"))


def test_whites_agree_with_astm_e308_table_5():
    # ASTM E308-01 table 5 (Y = 100), as instruments report them.
    table = {("D65", "10"): (94.811, 100, 107.304), ("D65", "2"): (95.047, 100, 108.883),
             ("D50", "2"): (96.422, 100, 82.521), ("A", "10"): (111.144, 100, 35.200),
             ("C", "2"): (98.074, 100, 118.232), ("F11", "10"): (103.866, 100, 65.627)}
    for (ill, obs), xyz in table.items():
        np.testing.assert_allclose(colour.white_xyz(ill, obs), np.array(xyz) / 100, atol=1.5e-3)


def test_lab_xyz_round_trip_and_reference():
    white = colour.white_xyz("D65", "10")
    xyz = np.asarray(colour.lab_to_xyz(LAB, white))
    assert np.allclose(xyz, cs.Lab_to_XYZ(LAB, cs.XYZ_to_xy(white)), rtol=1e-12, atol=1e-14)
    assert np.allclose(np.asarray(colour.xyz_to_lab(xyz, white)), LAB, atol=1e-9)
    assert np.allclose(np.asarray(colour.xyz_to_lab(xyz, white)),
                       cs.XYZ_to_Lab(xyz, cs.XYZ_to_xy(white)), atol=1e-9)


def test_adaptation_maps_white_to_white():
    src, dst = colour.white_xyz("D65", "10"), colour.white_xyz("D50", "2")
    m = colour.adaptation_matrix(src, dst)
    np.testing.assert_allclose(m @ src, dst, atol=1e-12)
    np.testing.assert_allclose(cs.chromatic_adaptation(LAB[:5] / 100, src, dst,
                                                       method="Von Kries", transform="Bradford"),
                               LAB[:5] / 100 @ m.T, atol=1e-12)


def test_srgb_encoding_matches_colour_science_and_clips():
    x = np.linspace(-0.2, 1.3, 301)
    ref = cs.cctf_encoding(np.clip(x, 0, 1), function="sRGB")
    assert np.allclose(np.asarray(colour.srgb_encode(x)), ref, atol=1e-12)
    v = np.linspace(0, 1, 101)
    assert np.allclose(np.asarray(colour.srgb_decode(v)), cs.cctf_decoding(v, function="sRGB"),
                       atol=1e-12)


def test_conversion_is_jittable_and_matches_numpy():
    with x64():
        f = jax.jit(lambda lab: colour.lab_to_display_linear(lab, "D65", "10", "srgb"))
        assert np.allclose(np.asarray(f(jnp.asarray(LAB))),
                           np.asarray(colour.lab_to_display_linear(LAB)), atol=1e-12)
        g = jax.jit(lambda lab: colour.gamut_map(lab, "D50", "2", "p3"))
        assert np.allclose(np.asarray(g(jnp.asarray(LAB[:20]))),
                           colour.gamut_map(LAB[:20], "D50", "2", "p3"), atol=1e-9)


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


def test_parsing_names_and_refusals():
    assert colour.parse_observer("10°") == colour.parse_observer("1964") == "10"
    assert colour.parse_observer("CIE 1931 2 Degree Standard Observer") == "2"
    assert colour.parse_observer(" 2 deg") == "2"
    assert colour.parse_illuminant("d65") == "D65"
    assert colour.parse_illuminant("F11") == "FL11"
    assert colour.parse_display("Display P3") == "p3"
    # every illuminant colour-science has a spectrum of is accepted
    assert set(colour.illuminants()) == set(cs.SDS_ILLUMINANTS)
    with pytest.raises(ValueError, match="known: A, B, C, D50"):
        colour.white_xyz("D93", "10")
    with pytest.raises(ValueError, match="known: 2"):
        colour.parse_observer("5")
    with pytest.raises(ValueError, match="known: srgb, p3"):
        colour.display_matrix("D65", "10", "adobe")


def test_in_display_gamut_against_colour_science():
    for ill, obs in PAIRS[:4]:
        xy = cs.XYZ_to_xy(colour.white_xyz(ill, obs))
        rgb = cs.XYZ_to_RGB(cs.Lab_to_XYZ(LAB, xy), "sRGB", illuminant=xy,
                            chromatic_adaptation_transform="Bradford")
        ref = np.all((rgb >= -1e-3) & (rgb <= 1 + 1e-3), axis=-1)
        assert np.array_equal(colour.in_display_gamut(LAB, ill, obs), ref)
    lab = np.array([[60.0, -50.0, 40.0], [60.0, -70.0, 60.0], [50.0, 70.0, -100.0],
                    [100.0, 0.0, 0.0], [101.0, 0.0, 0.0]])
    assert colour.in_display_gamut(lab).tolist() == [True, False, False, True, False]
    # the data white maps to RGB (1, 1, 1) within the rounding of the published matrix
    np.testing.assert_allclose(colour.lab_to_display_linear([100.0, 0, 0]), 1, atol=2e-4)
    assert colour.in_display_gamut(lab, display="p3").tolist() == [True, True, False, True,
                                                                    False]


def test_gamut_map_keeps_lightness_and_hue_and_lands_on_the_boundary():
    mapped = colour.gamut_map(LAB, "A", "10", "srgb")
    C0, h0 = colour.chroma_hue(LAB)
    C1, h1 = colour.chroma_hue(mapped)
    np.testing.assert_array_equal(mapped[:, 0], LAB[:, 0])
    keep = C1 > 1e-6
    np.testing.assert_allclose(((h1 - h0 + 180) % 360 - 180)[keep], 0, atol=1e-9)
    assert np.all(C1 <= C0 + 1e-12)
    displayable = (LAB[:, 0] >= 0) & (LAB[:, 0] <= 100)
    assert colour.in_display_gamut(mapped[displayable], "A", "10").all()
    inside = colour.in_display_gamut(LAB, "A", "10")
    np.testing.assert_array_equal(mapped[inside], LAB[inside])
    # mapped out-of-gamut colours sit on the boundary: 0.1 % more chroma is outside
    moved = displayable & ~inside & (C1 > 1e-3)
    nudged = np.column_stack([mapped[moved, 0], mapped[moved, 1:] * 1.01])
    assert not colour.in_display_gamut(nudged, "A", "10").any()


def test_delta_e00_sharma_reference_pairs():
    # Sharma, Wu & Dalal (2005) table 1, pairs 1, 7, 34
    lab1 = [[50.0, 2.6772, -79.7751], [50.0, 0.0, 0.0], [22.7233, 20.0904, -46.6940]]
    lab2 = [[50.0, 0.0, -82.7485], [50.0, -1.0, 2.0], [23.0331, 14.9730, -42.5619]]
    np.testing.assert_allclose(colour.delta_e00(lab1, lab2), [2.0425, 2.3669, 2.0373],
                               atol=1e-4)


def test_chroma_hue():
    C, h = colour.chroma_hue([[50.0, 3.0, 4.0], [50.0, 0.0, -2.0]])
    np.testing.assert_allclose(C, [5.0, 2.0])
    np.testing.assert_allclose(h, [np.degrees(np.arctan2(4, 3)), 270.0])


def test_delta_e00_matches_colour_science_everywhere():
    # Random pairs plus the branches of the formula: neutrals on one or both sides, pairs
    # on both sides of the a* axis (hue difference across 0/360°), equal colours.
    rng = np.random.default_rng(11)
    n = 20_000
    lab1 = np.column_stack([rng.uniform(0, 150, n), rng.uniform(-120, 120, (n, 2))])
    lab2 = lab1 + rng.normal(0, 8, lab1.shape)
    lab2[:500, 1:] = 0.0
    lab1[500:1000, 1:] = 0.0
    lab2[1000:1500] = lab1[1000:1500]
    lab2[1500:2500, 1] = lab1[1500:2500, 1]
    lab2[1500:2500, 2] = -lab1[1500:2500, 2]
    ref = cs.delta_E(lab1, lab2, method="CIE 2000")
    np.testing.assert_allclose(colour.delta_e00(lab1, lab2), ref, rtol=1e-12, atol=1e-12)
    assert np.asarray(colour.delta_e00(lab1[0], lab2[0])).shape == ()
