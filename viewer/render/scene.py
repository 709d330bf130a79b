"""The render scene: a paint design on a mesh in an environment, drawn headless with moderngl.

Used by ``gonio render``, the viewer and the tests, so all three show the same
pixels. The maths lives beside it, GL-free: :mod:`.camera` (orbit camera and
projections), :mod:`.lut` (the baked curve), :mod:`.lights` (the environment as
lights), :mod:`.flakes` (sparkle parameters), :mod:`.gamut` (display gamut mapping),
:mod:`.strip` (the palette bar), :mod:`.meshes`, :mod:`.environment`.

Per frame the GPU evaluates, per pixel (``shaders/scene_frag.glsl``):

- the subsurface colour lit by every light with its own aspecular angle (paper
  eq. 4): the key light, an explicit light placed in the environment (drawn in
  the background where it is, so the highlight and the visible light agree), and
  ``env_lights`` directional lights extracted from the environment by median cut
  (:func:`.lights.median_cut`), each read from the design's curve LUT: the
  environment's lights summed into a map over directions once per design,
  environment and camera (:mod:`.envmap`, ``shaders/envmap_frag.glsl``) and read per
  pixel with three texture fetches, whatever the number of lights;
- the Fresnel-weighted normalised Phong first surface from the key light and the
  prefiltered environment (ladder levels made once per environment, cached on
  disk, the two around the gloss blended);
- metallic flakes (sparkle) fixed in object space, off for solids;
- the display encoding: gamut mapping (:func:`gonio_fit.colorimetry.gamut_map` per
  pixel in the design's Lab, :mod:`.gamut`), tone map, sRGB curve and dithering
  before the 8-bit target.

Frames are drawn into a multisampled target (``samples``, 4 by default: anti-aliased
silhouettes) and resolved; the background (the environment behind the object,
depending only on the camera, environment, key light, exposure and size) is
rendered once per change into a texture and composited behind the object on the
far plane. What does not change per pixel is computed on the CPU once per change:
the LUT (``lut_builds``), the light set per environment, the coat's blended map
(``env_blends``), uniforms per frame key.

Interaction frames (``preview``, while a drag or slider moves): the object shaded at
half the width and height without multisampling, upsampled bilinearly with its
coverage over the full-resolution background, the coat from the two ladder levels
around the gloss (no CPU blend); the same lights, flakes and colour path. A preview
is shaded deferred (``SceneSettings.deferred``): the mesh first writes position,
normal and material per pixel (``shaders/gbuffer_frag.glsl``), then one full-screen
pass shades each covered pixel once (llvmpipe's early depth test drops the empty
pixel blocks), the same pixels as shading while rasterising, without the cost of the
many partly covered pixel blocks small triangles make; only the pixels the object's
projected mesh can reach are upsampled, over a copy of the background. Frames whose
shaded size is small (previews, thumbnails) draw the half-tessellated
:data:`COARSE_MESHES` (llvmpipe shades at least a 4x4 block per triangle), deferred
previews of the car the coarser :data:`PREVIEW_MESHES` one (its geometry pass costs
per triangle).

``split`` with a standard set (:meth:`Scene.set_standard`) draws the standard on the
left half and the design on the right half of the same object.
:meth:`Scene.render_tiles` draws several designs side by side in one framebuffer (a
Variations grid: one clear, background pass and read-back for all); the sphere's tiles
without a mesh or multisampling (:mod:`.tiles`: the ray meets the sphere per pixel, the
silhouette anti-aliased from its distance to the edge, each covered pixel shaded once)
and their environment maps baked together on the CPU (:mod:`.tile_maps`).

Output: :meth:`Scene.render_hdr` returns the linear HDR target (float32, linear
display RGB, unclipped, not gamut-mapped); :meth:`Scene.render` the display
encoding of the same radiance. With ``debug_gamut`` the pixels the gamut mapping
moved show magenta stripes (displayed frames).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from gonio_fit.viewer.render import gamut
from gonio_fit.viewer.render.camera import DEFAULT_VIEWS, camera, gl_matrix
from gonio_fit.viewer.render.environment import MIRROR_LEVEL, Environment, ladder
from gonio_fit.viewer.render.envmap import ENV_MAP_SIZE, map_frame
from gonio_fit.viewer.render.flakes import NO_FLAKES, Flakes, flakes_for
from gonio_fit.viewer.render.lights import DEFAULT_ENV_LIGHTS, MAX_ENV_LIGHTS, LightSet, median_cut
from gonio_fit.viewer.render.lut import (
    LUT_MAX_DEG,
    LUT_SIZE,
    MAX_LUT_SIZE,
    curve_lab,
    disk_average_matrix,
    effective_exponent,
    light_cosine_factor,
    lut_rgb,
)
from gonio_fit.viewer.render.meshes import GLASS, RIM, TYRE, Mesh, car_body, mesh_by_name, sphere
from gonio_fit.viewer.render.strip import STRIP_BORDER_FRACTION, strip_image
from gonio_fit.viewer.render.tile_maps import TileMapBaker
from gonio_fit.viewer.render.tiles import (
    DISK_MARGIN_PX,
    DISK_SIDES,
    MESH_ONLY_DEFINES,
    SPHERE_RADIUS,
    disk_radius,
    sphere_tile_program,
)

from gonio_fit import colorimetry as colour
from gonio_fit import gloss

__all__ = [
    "DEFAULT_VIEWS",
    "LUT_MAX_DEG",
    "LUT_SIZE",
    "STRIP_BORDER_FRACTION",
    "Flakes",
    "Scene",
    "SceneSettings",
    "camera",
    "curve_lab",
    "disk_average_matrix",
    "lut_rgb",
    "rgba_to_rgb_top_down",
    "strip_image",
]

CLOSED_SHAPES = ("sphere", "car")
#: Tessellations drawn for the built-in closed shapes: as fine as the silhouette needs
#: (sphere: chord error 0.25 px at 512^2, 0.36 px at 1280x720), not finer: small
#: triangles make llvmpipe shade many partly covered pixel blocks.
SHAPE_MESHES = {
    "sphere": lambda: sphere(n_lat=36, n_lon=72),
    "car": lambda: car_body(n_length=160, n_around=96),
}
#: The same shapes at half the tessellation, drawn when the shaded frame's smaller
#: side is at most :data:`COARSE_MESH_PIXELS` (previews, thumbnails): the sphere's chord
#: error stays about 0.5 px there. llvmpipe shades at least a 4x4 pixel block per
#: triangle, so on small frames the triangle count, not the pixel count, sets the cost.
COARSE_MESH_PIXELS = 300
COARSE_MESHES = {
    "sphere": lambda: sphere(n_lat=18, n_lon=36),
    "car": lambda: car_body(n_length=80, n_around=48),
}
#: Coarser still for frames whose smaller side is at most :data:`SMALL_MESH_PIXELS` (a
#: Variations tile of 160 px: the sphere spans about 140 px there, and 15° steps keep its
#: chord error at 0.6 px, which the 4x MSAA silhouette hides). Fewer triangles, fewer
#: partly covered 4 x 4 blocks that llvmpipe shades whole (see ``gonio bench render``).
SMALL_MESH_PIXELS = 200
SMALL_MESHES = {"sphere": lambda: sphere(n_lat=12, n_lon=24)}
#: Drawn by a deferred preview (``SceneSettings.deferred``) where a forward frame of
#: its size would draw a coarse or small mesh: the car at a third of the default tessellation (6,000
#: triangles, half the coarse mesh's; the wheel arches and shoulder a little softer,
#: chord error under a pixel of the viewer's 210 px preview). Deferred, the shading no
#: longer depends on the triangles, but the geometry pass still costs about 0.5 µs a
#: triangle on llvmpipe (3 ms of the car's preview at 6,000; ``gonio bench render``).
PREVIEW_MESHES = {"car": lambda: car_body(n_length=56, n_around=32)}
_PREVIEW_LEVEL = 3
_MESH_TABLES = (SHAPE_MESHES, COARSE_MESHES, SMALL_MESHES, PREVIEW_MESHES)
_SCENE_TOKENS = itertools.count(1)
_UNSET = object()
EVALUATIONS = {
    "lut": {"LUT_SIZE": LUT_SIZE}, "exact": {"EXACT": 1}, "per_vertex": {"PER_VERTEX": 1}
}
#: Non-paint materials of the car (albedo, coat weight): dark glass, tyre rubber, rims.
MATERIALS = {GLASS: (0.012, 1.0), TYRE: (0.025, 0.10), RIM: (0.28, 0.6)}
_MATERIAL_ALBEDO = np.zeros((4, 3), dtype=np.float32)
_MATERIAL_COAT = np.zeros(4, dtype=np.float32)
for _material, (_albedo, _coat) in MATERIALS.items():
    _MATERIAL_ALBEDO[_material], _MATERIAL_COAT[_material] = _albedo, _coat
_MATERIAL_ALBEDO, _MATERIAL_COAT = _MATERIAL_ALBEDO.tobytes(), _MATERIAL_COAT.tobytes()
#: Multisample anti-aliasing of the offscreen target (capped by the driver's maximum).
DEFAULT_SAMPLES = 4
#: The fraction of the width and height a preview frame is shaded at.
PREVIEW_SCALE = 0.5
#: The smallest angular radius the key light is drawn with in the background.
_KEY_DRAW_MIN_DEG = 0.5


@dataclasses.dataclass(frozen=True)
class SceneSettings:
    """Everything about a frame except the paint design (all fields have defaults).

    ``light_dir`` points from the surface to the key light (world space, y up; the
    camera orbits the origin at ``distance`` by ``yaw_deg``/``pitch_deg`` from +z).
    ``light_radius_deg`` > 0 makes the key light a disk (area light) of that angular
    radius; 0 is a directional light. ``key_light`` False leaves the environment alone
    to light the paint. ``env_lights`` is the number of lights (a power of two, 0 =
    none) the environment lights the subsurface colour with. ``ambient`` adds that
    fraction of the flop colour (a fill; 0 now that the environment lights the paint).
    ``sparkle`` False hides the flakes. ``split`` shows the standard
    (:meth:`Scene.set_standard`) on the left half. ``evaluation`` picks the subsurface
    path: the baked LUT (default), exact per-pixel evaluation, or the paper's per-vertex
    evaluation. ``debug_gamut`` overlays the gamut-mapped pixels. ``preview`` marks an
    interaction frame (a drag or a slider moving): the object is shaded at
    :data:`PREVIEW_SCALE` of the resolution without multisampling and upsampled over
    the full-resolution background, and the coat reads its two ladder levels (no CPU
    blend); the same lights, flakes and colour path, so a preview differs from the
    full frame only in sharpness (``gonio bench render`` reports the ΔE00). Render
    once more without it when the interaction stops. ``env_map_size`` is the side of
    the map the environment's lights are baked into for the LUT evaluation
    (:mod:`.envmap`; previews and tiles use half the side); 0 sums the lights per
    pixel (the reference). ``deferred`` (previews with the LUT or exact evaluation):
    the object is drawn in two passes, its geometry (position, normal, material per
    pixel) and then the shading once per covered pixel (:meth:`Scene.draw`); False
    shades while rasterising (the reference: the same pixels, at the cost of every
    pixel block the mesh's small triangles touch).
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
    key_light: bool = True
    env_lights: int = DEFAULT_ENV_LIGHTS
    ambient: float = 0.0
    env_intensity: float = 1.0
    background: float = 1.0
    exposure: float = 1.0
    projection: str = "perspective"
    fov_deg: float = 42.0
    evaluation: str = "lut"
    lut_size: int = LUT_SIZE
    sparkle: bool = True
    split: bool = False
    preview: bool = False
    env_map_size: int = ENV_MAP_SIZE
    deferred: bool = True


@dataclasses.dataclass(frozen=True)
class _Design:
    control_points: np.ndarray
    gloss_gu: float
    lobe: gloss.Lobe
    illuminant: str
    observer: str
    flakes: Flakes
    #: theta_deg -> L*a*b*: the design's own curve where it is not the bare quadratic
    #: (a measured design's residual layer); None: the control points' curve.
    curve: object = None

    def key(self) -> tuple:
        return (self.control_points.tobytes(), self.illuminant.upper(), self.observer,
                float(self.lobe.exponent), float(self.lobe.weight), self.flakes, self.curve)


def _design(control_points, gloss_gu, illuminant, observer, flakes, texture,
            curve=None) -> _Design:
    cp = np.array(control_points, dtype=np.float64).reshape(3, 3)
    if not np.all(np.isfinite(cp)):
        raise ValueError("control points must be finite")
    colour.white_xyz(illuminant, observer)  # validates the pair
    cp.setflags(write=False)
    chosen = flakes if flakes is not None else flakes_for(cp, texture)
    return _Design(cp, float(gloss_gu), gloss.lobe_from_gu(float(gloss_gu)), str(illuminant),
                   str(observer), chosen.validated(), curve)


class Scene:
    """A headless renderer of one design (see the module docstring)."""

    def __init__(self, width: int = 512, height: int = 512, ctx=None,
                 samples: int = DEFAULT_SAMPLES) -> None:
        import moderngl
        from gonio_fit.viewer.render import context as gl

        self._moderngl = moderngl
        self.ctx = ctx if ctx is not None else gl.standalone_context()
        self._gl = gl
        self.samples = int(max(0, min(int(samples), self.ctx.max_samples)))
        #: :meth:`render_tiles` draws the sphere without a mesh (False: from its mesh,
        #: multisampled, as other shapes; the reference for ``gonio bench render``).
        self.sphere_tiles = True
        self.settings = SceneSettings()
        self.design = _design(np.array([[50.0, 50.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
                              0.0, "D65", "10", NO_FLAKES, None)
        self.standard: _Design | None = None
        self.lut_builds = 0
        self.env_blends = 0
        self.background_renders = 0
        self.env_map_builds = 0
        self._env_maps: dict[tuple, tuple] = {}  # key -> (textures, objects)
        self._env_map_slots = 2  # the design's and the standard's; a tile grid's: one each
        self._tile_targets: dict[tuple, tuple] = {}  # (count, ms) -> (fbo, resolved, objects)
        self._tile_bakers: dict[tuple, TileMapBaker] = {}  # the tiles' map bakers (tile_maps)
        self._luts: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._lights: dict[tuple, LightSet] = {}
        self._token = next(_SCENE_TOKENS)  # marks the uniforms this scene wrote
        self._env_generation = 0  # bumped by set_environment
        self._states: dict[tuple, dict] = {}
        self._display_cache: dict[tuple, dict] = {}
        self._camera_cache: tuple | None = None  # (key, camera(), map_frame)
        self._box_cache: tuple | None = None  # (key, a preview object's output box)
        self._background_cache: dict[bool, tuple] = {}  # encode -> (key, fbo, objects)
        self._meshes: dict[tuple, Mesh] = {}
        self._vaos: dict[tuple, object] = {}
        self._buffers: dict[tuple, tuple] = {}
        self._environments: dict[str, Environment] = {}
        self._env_textures: dict[tuple[str, int], object] = {}
        self._blends: dict[tuple, tuple] = {}  # (env, exponent) -> (result, owned texture)
        self._fullscreen: dict[tuple, object] = {}
        self._targets: dict[bool, tuple] = {}
        self._preview_targets: dict[bool, tuple] = {}  # encode -> (fbo, texture, objects)
        self._gbuffer: tuple | None = None  # (fbo, position texture, normal texture, objects)
        self._shading_targets: dict[bool, object] = {}  # encode -> deferred shading fbo
        self.resize(width, height)

    # -- the design (public attributes of the main design) ---------------------------------

    @property
    def control_points(self) -> np.ndarray:
        return self.design.control_points

    @property
    def gloss_gu(self) -> float:
        return self.design.gloss_gu

    @property
    def lobe(self) -> gloss.Lobe:
        return self.design.lobe

    @property
    def illuminant(self) -> str:
        return self.design.illuminant

    @property
    def observer(self) -> str:
        return self.design.observer

    @property
    def flakes(self) -> Flakes:
        return self.design.flakes

    def set_design(self, control_points: np.ndarray, gloss_gu: float, illuminant: str = "D65",
                   observer: str = "10", *, flakes: Flakes | None = None,
                   texture: dict | None = None, curve=None) -> None:
        """The design drawn. ``flakes`` None: the defaults for its paint type, driven by
        measured sparkle values in ``texture`` (``Sample.extra["texture"]``) if given.
        ``curve`` (theta_deg -> L*a*b* (..., 3)), if given, is what the colour table is
        built from instead of the clamped quadratic (a bound method of the same design
        object compares equal, so an unchanged design keeps its table)."""
        self.design = _design(control_points, gloss_gu, illuminant, observer, flakes, texture,
                              curve)

    def set_standard(self, control_points: np.ndarray | None, gloss_gu: float = 0.0,
                     illuminant: str = "D65", observer: str = "10", *,
                     flakes: Flakes | None = None, texture: dict | None = None) -> None:
        """The standard shown on the left half when ``settings.split`` (None: no standard)."""
        self.standard = (None if control_points is None else
                         _design(control_points, gloss_gu, illuminant, observer, flakes, texture))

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
        if settings.env_map_size and not (16 <= settings.env_map_size <= 1024):
            raise ValueError("env_map_size must be 0 or in 16..1024")
        n = int(settings.env_lights)
        if n < 0 or n > MAX_ENV_LIGHTS or (n & (n - 1)):
            raise ValueError(f"env_lights must be 0 or a power of two up to {MAX_ENV_LIGHTS}")
        self.settings = settings

    # -- targets -------------------------------------------------------------------------

    def resize(self, width: int, height: int) -> None:
        width, height = int(width), int(height)
        if width < 1 or height < 1:
            raise ValueError(f"size must be positive, not {width}x{height}")
        self._gl.parking_framebuffer(self.ctx).use()
        for encode in list(self._background_cache):
            self._release_background(encode)
        self._release_targets()
        self.width, self.height = width, height
        ctx = self.ctx
        # Per output (float HDR for render_hdr, 8-bit display for render): a multisampled
        # colour + depth target drawn into, resolved into a single-sample texture read back.
        for encode, dtype in ((False, "f4"), (True, "f1")):
            objs = []
            if self.samples > 1:
                colour_rb = ctx.renderbuffer((width, height), 4, samples=self.samples, dtype=dtype)
                depth_rb = ctx.depth_renderbuffer((width, height), samples=self.samples)
                ms = ctx.framebuffer(color_attachments=[colour_rb], depth_attachment=depth_rb)
                objs += [ms, colour_rb, depth_rb]
            tex = ctx.texture((width, height), 4, dtype=dtype)
            depth = ctx.depth_renderbuffer((width, height))
            resolved = ctx.framebuffer(color_attachments=[tex], depth_attachment=depth)
            objs += [resolved, tex, depth]
            draw_target = objs[0] if self.samples > 1 else resolved
            self._targets[encode] = (draw_target, resolved, tex, objs)

    @property
    def _display_fbo(self):
        """The resolved 8-bit display framebuffer (read by :meth:`render`)."""
        return self._targets[True][1]

    @property
    def _fbo(self):
        return self._targets[False][1]

    @property
    def display_texture(self):
        """The resolved 8-bit RGBA texture of the last displayed frame (bottom-up)."""
        return self._targets[True][2]

    def _release_targets(self) -> None:
        for _, _, _, objs in self._targets.values():
            for obj in objs:
                obj.release()
        self._targets.clear()
        for _, _, objs in (*self._preview_targets.values(), *self._tile_targets.values()):
            for obj in objs:
                obj.release()
        self._preview_targets.clear()
        self._tile_targets.clear()
        for fbo in self._shading_targets.values():
            fbo.release()
        self._shading_targets.clear()
        if self._gbuffer is not None:
            for obj in self._gbuffer[3]:
                obj.release()
            self._gbuffer = None

    def preview_size(self) -> tuple[int, int]:
        """The (width, height) a preview frame is shaded at."""
        return (max(1, round(self.width * PREVIEW_SCALE)),
                max(1, round(self.height * PREVIEW_SCALE)))

    def _preview_target(self, encode: bool) -> tuple:
        """(framebuffer, colour texture) of the reduced-resolution preview, made on
        first use per output kind; released with the other targets on resize."""
        if encode not in self._preview_targets:
            size = self.preview_size()
            tex = self.ctx.texture(size, 4, dtype="f1" if encode else "f4")
            tex.filter = (self._moderngl.LINEAR, self._moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            depth = self.ctx.depth_renderbuffer(size)
            fbo = self.ctx.framebuffer(color_attachments=[tex], depth_attachment=depth)
            self._preview_targets[encode] = (fbo, tex, (fbo, tex, depth))
        return self._preview_targets[encode]

    def _gbuffer_target(self) -> tuple:
        """(framebuffer, position texture, normal texture) of a deferred preview's
        geometry pass (``shaders/gbuffer_frag.glsl``): float32 RGBA at the preview size,
        made on first use; released with the other targets on resize."""
        if self._gbuffer is None:
            size = self.preview_size()
            textures = [self.ctx.texture(size, 4, dtype="f4") for _ in range(2)]
            for tex in textures:
                tex.filter = (self._moderngl.NEAREST, self._moderngl.NEAREST)
            depth = self.ctx.depth_renderbuffer(size)
            fbo = self.ctx.framebuffer(color_attachments=textures, depth_attachment=depth)
            self._gbuffer = (fbo, *textures, (fbo, *textures, depth))
        return self._gbuffer[:3]

    def _shading_target(self, encode: bool):
        """The framebuffer a deferred preview is shaded into: the preview's colour
        texture with the geometry pass's depth, read-only. The shading pass's triangle
        lies on the far plane and passes the depth test (greater) only where the
        geometry pass drew, so llvmpipe's early depth test drops the pixel blocks
        without a surface before they are shaded."""
        if encode not in self._shading_targets:
            gbuffer = self._gbuffer_target()[0]
            fbo = self.ctx.framebuffer(color_attachments=[self._preview_target(encode)[1]],
                                       depth_attachment=gbuffer.depth_attachment)
            fbo.depth_mask = False
            self._shading_targets[encode] = fbo
        return self._shading_targets[encode]

    def release(self) -> None:
        """Release every GL object this scene made (the shared context stays)."""
        self._gl.parking_framebuffer(self.ctx).use()
        for encode in list(self._background_cache):
            self._release_background(encode)
        self._release_targets()
        self._states.clear()
        for _, owned in self._env_maps.values():
            for obj in owned:
                obj.release()
        self._env_maps.clear()
        objs = [*self._fullscreen.values(), *self._vaos.values(), *self._env_textures.values(),
                *(tex for _, tex in self._blends.values() if tex is not None)]
        for vbo, ibo in self._buffers.values():
            objs += [vbo, ibo]
        for obj in objs:
            obj.release()
        self._vaos.clear()
        self._buffers.clear()
        self._env_textures.clear()
        self._fullscreen.clear()
        self._blends.clear()

    # -- resources -----------------------------------------------------------------------

    def _lut_radius(self) -> float:
        """The disk radius baked into the LUT (only the LUT path uses a baked disk)."""
        s = self.settings
        return float(s.light_radius_deg) if s.evaluation == "lut" else 0.0

    def _lut(self, design: _Design) -> tuple[np.ndarray, np.ndarray]:
        """(LUT float32 (size, 3), flop RGB) of a design, rebuilt only when its inputs change."""
        s = self.settings
        key = (design.control_points.tobytes(), design.illuminant.upper(), design.observer,
               s.display, int(s.lut_size), self._lut_radius(), design.curve)
        if key not in self._luts:
            values = lut_rgb(design.control_points, s.lut_size, design.illuminant,
                             design.observer, s.display, self._lut_radius(), curve=design.curve)
            end = np.array([LUT_MAX_DEG])
            lab = (curve_lab(end, design.control_points) if design.curve is None
                   else np.asarray(design.curve(end)))
            flop = np.asarray(colour.lab_to_display_linear(
                lab, design.illuminant, design.observer, s.display), dtype=np.float64)[0]
            if len(self._luts) >= 4:
                self._luts.pop(next(iter(self._luts)))
            self._luts[key] = (values, flop)
            self.lut_builds += 1
        return self._luts[key]

    def environment(self) -> Environment:
        spec = str(self.settings.env)
        if spec not in self._environments:
            self._environments[spec] = Environment.from_spec(spec)
        return self._environments[spec]

    def set_environment(self, name: str, environment: Environment) -> None:
        """Register an in-memory environment under ``name`` (use it with env=name)."""
        for key in [k for k in self._env_textures if k[0] == name]:
            self._env_textures.pop(key).release()
        for key in [k for k in self._blends if k[0] == name]:
            _, tex = self._blends.pop(key)
            if tex is not None:
                tex.release()
        for key in [k for k in self._lights if k[0] == name]:
            self._lights.pop(key)
        self._env_generation += 1
        self._environments[name] = environment

    def env_light_set(self) -> LightSet:
        """The environment's lights for the subsurface layer (unscaled), made once per
        environment and count (:func:`.lights.median_cut`)."""
        s = self.settings
        key = (str(s.env), self._env_generation, int(s.env_lights))
        if key not in self._lights:
            self._lights[key] = median_cut(self.environment().image, int(s.env_lights))
        return self._lights[key]

    def _env_texture(self, k: int):
        env = self.environment()
        key = (str(self.settings.env), k)
        if key not in self._env_textures:
            image = np.ascontiguousarray(env.level(k, ctx=self.ctx), dtype=np.float32)
            h, w = image.shape[:2]
            # Half floats: half the memory traffic; 1e-3 relative, below display steps.
            tex = self.ctx.texture((w, h), 3, image.astype(np.float16).tobytes(), dtype="f2")
            tex.filter = (self._moderngl.LINEAR, self._moderngl.LINEAR)
            tex.repeat_x, tex.repeat_y = True, False
            self._env_textures[key] = tex
        return self._env_textures[key]

    def _coat_environment(self, exponent: float) -> tuple[object, object | None, float]:
        """The first-surface environment of a gloss: (map, None, 0) when one map serves (a
        ladder level, or the two bracketing levels blended exactly on the CPU once per
        gloss change, :meth:`Environment.blend`), else (lo, hi, mix) for the shader."""
        env = self.environment()
        key = (str(self.settings.env), float(exponent))
        if key in self._blends:
            return self._blends[key][0]
        blended, (k_lo, k_hi, mix) = env.blend(exponent, ctx=self.ctx)
        owned = None
        if mix <= 0.0 or mix >= 1.0:
            result = (self._env_texture(k_lo if mix <= 0.0 else k_hi), None, 0.0)
        elif blended is None:
            result = (self._env_texture(k_lo), self._env_texture(k_hi), float(mix))
        else:
            h, w = blended.shape[:2]
            data = blended.astype(np.float16).tobytes()
            if len(self._blends) >= 2:  # the design's and the standard's
                _, old = self._blends.pop(next(iter(self._blends)))
                if old is not None:
                    old.release()
            owned = self.ctx.texture((w, h), 3, data, dtype="f2")
            owned.filter = (self._moderngl.LINEAR, self._moderngl.LINEAR)
            owned.repeat_x, owned.repeat_y = True, False
            self.env_blends += 1
            result = (owned, None, 0.0)
        self._blends[key] = (result, owned)
        return result

    def _coat_pair(self, exponent: float) -> tuple[object, object | None, float]:
        """The two ladder levels around the gloss and the weight of the upper one, read
        and blended by the shader (a preview's coat: nothing made on the CPU)."""
        k_lo, k_hi, mix = ladder(exponent)
        if mix <= 0.0 or mix >= 1.0:
            return self._env_texture(k_lo if mix <= 0.0 else k_hi), None, 0.0
        return self._env_texture(k_lo), self._env_texture(k_hi), float(mix)

    def _fullscreen_vao(self, key: tuple, prog):
        if key not in self._fullscreen:
            self._fullscreen[key] = self.ctx.vertex_array(prog, [])
        return self._fullscreen[key]

    def mesh(self, shape: str, coarse: int = 0) -> Mesh:
        """The mesh drawn for ``shape``: ``coarse`` 0 the fine one, 1 the
        :data:`COARSE_MESHES` one, 2 the :data:`SMALL_MESHES` one, 3 the
        :data:`PREVIEW_MESHES` one (each where the table has the shape, else the next
        finer)."""
        level = self._mesh_level(shape, coarse)
        key = (shape, level)
        if key not in self._meshes:
            table = _MESH_TABLES[level]
            self._meshes[key] = table[shape]() if shape in table else mesh_by_name(shape)
        return self._meshes[key]

    @staticmethod
    def _mesh_level(shape: str, coarse: int) -> int:
        level = int(coarse)
        while level > 0 and shape not in _MESH_TABLES[level]:
            level -= 1
        return level

    @staticmethod
    def _coarseness(shaded: tuple[int, int]) -> int:
        """The mesh level (:meth:`mesh`) for a frame shaded at ``shaded`` pixels."""
        side = min(shaded)
        if side > COARSE_MESH_PIXELS:
            return 0
        return 2 if side <= SMALL_MESH_PIXELS else 1

    def _vao(self, shape: str, defines: dict, coarse: int = 0,
             fragment: str = "scene_frag.glsl"):
        coarse = self._mesh_level(shape, coarse)
        key = (shape, coarse, tuple(sorted(defines.items())), fragment)
        if key not in self._vaos:
            if (shape, coarse) not in self._buffers:
                mesh = self.mesh(shape, coarse)
                vbo = self.ctx.buffer(mesh.interleaved().tobytes())
                ibo = self.ctx.buffer(mesh.indices.tobytes())
                self._buffers[(shape, coarse)] = (vbo, ibo)
            vbo, ibo = self._buffers[(shape, coarse)]
            prog = self._gl.program(self.ctx, "scene_vert.glsl", fragment, defines)
            self._vaos[key] = self.ctx.vertex_array(
                prog, [(vbo, "3f 3f 1f", "in_position", "in_normal", "in_material")], ibo,
                index_element_size=4,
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

    def _key_light(self) -> tuple[np.ndarray, float]:
        """(unit direction, intensity E; 0 when off)."""
        s = self.settings
        light = np.asarray(s.light_dir, dtype=np.float64)
        if not np.all(np.isfinite(light)) or np.linalg.norm(light) == 0:
            raise ValueError(f"light direction must be a non-zero vector, not {s.light_dir}")
        return light / np.linalg.norm(light), float(s.light_intensity) if s.key_light else 0.0

    def _frame_key(self, encode: bool, design: _Design, tile: bool = False) -> tuple:
        """Everything a frame depends on; equal keys mean equal frames."""
        return (self.settings, design.key(), self._env_generation, bool(encode),
                self.width, self.height, bool(tile))

    def _background_key(self, encode: bool) -> tuple | None:
        """What the background depends on: camera, environment, its brightness, the key
        light, the frame size and (displayed frames) the exposure and the Lab the gamut
        mapping works in; None when black."""
        s = self.settings
        scale = float(s.env_intensity) * float(s.background)
        if scale <= 0:
            return None
        light, intensity = self._key_light()
        return (str(s.env), self._env_generation, float(s.yaw_deg), float(s.pitch_deg),
                float(s.distance), s.projection, float(s.fov_deg), scale, tuple(light),
                intensity, float(s.light_radius_deg), s.display,
                float(s.exposure) if encode else None, bool(encode), self.width, self.height,
                (self.design.illuminant.upper(), self.design.observer) if encode else None)

    def _display_values(self, design: _Design) -> dict:
        """The display encoding's uniforms; the gamut mapping works in the design's Lab.
        Made once per (illuminant, observer, display, exposure)."""
        key = (design.illuminant, design.observer, self.settings.display,
               float(self.settings.exposure))
        if key not in self._display_cache:
            m = gamut.rgb_to_xyz_matrix(design.illuminant, design.observer,
                                        self.settings.display)
            self._display_cache[key] = {
                "u_rgb_to_xyz": gl_matrix(m),
                "u_xyz_to_display": gl_matrix(np.linalg.inv(m)),
                "u_display_white": tuple(m @ np.ones(3)),
                "u_exposure": key[3],
            }
        return self._display_cache[key]

    def _camera(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`camera` of the settings at this frame's aspect, and the environment
        map's frame for its view (:func:`map_frame`), made once per camera."""
        s = self.settings
        key = (float(s.yaw_deg), float(s.pitch_deg), float(s.distance), float(s.fov_deg),
               s.projection, self.width / self.height)
        if self._camera_cache is None or self._camera_cache[0] != key:
            view_proj, eye, forward = camera(s, key[-1])
            self._camera_cache = (key, (view_proj, eye, forward), map_frame(-forward))
        return self._camera_cache[1]

    def _frame_state(self, encode: bool, design: _Design, tile: bool = False) -> dict:
        """The per-change part of a frame (camera, uniforms, program, textures), made
        once per change of its inputs and reused by every frame until then. ``tile``
        (:meth:`render_tiles`): the coat from the two ladder levels, as a preview's."""
        key = self._frame_key(encode, design, tile)
        if key in self._states:
            return self._states[key]
        s = self.settings
        light, intensity = self._key_light()
        lobe = design.lobe
        coat = lobe.weight > 0.0
        lut, flop = self._lut(design)
        if not coat:
            env_coat, env_hi, env_mix = None, None, 0.0
        elif s.preview or tile:
            env_coat, env_hi, env_mix = self._coat_pair(lobe.exponent)
        else:
            env_coat, env_hi, env_mix = self._coat_environment(lobe.exponent)
        view_proj, eye, forward = self._camera()
        defines = dict(EVALUATIONS[s.evaluation])
        if s.evaluation == "lut":
            defines["LUT_SIZE"] = int(s.lut_size)
        n_env = int(s.env_lights) if s.env_intensity > 0 else 0
        mapped = n_env > 0 and s.evaluation == "lut" and s.env_map_size > 0
        defines["ENV_LIGHTS"] = 0 if mapped else n_env
        if mapped:
            defines["ENV_MAP"] = 1
        if encode:
            defines["ENCODE"] = 1
        if not coat:
            defines["NO_COAT"] = 1
        elif env_hi is not None:
            defines["ENV_PAIR"] = 1
        flakes = design.flakes if s.sparkle else NO_FLAKES
        if flakes.on:
            defines["FLAKES"] = 1
        shaded = self.preview_size() if s.preview else (self.width, self.height)
        coarse = self._coarseness(shaded)
        deferred = s.preview and s.deferred and s.evaluation != "per_vertex"
        if deferred and coarse >= 1 and s.shape in PREVIEW_MESHES:
            coarse = _PREVIEW_LEVEL
        if deferred:
            # the shading pass: a full-screen triangle over the geometry pass's pixels
            defines["DEFERRED"] = 1
            prog = self._gl.program(self.ctx, "fullscreen_vert.glsl", "scene_frag.glsl", defines)
            vao = self._fullscreen_vao(("deferred", tuple(sorted(defines.items()))), prog)
            geometry = self._vao(s.shape, {}, coarse, fragment="gbuffer_frag.glsl")
        else:
            vao, geometry = self._vao(s.shape, defines, coarse), None
        cp = design.control_points
        radius = float(s.light_radius_deg)
        n_eff = effective_exponent(lobe.exponent, radius)
        m = colour.display_matrix(design.illuminant, design.observer, s.display)
        values = {
            "u_view_proj": gl_matrix(view_proj),
            "u_camera_pos": tuple(eye),
            "u_view_forward": tuple(forward),
            "u_orthographic": s.projection == "orthographic",
            "u_light_dir": tuple(light),
            "u_light_scale": intensity * (
                light_cosine_factor(radius) if s.evaluation == "lut" else 1.0),
            "u_light_radius": math.radians(radius),
            "u_light_spec": intensity * (n_eff + 1.0) / (2.0 * math.pi),
            "u_exponent_eff": float(n_eff),
            "u_weight": float(lobe.weight),
            "u_coat_index": float(gloss.COAT_INDEX),
            "u_ambient_rgb": tuple(float(s.ambient) * flop),
            "u_env_intensity": float(s.env_intensity),
            "u_env": 2,
            "u_env_hi": 3,
            "u_env_sharp": 4,
            "u_env_mix": float(env_mix),
            "u_debug_gamut": bool(s.debug_gamut),
            "u_face_lab": tuple(cp[:, 0]),
            "u_flop_lab": tuple(cp[:, 1]),
            "u_theta_c": tuple(cp[:, 2]),
            "u_white_xyz": tuple(colour.white_xyz(design.illuminant, design.observer)),
            "u_xyz_to_rgb": gl_matrix(m),
            "u_material_albedo": _MATERIAL_ALBEDO,
            "u_material_coat": _MATERIAL_COAT,
            "u_gbuffer_position": 9,
            "u_gbuffer_normal": 10,
            **self._display_values(design),
        }
        lut_key = (design.control_points.tobytes(), design.illuminant, design.observer,
                   s.display, int(s.lut_size), self._lut_radius(), design.curve)
        env_map = None
        if n_env:
            lights = self.env_light_set().scaled(s.env_intensity)
            light_values = {"u_env_light_dir": lights.directions.astype(np.float32).tobytes(),
                            "u_env_light_rgb": lights.rgb.astype(np.float32).tobytes()}
            if mapped:
                frame = self._camera_cache[2]
                # interaction frames and tiles: a quarter of the texels (a quarter of the
                # bake, made anew on every drag step or tile)
                size = int(s.env_map_size) // (2 if s.preview or tile else 1)
                values.update({"u_map_to_local": gl_matrix(frame.T),
                               "u_map_view": tuple(frame[:, 2]), "u_map_gx": 5,
                               "u_map_gy": 6, "u_map_gz": 7, "u_map_irradiance": 8})
                env_map = {
                    "key": (lut_key, str(s.env), self._env_generation, n_env,
                            float(s.env_intensity), tuple(frame[:, 2]), size),
                    "defines": {"LUT_SIZE": int(s.lut_size), "ENV_LIGHTS": n_env},
                    "values": {**light_values, "u_map_frame": gl_matrix(frame),
                               "u_map_size": float(size)},
                    "size": size,
                }
            else:
                values.update(light_values)
        if flakes.on:
            face = np.maximum(lut[0].astype(np.float64), 0.0)
            tint = 0.4 + 0.6 * face / max(float(face.max()), 1e-6)
            flake_radius = max(math.radians(radius), math.radians(0.5))
            n_f = 4.0 / (flake_radius * flake_radius)
            values.update({
                "u_flakes": (float(flakes.cells_per_unit), float(flakes.size),
                             math.tan(math.radians(flakes.spread_deg)), float(flakes.intensity)),
                "u_flake_density": float(flakes.density),
                "u_flake_tint": tuple(float(v) for v in tint),
                "u_flake_key": intensity * (n_f + 1.0) / (2.0 * math.pi),
                "u_flake_exponent": float(n_f),
            })
        state = {
            "key": key,
            "vao": vao,
            "defines": defines,
            "geometry": geometry,
            "values": values,
            "lut": np.ascontiguousarray(lut, dtype=np.float32).tobytes(),
            "lut_key": lut_key,
            "env_map": env_map,
            "cull": s.shape in CLOSED_SHAPES,
            "env_coat": env_coat,
            "env_hi": env_hi,
            "env_sharp": self._env_texture(MIRROR_LEVEL) if flakes.on else None,
            "view_proj": view_proj,
            "mesh": (s.shape, coarse),
            "forward": forward,
        }
        if len(self._states) >= 4:
            self._states.pop(next(iter(self._states)))
        self._states[key] = state
        return state

    def _upload(self, prog, state: dict) -> None:
        """Write the frame's uniforms into the (shared, cached) program: nothing when it
        last held this scene's same frame, else only the values that differ from what it
        holds. ``prog.extra`` records which scene and frame wrote them and the values
        written (programs are shared by every scene of the context, e.g. the viewer's
        thumbnails); a Variations grid's tiles differ in a few design uniforms only."""
        extra = prog.extra if isinstance(prog.extra, dict) else None
        if extra is None:
            extra = prog.extra = {"owner": None, "values": {}, "lut": None}
        if extra["owner"] != (self._token, state["key"]):
            held = extra["values"]
            for name, value in state["values"].items():
                if held.get(name, _UNSET) != value:
                    self._set(prog, name, value)
                    held[name] = value
            extra["owner"] = (self._token, state["key"])
        if "u_lut" in prog and extra["lut"] != state["lut_key"]:
            prog["u_lut"].write(state["lut"])
            extra["lut"] = state["lut_key"]

    def _env_map(self, state: dict) -> tuple | None:
        """The frame's environment-lit subsurface map (:mod:`.envmap`): four textures
        (G's columns and the irradiance), baked by ``shaders/envmap_frag.glsl`` when
        its inputs (design's LUT, environment, light count, camera direction, size)
        change; None when the frame sums its lights per pixel or has none."""
        spec = state["env_map"]
        if spec is None:
            return None
        key = spec["key"]
        cached = self._env_maps.pop(key, None)
        if cached is not None:
            self._env_maps[key] = cached  # most recently used last
            return cached[0]
        ctx, mgl, size = self.ctx, self._moderngl, spec["size"]
        objs = None
        if len(self._env_maps) >= self._env_map_slots:
            _, old = self._env_maps.pop(next(iter(self._env_maps)))
            if old[1].size == (size, size):
                objs = old
            else:
                self._gl.parking_framebuffer(ctx).use()
                for obj in old:
                    obj.release()
        if objs is None:
            textures = []
            for _ in range(4):
                tex = ctx.texture((size, size), 4, dtype="f4")
                tex.filter = (mgl.LINEAR, mgl.LINEAR)
                tex.repeat_x = tex.repeat_y = False
                textures.append(tex)
            objs = (ctx.framebuffer(color_attachments=textures), *textures)
        fbo = objs[0]
        fbo.use()
        ctx.viewport = (0, 0, size, size)
        ctx.disable(mgl.DEPTH_TEST | mgl.CULL_FACE | mgl.BLEND)
        prog = self._gl.program(ctx, "fullscreen_vert.glsl", "envmap_frag.glsl", spec["defines"])
        for name, value in spec["values"].items():
            self._set(prog, name, value)
        prog["u_lut"].write(state["lut"])
        vao = self._fullscreen_vao(("envmap", tuple(sorted(spec["defines"].items()))), prog)
        vao.render(mgl.TRIANGLES, vertices=3)
        self._env_maps[key] = (objs[1:], objs)
        self.env_map_builds += 1
        return objs[1:]

    def _background_texture(self, encode: bool):
        """The cached background (a texture, one texel per pixel), rendered only when its
        inputs (:meth:`_background_key`) change; None when the background is black."""
        key = self._background_key(encode)
        if key is None:
            return None
        cached = self._background_cache.get(encode)
        if cached is not None and cached[0] == key:
            return cached[2][1]
        ctx, mgl = self.ctx, self._moderngl
        if cached is None or cached[2][1].size != (self.width, self.height):
            if cached is not None:
                self._release_background(encode)
            tex = ctx.texture((self.width, self.height), 4, dtype="f1" if encode else "f4")
            fbo = ctx.framebuffer(color_attachments=[tex])
            objs = (fbo, tex)
        else:
            objs = cached[2]
        fbo = objs[0]
        fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        ctx.disable(mgl.DEPTH_TEST | mgl.CULL_FACE | mgl.BLEND)
        s = self.settings
        bg = self._gl.program(ctx, "fullscreen_vert.glsl", "background_frag.glsl",
                              {"ENCODE": 1} if encode else None)
        vao = self._fullscreen_vao(("background", encode), bg)
        self._env_texture(MIRROR_LEVEL).use(0)
        view_proj, _, forward = self._camera()
        light, intensity = self._key_light()
        draw_radius = math.radians(max(float(s.light_radius_deg), _KEY_DRAW_MIN_DEG))
        solid_angle = 2.0 * math.pi * (1.0 - math.cos(draw_radius))
        values = {
            "u_env": 0,
            "u_inv_view_proj": gl_matrix(np.linalg.inv(view_proj)),
            "u_view_forward": tuple(forward),
            "u_orthographic": s.projection == "orthographic",
            "u_background_scale": float(s.env_intensity) * float(s.background),
            "u_key_dir": tuple(light),
            "u_key_cos_radius": math.cos(draw_radius),
            # the disk radiance that gives irradiance E (1/pi convention of lights.py)
            "u_key_radiance": math.pi * intensity / solid_angle * float(s.background),
            **self._display_values(self.design),
        }
        for name, value in values.items():
            self._set(bg, name, value)
        vao.render(mgl.TRIANGLES, vertices=3)
        self._background_cache[encode] = (key, fbo, objs)
        self.background_renders += 1
        return objs[1]

    def _release_background(self, encode: bool) -> None:
        cached = self._background_cache.pop(encode, None)
        if cached is not None:
            self._gl.parking_framebuffer(self.ctx).use()
            for obj in cached[2]:
                obj.release()

    def _halves(self) -> list[tuple[_Design, tuple | None]]:
        if self.settings.split and self.standard is not None:
            left = self.width // 2
            return [(self.standard, (0, 0, left, self.height)),
                    (self.design, (left, 0, self.width - left, self.height))]
        return [(self.design, None)]

    def draw(self, encode: bool = True, *, background: bool = True, surface: bool = True) -> None:
        """Draw a frame into the display (``encode``) or HDR target and resolve it, without
        reading it back. ``background``/``surface`` off leave that part out (for timing).

        The object is drawn first into the cleared multisampled target; the cached
        background texture is then drawn on the far plane (depth test <=), filling only
        the samples the object left empty, and the target is resolved."""
        ctx, mgl = self.ctx, self._moderngl
        states = [(self._frame_state(encode, d), box) for d, box in self._halves()]
        maps = [self._env_map(state) if surface else None for state, _ in states]
        bg_tex = self._background_texture(encode) if background else None
        draw_target, resolved, _, _ = self._targets[encode]
        preview = self.settings.preview
        if preview:
            draw_target = self._preview_target(encode)[0]
            pw, ph = self.preview_size()
            scale = (pw / self.width, ph / self.height)
        else:
            pw, ph, scale = self.width, self.height, (1.0, 1.0)
        draw_target.use()
        ctx.viewport = (0, 0, pw, ph)
        ctx.clear(0.0, 0.0, 0.0, 0.0 if preview else 1.0, depth=1.0)
        ctx.disable(mgl.BLEND)
        ctx.enable(mgl.DEPTH_TEST)
        if surface:
            self._depth_and_culling(states[0][0])
            deferred = states[0][0]["geometry"] is not None
            if deferred:
                self._geometry_pass(states[0][0], self._shading_target(encode), (pw, ph))
            for (state, box), env_map in zip(states, maps, strict=True):
                ctx.scissor = box if box is None else (
                    round(box[0] * scale[0]), round(box[1] * scale[1]),
                    round(box[2] * scale[0]), round(box[3] * scale[1]))
                for unit, name in ((2, "env_coat"), (3, "env_hi"), (4, "env_sharp")):
                    if state[name] is not None:
                        state[name].use(unit)
                for unit, tex in enumerate(env_map or (), start=5):
                    tex.use(unit)
                vao = state["vao"]
                self._upload(vao.program, state)
                if deferred:
                    vao.render(mgl.TRIANGLES, vertices=3)
                else:
                    vao.render(mgl.TRIANGLES)
            ctx.scissor = None
            ctx.depth_func = "<"
        if preview:
            self._upsample(encode, resolved, bg_tex,
                           self._object_box(states[0][0]) if surface else (0, 0, 0, 0))
            return
        if bg_tex is not None:
            self._composite(bg_tex)
        if draw_target is not resolved:
            ctx.copy_framebuffer(resolved, draw_target)

    def _geometry_pass(self, state: dict, shading_target, size: tuple[int, int]) -> None:
        """A deferred frame's first pass: the mesh into the G-buffer
        (:meth:`_gbuffer_target`, ``shaders/gbuffer_frag.glsl``), depth-tested and culled
        as a forward frame; then ``shading_target`` (:meth:`_shading_target`) bound for
        the shading pass, which reads the G-buffer (units 9 and 10) once per covered
        pixel. llvmpipe runs a fragment shader on whole pixel blocks, so a mesh of small
        triangles runs the shading many times per covered pixel when drawn forward;
        here only the geometry pass's few instructions run that often."""
        ctx, mgl = self.ctx, self._moderngl
        fbo, position, normal = self._gbuffer_target()
        fbo.use()
        ctx.viewport = (0, 0, *size)
        ctx.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        geometry = state["geometry"]
        self._upload(geometry.program, state)
        geometry.render(mgl.TRIANGLES)
        shading_target.use()
        ctx.viewport = (0, 0, *size)
        ctx.disable(mgl.CULL_FACE)
        ctx.depth_func = ">"
        position.use(9)
        normal.use(10)

    def render_tiles(self, designs: list[dict]) -> list[np.ndarray]:
        """Displayed frames of several designs at this scene's size and settings (a
        Variations grid), drawn side by side into one framebuffer: one background
        pass and one read-back for all of them. Each design is a dict of
        :meth:`set_design`'s arguments (the last one stays the scene's design). Each
        tile equals :meth:`render` of its design up to the coat's map: the two ladder
        levels around the gloss mixed in the shader (as in a preview), not blended on
        the CPU, so a row of new glosses costs no blend.

        The sphere (:meth:`_sphere_tiles`) is drawn without a mesh or multisampling:
        the ray meets the sphere analytically per pixel and the silhouette is
        anti-aliased from the distance to its edge. Other shapes draw their mesh into
        a multisampled row, resolved once."""
        if not designs:
            return []
        s = self.settings
        if s.split or s.preview:
            raise ValueError("tiles are full frames of one design: no split, no preview")
        n, w, h = len(designs), self.width, self.height
        states = []
        for d in designs:
            self.set_design(**d)
            states.append(self._frame_state(True, self.design, tile=True))
        radius = disk_radius(s, w / h)
        analytic = (self.sphere_tiles and s.shape == "sphere" and radius is not None
                    and not MESH_ONLY_DEFINES & set(states[0]["defines"]))
        if analytic:
            maps = self._tile_env_maps(states)
        else:
            self._env_map_slots = max(self._env_map_slots, n)
            maps = [self._env_map(state) for state in states]
        bg_tex = self._background_texture(True)
        tiles = list(zip(states, maps, strict=True))
        if analytic:
            resolved = self._sphere_tiles(tiles, bg_tex, radius)
        else:
            resolved = self._mesh_tiles(tiles, bg_tex)
        data = resolved.read(components=4, dtype="f1")
        atlas = rgba_to_rgb_top_down(data, n * w, h)
        return [np.ascontiguousarray(atlas[:, i * w:(i + 1) * w]) for i in range(n)]

    def _depth_and_culling(self, state: dict) -> None:
        """Depth test "<"; closed meshes skip back faces (half the triangles of a sphere)."""
        ctx, mgl = self.ctx, self._moderngl
        ctx.depth_func = "<"
        if state["cull"]:
            ctx.front_face = "ccw"
            ctx.enable(mgl.CULL_FACE)
        else:
            ctx.disable(mgl.CULL_FACE)

    def _bind_frame_textures(self, state: dict, env_map) -> None:
        for unit, name in ((2, "env_coat"), (3, "env_hi"), (4, "env_sharp")):
            if state[name] is not None:
                state[name].use(unit)
        for unit, tex in enumerate(env_map or (), start=5):
            tex.use(unit)

    def _tile_env_maps(self, states: list[dict]) -> list[tuple | None]:
        """The tiles' environment-lit subsurface maps (the textures :meth:`_env_map`
        would bake one GL pass each), baked together on the CPU (:mod:`.tile_maps`:
        one matrix product per colour channel for the whole grid) into textures kept
        per grid size; None per tile when the frame has no map."""
        spec = states[0]["env_map"]
        if spec is None:
            return [None] * len(states)
        values, size = spec["values"], int(spec["size"])
        lut_size = int(spec["defines"]["LUT_SIZE"])
        key = (values["u_env_light_dir"], values["u_env_light_rgb"], values["u_map_frame"],
               size, lut_size)
        baker = self._tile_bakers.pop(key, None)
        if baker is None:
            lights = np.frombuffer(values["u_env_light_dir"], dtype=np.float32)
            rgb = np.frombuffer(values["u_env_light_rgb"], dtype=np.float32)
            frame = np.frombuffer(values["u_map_frame"], dtype=np.float32).reshape(3, 3).T
            baker = TileMapBaker(lights, rgb, frame, size, lut_size)
            if len(self._tile_bakers) >= 2:
                self._tile_bakers.pop(next(iter(self._tile_bakers)))
        self._tile_bakers[key] = baker  # most recently used last
        tables = np.stack([np.frombuffer(st["lut"], dtype=np.float32) for st in states])
        maps, irradiance = baker.bake(tables.reshape(len(states), lut_size, 3))
        tkey = ("env maps", len(states), size)
        if tkey not in self._tile_targets:
            ctx, mgl = self.ctx, self._moderngl
            textures = []
            for _ in range(3 * len(states) + 1):
                tex = ctx.texture((size, size), 4, dtype="f4")
                tex.filter = (mgl.LINEAR, mgl.LINEAR)
                tex.repeat_x = tex.repeat_y = False
                textures.append(tex)
            self._tile_targets[tkey] = (None, None, textures)
        textures = self._tile_targets[tkey][2]
        shared = textures[-1]
        shared.write(irradiance.tobytes())
        out = []
        for i, tile_maps in enumerate(maps):
            own = textures[3 * i:3 * i + 3]
            for tex, data in zip(own, tile_maps, strict=True):
                tex.write(data.tobytes())
            out.append((*own, shared))
        return out

    def _sphere_tiles(self, states: list, bg_tex, radius: tuple[float, float]):
        """The tiles of the sphere (``shaders/sphere_tile_frag.glsl``, :mod:`.tiles`): the
        background over the row; the sphere's silhouette disk (:func:`.tiles.disk_radius`
        plus a margin) into the depth buffer; then a full-screen triangle per tile whose
        pixels outside the disk fail the early depth test (llvmpipe skips their
        shading: it runs every branch of a shader, so only a rejected pixel group is
        not shaded); each covered pixel shaded once, its coverage mixed over the
        background."""
        ctx, mgl = self.ctx, self._moderngl
        n, w, h = len(states), self.width, self.height
        _, target = self._tile_target(n, multisample=False)
        target.use()
        ctx.viewport = (0, 0, n * w, h)
        ctx.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        ctx.disable(mgl.CULL_FACE | mgl.BLEND)
        if bg_tex is not None:
            ctx.disable(mgl.DEPTH_TEST)
            self._composite(bg_tex)
            bg_tex.use(1)
        ctx.enable(mgl.DEPTH_TEST)
        ctx.depth_func = "<"
        disk = self._gl.program(ctx, "tile_disk_vert.glsl", "tile_disk_frag.glsl")
        margin = (DISK_MARGIN_PX * 2.0 / w, DISK_MARGIN_PX * 2.0 / h)
        self._set(disk, "u_radius", (radius[0] + margin[0], radius[1] + margin[1]))
        self._set(disk, "u_sides", DISK_SIDES)
        target.color_mask = (False, False, False, False)
        vao = self._fullscreen_vao(("tile disk",), disk)
        for i in range(n):
            ctx.viewport = (i * w, 0, w, h)
            vao.render(mgl.TRIANGLES, vertices=3 * DISK_SIDES)
        target.color_mask = (True, True, True, True)
        ctx.depth_func = ">"  # the tiles' triangles lie on the far plane, the disk before it
        target.depth_mask = False
        inv_view_proj = gl_matrix(np.linalg.inv(states[0][0]["view_proj"]))
        for i, (state, env_map) in enumerate(states):
            prog = sphere_tile_program(ctx, state["defines"])
            ctx.viewport = (i * w, 0, w, h)
            self._bind_frame_textures(state, env_map)
            self._upload(prog, state)
            for name, value in (("u_inv_view_proj", inv_view_proj),
                                ("u_sphere_radius", SPHERE_RADIUS), ("u_tile_background", 1),
                                ("u_has_background", bg_tex is not None), ("u_tile_x", i * w)):
                self._set(prog, name, value)
            self._fullscreen_vao(("sphere tile", id(prog)), prog).render(mgl.TRIANGLES,
                                                                          vertices=3)
        target.depth_mask = True
        ctx.depth_func = "<"
        return target

    def _mesh_tiles(self, states: list, bg_tex):
        """The tiles of a meshed shape: drawn into a multisampled row, the background
        composited behind them on the far plane, resolved once."""
        ctx, mgl = self.ctx, self._moderngl
        n, w, h = len(states), self.width, self.height
        draw_target, resolved = self._tile_target(n)
        draw_target.use()
        ctx.viewport = (0, 0, n * w, h)
        ctx.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        ctx.disable(mgl.BLEND)
        ctx.enable(mgl.DEPTH_TEST)
        self._depth_and_culling(states[0][0])
        for i, (state, env_map) in enumerate(states):
            ctx.viewport = (i * w, 0, w, h)
            self._bind_frame_textures(state, env_map)
            self._upload(state["vao"].program, state)
            state["vao"].render(mgl.TRIANGLES)
        ctx.viewport = (0, 0, n * w, h)
        if bg_tex is not None:
            self._composite(bg_tex)
        if draw_target is not resolved:
            ctx.copy_framebuffer(resolved, draw_target)
        return resolved

    def _tile_target(self, count: int, multisample: bool = True) -> tuple:
        """(draw target, resolved framebuffer) of a row of ``count`` tiles, 8-bit,
        multisampled as the frame targets (``multisample``) or single-sample (the
        sphere's tiles); kept per kind, released on resize."""
        ms = multisample and self.samples > 1
        key = (count, ms)
        if key not in self._tile_targets:
            ctx, size = self.ctx, (count * self.width, self.height)
            objs = []
            if ms:
                colour_rb = ctx.renderbuffer(size, 4, samples=self.samples, dtype="f1")
                depth_rb = ctx.depth_renderbuffer(size, samples=self.samples)
                objs += [ctx.framebuffer(color_attachments=[colour_rb],
                                         depth_attachment=depth_rb), colour_rb, depth_rb]
            colour_rb = ctx.renderbuffer(size, 4, dtype="f1")
            depth_rb = ctx.depth_renderbuffer(size)
            resolved = ctx.framebuffer(color_attachments=[colour_rb], depth_attachment=depth_rb)
            objs += [resolved, colour_rb, depth_rb]
            self._tile_targets[key] = (objs[0], resolved, objs)
        return self._tile_targets[key][:2]

    def _composite(self, bg_tex) -> None:
        """The cached background behind the object on the far plane (depth <=), tiled
        over the viewport (``shaders/composite_frag.glsl``)."""
        ctx, mgl = self.ctx, self._moderngl
        ctx.disable(mgl.CULL_FACE)
        ctx.depth_func = "<="
        comp = self._gl.program(ctx, "fullscreen_vert.glsl", "composite_frag.glsl")
        bg_tex.use(0)
        self._set(comp, "u_background", 0)
        self._fullscreen_vao(("composite",), comp).render(mgl.TRIANGLES, vertices=3)
        ctx.depth_func = "<"

    def _object_box(self, state: dict) -> tuple[int, int, int, int] | None:
        """(x, y, width, height) of the output pixels a preview's object can reach: the
        bounding box of its mesh's projected vertices in the shaded frame, widened by
        the bilinear upsampling's reach, in output pixels; None (the whole frame) when
        a vertex lies behind the camera. Made once per camera and mesh."""
        shape, level = state["mesh"]
        pw, ph = self.preview_size()
        view_proj = state["view_proj"]
        key = (shape, level, view_proj.tobytes(), pw, ph, self.width, self.height)
        if self._box_cache is not None and self._box_cache[0] == key:
            return self._box_cache[1]
        p = self.mesh(shape, level).positions.astype(np.float64)
        clip = p @ view_proj[:3, :3].T + view_proj[:3, 3]
        w = p @ view_proj[3, :3] + view_proj[3, 3]
        box = None
        if np.all(w > 1e-6):
            ndc = clip[:, :2] / w[:, None]
            lo = (0.5 * ndc.min(axis=0) + 0.5) * (pw, ph)
            hi = (0.5 * ndc.max(axis=0) + 0.5) * (pw, ph)
            scale = np.array([self.width / pw, self.height / ph])
            full = np.array([self.width, self.height])
            # 1 shaded texel beyond the vertices (pixel centres, bilinear neighbours),
            # then 2 output pixels of rounding
            x0, y0 = np.clip(np.floor((lo - 1.0) * scale) - 2, 0, full).astype(int)
            x1, y1 = np.clip(np.ceil((hi + 1.0) * scale) + 2, 0, full).astype(int)
            box = (int(x0), int(y0), int(x1 - x0), int(y1 - y0))
        self._box_cache = (key, box)
        return box

    def _upsample(self, encode: bool, resolved, bg_tex, box=None) -> None:
        """The preview's object, upsampled bilinearly, over the background into the
        resolved output (``shaders/upsample_frag.glsl``). With ``box`` (x, y, width,
        height; :meth:`_object_box`) the output is first the background (a copy) or
        black, and only the box is drawn: outside it the object's coverage is 0 and the
        pass would only copy the background, at the cost of a filtered read per pixel."""
        ctx, mgl = self.ctx, self._moderngl
        if box is not None:
            if bg_tex is not None:
                ctx.copy_framebuffer(resolved, self._background_cache[encode][1])
            else:
                resolved.use()
                ctx.viewport = (0, 0, self.width, self.height)
                ctx.clear(0.0, 0.0, 0.0, 1.0)
        resolved.use()
        ctx.viewport = (0, 0, self.width, self.height)
        ctx.scissor = box
        ctx.disable(mgl.DEPTH_TEST | mgl.CULL_FACE | mgl.BLEND)
        prog = self._gl.program(ctx, "fullscreen_vert.glsl", "upsample_frag.glsl")
        self._preview_target(encode)[1].use(0)
        if bg_tex is not None:
            bg_tex.use(1)
        for name, value in (("u_object", 0), ("u_background", 1),
                            ("u_has_background", bg_tex is not None),
                            ("u_size", (float(self.width), float(self.height)))):
            self._set(prog, name, value)
        self._fullscreen_vao(("upsample",), prog).render(mgl.TRIANGLES, vertices=3)
        ctx.scissor = None
        ctx.enable(mgl.DEPTH_TEST)

    def render_hdr(self) -> np.ndarray:
        """(H, W, 3) float32 linear HDR display RGB, row 0 = top."""
        self.draw(encode=False)
        data = self._fbo.read(components=3, dtype="f4", attachment=0)
        img = np.frombuffer(data, dtype=np.float32).reshape(self.height, self.width, 3)
        return np.ascontiguousarray(img[::-1])

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 display-encoded image, row 0 = top."""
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
