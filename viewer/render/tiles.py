"""Variations tiles of the sphere without a mesh: the program of ``shaders/sphere_tile_frag.glsl``.

A Variations grid draws the same sphere in every tile; only the design changes. The
tile program finds the sphere per pixel analytically (a ray against the sphere of
:data:`SPHERE_RADIUS`, the radius of the ``"sphere"`` shape's meshes), anti-aliases
its silhouette from the distance to the edge instead of multisampling, and shades
each covered pixel once with the scene's own fragment code: ``scene_frag.glsl`` with
its ``main`` renamed ``scene_main`` and its inputs made plain globals, followed by the
tile's entry point. So a tile has the full frame's lights, coat, flakes and display
encoding, whatever that file comes to hold. :meth:`.scene.Scene.render_tiles` uses it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

from gonio_fit.viewer.render import context as gl

__all__ = [
    "DISK_MARGIN_PX",
    "DISK_SIDES",
    "MESH_ONLY_DEFINES",
    "SPHERE_RADIUS",
    "disk_radius",
    "sphere_tile_program",
    "sphere_tile_source",
]

#: The radius of the ``"sphere"`` shape (:func:`.meshes.sphere`'s default).
SPHERE_RADIUS = 1.0
#: Defines of the scene program the tile program cannot draw: the per-vertex
#: evaluation needs the mesh's vertices.
MESH_ONLY_DEFINES = frozenset({"PER_VERTEX"})

#: Sides of the polygon drawn around the sphere's silhouette for the depth prepass,
#: and how far outside the silhouette it reaches (px): the coverage ramp reaches half
#: a pixel beyond the edge.
DISK_SIDES = 32
DISK_MARGIN_PX = 1.0

_INPUT = re.compile(r"^([ \t]*)(?:(?:flat|smooth|noperspective|centroid|sample)[ \t]+)*"
                    r"in[ \t]+(\w+[ \t]+\w+[ \t]*;)", re.MULTILINE)
_MAIN = re.compile(r"\bvoid[ \t]+main[ \t]*\([ \t]*\)")
_PROGRAMS: dict[tuple, tuple[object, object]] = {}


def sphere_tile_source(defines: Mapping[str, object] | None = None) -> str:
    """The tile's fragment shader: the scene's with ``main`` renamed and its inputs
    made globals, then the tile's entry point (``sphere_tile_frag.glsl``)."""
    scene, inputs = _INPUT.subn(r"\1\2", gl.shader_source("scene_frag.glsl", defines))
    scene, mains = _MAIN.subn("void scene_main()", scene)
    if inputs == 0 or mains != 1:
        raise RuntimeError("scene_frag.glsl: expected its inputs and one main()")
    tile = gl.shader_source("sphere_tile_frag.glsl").split("\n", 1)[1]
    return scene + "\n" + tile


def sphere_tile_program(ctx, defines: Mapping[str, object] | None = None):
    """The linked tile program for the scene program's ``defines``, cached per context."""
    frozen = tuple(sorted((str(k), str(v)) for k, v in (defines or {}).items()))
    key = (id(ctx), frozen)
    cached = _PROGRAMS.get(key)
    if cached is not None and cached[0] is ctx:
        return cached[1]
    d = dict(frozen)
    prog = ctx.program(vertex_shader=gl.shader_source("fullscreen_vert.glsl", d),
                       fragment_shader=sphere_tile_source(d))
    _PROGRAMS[key] = (ctx, prog)
    return prog


def disk_radius(settings, aspect: float) -> tuple[float, float] | None:
    """The NDC radii (x, y) of the sphere's silhouette, an ellipse around the frame's
    centre (the camera looks at the sphere's centre); None when the camera is inside
    the sphere. Perspective: the cone of rays tangent to the sphere, of half-angle
    asin(r / d), meets the image plane in a circle of radius tan of that angle."""
    d, r = float(settings.distance), SPHERE_RADIUS
    t = math.tan(math.radians(float(settings.fov_deg)) / 2.0)
    if settings.projection == "orthographic":
        ry = r / (d * t)
    elif d <= r:
        return None
    else:
        ry = r / (math.sqrt(d * d - r * r) * t)
    return ry / aspect, ry
