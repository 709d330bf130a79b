"""Camera maths for the render scene: orbit camera, look-at, projections (pure numpy, no GL)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["DEFAULT_DISTANCES", "DEFAULT_VIEWS", "camera", "gl_matrix", "look_at", "orbit_eye"]

#: Default (yaw, pitch) in degrees per shape: the car from the front three-quarter
#: above, where the bonnet and roof show the face colour and the flanks the flop;
#: other shapes face the camera.
DEFAULT_VIEWS: dict[str, tuple[float, float]] = {"car": (40.0, 25.0)}
#: Default camera distance per shape (others: SceneSettings.distance, 3): the car,
#: long and low inside its bounding sphere, is seen closer so that in its default
#: view it spans about 87 % of a square frame's width (the nose not cut off).
DEFAULT_DISTANCES: dict[str, float] = {"car": 2.7}


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9:
        s = np.cross(f, np.array([0.0, 0.0, -1.0]))
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def orbit_eye(yaw_deg: float, pitch_deg: float, distance: float) -> np.ndarray:
    """Camera position orbiting the origin: yaw about +y from +z, pitch up."""
    yaw, pitch = math.radians(yaw_deg), math.radians(pitch_deg)
    return float(distance) * np.array(
        [math.sin(yaw) * math.cos(pitch), math.sin(pitch), math.cos(yaw) * math.cos(pitch)]
    )


def camera(settings, aspect: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(view_proj 4x4, eye position, forward unit vector) for the settings (any object
    with yaw_deg, pitch_deg, distance, fov_deg and projection)."""
    d = float(settings.distance)
    eye = orbit_eye(settings.yaw_deg, settings.pitch_deg, d)
    forward = -eye / np.linalg.norm(eye)
    view = look_at(eye, np.zeros(3), np.array([0.0, 1.0, 0.0]))
    near, far = 0.05, 100.0
    t = math.tan(math.radians(settings.fov_deg) / 2.0)
    proj = np.zeros((4, 4))
    if settings.projection == "orthographic":
        half_h = d * t
        half_w = half_h * aspect
        proj[0, 0], proj[1, 1] = 1.0 / half_w, 1.0 / half_h
        proj[2, 2], proj[2, 3] = -2.0 / (far - near), -(far + near) / (far - near)
        proj[3, 3] = 1.0
    elif settings.projection == "perspective":
        proj[0, 0], proj[1, 1] = 1.0 / (t * aspect), 1.0 / t
        proj[2, 2], proj[2, 3] = -(far + near) / (far - near), -2.0 * far * near / (far - near)
        proj[3, 2] = -1.0
    else:
        raise ValueError(
            f"projection must be perspective or orthographic, not {settings.projection!r}"
        )
    return proj @ view, eye, forward


def gl_matrix(m: np.ndarray) -> bytes:
    """A 4x4 (or 3x3) matrix as column-major float32 bytes for a GL uniform."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()
