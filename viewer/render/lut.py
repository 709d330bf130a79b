"""The subsurface colour table the shaders read: the curve baked per design, by aspecular angle.

Pure maths (numpy), no GL. The table is indexed by ``s = sin(theta / 2)`` in
[0, 1] rather than by theta: the shader gets s from one dot product and a square
root per light, ``s = sqrt((1 - R_V . L) / 2)`` with R_V the mirror of the view
direction (R_V . L = cos theta, paper eq. 4), instead of an arccosine per light,
and the texels are densest near the specular direction, where the clamped
quadratic bends most (0.45° per texel at theta = 0 with 256 texels, 0.64° at
90°, 1.7° at 150°, where every bundled curve is flat already).

For an area light (a disk of angular radius rho) each texel holds the disk average
of the curve (:func:`disk_average_matrix`): the aspecular angles of the disk's
points depend only on theta and rho, so the shader needs one LUT fetch instead of
a per-pixel disk quadrature.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from gonio_fit import colorimetry as colour
from gonio_fit import model

__all__ = [
    "LUT_MAX_DEG",
    "LUT_SIZE",
    "MAX_LUT_SIZE",
    "curve_lab",
    "disk_average_matrix",
    "effective_exponent",
    "light_cosine_factor",
    "lut_rgb",
    "lut_theta",
]

LUT_SIZE = 256
#: The LUT is a uniform array: 1024 vec3 fit the fragment uniform space of current
#: GPUs and llvmpipe (4096 vectors); GL 3.3's minimum (256 vectors) holds the default.
MAX_LUT_SIZE = 1024
LUT_MAX_DEG = 180.0


def curve_lab(theta_deg: np.ndarray, control_points: np.ndarray) -> np.ndarray:
    """(..., 3) L*, a*, b* of the clamped quadratics at theta, in float64 numpy:
    :func:`gonio_fit.model.evaluate` (numpy in, numpy out; no JAX)."""
    theta = np.asarray(theta_deg, dtype=np.float64)[..., None]
    cp = np.asarray(control_points, dtype=np.float64).reshape(3, 3)
    return np.asarray(model.evaluate(theta, cp[:, 0], cp[:, 1], cp[:, 2]))


def lut_theta(size: int) -> np.ndarray:
    """(size,) aspecular angles (degrees) of the texels: theta_i = 2 asin(i / (size - 1))."""
    s = np.linspace(0.0, 1.0, int(size))
    return np.degrees(2.0 * np.arcsin(s))


def lut_position(theta_deg: np.ndarray, size: int) -> np.ndarray:
    """Fractional texel index of theta (the shader's ``sin(theta / 2) * (size - 1)``)."""
    t = np.radians(np.clip(np.abs(np.asarray(theta_deg, dtype=np.float64)), 0.0, 180.0))
    return np.sin(0.5 * t) * (int(size) - 1)


def lut_lookup(table: np.ndarray, theta_deg: np.ndarray) -> np.ndarray:
    """(..., 3) the table linearly interpolated at theta, as the shader reads it."""
    table = np.asarray(table, dtype=np.float64)
    size = table.shape[0]
    x = lut_position(theta_deg, size)
    i = np.minimum(np.floor(x).astype(np.int64), size - 2)
    f = (x - i)[..., None]
    return table[i] * (1.0 - f) + table[i + 1] * f


#: Fine curve samples per LUT texel interval, and the disk quadrature (Gauss-Legendre
#: nodes in cos r, midpoint nodes in azimuth over the symmetric half disk).
_FINE_PER_TEXEL = 4
_DISK_RADIAL_NODES = 8
_DISK_AZIMUTH_NODES = 16


@functools.lru_cache(maxsize=16)
def disk_average_matrix(size: int, radius_deg: float) -> np.ndarray:
    """(size, 4 (size - 1) + 1) weights: LUT texel i = the average, over a uniform disk
    of angular radius ``radius_deg`` (a spherical cap) centred at the texel's aspecular
    angle theta_i (:func:`lut_theta`), of the curve sampled on the fine grid of
    the same parameterisation (linear interpolation between fine samples).

    A disk point at angular distance r from the centre and azimuth phi lies at
    cos(theta) = cos(theta_i) cos(r) + sin(theta_i) sin(r) cos(phi) from the mirror
    direction (spherical law of cosines); uniform on the cap means uniform in cos(r).
    """
    size = int(size)
    fine = _FINE_PER_TEXEL * (size - 1) + 1
    rho = math.radians(float(radius_deg))
    x, w = np.polynomial.legendre.leggauss(_DISK_RADIAL_NODES)
    cos_r = 0.5 * (1.0 + math.cos(rho)) + 0.5 * (1.0 - math.cos(rho)) * x
    sin_r = np.sqrt(np.maximum(0.0, 1.0 - cos_r * cos_r))
    phi = (np.arange(_DISK_AZIMUTH_NODES) + 0.5) * math.pi / _DISK_AZIMUTH_NODES
    weight = np.repeat(0.5 * w, _DISK_AZIMUTH_NODES) / _DISK_AZIMUTH_NODES  # sums to 1
    cr, sr = np.repeat(cos_r, _DISK_AZIMUTH_NODES), np.repeat(sin_r, _DISK_AZIMUTH_NODES)
    cp = np.tile(np.cos(phi), _DISK_RADIAL_NODES)
    theta0 = np.radians(lut_theta(size))[:, None]
    cos_t = np.cos(theta0) * cr + np.sin(theta0) * sr * cp
    theta = np.degrees(np.arccos(np.clip(cos_t, -1.0, 1.0)))  # (size, nodes)
    pos = lut_position(theta, fine)
    j0 = np.minimum(np.floor(pos).astype(np.int64), fine - 2)
    frac = pos - j0
    matrix = np.zeros((size, fine))
    rows = np.broadcast_to(np.arange(size)[:, None], j0.shape)
    np.add.at(matrix, (rows, j0), weight * (1.0 - frac))
    np.add.at(matrix, (rows, j0 + 1), weight * frac)
    matrix.setflags(write=False)
    return matrix


def lut_rgb(
    control_points: np.ndarray,
    size: int = LUT_SIZE,
    illuminant: str = "D65",
    observer: str = "10",
    display: str = "srgb",
    light_radius_deg: float = 0.0,
    curve=None,
) -> np.ndarray:
    """(size, 3) float32 linear display RGB of the curve at the texel angles
    (:func:`lut_theta`); with ``light_radius_deg`` > 0, its average over the area
    light's disk (:func:`disk_average_matrix`). ``curve`` (theta_deg (n,) -> L*a*b*
    (n, 3)), when given, replaces the clamped quadratic of ``control_points`` (a
    measured design's own curve: the model plus its residual layer)."""
    if light_radius_deg <= 0.0:
        theta = lut_theta(size)
        lab = curve_lab(theta, control_points) if curve is None else np.asarray(curve(theta))
        rgb = np.asarray(colour.lab_to_display_linear(lab, illuminant, observer, display))
        return rgb.astype(np.float32)
    fine = lut_rgb(control_points, _FINE_PER_TEXEL * (int(size) - 1) + 1, illuminant,
                   observer, display, curve=curve).astype(np.float64)
    return (disk_average_matrix(int(size), float(light_radius_deg)) @ fine).astype(np.float32)


def light_cosine_factor(light_radius_deg: float) -> float:
    """Average of N . L_k / N . L over a uniform disk (cap) of that angular radius:
    the cap's mean direction is L (1 + cos rho) / 2 (no horizon clipping)."""
    return 0.5 * (1.0 + math.cos(math.radians(float(light_radius_deg))))


def effective_exponent(exponent: float, light_radius_deg: float) -> float:
    """The Phong exponent of the lobe widened by the disk light: 1 / (1/n + rho^2 / 4)
    (the variances of the lobe, about 1/n, and of the disk, rho^2 / 4, add)."""
    rho = math.radians(float(light_radius_deg))
    return 1.0 / (1.0 / float(exponent) + 0.25 * rho * rho)
