"""QC checks: flop index, ΔE00 and the CIELAB differences, tolerances, object-colour
solid, display gamuts, reachability and verdicts (gonio_fit.qc)."""

from __future__ import annotations

import dataclasses
import json
import math

import colour
import numpy as np
import pytest

from gonio_fit import colorimetry
from gonio_fit import qc as checks
from gonio_fit.io.document import ChannelFit, Sample
from gonio_fit.io.errors import InputError
from gonio_fit.model import control_to_coefficients

ANGLES = (15.0, 25.0, 45.0, 75.0, 110.0)


def make_sample(name, face, flop, tc, angles=ANGLES, illuminant="D65", observer="10",
                status="ok") -> Sample:
    """A sample straight from control points (rows L, a, b), data on the curve."""
    channels = {}
    for j, c in enumerate("Lab"):
        A, B, C = (float(v) for v in control_to_coefficients(face[j], flop[j], tc[j]))
        channels[c] = ChannelFit(float(face[j]), float(flop[j]), float(tc[j]), A, B, C, 0.0,
                                 status)
    s = Sample(name=name, source="test", illumination_deg=45.0, illuminant=illuminant,
               observer=observer, angles_deg=tuple(angles), lab=(), excluded_angles_deg=(),
               clamp="per-channel", channels=channels, fit_rms_delta_e00=0.0)
    lab = s.evaluate(np.array(angles))
    return dataclasses.replace(s, lab=tuple(map(tuple, lab.tolist())))


# ------------------------------------------------------------------- flop index


def test_flop_index_hand_computed():
    # L15 - L110 = 1, L45 = 1: FI = 2.69 * 1^1.11 / 1^0.86 = 2.69.
    value, status = checks.flop_index(11.0, 1.0, 10.0)
    assert value == pytest.approx(2.69, abs=1e-12)
    assert status == "ok"
    # L15 - L110 = 2, L45 = 2: FI = 2.69 * 2^1.11 / 2^0.86 = 2.69 * 2^0.25
    #                            = 2.69 * 1.189207115 = 3.198967140.
    value, _ = checks.flop_index(12.0, 2.0, 10.0)
    assert value == pytest.approx(3.198967140, abs=1e-8)
    # A blue metallic, L* 61.3 / 18.14 / 4.0:
    # 57.3^1.11 = exp(1.11 ln 57.3) = exp(1.11 * 4.048301) = exp(4.493614) = 89.4441
    #   (e^4.5 = 90.01713, e^-0.006386 = 0.993634)
    # 18.14^0.86 = exp(0.86 * 2.898119) = exp(2.492383) = 12.0900
    #   (e^2.5 = 12.18249, e^-0.007617 = 0.992412)
    # FI = 2.69 * 89.4441 / 12.0900 = 240.6046 / 12.0900 = 19.9010
    value, _ = checks.flop_index(61.3, 18.14, 4.0)
    assert value == pytest.approx(19.9010, abs=2e-4)
    assert value == pytest.approx(2.69 * 57.3**1.11 / 18.14**0.86, rel=1e-14)


def test_flop_index_reverse_and_undefined():
    # L15 < L110: the formula continued with its sign, status says so.
    value, status = checks.flop_index(10.0, 2.0, 12.0)
    assert value == pytest.approx(-3.198967140, abs=1e-8)
    assert status == "reverse_flop"
    # L15 == L110: zero, fine.
    value, status = checks.flop_index(30.0, 30.0, 30.0)
    assert value == 0.0 and status == "ok"
    # L45 <= 0: undefined (NaN), never a division error.
    for L45 in (0.0, -1.0):
        value, status = checks.flop_index(40.0, L45, 10.0)
        assert math.isnan(value) and status == "undefined"
    # Vectorised.
    v, s = checks.flop_index([11.0, 10.0, 40.0], [1.0, 2.0, 0.0], [10.0, 12.0, 10.0])
    assert v.shape == (3,) and list(s) == ["ok", "reverse_flop", "undefined"]


def test_metallic_indices_from_curve():
    # L: face 100, flop 10, tc 100 -> L(t) = 10 + 90 (1 - t/100)^2:
    # L15 = 10 + 90 * 0.85^2 = 75.025, L45 = 10 + 90 * 0.55^2 = 37.225, L110 = 10.
    s = make_sample("m", face=(100.0, 3.0, 4.0), flop=(10.0, -6.0, 8.0), tc=(100.0, 60.0, 80.0))
    ind = checks.metallic_indices(s)
    assert (ind.L15, ind.L45, ind.L110) == pytest.approx((75.025, 37.225, 10.0), abs=1e-9)
    assert ind.flop_index == pytest.approx(2.69 * 65.025**1.11 / 37.225**0.86, rel=1e-12)
    assert ind.travel_deg == {"L": 100.0, "a": 60.0, "b": 80.0}
    # face a, b = 3, 4: C = 5, h = atan2(4, 3) = 53.1301°; flop -6, 8: C = 10, h = 126.8699°.
    assert ind.face["C"] == pytest.approx(5.0) and ind.face["h"] == pytest.approx(53.130102)
    assert ind.flop["C"] == pytest.approx(10.0) and ind.flop["h"] == pytest.approx(126.869898)
    C, h = colour.Lab_to_LCHab(np.array([100.0, 3.0, 4.0]))[1:]
    assert (ind.face["C"], ind.face["h"]) == pytest.approx((C, h))


# ------------------------------------------------------------ colour differences


def test_delta_e00_hand_computed_neutral():
    # Neutrals: a' = a = 0, C' = 0, so only the lightness term remains.
    # L-bar = 55, S_L = 1 + 0.015 (55 - 50)^2 / sqrt(20 + (55 - 50)^2)
    #             = 1 + 0.375 / sqrt(45) = 1 + 0.375 / 6.7082039 = 1.0559017
    # dE00 = dL / S_L = 10 / 1.0559017 = 9.470579
    de = checks.delta_e00([50.0, 0.0, 0.0], [60.0, 0.0, 0.0])
    assert de == pytest.approx(9.470579, abs=1e-6)


def test_delta_e00_sharma_reference_pairs():
    # Sharma, Wu & Dalal (2005) test data, pairs 1, 7 and 17.
    lab1 = np.array([[50.0, 2.6772, -79.7751], [50.0, 0.0, 0.0], [50.0, 2.5, 0.0]])
    lab2 = np.array([[50.0, 0.0, -82.7485], [50.0, -1.0, 2.0], [73.0, 25.0, -18.0]])
    np.testing.assert_allclose(checks.delta_e00(lab1, lab2), [2.0425, 2.3669, 27.1492],
                               atol=1e-4)


def test_lab_differences_hand_computed():
    # Trial (50, 10, 0), standard (50, 0, 10): C* 10 both, hue 0° vs 90°, dh = -90°:
    # dH = 2 sqrt(10 * 10) sin(-45°) = -14.142136.
    dL, dC, dH = checks.lab_differences([50.0, 10.0, 0.0], [50.0, 0.0, 10.0])
    assert (dL, dC) == (0.0, 0.0)
    assert dH == pytest.approx(-14.142136, abs=1e-6)
    # dE*ab^2 = dL^2 + dC^2 + dH^2 (CIE 15:2004), on random pairs.
    rng = np.random.default_rng(3)
    t = rng.uniform([20, -60, -60], [90, 60, 60], (50, 3))
    s = t + rng.normal(0, 3, (50, 3))
    dL, dC, dH = checks.lab_differences(t, s)
    np.testing.assert_allclose(dL**2 + dC**2 + dH**2, np.sum((t - s) ** 2, axis=1), rtol=1e-10)
    # Hue wraps across 0°: 350° vs 10° is a 20° change, not 340°.
    _, _, dH = checks.lab_differences([50, 10 * np.cos(np.radians(10)),
                                       10 * np.sin(np.radians(10))],
                                      [50, 10 * np.cos(np.radians(350)),
                                       10 * np.sin(np.radians(350))])
    assert dH == pytest.approx(2 * 10 * np.sin(np.radians(10)))


def test_compare_against_colour_science():
    std = make_sample("std", face=(90.0, -3.0, -25.0), flop=(8.0, -2.0, -20.0),
                      tc=(70.0, 120.0, 100.0))
    trial = make_sample("trial", face=(91.0, -3.5, -24.0), flop=(8.5, -2.0, -21.0),
                        tc=(72.0, 120.0, 100.0))
    cmp = checks.compare(trial, std)
    np.testing.assert_array_equal(cmp.angles_deg, ANGLES)
    ref = colour.delta_E(trial.evaluate(np.array(ANGLES)), std.evaluate(np.array(ANGLES)),
                         method="CIE 2000")
    np.testing.assert_allclose(cmp.delta_e00, ref, rtol=1e-12)
    np.testing.assert_allclose(cmp.tolerance, [1.5, 1.2, 1.0, 1.2, 1.5])
    np.testing.assert_array_equal(cmp.passed, cmp.delta_e00 <= cmp.tolerance)
    same = checks.compare(std, std)
    assert same.all_pass and np.all(same.delta_e00 == 0)
    with pytest.raises(ValueError, match="not comparable"):
        checks.compare(trial, dataclasses.replace(std, observer="2"))


def test_compare_at_unmeasured_tolerance_angles_uses_the_measured_curve():
    """A tolerance angle the instrument did not measure (35°) is compared on the
    measured curves (the monotone Hermite through the readings), the measured angles
    on the fitted curves as before."""
    from gonio_fit.measured import measured_curve

    std = make_sample("std", face=(90.0, -3.0, -25.0), flop=(8.0, -2.0, -20.0),
                      tc=(70.0, 120.0, 100.0))
    # Readings off the model, so the measured curve and the fit differ between readings.
    lab = np.array(std.lab) + np.array([[0.0, 0, 0], [2.0, 0.5, -0.5], [0, 0, 0],
                                        [-1.0, 0, 0.3], [0, 0, 0]])
    trial = dataclasses.replace(std, name="trial", lab=tuple(map(tuple, lab.tolist())))
    tol = checks.parse_tolerance("15:1.5,35:1.1,45:1.0,110:1.5,150:2")
    cmp = checks.compare(trial, std, tol)
    np.testing.assert_array_equal(cmp.angles_deg, [15, 25, 35, 45, 75, 110])  # not 150°
    at = np.array([35.0])
    want = colour.delta_E(measured_curve(trial)(at), measured_curve(std)(at), method="CIE 2000")
    assert cmp.delta_e00[2] == pytest.approx(float(want[0]), rel=1e-12)
    fitted = colour.delta_E(trial.evaluate(at), std.evaluate(at), method="CIE 2000")
    assert abs(float(want[0]) - float(fitted[0])) > 1e-3  # the two curves do differ there
    ref = colour.delta_E(trial.evaluate(np.array(ANGLES)), std.evaluate(np.array(ANGLES)),
                         method="CIE 2000")
    np.testing.assert_allclose(cmp.delta_e00[[0, 1, 3, 4, 5]], ref, rtol=1e-12)


# --------------------------------------------------------------------- tolerances


def test_tolerance_table_interpolates_and_holds():
    tol = checks.parse_tolerance("15:1.5,45:1.0")
    np.testing.assert_allclose(tol.at([0, 15, 30, 45, 110]), [1.5, 1.5, 1.25, 1.0, 1.0])
    assert checks.parse_tolerance("0.8").at([15, 110]).tolist() == [0.8, 0.8]
    default = checks.parse_tolerance(None)
    assert default.table == checks.DEFAULT_TOLERANCE_DE00
    assert default.at(60.0) == pytest.approx(1.1)  # halfway between 45°: 1.0 and 75°: 1.2


@pytest.mark.parametrize("doc, key, text", [
    ({"schema": "gonio-fit.tolerance", "version": 1, "delta_e00": {"15": "x"}},
     "delta_e00.15", "not of type 'number'"),
    ({"schema": "gonio-fit.tolerance", "version": 1, "delta_e00": {"15": -1}},
     "delta_e00.15", "less than or equal to the minimum"),
    ({"schema": "gonio-fit.tolerance", "version": 1, "delta_e00": {"fifteen": 1}},
     "delta_e00.fifteen", "not a number"),
    ({"schema": "gonio-fit.tolerance", "version": 1, "delta_e00": {}}, "delta_e00",
     "non-empty"),
    ({"schema": "gonio-fit.tolerance", "version": 1, "delta_e00": {"15": 1, "15.0": 2}},
     "delta_e00", "twice"),
    ({"schema": "gonio-fit.tolerance", "version": 1}, "[delta_e00]", "missing key 'delta_e00'"),
    ({"schema": "something", "version": 1, "delta_e00": {"15": 1}}, "[schema]",
     "expected 'gonio-fit.tolerance'"),
    ({"schema": "gonio-fit.tolerance", "version": 2, "delta_e00": {"15": 1}}, "[version]",
     "expected 1"),
    ([1, 2], "bad.json", "not of type 'object'"),
])
def test_tolerance_file_errors_name_the_key(tmp_path, doc, key, text):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(InputError) as info:
        checks.parse_tolerance(str(bad))
    message = str(info.value)
    assert "bad.json" in message and key in message and text in message, message


def test_tolerance_file_and_spec_errors(tmp_path):
    good = tmp_path / "tol.json"
    good.write_text(json.dumps({"schema": "gonio-fit.tolerance", "version": 1,
                                "delta_e00": {"45": 1.0, "15": 2.0}}))
    assert checks.parse_tolerance(str(good)).table == ((15.0, 2.0), (45.0, 1.0))
    # the schema itself is valid JSON Schema (checked by jsonschema's meta-schema)
    import jsonschema

    jsonschema.Draft202012Validator.check_schema(checks.tolerances.tolerance_schema())
    for spec in ("abc", "15:", "15:-1", "15:nan"):
        with pytest.raises(InputError, match="tolerance"):
            checks.parse_tolerance(spec)


# ----------------------------------------------------------------- plausibility


def test_object_colour_solid_agrees_with_macadam_limits():
    # Where colour-science's MacAdam table applies (2° observer, Y 0.1..0.95): points
    # 10 % inside / outside the tabulated limit at Y = 0.3 and 0.6, along lines from white.
    table = colour.volume.OPTIMAL_COLOUR_STIMULI_ILLUMINANTS["D65"]
    white = np.asarray(colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])
    for Y in (30.0, 60.0):
        ring = table[table[:, 2] == Y]
        for scale, expected in ((0.9, True), (1.1, False)):
            xy = white + scale * (ring[:, :2] - white)
            xyY = np.column_stack([xy, np.full(len(xy), Y / 100)])
            assert np.all(colour.is_within_macadam_limits(xyY, "D65") == expected)
            lab = colour.XYZ_to_Lab(colour.xyY_to_XYZ(xyY), white)
            assert np.all(colorimetry.inside_object_colour_solid(lab, "D65", "2") == expected)


def test_object_colour_solid_dark_colours_against_linear_programme():
    # Below Y = 0.1 the MacAdam table says nothing; decide independently: is there a
    # reflectance r in [0, 1]^n (1 nm) with M r = XYZ? (scipy linprog feasibility)
    from scipy.optimize import linprog

    shape = colour.SpectralShape(360, 830, 1)
    cmfs = colour.MSDS_CMFS["CIE 1964 10 Degree Standard Observer"].copy().align(shape)
    sd = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    M = (cmfs.values * sd.values[:, None]).T
    M /= M[1].sum()
    white = colour.CCS_ILLUMINANTS["CIE 1964 10 Degree Standard Observer"]["D65"]
    labs = np.array([[4.0, -2.0, -28.0], [4.0, -2.0, -20.0], [7.0, -2.0, -28.0],
                     [5.0, 0.0, -60.0], [40.0, 90.0, 0.0], [19.0, -2.0, -28.0]])
    ours = colorimetry.inside_object_colour_solid(labs, "D65", "10")
    for lab, inside in zip(labs, ours, strict=True):
        xyz = colour.Lab_to_XYZ(lab, white)
        feasible = linprog(np.zeros(M.shape[1]), A_eq=M, b_eq=xyz, bounds=(0, 1),
                           method="highs").status == 0
        assert inside == feasible, lab
    assert list(ours) == [False, True, True, False, False, True]


def test_object_colour_solid_white_and_black():
    inside = colorimetry.inside_object_colour_solid(
        np.array([[100.0, 0, 0], [100.5, 0, 0], [0.5, 0, 0], [50, 0, 0]]), "D65", "10")
    assert list(inside) == [True, False, True, True]
    with pytest.raises(ValueError, match="illuminant"):
        colorimetry.inside_object_colour_solid([50.0, 0, 0], "XYZ123", "10")


def test_plausibility_counts_only_25_to_110():
    # Bright face (L* 126 at 15°, 106 at 20°: outside, only reported); plausible from 25°
    # (L* 30 + 170 (1 - 25/60)^2 = 87.8).
    s = make_sample("silver", face=(200.0, 0.0, -1.0), flop=(30.0, 0.0, -1.0),
                    tc=(60.0, 60.0, 60.0))
    p = checks.plausibility(s)
    assert p.solid_status == "ok"
    assert len(p.outside_counted) == 0
    np.testing.assert_array_equal(p.outside_near_specular, [15.0, 20.0])
    result = checks.check_sample(s)
    assert not any("object-colour" in r for r in result.reasons)
    assert any("near specular" in n for n in result.notes)


def test_negative_lightness_fails():
    s = make_sample("bad", face=(40.0, 0.0, 0.0), flop=(-3.0, 0.0, 0.0), tc=(80.0, 80.0, 80.0))
    assert checks.plausibility(s).L_min == -3.0
    result = checks.check_sample(s)
    assert result.verdict == "fail"
    assert any("below 0" in r for r in result.reasons)


# ------------------------------------------------------------------- reachability


def test_curve_difference_is_rms_delta_e00():
    a = make_sample("a", face=(80.0, 10.0, 5.0), flop=(20.0, 5.0, 2.0), tc=(70.0, 70.0, 70.0))
    b = make_sample("b", face=(82.0, 9.0, 6.0), flop=(21.0, 5.0, 2.0), tc=(75.0, 70.0, 70.0))
    angles = np.array(checks.REACH_ANGLES_DEG)
    de = colour.delta_E(a.evaluate(angles), b.evaluate(angles), method="CIE 2000")
    assert checks.curve_difference(a, b) == pytest.approx(np.sqrt(np.mean(de**2)), rel=1e-12)
    assert checks.curve_difference(a, b) == pytest.approx(checks.curve_difference(b, a))
    near = checks.nearest(a, [b, a, dataclasses.replace(a, name="other space", observer="2")],
                          k=5)
    assert [n.name for n in near] == ["a", "b"]
    assert near[0].difference == 0.0


def test_bundled_library_and_verdicts():
    library = checks.bundled_library()
    names = [p.name for p in __import__("gonio_fit.testing.samples", fromlist=["PANELS"]).PANELS]
    assert [s.name for s in library] == names + names
    assert [s.illumination_deg for s in library] == [45.0] * 7 + [15.0] * 7
    demo = [checks.demo_library()]
    assert demo[0].label == "demo library"
    shift = next(s for s in library if s.name == "Green-Purple Shift")
    assert all(shift.channels[c].status == "ok" for c in "Lab")
    # A batch a little off the standard: within tolerance, near a library paint -> pass.
    cp = shift.control_points()
    near = make_sample("batch", face=cp[:, 0] + [0.3, 0, 0], flop=cp[:, 1] + [0.2, 0, 0],
                       tc=cp[:, 2])
    ok = checks.check_sample(near, standard=shift, library=demo)
    assert ok.verdict == "pass", ok.reasons
    assert ok.nearest[0].name == "Green-Purple Shift" and ok.nearest[0].difference < 1.0
    assert ok.nearest[0].illumination_deg == 45.0 and ok.nearest[0].library == "demo library"
    # Far off: fails its tolerance at every angle.
    far = make_sample("far", face=cp[:, 0] + [6, 0, 0], flop=cp[:, 1] + [4, 0, 0], tc=cp[:, 2])
    bad = checks.check_sample(far, standard=shift)
    assert bad.verdict == "fail" and not bad.comparison.passed.any()
    assert bad.reasons[0].startswith("fail: out of tolerance")
    # Reverse flop and a far-away design: warnings, with reasons.
    odd = make_sample("odd", face=(20.0, 60.0, 0.0), flop=(40.0, 60.0, 0.0),
                      tc=(90.0, 90.0, 90.0))
    warned = checks.check_sample(odd, library=demo)
    assert warned.verdict == "warn"
    assert any("reverse flop" in r for r in warned.reasons)
    assert any("unreachable" in r and "demo library" in r and "45° illumination" in r
               for r in warned.reasons)
    # without a library, reachability is not checked (a note, not a warning)
    plain = checks.check_sample(odd)
    assert plain.nearest == [] and not any("unreachable" in r for r in plain.reasons)
    assert any("reachability not checked" in n for n in plain.notes)
    payload = warned.to_json()
    for key in ("name", "flop_index", "per_angle", "in_object_colour_solid", "nearest",
                "verdict", "reasons"):
        assert key in payload
    json.dumps(payload, allow_nan=False)


def test_bundled_samples_are_physically_plausible():
    # The generator lowers metallic chroma with lightness so that every bundled panel's
    # fitted curve stays inside the object-colour solid from 25° to 110°.
    for sample in checks.bundled_library():
        result = checks.check_sample(sample, standard=sample)
        assert result.comparison.all_pass
        reasons = result.reasons
        assert not any("object-colour solid" in r for r in reasons), (sample.name, reasons)


def test_dark_saturated_flop_is_outside_the_solid():
    # L* 5 with b* -30 needs reflectance above 1 in the blue: no real paint shows it.
    dark = make_sample("too blue", face=(60.0, -3.0, -28.0), flop=(5.0, -1.5, -30.0),
                       tc=(70.0, 120.0, 100.0))
    result = checks.check_sample(dark)
    assert result.verdict == "fail"
    assert any("object-colour solid" in r and "110°" in r for r in result.reasons)


# ------------------------------------------------------ illumination geometry (issue 15)


def test_standard_curve_of_the_same_illumination_only():
    std45 = make_sample("std", face=(90.0, -3.0, -25.0), flop=(8.0, -2.0, -20.0),
                        tc=(70.0, 120.0, 100.0))
    # the same panel under 15° illumination: another curve, measured at 15, 45, 80°
    std15 = dataclasses.replace(
        make_sample("std", face=(80.0, -3.0, -25.0), flop=(10.0, -2.0, -20.0),
                    tc=(60.0, 120.0, 100.0), angles=(15.0, 45.0, 80.0)),
        illumination_deg=15.0)
    curves = [std45, std15]
    for curve in curves:  # the standard passes against itself under both illuminations
        result = checks.check_sample(curve, standard=curves)
        assert result.standard is curve and result.comparison.all_pass, result.reasons
        assert result.comparison.illumination_deg == curve.illumination_deg
    # angles both were measured at: the 15° curve only at 15, 45, 80°
    trial15 = dataclasses.replace(std15, name="trial")
    cmp = checks.check_sample(trial15, standard=curves).comparison
    np.testing.assert_array_equal(cmp.angles_deg, [15.0, 45.0, 80.0])
    assert all(row["illumination_deg"] == 15.0 for row in cmp.to_json())
    # across illuminations: never compared, and said so
    with pytest.raises(ValueError, match="not comparable"):
        checks.compare(std15, std45)
    alone = checks.check_sample(trial15, standard=[std45])
    assert alone.comparison is None and alone.verdict == "warn"
    assert any("no curve of the standard 'std' under 15° illumination" in r
               and "45° illumination" in r for r in alone.reasons)


def test_bundled_standard_passes_against_itself_under_both_illuminations():
    library = checks.bundled_library()
    for name in ("Blue Metallic", "White Pearl"):
        curves = [s for s in library if s.name == name]
        assert sorted(c.illumination_deg for c in curves) == [15.0, 45.0]
        for c in curves:
            result = checks.check_sample(c, standard=curves)
            assert result.comparison.all_pass and np.all(result.comparison.delta_e00 == 0)
            assert result.standard.illumination_deg == c.illumination_deg
            others = [s for s in library if s.name != name and
                      s.illumination_deg == c.illumination_deg]
            assert checks.check_sample(others[0], standard=curves).standard is c


def test_texture_difference_to_the_standard():
    s = make_sample("s", face=(80.0, 10.0, 5.0), flop=(20.0, 5.0, 2.0), tc=(70.0, 70.0, 70.0))
    std = dataclasses.replace(s, extra={"texture": {"45as15": {"sparkle_grade": 4.0,
                                                                "sparkle_area": 10.0},
                                                     "all": {"graininess": 3.0}}})
    trial = dataclasses.replace(s, extra={"texture": {"45as15": {"sparkle_grade": 4.5},
                                                       "all": {"graininess": 2.5}}})
    assert checks.texture_difference(trial, std) == {"45as15": {"sparkle_grade": 0.5},
                                                     "all": {"graininess": -0.5}}
    payload = checks.check_sample(trial, standard=std).to_json()
    assert payload["texture_difference"] == {"45as15": {"sparkle_grade": 0.5},
                                             "all": {"graininess": -0.5}}
