"""The render scene: a paint design on a mesh in an environment, drawn headless with moderngl.

Used by ``gonio render``, the viewer and the tests, so all three show the same
pixels. Per frame the GPU evaluates, per pixel, the aspecular angle (paper eq. 4),
looks the subsurface colour up in a baked 1-D table (a uniform array), and adds the Fresnel-weighted
normalised Phong first surface from the key light and the prefiltered environment
(``shaders/scene_frag.glsl``). Model only what a scene needs: what does not change
per pixel is computed on the CPU once per change, not per pixel per frame:

- the colour LUT (linear display RGB over theta) is rebuilt only when the control
  points, the reference white, the display or the area light's radius change
  (``lut_builds`` counts it). For an area light (a disk of angular radius rho) each
  texel holds the disk average of the curve (:func:`disk_average_matrix`: the
  aspecular angles of the disk's points depend only on theta and rho), so the
  shader needs one LUT fetch instead of a per-pixel disk quadrature;
- the first-surface environment is one map: the two ladder levels bracketing the
  gloss's exponent are blended into it on the CPU once per gloss change, exactly
  (:func:`gonio_fit.viewer.render.environment.blend_exact`; one texture fetch per pixel; two
  fetches only for level pairs that do not share a grid); prefiltered levels are
  made only for the levels in use, cached on disk and kept as textures per
  (environment, level); gloss 0 compiles the shader without the first surface (no
  environment fetch, no prefiltering);
- the lobe widening for the area light, the lobe normalisation and the light's
  disk-averaged cosine are uniforms;
- meshes (:data:`SHAPE_MESHES`: as fine as the silhouette needs) and their vertex
  arrays are made once per shape and program variant; back faces of closed meshes
  are culled;
- the background (the environment behind the object) depends only on the camera,
  the environment, its brightness, the exposure and the frame size, not on the design
  or gloss: it is rendered into a cached target (colour, and depth cleared to the far
  plane) once per change of those (``background_renders`` counts it), and every
  frame starts from a copy of it (a blit, about 0.2 ms at 512^2 on llvmpipe, against
  2-4 ms for the background pass) and draws the object over it; a black background
  is a clear;
- per frame, nothing is recomputed that did not change: camera, uniform values,
  program and textures are kept per frame key, and uniforms are written into the
  (shared, cached) program only when it last held another frame's (``prog.extra``
  names the scene and frame, so two scenes on one context never see each other's);
- a displayed frame is tone-mapped and sRGB-encoded in the shading passes, straight
  into an 8-bit RGBA target read back as RGBA (no driver format conversion) and
  packed to RGB in numpy (:func:`rgba_to_rgb_top_down`); no multisampling.

LUT resolution: :data:`LUT_SIZE` = 256 values over 0..180°, linear interpolation.
Measured (``gonio bench render``) against exact per-pixel evaluation over the seven
bundled sample panels: max ΔE00 0.009 at 256 texels (0.036 at 128, 0.15 at 64,
0.60 at 32), in rendered frames and for the curve alone; the paper's per-vertex
evaluation on the drawn meshes is off by up to ΔE00 12-15 at silhouettes and
highlights (p99 2.4-2.7).

Output: :meth:`Scene.render_hdr` returns the linear HDR target (float32, linear
display RGB, unclipped); :meth:`Scene.render` returns the display encoding
(exposure, the tone map of :func:`gonio_fit.colour.tone_map`, sRGB transfer curve)
of the same radiance. With ``debug_gamut`` the subsurface colours outside the
display gamut show as magenta stripes over a grey luminance image.

:func:`strip_image` draws the paper's palette bar (section 5.6) on the CPU.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Sequence

import numpy as np
from gonio_fit.viewer.render.environment import MIRROR_LEVEL, Environment
from gonio_fit.viewer.render.meshes import Mesh, car_body, mesh_by_name, sphere

from gonio_fit import colorimetry as colour
from gonio_fit import gloss, model

__all__ = [
    "LUT_MAX_DEG",
    "LUT_SIZE",
    "STRIP_BORDER_FRACTION",
    "Scene",
    "SceneSettings",
    "camera",
    "curve_lab",
    "disk_average_matrix",
    "lut_rgb",
    "rgba_to_rgb_top_down",
    "strip_image",
]

LUT_SIZE = 256
#: The LUT is a uniform array: 1024 vec3 fit the fragment uniform space of current
#: GPUs and llvmpipe (4096 vectors); GL 3.3's minimum (256 vectors) holds the default.
MAX_LUT_SIZE = 1024
LUT_MAX_DEG = 180.0
#: Height of the gloss frame above and below the palette bar, as a fraction of the height.
STRIP_BORDER_FRACTION = 0.08
CLOSED_SHAPES = ("sphere", "car")
#: Tessellations drawn for the built-in closed shapes: as fine as the silhouette needs
#: (sphere: chord error 0.25 px at 512^2, 0.36 px at 1280x720; car: the same
#: around its sections), not finer: small triangles make llvmpipe shade many
#: partly covered pixel blocks (about 1.3x faster than the meshes' defaults).
SHAPE_MESHES = {
    "sphere": lambda: sphere(n_lat=36, n_lon=72),
    "car": lambda: car_body(n_length=120, n_around=96),
}
_SCENE_TOKENS = itertools.count(1)
EVALUATIONS = {
    "lut": {"LUT_SIZE": LUT_SIZE}, "exact": {"EXACT": 1}, "per_vertex": {"PER_VERTEX": 1}
}


@dataclasses.dataclass(frozen=True)
class SceneSettings:
    """Everything about a frame except the paint design (all fields have defaults).

    ``light_dir`` points from the surface to the key light (world space, y up; the
    camera orbits the origin at ``distance`` by ``yaw_deg``/``pitch_deg`` from +z).
    ``light_radius_deg`` > 0 makes the key light a disk (area light) of that angular
    radius; 0 is a directional light. ``ambient`` adds that fraction of the flop
    colour (a fill standing in for the environment's diffuse light, which the paper's
    model does not compute). ``evaluation`` picks the subsurface path: the baked LUT
    (default), exact per-pixel evaluation, or the paper's per-vertex evaluation.
    """

    shape: str = "sphere"
    env: str = "booth"
    light_dir: tuple[float, float, float] = (0.35, 0.6, 0.72)
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    distance: float = 3.0
    display: str = "srgb"
    debug_gamut: bool = False
    light_intensity: float = 1.0
    light_radius_deg: float = 2.0
    ambient: float = 0.05
    env_intensity: float = 1.0
    background: float = 1.0
    exposure: float = 1.0
    projection: str = "perspective"
    fov_deg: float = 42.0
    evaluation: str = "lut"
    lut_size: int = LUT_SIZE


def curve_lab(theta_deg: np.ndarray, control_points: np.ndarray) -> np.ndarray:
    """(..., 3) L*, a*, b* of the clamped quadratics at theta: the numpy twin of
    :func:`gonio_fit.model.evaluate` (same formula and conventions; tested equal)."""
    theta = np.abs(np.asarray(theta_deg, dtype=np.float64))[..., None]
    cp = np.asarray(control_points, dtype=np.float64).reshape(3, 3)
    face, flop, tc = cp[:, 0], cp[:, 1], cp[:, 2]
    constant = tc <= 0
    tc_safe = np.clip(np.where(constant, 1.0, tc), model.THETA_C_FLOOR_DEG, model.THETA_C_CAP_DEG)
    s = np.maximum(0.0, 1.0 - theta / tc_safe)
    return np.where(constant, flop, flop + (face - flop) * s * s)


#: Fine curve samples per LUT texel interval, and the disk quadrature (Gauss-Legendre
#: nodes in cos r, midpoint nodes in azimuth over the symmetric half disk).
_FINE_PER_TEXEL = 4
_DISK_RADIAL_NODES = 8
_DISK_AZIMUTH_NODES = 16


@functools.lru_cache(maxsize=16)
def disk_average_matrix(size: int, radius_deg: float) -> np.ndarray:
    """(size, 4 (size - 1) + 1) weights: LUT texel i = the average, over a uniform disk
    of angular radius ``radius_deg`` (a spherical cap) centred at aspecular angle
    theta_i = i / (size - 1) * 180° from the mirror direction, of the curve sampled
    on the fine grid (linear interpolation between fine samples).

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
    theta0 = np.radians(np.linspace(0.0, LUT_MAX_DEG, size))[:, None]
    cos_t = np.cos(theta0) * cr + np.sin(theta0) * sr * cp
    theta = np.degrees(np.arccos(np.clip(cos_t, -1.0, 1.0)))  # (size, nodes)
    pos = theta / LUT_MAX_DEG * (fine - 1)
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
    """(size, 3) float32 linear display RGB of the curve at theta = i/(size-1) * 180°;
    with ``light_radius_deg`` > 0, its average over the area light's disk
    (:func:`disk_average_matrix`). ``curve`` (theta_deg (n,) -> L*a*b* (n, 3)) replaces
    the clamped quadratic of ``control_points`` (a measured design's own curve)."""
    if light_radius_deg <= 0.0:
        theta = np.linspace(0.0, LUT_MAX_DEG, int(size))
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


def _look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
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


def camera(settings: SceneSettings, aspect: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(view_proj 4x4, eye position, forward unit vector) for the settings."""
    yaw, pitch = math.radians(settings.yaw_deg), math.radians(settings.pitch_deg)
    d = float(settings.distance)
    eye = d * np.array(
        [math.sin(yaw) * math.cos(pitch), math.sin(pitch), math.cos(yaw) * math.cos(pitch)]
    )
    forward = -eye / np.linalg.norm(eye)
    view = _look_at(eye, np.zeros(3), np.array([0.0, 1.0, 0.0]))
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


def _gl_matrix(m: np.ndarray) -> bytes:
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()


class Scene:
    """A headless renderer of one design (see the module docstring)."""

    def __init__(self, width: int = 512, height: int = 512, ctx=None) -> None:
        import moderngl
        from gonio_fit.viewer.render import context as gl

        self._moderngl = moderngl
        self.ctx = ctx if ctx is not None else gl.standalone_context()
        self._gl = gl
        self.settings = SceneSettings()
        self.control_points = np.array([[50.0, 50.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        self.curve = None
        self.gloss_gu = 0.0
        self.illuminant, self.observer = "D65", "10"
        self.lobe = gloss.lobe_from_gu(0.0)
        self.lut_builds = 0
        self.env_blends = 0
        self._lut_key: tuple | None = None
        self._lut_values: np.ndarray | None = None
        self.background_renders = 0
        self._token = next(_SCENE_TOKENS)  # marks the uniforms this scene wrote
        self._env_generation = 0  # bumped by set_environment
        self._frame_state_key: tuple | None = None
        self._frame_state_value: dict = {}
        self._background_cache: dict[bool, tuple] = {}  # encode -> (key, fbo, objects)
        self._flop: np.ndarray | None = None
        self._meshes: dict[str, Mesh] = {}
        self._vaos: dict[tuple, object] = {}
        self._buffers: dict[str, tuple] = {}
        self._environments: dict[str, Environment] = {}
        self._env_textures: dict[tuple[str, int], object] = {}
        self._blend_key: tuple | None = None
        self._blend_result: tuple = (None, None, 0.0)
        self._blend_tex = None
        self._backgrounds: dict[bool, object] = {}
        self._fbo = self._display_fbo = None
        self._hdr_tex = self._depth = self._display_tex = None
        self.resize(width, height)

    # -- configuration -------------------------------------------------------------------

    def set_design(
        self,
        control_points: np.ndarray,
        gloss_gu: float,
        illuminant: str = "D65",
        observer: str = "10",
        curve=None,
    ) -> None:
        """``curve`` (theta_deg -> L*a*b* (..., 3)), if given, is what the colour table is
        built from instead of the clamped quadratic (cached while it compares equal)."""
        self.curve = curve
        cp = np.array(control_points, dtype=np.float64).reshape(3, 3)
        if not np.all(np.isfinite(cp)):
            raise ValueError("control points must be finite")
        colour.white_xyz(illuminant, observer)  # validates the pair
        self.control_points = cp
        self.illuminant, self.observer = str(illuminant), str(observer)
        self.gloss_gu = float(gloss_gu)
        self.lobe = gloss.lobe_from_gu(self.gloss_gu)

    def set_settings(self, settings: SceneSettings) -> None:
        if settings.evaluation not in EVALUATIONS:
            raise ValueError(f"evaluation must be one of {', '.join(EVALUATIONS)}")
        if settings.display not in colour.DISPLAYS:
            raise ValueError(f"display must be one of {', '.join(colour.DISPLAYS)}")
        if not (2 <= settings.lut_size <= MAX_LUT_SIZE):
            raise ValueError(f"lut_size must be in 2..{MAX_LUT_SIZE}")
        if not (0.0 <= settings.light_radius_deg < 90.0):
            raise ValueError(
                f"light radius must be in [0, 90) degrees, not {settings.light_radius_deg}"
            )
        self.settings = settings

    def resize(self, width: int, height: int) -> None:
        width, height = int(width), int(height)
        if width < 1 or height < 1:
            raise ValueError(f"size must be positive, not {width}x{height}")
        self._gl.parking_framebuffer(self.ctx).use()
        for encode in list(self._background_cache):
            self._release_background(encode)
        for obj in (self._fbo, self._display_fbo, self._hdr_tex, self._depth, self._display_tex):
            if obj is not None:
                obj.release()
        self.width, self.height = width, height
        ctx = self.ctx
        # One depth buffer, two colour targets: float HDR (render_hdr) and 8-bit display
        # (render, encoded in the shading passes). No multisampling.
        self._depth = ctx.depth_renderbuffer((width, height))
        self._hdr_tex = ctx.texture((width, height), 4, dtype="f4")
        self._fbo = ctx.framebuffer(color_attachments=[self._hdr_tex], depth_attachment=self._depth)
        self._display_tex = ctx.texture((width, height), 4, dtype="f1")
        self._display_fbo = ctx.framebuffer(
            color_attachments=[self._display_tex], depth_attachment=self._depth
        )

    def release(self) -> None:
        """Release every GL object this scene made (the shared context stays)."""
        self._gl.parking_framebuffer(self.ctx).use()
        for encode in list(self._background_cache):
            self._release_background(encode)
        self._frame_state_key, self._frame_state_value = None, {}
        objs = [
            self._fbo,
            self._display_fbo,
            self._hdr_tex,
            self._depth,
            self._display_tex,
            self._blend_tex,
            *self._backgrounds.values(),
            *self._vaos.values(),
            *self._env_textures.values(),
        ]
        for vbo, ibo in self._buffers.values():
            objs += [vbo, ibo]
        for obj in objs:
            if obj is not None:
                obj.release()
        self._vaos.clear()
        self._buffers.clear()
        self._env_textures.clear()
        self._backgrounds.clear()
        self._fbo = self._display_fbo = None
        self._blend_tex = self._blend_key = None
        self._blend_result = (None, None, 0.0)
        self._hdr_tex = self._depth = self._display_tex = None

    # -- resources -----------------------------------------------------------------------

    def _lut_radius(self) -> float:
        """The disk radius baked into the LUT (only the LUT path uses a baked disk)."""
        s = self.settings
        return float(s.light_radius_deg) if s.evaluation == "lut" else 0.0

    def _lut(self) -> np.ndarray:
        """The baked curve (float32 (size, 3)), rebuilt only when its inputs change."""
        s = self.settings
        key = (
            self.control_points.tobytes(),
            self.illuminant.upper(),
            self.observer,
            s.display,
            int(s.lut_size),
            self._lut_radius(),
            self.curve,  # a bound method compares equal for the same design object
        )
        if key != self._lut_key:
            self._lut_values = lut_rgb(self.control_points, s.lut_size, self.illuminant,
                                       self.observer, s.display, self._lut_radius(),
                                       curve=self.curve)
            end = np.array([LUT_MAX_DEG])
            lab = (curve_lab(end, self.control_points) if self.curve is None
                   else np.asarray(self.curve(end)))
            self._flop = np.asarray(colour.lab_to_display_linear(
                lab, self.illuminant, self.observer, s.display), dtype=np.float64)[0]
            self._lut_key = key
            self.lut_builds += 1
        return self._lut_values

    def _flop_rgb(self) -> np.ndarray:
        self._lut()
        return self._flop

    def environment(self) -> Environment:
        spec = str(self.settings.env)
        if spec not in self._environments:
            self._environments[spec] = Environment.from_spec(spec)
        return self._environments[spec]

    def set_environment(self, name: str, environment: Environment) -> None:
        """Register an in-memory environment under ``name`` (use it with env=name)."""
        for key in [k for k in self._env_textures if k[0] == name]:
            self._env_textures.pop(key).release()
        if self._blend_key is not None and self._blend_key[0] == name:
            self._blend_key = None
        self._env_generation += 1
        self._environments[name] = environment

    def _env_texture(self, k: int):
        env = self.environment()
        key = (str(self.settings.env), k)
        if key not in self._env_textures:
            image = np.ascontiguousarray(env.level(k), dtype=np.float32)
            h, w = image.shape[:2]
            # Half floats: half the memory traffic; 1e-3 relative, below display steps.
            tex = self.ctx.texture((w, h), 3, image.astype(np.float16).tobytes(), dtype="f2")
            tex.filter = (self._moderngl.LINEAR, self._moderngl.LINEAR)
            tex.repeat_x, tex.repeat_y = True, False
            self._env_textures[key] = tex
        return self._env_textures[key]

    def _coat_environment(self) -> tuple[object, object | None, float]:
        """The first-surface environment of the current gloss: (map, None, 0) when one
        map serves (a ladder level, or the two bracketing levels blended exactly on
        the CPU once per gloss change, :meth:`Environment.blend`), else (lo, hi, mix)
        for the shader to blend two fetches."""
        env = self.environment()
        key = (str(self.settings.env), float(self.lobe.exponent))
        if key == self._blend_key:
            return self._blend_result
        blended, (k_lo, k_hi, mix) = env.blend(self.lobe.exponent)
        if mix <= 0.0 or mix >= 1.0:
            result = (self._env_texture(k_lo if mix <= 0.0 else k_hi), None, 0.0)
        elif blended is None:
            result = (self._env_texture(k_lo), self._env_texture(k_hi), float(mix))
        else:
            h, w = blended.shape[:2]
            data = blended.astype(np.float16).tobytes()
            if self._blend_tex is not None and self._blend_tex.size == (w, h):
                self._blend_tex.write(data)
            else:
                if self._blend_tex is not None:
                    self._blend_tex.release()
                self._blend_tex = self.ctx.texture((w, h), 3, data, dtype="f2")
                self._blend_tex.filter = (self._moderngl.LINEAR, self._moderngl.LINEAR)
                self._blend_tex.repeat_x, self._blend_tex.repeat_y = True, False
            self.env_blends += 1
            result = (self._blend_tex, None, 0.0)
        self._blend_key, self._blend_result = key, result
        return result

    def _fullscreen_vao(self, key: tuple, prog):
        if key not in self._backgrounds:
            self._backgrounds[key] = self.ctx.vertex_array(prog, [])
        return self._backgrounds[key]

    def _vao(self, shape: str, defines: dict):
        key = (shape, tuple(sorted(defines.items())))
        if key not in self._vaos:
            if shape not in self._buffers:
                mesh = self._meshes.get(shape)
                if mesh is None:
                    mesh = SHAPE_MESHES[shape]() if shape in SHAPE_MESHES else mesh_by_name(shape)
                self._meshes[shape] = mesh
                vbo = self.ctx.buffer(mesh.interleaved().tobytes())
                ibo = self.ctx.buffer(mesh.indices.tobytes())
                self._buffers[shape] = (vbo, ibo)
            vbo, ibo = self._buffers[shape]
            prog = self._gl.program(self.ctx, "scene_vert.glsl", "scene_frag.glsl", defines)
            self._vaos[key] = self.ctx.vertex_array(
                prog, [(vbo, "3f 3f", "in_position", "in_normal")], ibo, index_element_size=4
            )
        return self._vaos[key]

    @staticmethod
    def _set(prog, name: str, value) -> None:
        if name in prog:
            if isinstance(value, bytes):
                prog[name].write(value)
            else:
                prog[name].value = value

    # -- drawing -------------------------------------------------------------------------

    def _frame_key(self, encode: bool) -> tuple:
        """Everything a frame depends on; equal keys mean equal frames."""
        return (self.settings, self.control_points.tobytes(), self.illuminant, self.observer,
                float(self.lobe.exponent), float(self.lobe.weight), self._env_generation,
                bool(encode), self.width, self.height)

    def _background_key(self, encode: bool) -> tuple | None:
        """What the background depends on: camera, environment, its brightness, the frame
        size and (displayed frames) the exposure; None when it is black."""
        s = self.settings
        scale = float(s.env_intensity) * float(s.background)
        if scale <= 0:
            return None
        return (str(s.env), self._env_generation, float(s.yaw_deg), float(s.pitch_deg),
                float(s.distance), s.projection, float(s.fov_deg), scale,
                float(s.exposure) if encode else None, bool(encode), self.width, self.height)

    def _frame_state(self, encode: bool) -> dict:
        """The per-change part of a frame (camera, uniforms, program, textures), made
        once per change of its inputs and reused by every frame until then."""
        key = self._frame_key(encode)
        if key == self._frame_state_key:
            return self._frame_state_value
        s = self.settings
        light = np.asarray(s.light_dir, dtype=np.float64)
        if not np.all(np.isfinite(light)) or np.linalg.norm(light) == 0:
            raise ValueError(f"light direction must be a non-zero vector, not {s.light_dir}")
        coat = self.lobe.weight > 0.0
        lut = self._lut()
        env_coat, env_hi, env_mix = self._coat_environment() if coat else (None, None, 0.0)
        view_proj, eye, forward = camera(s, self.width / self.height)
        defines = dict(EVALUATIONS[s.evaluation])
        if s.evaluation == "lut":
            defines["LUT_SIZE"] = int(s.lut_size)
        if encode:
            defines["ENCODE"] = 1
        if not coat:
            defines["NO_COAT"] = 1
        elif env_hi is not None:
            defines["ENV_PAIR"] = 1
        vao = self._vao(s.shape, defines)
        cp = self.control_points
        intensity = float(s.light_intensity)
        radius = float(s.light_radius_deg)
        n_eff = effective_exponent(self.lobe.exponent, radius)
        m = colour.display_matrix(self.illuminant, self.observer, s.display)
        values = {
            "u_view_proj": _gl_matrix(view_proj),
            "u_camera_pos": tuple(eye),
            "u_view_forward": tuple(forward),
            "u_orthographic": s.projection == "orthographic",
            "u_light_dir": tuple(light / np.linalg.norm(light)),
            "u_light_scale": intensity * (
                light_cosine_factor(radius) if s.evaluation == "lut" else 1.0),
            "u_light_radius": math.radians(radius),
            "u_light_spec": intensity * (n_eff + 1.0) / (2.0 * math.pi),
            "u_exponent_eff": float(n_eff),
            "u_weight": float(self.lobe.weight),
            "u_coat_index": float(gloss.COAT_INDEX),
            "u_ambient_rgb": tuple(float(s.ambient) * self._flop_rgb()),
            "u_env_intensity": float(s.env_intensity),
            "u_env": 2,
            "u_env_hi": 3,
            "u_env_mix": float(env_mix),
            "u_debug_gamut": bool(s.debug_gamut),
            "u_exposure": float(s.exposure),
            "u_lut_max_deg": LUT_MAX_DEG,
            "u_face_lab": tuple(cp[:, 0]),
            "u_flop_lab": tuple(cp[:, 1]),
            "u_theta_c": tuple(cp[:, 2]),
            "u_white_xyz": tuple(colour.white_xyz(self.illuminant, self.observer)),
            "u_xyz_to_rgb": _gl_matrix(m),
        }
        state = {
            "key": key,
            "vao": vao,
            "values": values,
            "lut": np.ascontiguousarray(lut, dtype=np.float32).tobytes(),
            "lut_key": self._lut_key,
            "cull": s.shape in CLOSED_SHAPES,
            "env_coat": env_coat,
            "env_hi": env_hi,
            "view_proj": view_proj,
            "forward": forward,
            "background_key": self._background_key(encode),
        }
        self._frame_state_key, self._frame_state_value = key, state
        return state

    def _upload(self, prog, state: dict) -> None:
        """Write the frame's uniforms into the (shared, cached) program only when it last
        held another frame's: ``prog.extra`` records which scene and frame wrote them
        (programs are shared by every scene of the context, e.g. the viewer's thumbnails)."""
        owner = prog.extra if isinstance(prog.extra, tuple) else (None, None, None)
        if owner[:2] != (self._token, state["key"]):
            for name, value in state["values"].items():
                self._set(prog, name, value)
        lut_key = owner[2] if owner[0] == self._token else None
        if "u_lut" in prog and lut_key != state["lut_key"]:
            prog["u_lut"].write(state["lut"])
            lut_key = state["lut_key"]
        prog.extra = (self._token, state["key"], lut_key)

    def _background_target(self, encode: bool, state: dict):
        """The cached background frame (colour + depth cleared to the far plane) for the
        state, rendered only when its inputs (:meth:`_background_key`) change; None when
        the background is black."""
        key = state["background_key"]
        if key is None:
            return None
        cached = self._background_cache.get(encode)
        if cached is not None and cached[0] == key:
            return cached[1]
        ctx, mgl = self.ctx, self._moderngl
        if cached is None or cached[1].size != (self.width, self.height):
            if cached is not None:
                self._release_background(encode)
            tex = ctx.texture((self.width, self.height), 4, dtype="f1" if encode else "f4")
            depth = ctx.depth_renderbuffer((self.width, self.height))
            fbo = ctx.framebuffer(color_attachments=[tex], depth_attachment=depth)
            objs = (fbo, tex, depth)
        else:
            objs = cached[2]
        fbo = objs[0]
        fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        ctx.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        ctx.disable(mgl.DEPTH_TEST | mgl.CULL_FACE | mgl.BLEND)
        s = self.settings
        bg = self._gl.program(ctx, "fullscreen_vert.glsl", "background_frag.glsl",
                              {"ENCODE": 1} if encode else None)
        vao = self._fullscreen_vao(("background", encode), bg)
        self._env_texture(MIRROR_LEVEL).use(0)
        for name, value in {
            "u_env": 0,
            "u_inv_view_proj": _gl_matrix(np.linalg.inv(state["view_proj"])),
            "u_view_forward": tuple(state["forward"]),
            "u_orthographic": s.projection == "orthographic",
            "u_background_scale": float(s.env_intensity) * float(s.background),
            "u_exposure": float(s.exposure),
        }.items():
            self._set(bg, name, value)
        vao.render(mgl.TRIANGLES, vertices=3)
        self._background_cache[encode] = (key, fbo, objs)
        self.background_renders += 1
        return fbo

    def _release_background(self, encode: bool) -> None:
        cached = self._background_cache.pop(encode, None)
        if cached is not None:
            self._gl.parking_framebuffer(self.ctx).use()
            for obj in cached[2]:
                obj.release()

    def draw(self, encode: bool = True, *, background: bool = True, surface: bool = True) -> None:
        """Draw a frame into the display (``encode``) or HDR target, without reading it
        back. ``background``/``surface`` off leave that part out (for timing parts).

        A frame starts from a copy of the cached background (colour and far-plane depth,
        :meth:`_background_target`; a clear when it is black), then draws the object
        over it; uniforms are written only when the frame's inputs changed."""
        ctx, mgl = self.ctx, self._moderngl
        state = self._frame_state(encode)
        target = self._display_fbo if encode else self._fbo
        source = self._background_target(encode, state) if background else None
        target.use()
        ctx.viewport = (0, 0, self.width, self.height)
        if source is not None:
            ctx.copy_framebuffer(target, source)
        else:
            ctx.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        if not surface:
            return
        ctx.disable(mgl.BLEND)
        ctx.enable(mgl.DEPTH_TEST)
        ctx.depth_func = "<"
        if state["cull"]:
            # Closed meshes: skip back faces (half the triangles of a sphere).
            ctx.front_face = "ccw"
            ctx.enable(mgl.CULL_FACE)
        else:
            ctx.disable(mgl.CULL_FACE)
        if state["env_coat"] is not None:
            state["env_coat"].use(2)
        if state["env_hi"] is not None:
            state["env_hi"].use(3)
        vao = state["vao"]
        self._upload(vao.program, state)
        vao.render(mgl.TRIANGLES)

    def render_hdr(self) -> np.ndarray:
        """(H, W, 3) float32 linear HDR display RGB, row 0 = top."""
        self.draw(encode=False)
        data = self._fbo.read(components=3, dtype="f4", attachment=0)
        img = np.frombuffer(data, dtype=np.float32).reshape(self.height, self.width, 3)
        return np.ascontiguousarray(img[::-1])

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 display-encoded (tone-mapped) image, row 0 = top."""
        self.draw(encode=True)
        # RGBA is the target's own layout: reading it is a copy, while an RGB read makes
        # Mesa convert (about 1 ms at 512^2 on llvmpipe); alpha is dropped below.
        data = self._display_fbo.read(components=4, dtype="f1")
        return rgba_to_rgb_top_down(data, self.width, self.height)

    def finish(self) -> None:
        """Wait for the GPU (for timing)."""
        self.ctx.finish()


def rgba_to_rgb_top_down(data: bytes, width: int, height: int) -> np.ndarray:
    """(H, W, 3) uint8 from bottom-up 8-bit RGBA rows (an OpenGL read-back), row 0 = top.

    Each pixel is copied as one 4-byte word to byte offset 3 i of the output, in
    increasing order, so every word's alpha byte is overwritten by the next pixel's
    red; only the first column of each row needs a second write (the rows are copied
    bottom-up, so the row above may have written its alpha there). About 10x faster
    than a numpy slice ``[..., :3]`` (whose inner copy is 3 bytes long).
    """
    words = np.frombuffer(data, dtype=np.uint32, count=width * height).reshape(height, width)
    out = np.empty(height * width * 3 + 1, dtype=np.uint8)
    packed = np.ndarray((height, width), dtype=np.uint32, buffer=out, strides=(3 * width, 3))
    packed[...] = words[::-1]
    img = out[:-1].reshape(height, width, 3)
    rgba = np.frombuffer(data, dtype=np.uint8, count=width * height * 4)
    img[:, 0] = rgba.reshape(height, width, 4)[::-1, 0, :3]
    return img


def strip_image(
    control_points: np.ndarray,
    gloss_gu: float,
    width: int,
    height: int,
    strip_max_deg: float = 110.0,
    illuminant: str = "D65",
    observer: str = "10",
    display: str = "srgb",
) -> np.ndarray:
    """The paper's palette bar (section 5.6) as (H, W, 3) uint8, on the CPU.

    Column x shows the subsurface colour at theta = strip_max * (x + 0.5) / W,
    converted to linear display RGB, clipped to [0, 1] and sRGB-encoded (no tone
    map: a colorimetric swatch). A frame of ``floor(0.08 H)`` rows (at least one when
    H >= 10, never more than 10 % of H) above and below the bar shows the gloss as
    its grey level, round(255 * GU / 100) with GU clipped to 0..100; the left and
    right edges carry no frame, so every column keeps its angle.
    """
    width, height = int(width), int(height)
    if width < 1 or height < 1:
        raise ValueError(f"strip size must be positive, not {width}x{height}")
    if not (strip_max_deg > 0 and math.isfinite(strip_max_deg)):
        raise ValueError(f"strip maximum angle must be > 0, not {strip_max_deg}")
    theta = strip_max_deg * (np.arange(width) + 0.5) / width
    lab = curve_lab(theta, control_points)
    rgb = np.asarray(colour.lab_to_display_linear(lab, illuminant, observer, display))
    row = np.round(np.asarray(colour.srgb_encode(rgb)) * 255.0).astype(np.uint8)
    img = np.repeat(row[None, :, :], height, axis=0)
    border = max(1, int(STRIP_BORDER_FRACTION * height)) if height >= 10 else 0
    if border:
        grey = np.uint8(round(255.0 * min(max(float(gloss_gu), 0.0), 100.0) / 100.0))
        img[:border] = grey
        img[height - border :] = grey
    return img


def _as_tuple3(values: Sequence[float]) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in values)
    return (x, y, z)
