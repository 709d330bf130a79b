"""The render scene: a paint design on a mesh in an environment, drawn headless with moderngl.

Used by ``gonio render``, the viewer and the tests, so all three show the same
pixels. Per frame the GPU evaluates, per pixel, the aspecular angle (paper eq. 4),
looks the subsurface colour up in a baked 1-D texture, and adds the Fresnel-weighted
normalised Phong first surface from the key light and the prefiltered environment
(``shaders/scene_frag.glsl``). What does not change is not recomputed:

- the colour LUT (linear display RGB over theta) is rebuilt only when the control
  points, the reference white or the display change (``lut_builds`` counts it);
- prefiltered environment levels are made only for the ladder levels the gloss
  needs (two), cached on disk and kept as textures per (environment, level);
- meshes and their vertex arrays are made once per shape and program variant.

LUT resolution: :data:`LUT_SIZE` = 256 texels over 0..180°, linear filtering.
Measured (``gonio bench render``) against exact per-pixel evaluation over the seven
bundled sample panels: max ΔE00 0.009 at 256 texels (0.036 at 128, 0.15 at 64,
0.60 at 32), in rendered frames and for the curve alone; the paper's per-vertex
evaluation is off by up to ΔE00 15-35 at silhouettes and highlights (p99 1.4-1.6).

Output: :meth:`Scene.render_hdr` returns the linear HDR target (float32, linear
display RGB, unclipped); :meth:`Scene.render` applies the display encoding
(exposure, the tone map of :func:`gonio_fit.colour.tone_map`, sRGB transfer curve).
With ``debug_gamut`` the subsurface colours outside the display gamut show as
magenta stripes over a grey luminance image.

:func:`strip_image` draws the paper's palette bar (section 5.6) on the CPU.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from gonio_fit import colour, gloss, model
from gonio_fit.environment import Environment, ladder
from gonio_fit.meshes import Mesh, mesh_by_name

__all__ = [
    "LUT_MAX_DEG",
    "LUT_SIZE",
    "STRIP_BORDER_FRACTION",
    "Scene",
    "SceneSettings",
    "camera",
    "curve_lab",
    "lut_rgb",
    "strip_image",
]

LUT_SIZE = 256
LUT_MAX_DEG = 180.0
#: Height of the gloss frame above and below the palette bar, as a fraction of the height.
STRIP_BORDER_FRACTION = 0.08
CLOSED_SHAPES = ("sphere", "car")
EVALUATIONS = {"lut": {}, "exact": {"EXACT": 1}, "per_vertex": {"PER_VERTEX": 1}}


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


def lut_rgb(
    control_points: np.ndarray,
    size: int = LUT_SIZE,
    illuminant: str = "D65",
    observer: str = "10",
    display: str = "srgb",
) -> np.ndarray:
    """(size, 3) float32 linear display RGB of the curve at theta = i/(size-1) * 180°."""
    theta = np.linspace(0.0, LUT_MAX_DEG, int(size))
    lab = curve_lab(theta, control_points)
    rgb = np.asarray(colour.lab_to_display_linear(lab, illuminant, observer, display))
    return rgb.astype(np.float32)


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

        from . import gl

        self._moderngl = moderngl
        self.ctx = ctx if ctx is not None else gl.standalone_context()
        self._gl = gl
        self.settings = SceneSettings()
        self.control_points = np.array([[50.0, 50.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        self.gloss_gu = 0.0
        self.illuminant, self.observer = "D65", "10"
        self.lobe = gloss.lobe_from_gu(0.0)
        self.lut_builds = 0
        self._lut_key: tuple | None = None
        self._lut_tex = None
        self._lut_values: np.ndarray | None = None
        self._meshes: dict[str, Mesh] = {}
        self._vaos: dict[tuple[str, str], object] = {}
        self._buffers: dict[str, tuple] = {}
        self._environments: dict[str, Environment] = {}
        self._env_textures: dict[tuple[str, int], object] = {}
        self._fullscreen = self._display_vao = None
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
    ) -> None:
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
        if settings.lut_size < 2:
            raise ValueError("lut_size must be at least 2")
        self.settings = settings

    def resize(self, width: int, height: int) -> None:
        width, height = int(width), int(height)
        if width < 1 or height < 1:
            raise ValueError(f"size must be positive, not {width}x{height}")
        self._gl.parking_framebuffer(self.ctx).use()
        for obj in (self._fbo, self._display_fbo, self._hdr_tex, self._depth, self._display_tex):
            if obj is not None:
                obj.release()
        self.width, self.height = width, height
        ctx = self.ctx
        self._hdr_tex = ctx.texture((width, height), 4, dtype="f4")
        self._depth = ctx.depth_renderbuffer((width, height))
        self._fbo = ctx.framebuffer(color_attachments=[self._hdr_tex], depth_attachment=self._depth)
        self._display_tex = ctx.texture((width, height), 4, dtype="f1")
        self._display_fbo = ctx.framebuffer(color_attachments=[self._display_tex])

    def release(self) -> None:
        """Release every GL object this scene made (the shared context stays)."""
        self._gl.parking_framebuffer(self.ctx).use()
        objs = [
            self._fbo,
            self._display_fbo,
            self._hdr_tex,
            self._depth,
            self._display_tex,
            self._lut_tex,
            self._fullscreen,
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
        self._fbo = self._display_fbo = self._lut_tex = self._fullscreen = None
        self._display_vao = None
        self._hdr_tex = self._depth = self._display_tex = None

    # -- resources -----------------------------------------------------------------------

    def _lut(self):
        s = self.settings
        key = (
            self.control_points.tobytes(),
            self.illuminant.upper(),
            self.observer,
            s.display,
            int(s.lut_size),
        )
        if key != self._lut_key:
            values = lut_rgb(
                self.control_points, s.lut_size, self.illuminant, self.observer, s.display
            )
            if self._lut_tex is not None and self._lut_tex.width == s.lut_size:
                self._lut_tex.write(values.tobytes())
            else:
                if self._lut_tex is not None:
                    self._lut_tex.release()
                self._lut_tex = self.ctx.texture(
                    (int(s.lut_size), 1), 3, values.tobytes(), dtype="f4"
                )
                self._lut_tex.filter = (self._moderngl.LINEAR, self._moderngl.LINEAR)
                self._lut_tex.repeat_x = self._lut_tex.repeat_y = False
            self._lut_values = values
            self._lut_key = key
            self.lut_builds += 1
        return self._lut_tex

    def _flop_rgb(self) -> np.ndarray:
        self._lut()
        return self._lut_values[-1].astype(np.float64)

    def environment(self) -> Environment:
        spec = str(self.settings.env)
        if spec not in self._environments:
            self._environments[spec] = Environment.from_spec(spec)
        return self._environments[spec]

    def set_environment(self, name: str, environment: Environment) -> None:
        """Register an in-memory environment under ``name`` (use it with env=name)."""
        for key in [k for k in self._env_textures if k[0] == name]:
            self._env_textures.pop(key).release()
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

    def _vao(self, shape: str, evaluation: str):
        key = (shape, evaluation)
        if key not in self._vaos:
            if shape not in self._buffers:
                mesh = self._meshes.get(shape) or mesh_by_name(shape)
                self._meshes[shape] = mesh
                vbo = self.ctx.buffer(mesh.interleaved().tobytes())
                ibo = self.ctx.buffer(mesh.indices.tobytes())
                self._buffers[shape] = (vbo, ibo)
            vbo, ibo = self._buffers[shape]
            prog = self._program(evaluation)
            self._vaos[key] = self.ctx.vertex_array(
                prog, [(vbo, "3f 3f", "in_position", "in_normal")], ibo, index_element_size=4
            )
        return self._vaos[key]

    def _program(self, evaluation: str):
        return self._gl.program(
            self.ctx, "scene_vert.glsl", "scene_frag.glsl", EVALUATIONS[evaluation]
        )

    @staticmethod
    def _set(prog, name: str, value) -> None:
        if name in prog:
            if isinstance(value, bytes):
                prog[name].write(value)
            else:
                prog[name].value = value

    # -- drawing -------------------------------------------------------------------------

    def _draw(self) -> None:
        s = self.settings
        ctx = self.ctx
        self._fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        ctx.disable(self._moderngl.BLEND | self._moderngl.CULL_FACE)
        ctx.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        view_proj, eye, forward = camera(s, self.width / self.height)
        ortho = s.projection == "orthographic"
        k_lo, k_hi, mix = ladder(self.lobe.exponent)
        env_lo, env_hi = self._env_texture(k_lo), self._env_texture(k_hi)
        env_base = self._env_texture(100)  # >= MIRROR_LEVEL: the unfiltered map

        # Background: the environment along the camera rays.
        if self._fullscreen is None:
            bg = self._gl.program(ctx, "fullscreen_vert.glsl", "background_frag.glsl")
            self._fullscreen = ctx.vertex_array(bg, [])
        bg = self._fullscreen.program
        ctx.disable(self._moderngl.DEPTH_TEST)
        env_base.use(0)
        self._set(bg, "u_env", 0)
        self._set(bg, "u_inv_view_proj", _gl_matrix(np.linalg.inv(view_proj)))
        self._set(bg, "u_view_forward", tuple(forward))
        self._set(bg, "u_orthographic", ortho)
        self._set(bg, "u_env_intensity", float(s.env_intensity))
        self._set(bg, "u_background", float(s.background))
        self._fullscreen.render(self._moderngl.TRIANGLES, vertices=3)

        ctx.enable(self._moderngl.DEPTH_TEST)
        if s.shape in CLOSED_SHAPES:
            # Closed meshes: skip back faces (half the fragments of a sphere).
            ctx.front_face = "ccw"
            ctx.enable(self._moderngl.CULL_FACE)
        vao = self._vao(s.shape, s.evaluation)
        prog = vao.program
        cp = self.control_points
        light = np.asarray(s.light_dir, dtype=np.float64)
        if not np.all(np.isfinite(light)) or np.linalg.norm(light) == 0:
            raise ValueError(f"light direction must be a non-zero vector, not {s.light_dir}")
        self._lut().use(1)
        env_lo.use(2)
        env_hi.use(3)
        m = colour.display_matrix(self.illuminant, self.observer, s.display)
        values = {
            "u_view_proj": _gl_matrix(view_proj),
            "u_camera_pos": tuple(eye),
            "u_view_forward": tuple(forward),
            "u_orthographic": ortho,
            "u_light_dir": tuple(light / np.linalg.norm(light)),
            "u_light_intensity": float(s.light_intensity),
            "u_light_radius": math.radians(float(s.light_radius_deg)),
            "u_exponent": float(self.lobe.exponent),
            "u_weight": float(self.lobe.weight),
            "u_coat_index": float(gloss.COAT_INDEX),
            "u_ambient_rgb": tuple(float(s.ambient) * self._flop_rgb()),
            "u_env_intensity": float(s.env_intensity),
            "u_env_lo": 2,
            "u_env_hi": 3,
            "u_env_mix": float(mix),
            "u_debug_gamut": bool(s.debug_gamut),
            "u_lut": 1,
            "u_lut_size": float(s.lut_size),
            "u_lut_max_deg": LUT_MAX_DEG,
            "u_face_lab": tuple(cp[:, 0]),
            "u_flop_lab": tuple(cp[:, 1]),
            "u_theta_c": tuple(cp[:, 2]),
            "u_white_xyz": tuple(colour.white_xyz(self.illuminant, self.observer)),
            "u_xyz_to_rgb": _gl_matrix(m),
        }
        for name, value in values.items():
            self._set(prog, name, value)
        vao.render(self._moderngl.TRIANGLES)

    def render_hdr(self) -> np.ndarray:
        """(H, W, 3) float32 linear HDR display RGB, row 0 = top."""
        self._draw()
        data = self._fbo.read(components=3, dtype="f4", attachment=0)
        img = np.frombuffer(data, dtype=np.float32).reshape(self.height, self.width, 3)
        return np.ascontiguousarray(img[::-1])

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 display-encoded (tone-mapped) image, row 0 = top."""
        self._draw()
        self._encode()
        data = self._display_fbo.read(components=3, dtype="f1")
        img = np.frombuffer(data, dtype=np.uint8).reshape(self.height, self.width, 3)
        return np.ascontiguousarray(img[::-1])

    def _encode(self) -> None:
        ctx = self.ctx
        prog = self._gl.program(ctx, "fullscreen_vert.glsl", "display_frag.glsl")
        if self._display_vao is None:
            self._display_vao = ctx.vertex_array(prog, [])
        self._display_fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        ctx.disable(self._moderngl.DEPTH_TEST)
        self._hdr_tex.use(0)
        self._set(prog, "u_hdr", 0)
        self._set(prog, "u_exposure", float(self.settings.exposure))
        self._display_vao.render(self._moderngl.TRIANGLES, vertices=3)

    def finish(self) -> None:
        """Wait for the GPU (for timing)."""
        self.ctx.finish()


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
