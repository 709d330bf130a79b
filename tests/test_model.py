"""The clamped quadratic in its three forms (paper eqs. 1-3) and its degenerate cases."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from gonio_fit import model
from gonio_fit._x64 import x64

ANGLES = np.array([0.0, 15.0, 25.0, 45.0, 75.0, 110.0, 180.0])


def test_paper_equations():
    face, flop, tc = 92.0, 5.0, 70.0
    A, B, C = model.control_to_coefficients(face, flop, tc)
    assert float(C) == face
    assert float(A) == pytest.approx((face - flop) / tc**2)
    assert float(B) == pytest.approx(-2 * float(A) * tc)
    # theta_c = -B / (2A), flop = q(theta_c)
    assert -float(B) / (2 * float(A)) == pytest.approx(tc)
    q = lambda t: float(A) * t * t + float(B) * t + float(C)  # noqa: E731
    assert q(tc) == pytest.approx(flop)
    y = np.asarray(model.evaluate(ANGLES, face, flop, tc))
    expected = [q(min(t, tc)) for t in ANGLES]
    np.testing.assert_allclose(y, expected, rtol=1e-12)


def test_round_trip_control_coefficients():
    rng = np.random.default_rng(0)
    face = rng.uniform(-50, 150, 1000)
    flop = rng.uniform(-50, 150, 1000)
    tc = np.exp(rng.uniform(np.log(1e-3), np.log(1e6), 1000))
    cp = model.coefficients_to_control(*model.control_to_coefficients(face, flop, tc))
    np.testing.assert_allclose(cp.face, face, rtol=1e-12)
    np.testing.assert_allclose(cp.flop, flop, rtol=1e-12, atol=1e-12 * np.abs(face).max())
    np.testing.assert_allclose(cp.theta_c_deg, tc, rtol=1e-12)
    coef = model.control_to_coefficients(face, flop, tc)
    back = model.control_to_coefficients(*cp)
    for a, b in zip(coef, back, strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=0)


def test_round_trip_coefficients_control():
    rng = np.random.default_rng(1)
    A = rng.uniform(1e-4, 1e-1, 500)
    tc = rng.uniform(1, 500, 500)
    B = -2 * A * tc
    C = rng.uniform(0, 100, 500)
    back = model.control_to_coefficients(*model.coefficients_to_control(A, B, C))
    np.testing.assert_allclose(back.A, A, rtol=1e-12)
    np.testing.assert_allclose(back.B, B, rtol=1e-12)
    np.testing.assert_allclose(back.C, C, rtol=1e-12)


@pytest.mark.parametrize(
    ("A", "B", "C"),
    [
        (0.0, 0.0, 40.0),  # constant
        (0.0, -0.3, 40.0),  # straight line: apex at infinity
        (0.01, 0.5, 40.0),  # apex before 0
        (-0.01, -0.5, 40.0),  # apex before 0, opening down
        (1e-300, -1.0, 40.0),  # nearly a line
        (1e-3, -1e-300, 40.0),  # apex at ~0
    ],
)
def test_degenerate_coefficients_are_finite(A, B, C):
    cp = model.coefficients_to_control(A, B, C)
    assert np.isfinite(cp).all()
    back = model.control_to_coefficients(*cp)
    assert np.isfinite(back).all()
    y = np.asarray(model.evaluate(ANGLES, *cp))
    assert np.isfinite(y).all()
    q = A * ANGLES**2 + B * ANGLES + C
    if A * B < 0 or (A == 0 and B != 0):
        # Rising apex or line: the curve follows q up to the apex (within the cap).
        tc = float(cp.theta_c_deg)
        inside = ANGLES <= tc
        np.testing.assert_allclose(y[inside], q[inside], rtol=1e-9, atol=1e-9)
    else:
        # Apex at or before 0: constant q(apex) for theta >= 0.
        assert np.ptp(y) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("tc", [0.0, -5.0, 1e-12, 1e15, np.finfo(float).max])
def test_degenerate_control_points_are_finite(tc):
    coef = model.control_to_coefficients(80.0, 20.0, tc)
    assert np.isfinite(coef).all()
    y = np.asarray(model.evaluate(ANGLES, 80.0, 20.0, tc))
    assert np.isfinite(y).all()
    if tc <= 0:
        np.testing.assert_array_equal(y, 20.0)  # theta_c <= 0: constant flop


def test_face_equals_flop():
    coef = model.control_to_coefficients(50.0, 50.0, 60.0)
    assert float(coef.A) == 0 and float(coef.B) == 0 and float(coef.C) == 50.0
    cp = model.coefficients_to_control(*coef)
    assert float(cp.face) == float(cp.flop) == 50.0


def test_sample_shapes_and_jit():
    face = np.array([[90.0, 80.0], [70.0, 60.0]])
    out = model.data_points(np.array([15.0, 45.0, 110.0]), face, 10.0, 60.0)
    assert out.shape == (2, 2, 3)
    jitted = jax.jit(model.evaluate)
    with x64():  # JAX in float64 here, as the fit's kernels run it (numpy is float64)
        np.testing.assert_allclose(
            jitted(ANGLES, 90.0, 10.0, 60.0), model.evaluate(ANGLES, 90.0, 10.0, 60.0)
        )
    def round_trip(a, b, c):
        return model.coefficients_to_control(*model.control_to_coefficients(a, b, c))

    f = jax.jit(round_trip)
    with x64():
        np.testing.assert_allclose(f(90.0, 10.0, 60.0), [90.0, 10.0, 60.0], rtol=1e-12)


def test_curve_is_clamped_beyond_theta_c():
    y = np.asarray(model.evaluate(np.array([60.0, 90.0, 150.0]), 90.0, 10.0, 60.0))
    np.testing.assert_array_equal(y, 10.0)


def test_numpy_in_numpy_out_and_jax_in_jax_out():
    y = model.evaluate(ANGLES, 90.0, 10.0, 60.0)
    assert type(y) is np.ndarray and y.dtype == np.float64
    assert type(model.jacobian(ANGLES, 90.0, 10.0, 60.0)) is np.ndarray
    assert type(model.data_points(ANGLES, [90.0, 80.0], 10.0, 60.0)) is np.ndarray
    assert type(model.control_to_coefficients(90, 10, 60).A) is np.ndarray
    yj = model.evaluate(jax.numpy.asarray(ANGLES), 90.0, 10.0, 60.0)
    assert isinstance(yj, jax.Array)
    np.testing.assert_allclose(np.asarray(yj), y, rtol=1e-6)  # float32 outside x64


def test_jacobian_matches_autodiff_and_finite_differences():
    theta = np.array([-30.0, 0.0, 10.0, 30.0, 59.0, 61.0, 100.0])
    p = np.array([70.0, 20.0, 60.0])
    J = model.jacobian(theta, *p)
    assert J.shape == (7, 3)
    with x64():
        auto = jax.jacfwd(lambda q: model.evaluate(theta, q[0], q[1], q[2]))(jax.numpy.asarray(p))
    np.testing.assert_allclose(J, np.asarray(auto), rtol=1e-12, atol=1e-12)
    h = 1e-6 * np.maximum(np.abs(p), 1.0)
    fd = np.stack([(model.evaluate(theta, *(p + e)) - model.evaluate(theta, *(p - e))) / (2 * e[k])
                   for k, e in enumerate(np.diag(h))], axis=-1)
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(model.jacobian(theta, 5.0, 5.0, 0.0), [[0.0, 1.0, 0.0]] * 7)


def test_model_module_does_not_import_jax():
    import subprocess
    import sys

    code = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('m', {model.__file__!r})\n"
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
        "m.evaluate([0.0, 45.0], 90.0, 10.0, 60.0)\n"
        "assert 'jax' not in sys.modules, 'jax imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
