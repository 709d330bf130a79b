"""Design state of the viewer (gonio_fit.viewer.design), tested without Qt."""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest
from gonio_fit.viewer import design as D

from gonio_fit import fit_one
from gonio_fit.io import document

ANGLES = (15.0, 25.0, 45.0, 75.0, 110.0)
# A red metallic: L* falls steeply, chroma falls, hue slightly turns.
RED = np.array([[70.0, 12.0, 60.0], [45.0, 28.0, 95.0], [24.0, 18.0, 110.0]])


def red(**kw) -> D.Design:
    return D.design_from_control("red", RED, ANGLES, **kw)


def distance(x: D.Design, y: D.Design) -> float:
    return float(
        np.abs(x.control_points() - y.control_points()).sum() + abs(x.gloss_gu - y.gloss_gu)
    )


def pairwise(points: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.norm(p - q) for p, q in itertools.combinations(points, 2)])


def test_design_module_imports_no_qt():
    # In a fresh interpreter: pytest-qt has already loaded Qt into this one.
    code = (
        "import sys, gonio_fit.viewer.design; "
        "bad = [m for m in ('PySide6', 'pyqtgraph', 'moderngl') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_opening_the_bundled_designs_loads_no_heavy_library():
    """What ``gonio view`` does before its window: read the designs, and the second time
    prepare the illuminant switch, from the value cache: no JAX (seconds), no
    scipy.interpolate (0.8 s), no colour-science (the Bradford matrices are cached)."""
    code = (
        "import sys, gonio_fit.viewer.design as D; D.load_designs_any(None); "
        "D.prepare_illuminants(('10', '2'), ('D65',)); "
        "print(sorted(m for m in ('jax', 'scipy.interpolate', 'colour') if m in sys.modules))"
    )
    runs = [subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                           text=True).stdout.strip() for _ in range(2)]
    assert runs[1] == "[]", runs


def test_three_representations_in_sync():
    d = red()
    lab = d.lab_array()
    # data points lie on the curve of the control points
    np.testing.assert_allclose(lab, d.curve(ANGLES), atol=1e-12)
    np.testing.assert_allclose(d.control_points(), RED)
    # coefficients reproduce the curve (paper eq. 1-3), below the apex
    A, B, C = d.coefficients().T
    t = np.array(ANGLES)[:, None]
    q = A * np.minimum(t, RED[:, 2]) ** 2 + B * np.minimum(t, RED[:, 2]) + C
    np.testing.assert_allclose(q, lab, atol=1e-9)
    assert d.status == ("ok", "ok", "ok")


def test_move_point_refits_with_exact_fitter():
    d = red()
    moved = D.move_point(d, 1, 0, 50.0)
    assert moved.lab_array()[1, 0] == 50.0
    np.testing.assert_array_equal(moved.lab_array()[[0, 2, 3, 4]], d.lab_array()[[0, 2, 3, 4]])
    expected = fit_one(np.array(ANGLES), moved.lab_array().T)
    np.testing.assert_allclose(moved.control_points()[:, 0], expected.face)
    np.testing.assert_allclose(moved.control_points()[:, 2], expected.theta_c_deg)
    assert not np.allclose(moved.control_points()[0], d.control_points()[0])
    assert moved.kind == "designed"
    # the original is untouched (immutable states)
    np.testing.assert_allclose(d.control_points(), RED)


def test_move_point_ab_and_clamping():
    d = red()
    m = D.move_point_ab(d, 0, 30.0, 40.0)
    np.testing.assert_allclose(m.lab_array()[0], [d.lab_array()[0, 0], 30.0, 40.0])
    assert "lab_clamped" not in m.flags
    far = D.move_point(d, 0, 0, 1e6)
    assert far.lab_array()[0, 0] == D.L_MAX and "lab_clamped" in far.flags
    neg = D.move_point(d, 0, 0, -5.0)
    assert neg.lab_array()[0, 0] == 0.0 and "lab_clamped" in neg.flags
    nan = D.move_point(d, 0, 1, float("nan"))
    assert np.all(np.isfinite(nan.control_points()))


def test_hsb_rotation_keeps_spacing():
    d = red()
    ab = d.lab_array()[:, 1:]
    r = D.hsb_transform(d, hue_deg=90.0)
    ab_r = r.lab_array()[:, 1:]
    np.testing.assert_allclose(pairwise(ab_r), pairwise(ab), rtol=1e-12)
    # a quarter turn: (a, b) -> (-b, a)
    np.testing.assert_allclose(ab_r, np.stack([-ab[:, 1], ab[:, 0]], 1), atol=1e-12)
    np.testing.assert_allclose(r.lab_array()[:, 0], d.lab_array()[:, 0])
    # saturation scales distances by the same factor (their ratios are kept)
    s = D.hsb_transform(d, saturation=1.5)
    np.testing.assert_allclose(pairwise(s.lab_array()[:, 1:]), 1.5 * pairwise(ab), rtol=1e-12)
    # brightness shifts every L* equally
    b = D.shift_lightness(d, 7.0)
    np.testing.assert_allclose(b.lab_array()[:, 0], d.lab_array()[:, 0] + 7.0)


def test_hsb_handle_drag():
    d = red()
    a0, b0, L0 = D.hsb_handle(d)
    np.testing.assert_allclose([a0, b0, L0], d.lab_array().mean(0)[[1, 2, 0]])
    # drag the handle a quarter turn and twice as far out
    h = np.arctan2(b0, a0) + np.pi / 2
    c = 2 * np.hypot(a0, b0)
    m = D.move_hsb_handle(d, c * np.cos(h), c * np.sin(h))
    a1, b1, _ = D.hsb_handle(m)
    np.testing.assert_allclose([a1, b1], [c * np.cos(h), c * np.sin(h)], atol=1e-9)
    np.testing.assert_allclose(pairwise(m.lab_array()[:, 1:]), 2 * pairwise(d.lab_array()[:, 1:]))


def test_hsb_handle_on_neutral_colour_translates():
    grey = D.design_from_control("grey", [[80, 30, 50], [0, 0, 40], [0, 0, 40]], ANGLES)
    m = D.move_hsb_handle(grey, 10.0, -5.0)
    np.testing.assert_allclose(m.lab_array()[:, 1:], np.tile([10.0, -5.0], (5, 1)), atol=1e-12)
    assert "neutral_hue" in m.flags


def test_face_flop_arrow_regenerates_data_points():
    d = red()
    f = D.set_face_ab(d, -20.0, 30.0)
    np.testing.assert_allclose(f.control_points()[1:, 0], [-20.0, 30.0])
    np.testing.assert_allclose(f.control_points()[1:, 1], RED[1:, 1])
    np.testing.assert_allclose(f.lab_array(), f.curve(ANGLES), atol=1e-12)
    t = D.set_flop_ab(d, 5.0, -6.0)
    np.testing.assert_allclose(t.control_points()[1:, 1], [5.0, -6.0])
    np.testing.assert_allclose(t.control_points()[1:, 0], RED[1:, 0])
    w = D.move_arrow(d, 3.0, -4.0)
    np.testing.assert_allclose(w.control_points()[1:, :2], RED[1:, :2] + [[3.0, 3.0], [-4, -4]])
    np.testing.assert_allclose(w.control_points()[:, 2], RED[:, 2])


def test_set_control_and_travel():
    d = red()
    c = D.set_control(d, 0, theta_c_deg=40.0)
    assert c.control_points()[0, 2] == 40.0
    np.testing.assert_allclose(c.lab_array()[:, 0], c.curve(ANGLES)[:, 0])
    # the exact fit of regenerated points returns the control points
    back = fit_one(np.array(ANGLES), c.lab_array().T)
    np.testing.assert_allclose(back.theta_c_deg, c.control_points()[:, 2], rtol=1e-6)
    t = D.set_travel(d, 50.0)
    np.testing.assert_allclose(t.control_points()[:, 2], 50.0)


@pytest.mark.parametrize("tc", [0.0, -30.0, 250.0, float("inf")])
def test_degenerate_travel_is_clamped_and_flagged(tc):
    d = D.set_control(red(), 0, theta_c_deg=tc)
    got = d.control_points()[0, 2]
    assert D.TRAVEL_MIN_DEG <= got <= D.TRAVEL_MAX_DEG
    if np.isfinite(tc):
        assert "travel_clamped" in d.flags
    assert np.all(np.isfinite(d.lab_array()))
    assert any("travel" in m for m in d.messages()) or not np.isfinite(tc)


def test_face_equals_flop_flagged_and_flat():
    d = D.set_face_ab(red(), RED[1, 1], RED[2, 1])
    assert "face_equals_flop" in d.flags
    assert d.status[1:] == ("flat", "flat")
    assert "a*" in " ".join(d.messages())
    np.testing.assert_allclose(d.lab_array()[:, 1], RED[1, 1])
    # refitting the flat data is fine too
    m = D.move_point(d, 0, 0, 60.0)
    assert np.all(np.isfinite(m.control_points()))


def test_out_of_gamut_flag_is_the_one_gamut_test():
    inside = D.design_from_control("grey", [[60, 40, 50], [0, 0, 40], [0, 0, 40]], ANGLES)
    assert "out_of_gamut" not in inside.flags
    vivid = D.design_from_control("g", [[50, 40, 50], [-120, -100, 40], [0, 0, 40]], ANGLES)
    assert "out_of_gamut" in vivid.flags
    # The flag names exactly the angles the shared test puts outside
    outside = ~D.in_display_gamut(vivid.curve(D.GAMUT_ANGLES_DEG), "D65", "10")
    assert outside.all() and "0–110°" in " ".join(vivid.messages())
    bright = D.design_from_control("face", [[130, 40, 60], [0, 0, 40], [0, 0, 40]], ANGLES)
    over = D.GAMUT_ANGLES_DEG[~D.in_display_gamut(bright.curve(D.GAMUT_ANGLES_DEG), "D65", "10")]
    assert over.tolist() == [0.0, 5.0, 10.0]  # only the over-bright face angles
    assert f"0–{over.max():g}°" in " ".join(bright.messages())


def test_gamut_test_against_colour_science():
    """Independent reference: colour-science's Lab -> sRGB (Bradford) within [0, 1]."""
    import colour

    rng = np.random.default_rng(3)
    lab = np.column_stack([rng.uniform(5, 98, 400), rng.uniform(-90, 90, (400, 2))])
    white = colour.CCS_ILLUMINANTS["CIE 1964 10 Degree Standard Observer"]["D65"]
    rgb = colour.XYZ_to_RGB(colour.Lab_to_XYZ(lab, white), "sRGB", illuminant=white,
                            chromatic_adaptation_transform="Bradford", apply_cctf_encoding=False)
    margin = np.min(np.minimum(rgb, 1 - rgb), axis=-1)
    clear = np.abs(margin) > 5e-3  # away from the edge, where rounding cannot matter
    got = D.in_display_gamut(lab, "D65", "10")
    np.testing.assert_array_equal(got[clear], (margin >= 0)[clear])


def test_gloss_clamped():
    d = red()
    assert D.set_gloss(d, 30.0).gloss_gu == 30.0
    g = D.set_gloss(d, 140.0)
    assert g.gloss_gu == 100.0 and "gloss_clamped" in g.flags
    assert D.set_gloss(d, -1.0).gloss_gu == 0.0
    assert "gloss_clamped" not in D.set_gloss(g, 50.0).flags


@pytest.mark.parametrize("category", D.VARIATION_CATEGORIES)
def test_variations_grid(category):
    d = red(gloss_gu=50.0)
    grid = D.variations(d, category)
    cells = {(v.row, v.col) for v in grid}
    assert len(cells) == len(grid)
    rows, cols = D.grid_shape(category)
    assert all(0 <= v.row < rows and 0 <= v.col < cols for v in grid)
    current = [v for v in grid if v.is_current]
    # the current design once, in the centre
    assert len(current) == 1 and (current[0].row, current[0].col) == (rows // 2, cols // 2)
    assert current[0].design == d and current[0].caption() == "current"
    others = [v for v in grid if not v.is_current]
    assert len(others) == (14 if category != "travel_gloss" else 8)
    assert all(v.design != d for v in others)
    assert len(set(others_designs := [v.design for v in others])) == len(others_designs)
    # a bigger ΔE00 step moves further from the current design
    big = D.variations(d, category, D.VariationSteps(delta_e00=6.0))
    for v, w in zip(grid, big, strict=True):
        assert (v.row, v.col) == (w.row, w.col)
        if not v.is_current and v.delta_e00 > 0:
            assert distance(w.design, d) > distance(v.design, d)


def test_variation_steps_are_in_delta_e00():
    """Every colour tile is the asked ΔE00 from the current design (largest over
    15-110°, colour-science's CIEDE2000 recomputed here), on a dark red and a pale pearl."""
    import colour

    pearl = D.design_from_control(
        "pearl", np.array([[92.0, 80.0, 50.0], [-1.0, 1.5, 40.0], [4.0, -2.0, 45.0]]), ANGLES)
    for d in (red(gloss_gu=50.0), pearl):
        for category in ("face", "flop", "travel_gloss"):
            for v in D.variations(d, category, D.VariationSteps(delta_e00=2.5)):
                if v.is_current or not v.delta_e00:
                    continue
                de = colour.delta_E(v.design.curve(ANGLES), d.curve(ANGLES), method="CIE 2000")
                assert np.max(de) == pytest.approx(v.delta_e00, abs=1e-9)
                assert v.delta_e00 == pytest.approx(2.5, rel=0.05), (category, v.label)
                assert f"ΔE00 {v.delta_e00:.1f}" in v.caption()


def test_variation_contents():
    d = red(gloss_gu=50.0)
    s = D.VariationSteps(delta_e00=3.0, gloss_gu=10.0)
    face = {(v.row, v.col): v for v in D.variations(d, "face", s)}
    redder = face[(1, 3)].design
    assert redder.control_points()[1, 0] > RED[1, 0]
    np.testing.assert_allclose(redder.control_points()[2, 0], RED[2, 0])
    np.testing.assert_allclose(redder.control_points()[1:, 1], RED[1:, 1])
    assert "redder" in face[(1, 3)].label
    assert face[(0, 0)].design.control_points()[0, 0] > RED[0, 0]  # lighter
    assert face[(2, 0)].design.control_points()[0, 0] < RED[0, 0]  # darker
    C = lambda x: np.hypot(*x.control_points()[1:, 0])  # noqa: E731
    assert C(face[(0, 4)].design) > C(d) > C(face[(2, 4)].design)
    flop = {(v.row, v.col): v for v in D.variations(d, "flop", s)}
    assert flop[(0, 2)].design.control_points()[2, 1] > RED[2, 1]  # yellower flop
    np.testing.assert_allclose(flop[(0, 2)].design.control_points()[:, 0], RED[:, 0])
    tg = {(v.row, v.col): v for v in D.variations(d, "travel_gloss", s)}
    assert np.all(tg[(1, 2)].design.control_points()[:, 2] > RED[:, 2])
    assert tg[(0, 1)].design.gloss_gu == 60.0 and tg[(2, 1)].design.gloss_gu == 40.0
    assert "+10 GU" in tg[(0, 1)].caption()
    with pytest.raises(ValueError):
        D.variations(d, "nope")


def test_history_undo_redo():
    d0 = red()
    h = D.History(d0)
    assert not h.can_undo
    d1 = D.set_gloss(d0, 20.0)
    d2 = D.set_travel(d1, 60.0)
    h = h.commit(d1).commit(d2)
    assert h.commit(d2) is h
    assert h.undo().present == d1 and h.undo().undo().present == d0
    assert h.undo().undo().undo().present == d0
    assert h.undo().redo().present == d2
    # a new edit after undo drops the redo branch
    h2 = h.undo().commit(D.set_gloss(d1, 70.0))
    assert not h2.can_redo and h2.undo().present == d1


def test_save_load_roundtrip(tmp_path):
    d = D.set_gloss(D.set_face_ab(red(), -10.0, 20.0), 42.0)
    path = tmp_path / "design.json"
    D.save_designs(path, [d])
    raw = document.load(path)
    assert raw[0].extra["kind"] == "designed" and raw[0].extra["gloss_gu"] == 42.0
    assert raw[0].fit_rms_delta_e00 == pytest.approx(0.0, abs=1e-9)
    back = D.load_designs(path)[0]
    np.testing.assert_array_equal(back.control_points(), d.control_points())
    np.testing.assert_array_equal(back.lab_array(), d.lab_array())
    assert back.gloss_gu == 42.0 and back.kind == "designed"


def test_measured_sample_to_design_keeps_document_fit():
    angles = np.array([-15.0, 15, 15, 25, 25, 45, 45, 75, 75, 110, 110])
    truth = D.design_from_control("x", RED, ANGLES)
    lab = np.concatenate([[[80.0, 20.0, 20.0]], np.repeat(truth.lab_array(), 2, axis=0)])
    lab[1::2] += 0.3
    lab[2::2] -= 0.3
    result = fit_one(angles[1:], lab[1:].T)
    s = document.sample_from_fit(
        name="m", angles_deg=angles, lab=lab, fit_result=result, excluded_angles_deg=[-15.0],
        kind="measured", gloss_gu=75.0,
    )
    d = D.design_from_sample(s)
    assert d.angles_deg == ANGLES and d.kind == "measured" and d.gloss_gu == 75.0
    np.testing.assert_allclose(d.lab_array(), truth.lab_array(), atol=1e-12)
    np.testing.assert_array_equal(d.control_points(), s.control_points())


def test_export_for_manufacture():
    d = D.design_from_control("r", RED, (10.0, 20.0, 30.0), gloss_gu=60.0)
    e = D.export_for_manufacture(d)
    assert e.angles_deg == D.MANUFACTURE_ANGLES_DEG
    np.testing.assert_allclose(e.lab_array(), d.curve(D.MANUFACTURE_ANGLES_DEG))
    np.testing.assert_array_equal(e.control_points(), d.control_points())


def test_palette(tmp_path):
    a, b = red(), D.set_gloss(red(), 10.0)
    p = D.Palette().add(a).add(b).add(a)
    assert len(p) == 2
    p.save(tmp_path / "pal.json")
    q = D.Palette.load(tmp_path / "pal.json")
    assert [e.gloss_gu for e in q.entries] == [a.gloss_gu, 10.0]
    assert len(q.remove(0)) == 1
    r = p.rename(1, "  glossless ")
    assert [e.name for e in r.entries] == ["red", "glossless"] and r.entries[1].gloss_gu == 10.0
    assert p.rename(0, "   ") is p
    moved = r.move(1, 0)
    assert [e.name for e in moved.entries] == ["glossless", "red"]
    assert moved.move(0, 99).entries == r.entries


def test_names_disambiguated_by_illumination():
    import dataclasses

    at45 = red()
    at15 = dataclasses.replace(D.set_gloss(red(), 30.0), name="red", illumination_deg=15.0)
    other = D.design_from_control("blue", RED[::-1], ANGLES)
    assert D.display_names([at45, at15, other]) == ["red · 45° ill.", "red · 15° ill.", "blue"]
    assert D.display_names([at45, at45]) == ["red · 45° ill. (1)", "red · 45° ill. (2)"]


def test_compare_to_standard_uses_qc_numbers():
    from gonio_fit import qc

    std = red()
    trial = D.set_face_ab(std, 20.0, 60.0)
    c = D.compare_to_standard(trial, std)
    np.testing.assert_array_equal(c.angles_deg, ANGLES)
    expected = qc.delta_e00(trial.curve(ANGLES), std.curve(ANGLES))
    np.testing.assert_allclose(c.delta_e00, expected)
    dL, dC, dH = qc.lab_differences(trial.curve(ANGLES), std.curve(ANGLES))
    np.testing.assert_allclose(c.dC, dC)
    np.testing.assert_allclose(c.dH, dH)
    assert c.delta_e00[0] > c.delta_e00[-2] > 0 and not c.all_pass
    assert D.compare_to_standard(std, std).all_pass


def test_under_illuminant_is_bradford_with_the_data_observer():
    import colour

    d = red()
    assert D.under_illuminant(d, "D65") == (d, d)
    report, render = D.under_illuminant(d, "A")
    assert report.illuminant == "A" and report.observer == "10" and render.illuminant == "D65"
    obs = colour.CCS_ILLUMINANTS["CIE 1964 10 Degree Standard Observer"]
    xyz = colour.Lab_to_XYZ(d.lab_array(), obs["D65"])
    xyz_a = colour.adaptation.chromatic_adaptation_VonKries(
        xyz, colour.xy_to_XYZ(obs["D65"]), colour.xy_to_XYZ(obs["A"]), transform="Bradford")
    # data points: the corresponding colours (report: relative to A, render: to D65)
    np.testing.assert_allclose(report.lab_array(), colour.XYZ_to_Lab(xyz_a, obs["A"]), atol=0.05)
    np.testing.assert_allclose(render.lab_array(), colour.XYZ_to_Lab(xyz_a, obs["D65"]),
                               atol=0.05)
    # seen under A the paint is yellower on the D65 display, and its curve is refitted
    assert np.all(render.lab_array()[:, 2] > d.lab_array()[:, 2] + 3)
    assert render.status == ("ok", "ok", "ok")


# -- the measurement kept: residual layer (issue 14, item 2) ---------------------------


def measured_red() -> tuple[document.Sample, np.ndarray]:
    """A measured sample whose readings the clamped quadratic cannot hold (a bump at 45°
    and a dip at 75° on top of RED's curve), fitted by the exact fitter."""
    truth = D.design_from_control("x", RED, ANGLES).lab_array()
    readings = truth + np.array([[0.0, 0, 0], [1.5, -2.0, 1.0], [3.0, 2.5, -2.0],
                                 [-2.0, 1.0, 1.5], [0.5, 0.0, -1.0]])
    result = fit_one(np.asarray(ANGLES), readings.T)
    s = document.sample_from_fit(name="measured red", angles_deg=ANGLES, lab=readings,
                                 fit_result=result, kind="measured")
    return s, readings


def test_measured_design_passes_through_its_readings():
    s, readings = measured_red()
    d = D.design_from_sample(s)
    assert d.residual is not None and d.residual.fade == 1.0
    np.testing.assert_array_equal(d.control_points(), s.control_points())  # the paper's
    np.testing.assert_allclose(d.curve(ANGLES), readings, atol=1e-10)
    # the bare model misses the readings (else the test proves nothing)
    assert np.abs(d.model_curve(ANGLES) - readings).max() > 1.0
    # the layer is zero at the ends: there the curve is the model's
    np.testing.assert_allclose(d.curve([0.0, 180.0]), d.model_curve([0.0, 180.0]), atol=1e-12)
    # a designed sample keeps no layer
    assert D.design_from_control("c", RED, ANGLES).residual is None


def test_handle_edit_carries_the_residual_shape():
    s, _ = measured_red()
    d = D.design_from_sample(s)
    moved = D.set_control(D.set_travel(d, 60.0), 0, face=d.control[0][0] + 8.0)
    fine = np.linspace(0.0, 180.0, 361)
    np.testing.assert_allclose(moved.curve(fine) - moved.model_curve(fine),
                               d.curve(fine) - d.model_curve(fine), atol=1e-12)
    assert np.abs(moved.curve(fine) - d.curve(fine)).max() > 1.0
    # the data points ride on the moved curve
    np.testing.assert_allclose(moved.lab_array(), moved.curve(ANGLES), atol=1e-12)
    # a data-point drag refits the model to the points minus the layer: unmoved points
    # give the same model back, a moved one moves the curve towards it
    same = D.move_point(d, 2, 0, d.lab[2][0])
    np.testing.assert_allclose(same.control_points(), d.control_points(), atol=1e-6)
    up = D.move_point(d, 2, 0, d.lab[2][0] + 5.0)
    assert up.curve([45.0])[0, 0] > d.curve([45.0])[0, 0] + 1.0
    assert up.residual is d.residual


def test_fade_zero_is_the_bare_model():
    s, readings = measured_red()
    d = D.design_from_sample(s)
    bare = D.set_fade(d, 0.0)
    fine = np.linspace(0.0, 180.0, 181)
    np.testing.assert_array_equal(bare.curve(fine), d.model_curve(fine))
    np.testing.assert_array_equal(bare.control_points(), d.control_points())
    np.testing.assert_array_equal(bare.lab_array(), readings)  # the data points stay
    half = D.set_fade(d, 0.5)
    np.testing.assert_allclose(half.curve(fine), 0.5 * (d.curve(fine) + bare.curve(fine)),
                               atol=1e-12)
    assert D.set_fade(d, 7.0).residual.fade == 1.0
    plain = D.design_from_control("c", RED, ANGLES)
    assert D.set_fade(plain, 0.3) is plain


def test_residual_layer_round_trip_and_export(tmp_path):
    from gonio_fit.measured import RESIDUAL_LAYER_KEY

    s, readings = measured_red()
    d = D.set_fade(D.set_control(D.design_from_sample(s), 1, flop=5.0), 0.75)
    path = tmp_path / "kept.json"
    D.save_designs(path, [d])
    raw = document.load(path)[0]
    saved = raw.extra[RESIDUAL_LAYER_KEY]
    assert saved["fade"] == 0.75 and saved["angles_deg"] == list(ANGLES)
    np.testing.assert_array_equal(raw.control_points(), d.control_points())  # the paper's
    back = D.load_designs(path)[0]
    fine = np.linspace(0.0, 180.0, 181)
    np.testing.assert_allclose(back.curve(fine), d.curve(fine), atol=1e-12)
    assert back.residual.fade == 0.75
    # exported: the paper's control points, data points on the design's curve
    e = D.export_for_manufacture(d)
    np.testing.assert_array_equal(e.control_points(), d.control_points())
    np.testing.assert_allclose(e.lab_array(), d.curve(D.MANUFACTURE_ANGLES_DEG), atol=1e-12)
    # bad saved data: InputError naming the key
    import json

    from gonio_fit.io.errors import InputError

    doc = json.loads(path.read_text())
    doc["samples"][0][RESIDUAL_LAYER_KEY]["fade"] = "lots"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=RESIDUAL_LAYER_KEY):
        D.load_designs(path)


def test_measured_design_under_another_illuminant_keeps_its_readings():
    s, _ = measured_red()
    d = D.design_from_sample(s)
    report, _render = D.under_illuminant(d, "A")
    np.testing.assert_allclose(report.curve(ANGLES), report.lab_array(), atol=1e-8)
    assert report.residual is not None
