"""A design on the stretched exponential (issue 14, item 3): the plain-Python design
state, no window. The clamped quadratic stays the default and stays what is exported."""

from __future__ import annotations

import numpy as np
import pytest
from gonio_fit.viewer import design as D
from gonio_fit.viewer.app.render_server import scene_design

from gonio_fit import fit_one
from gonio_fit.fit import stretched
from gonio_fit.io.document import Sample
from gonio_fit.measured import ResidualLayer

ANGLES = (15.0, 25.0, 45.0, 75.0, 110.0)
FACE = np.array([92.0, -4.0, 30.0])
FLOP = np.array([38.0, 6.0, 12.0])
TAU, P = 28.0, 0.7


def truth(angles) -> np.ndarray:
    t = np.asarray(angles, float)[:, None]
    return stretched.evaluate(t, FACE, FLOP, TAU, P, min(ANGLES), max(ANGLES))


@pytest.fixture(scope="module")
def sexp_design() -> D.Design:
    base = D.design_from_control("shift", np.array([[90.0, 40.0, 60.0], [-4.0, 6.0, 50.0],
                                                    [30.0, 12.0, 60.0]]), ANGLES)
    base = D.move_point(base, 0, 0, 90.0)  # any data; replaced below
    lab = truth(ANGLES)
    from gonio_fit.viewer.design.state import refit

    return D.set_model(refit(base, lab), "sexp")


def test_clamped_is_the_default_and_has_no_sharpness(sexp_design):
    d = D.design_from_control("plain", np.array([[70.0, 40.0, 60.0], [0.0, 5.0, 60.0],
                                                 [10.0, 5.0, 60.0]]), ANGLES)
    assert d.model == "clamped" and d.stretched is None and d.face_angle_deg == 0.0
    np.testing.assert_array_equal(d.handles(), d.control_points())
    assert D.set_sharpness(d, 2.0) is d
    assert D.set_model(d, "clamped") is d
    with pytest.raises(ValueError, match="model must be"):
        D.set_model(d, "cubic")


def test_set_model_fits_the_stretched_curve_globally(sexp_design):
    d = sexp_design
    assert d.model == "sexp" and d.face_angle_deg == stretched.FACE_ANGLE_DEG
    st = d.stretched
    # noise-free data of a known stretched curve: the global fit recovers it
    np.testing.assert_allclose(st.face, FACE, atol=1e-5)
    np.testing.assert_allclose(st.flop, FLOP, atol=1e-5)
    assert st.tau_deg == pytest.approx(TAU, rel=1e-5)
    assert st.sharpness == pytest.approx(P, rel=1e-5)
    # the data points stay; the curve is the stretched one, and it passes through them
    np.testing.assert_allclose(d.lab_array(), truth(ANGLES), atol=1e-12)
    np.testing.assert_allclose(d.curve(ANGLES), truth(ANGLES), atol=1e-5)
    # handles: face, flop per channel, τ shared
    h = d.handles()
    np.testing.assert_allclose(h[:, 2], [st.tau_deg] * 3)
    # the control points stay the paper's clamped fit of the data points
    ref = fit_one(np.asarray(ANGLES), d.lab_array().T)
    np.testing.assert_allclose(d.control_points()[:, 0], np.asarray(ref.face), atol=1e-9)
    np.testing.assert_allclose(d.control_points()[:, 2], np.asarray(ref.theta_c_deg), atol=1e-9)
    back = D.set_model(d, "clamped")
    assert back.model == "clamped"
    np.testing.assert_allclose(back.curve(ANGLES), back.clamped_curve(ANGLES), atol=0)
    np.testing.assert_array_equal(back.control_points(), d.control_points())


def test_handles_move_the_stretched_curve(sexp_design):
    d = sexp_design
    up = D.set_control(d, 0, face=80.0)
    assert up.stretched.face[0] == 80.0 and up.stretched.face[1:] == d.stretched.face[1:]
    assert up.stretched.tau_deg == d.stretched.tau_deg
    # data points re-sampled from the new curve; face is its value at 15°
    np.testing.assert_allclose(up.lab_array(), up.stretched(ANGLES), atol=1e-12)
    assert up.curve([15.0])[0, 0] == pytest.approx(80.0, abs=1e-12)
    # a flop/travel drag on one plot moves the shared τ of all three channels
    moved = D.set_control(d, 2, flop=5.0, theta_c_deg=40.0)
    assert moved.stretched.flop[2] == 5.0 and moved.stretched.tau_deg == 40.0
    np.testing.assert_allclose(moved.handles()[:, 2], 40.0)
    assert D.set_travel(d, 55.0).stretched.tau_deg == 55.0
    sharp = D.set_sharpness(d, 0.4)
    assert sharp.stretched.sharpness == 0.4 and "travel_clamped" not in sharp.flags
    # the sharpness changes the shape between the face and the flop, not the ends
    mid = sharp.curve([35.0])[0] - d.curve([35.0])[0]
    assert np.abs(mid).max() > 0.5
    np.testing.assert_allclose(sharp.curve([15.0]), d.curve([15.0]), atol=1e-9)
    # clamped, with the flag
    lo, hi = D.SEXP_SHARPNESS_RANGE
    assert D.set_sharpness(d, 99.0).stretched.sharpness == hi
    assert "travel_clamped" in D.set_sharpness(d, 99.0).flags
    assert D.set_control(d, 0, theta_c_deg=0.5).stretched.tau_deg == D.SEXP_TAU_RANGE_DEG[0]
    # the a*-b* arrow: face and flop colour, and both together
    ab = D.set_face_ab(d, 20.0, -10.0)
    assert ab.stretched.face[1:] == (20.0, -10.0) and ab.stretched.flop == d.stretched.flop
    arrow = D.move_arrow(d, 3.0, -2.0)
    np.testing.assert_allclose(np.subtract(arrow.stretched.face, d.stretched.face), [0, 3, -2])
    np.testing.assert_allclose(np.subtract(arrow.stretched.flop, d.stretched.flop), [0, 3, -2])
    # every edit keeps the paper's control points fitted to the new data points
    ref = fit_one(np.asarray(ANGLES), ab.lab_array().T)
    np.testing.assert_allclose(ab.control_points()[:, 1], np.asarray(ref.flop), atol=1e-9)


def test_data_point_edit_refits_face_and_flop_with_tau_and_p_held(sexp_design):
    d = sexp_design
    e = D.move_point(d, 2, 0, d.lab_array()[2, 0] + 8.0)
    st = e.stretched
    assert (st.tau_deg, st.sharpness) == (d.stretched.tau_deg, d.stretched.sharpness)
    lab = e.lab_array()

    def rss(face, flop):
        c = st.replace(face=tuple(face), flop=tuple(flop))(ANGLES)
        return np.sum((lab - c) ** 2, axis=0)

    best = rss(st.face, st.flop)
    assert best[0] > 1e-6 and np.all(best[1:] < 1e-12)
    # least squares: any small change of a face or flop is worse
    for which in (0, 1):
        for sign in (-1, 1):
            v = [list(st.face), list(st.flop)]
            v[which][0] += sign * 1e-3
            assert rss(*v)[0] > best[0]


def test_variations_and_export_keep_the_stretched_model(sexp_design):
    d = sexp_design
    for cat in D.VARIATION_CATEGORIES:
        cells = D.variations(d, cat, D.VariationSteps())
        assert all(v.design.model == "sexp" for v in cells)
        assert any(v.design.stretched != d.stretched for v in cells if not v.is_current)
    out = D.export_for_manufacture(d)
    np.testing.assert_allclose(out.lab_array(), d.curve(D.MANUFACTURE_ANGLES_DEG), atol=1e-12)


def test_saved_and_loaded_with_its_model(sexp_design, tmp_path):
    d = D.set_sharpness(sexp_design, 0.45)
    path = tmp_path / "sexp.json"
    D.save_designs(path, [d])
    back = D.load_designs(path)[0]
    assert back.stretched == d.stretched
    np.testing.assert_allclose(back.curve(ANGLES), d.curve(ANGLES), atol=1e-12)
    # what the document holds as control points is the paper's clamped quadratic
    s = D.design_to_sample(d)
    np.testing.assert_allclose(s.control_points(), d.control_points(), atol=1e-12)


def test_bad_saved_model_is_refused_naming_the_key(sexp_design):
    s = D.design_to_sample(sexp_design)
    extra = dict(s.extra)
    extra[D.library.STRETCHED_KEY] = {"face": [1, 2], "flop": [1, 2, 3], "tau_deg": 20,
                                      "sharpness": 1, "range_deg": [15, 110]}
    bad = Sample(**{**s.__dict__, "extra": extra})
    with pytest.raises(ValueError, match="stretched_model"):
        D.design_from_sample(bad)


def test_measured_layer_rides_on_the_stretched_model(sexp_design):
    d = sexp_design
    readings = d.lab_array() + np.array([[0.0, 0.0, 0.0], [1.5, -0.5, 0.3], [0, 0, 0],
                                         [-1.0, 0.4, 0.0], [0, 0, 0]])
    layer = ResidualLayer(np.asarray(ANGLES), readings - d.clamped_curve(ANGLES))
    from gonio_fit.viewer.design.state import rebuild

    measured = rebuild(D.set_model(d, "clamped"), lab=readings, control=d.control_points(),
                       status=d.status, residual=layer)
    np.testing.assert_allclose(measured.curve(ANGLES), readings, atol=1e-9)
    s = D.set_model(measured, "sexp")
    assert s.model == "sexp" and s.residual is not None
    np.testing.assert_allclose(s.curve(ANGLES), readings, atol=1e-9)  # still through them
    moved = D.set_control(s, 0, face=s.stretched.face[0] + 5.0)
    np.testing.assert_allclose(moved.curve(ANGLES) - moved.model_curve(ANGLES),
                               s.curve(ANGLES) - s.model_curve(ANGLES), atol=1e-9)
    # the renderer is handed the design's own curve
    assert scene_design(s)["curve"] == s.curve
    assert scene_design(D.set_model(d, "clamped"))["curve"] is None
