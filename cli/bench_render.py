"""``gonio bench render``: frame time of the render path, and its colour error.

Two tables, measured side by side in one run on whatever OpenGL the standalone
context gets (here Mesa llvmpipe, reported in the output):

1. Frame time (ms, median of single frames each waited for with ctx.finish; CPU
   ms beside it: llvmpipe shades on this process's threads) for
   sphere and car at 512x512 and 1280x720: the full displayed frame (draw with the
   display encoding in the shading passes, 8-bit read-back) and the draw alone; then
   the parts of a frame at the first size (the copy of the cached background, the
   surface pass, read-back, and the background render a camera, environment or
   exposure change costs once), and the load average (the machine may be shared).
   Frame time against the number of environment lights, full frames and previews,
   each with the lights summed per pixel (the path before the environment map) and
   through the map (now), side by side; the map's ΔE00 against the per-pixel sum and
   both against a Monte Carlo integral of the booth at pixels of the sphere; the
   viewer's loops (drag -> refit -> render, gloss slider) with full frames and
   previews, per-pixel loop and map, previews shaded forward and deferred; the
   preview's ΔE00 against the full frame; and a Variations grid (fine mesh as two
   stops ago, coarse mesh with the loop, with the map, previews, all tiles in one
   pass).
2. Error against exact per-pixel evaluation, as CIEDE2000 between the rendered
   subsurface colour (gloss 0, no ambient) of each variant and the same frame with
   the curve evaluated exactly in the fragment shader: LUT sizes 16..256 and the
   paper's per-vertex evaluation. Also the CPU error of the LUT curve itself over
   0..180° for the bundled sample panels (no rasterisation involved).
"""

from __future__ import annotations

import os
import time
from typing import Annotated

import typer
from gonio_fit.cli._common import envelope, print_json

SCHEMA = "gonio-fit.bench-render"
VERSION = 5
LUT_SIZES = (16, 32, 64, 128, 256)
ENV_MAP_SIZES = (32, 64, 128)
#: The viewer loops' frames: (preview, environment map, deferred, key suffix). The
#: per-light loop (no map) is the shader path before the map; full frames are what the
#: viewer drew before previews; forward previews shade while rasterising (before the
#: deferred previews, SceneSettings.deferred).
INTERACTION_VARIANTS = ((False, False, True, "_loop"), (True, False, True, "_preview_loop"),
                        (False, True, True, ""), (True, True, False, "_preview_forward"),
                        (True, True, True, "_preview"))
ENV_LIGHT_COUNTS = (0, 4, 8, 16, 32, 64, 128)


def _panel_designs():
    import numpy as np

    import gonio_fit
    from gonio_fit.testing import samples

    angles = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
    out = []
    for panel in samples.PANELS:
        r = gonio_fit.fit_one(angles, panel.lab(angles).T)
        out.append((panel.name, np.stack([np.asarray(r.face), np.asarray(r.flop),
                                          np.asarray(r.theta_c_deg)], axis=1)))
    return out


def _lut_curve_error(designs, sizes):
    """Max ΔE00 over 0..180° between the linearly interpolated LUT and the exact curve."""
    import colour as cs
    import numpy as np
    from gonio_fit.viewer.render.lut import LUT_MAX_DEG, curve_lab, lut_lookup, lut_rgb

    from gonio_fit import colorimetry as colour

    theta = np.linspace(0.0, LUT_MAX_DEG, 7201)
    rows = {}
    for size in sizes:
        worst = 0.0
        for _, cp in designs:
            lab = curve_lab(theta, cp)
            rgb = lut_lookup(lut_rgb(cp, size), theta)
            de = cs.delta_E(np.asarray(colour.linear_to_lab(rgb)), lab, method="CIE 2000")
            worst = max(worst, float(np.max(de)))
        rows[size] = worst
    return rows


def _image_error(scene, designs, shape, variants):
    """Max and 99th-percentile ΔE00 of each variant's frame against the exact frame."""
    import colour as cs
    import numpy as np
    from gonio_fit.viewer.render.environment import Environment
    from gonio_fit.viewer.render.scene import SceneSettings

    from gonio_fit import colorimetry as colour

    scene.set_environment("black", Environment.constant(0.0, 32))
    base = dict(shape=shape, env="black", ambient=0.0, light_radius_deg=0.0, yaw_deg=25.0,
                pitch_deg=15.0, env_lights=0, sparkle=False)
    result = {name: [0.0, 0.0] for name, _ in variants}
    for _, cp in designs:
        scene.set_design(cp, 0.0)
        scene.set_settings(SceneSettings(evaluation="exact", **base))
        exact = scene.render_hdr()
        mask = exact.max(axis=-1) > 1e-4  # lit object pixels
        lab_exact = np.asarray(colour.linear_to_lab(exact[mask]))
        for name, kw in variants:
            scene.set_settings(SceneSettings(**base, **kw))
            img = scene.render_hdr()
            de = cs.delta_E(np.asarray(colour.linear_to_lab(img[mask])), lab_exact,
                            method="CIE 2000")
            result[name][0] = max(result[name][0], float(np.max(de)))
            result[name][1] = max(result[name][1], float(np.percentile(de, 99)))
    return result


def _env_light_rows(scene, design, frames, mc_samples, counts=ENV_LIGHT_COUNTS):
    """Per light count: ΔE00 (mean, max) of the subsurface layer lit by the booth through
    K lights against a brute-force Monte Carlo integral of the booth (CPU, 24 normal and
    view pairs over the upper hemisphere), and the frame time (sphere and car at the
    first size, environment lighting and sparkle on; full and preview frames)."""
    import colour as cs
    import numpy as np
    from gonio_fit.viewer.render import lights
    from gonio_fit.viewer.render.envmap import ENV_MAP_SIZE
    from gonio_fit.viewer.render.lut import curve_lab
    from gonio_fit.viewer.render.scene import SceneSettings

    from gonio_fit import colorimetry as colour

    def colour_at(theta):
        return np.asarray(colour.lab_to_display_linear(curve_lab(theta, design)))

    def lab(rgb):
        return np.asarray(colour.linear_to_lab(rgb))

    normals, views = lights.normal_view_pairs(24, seed=11)
    image = scene.environment().image
    ref = lights.monte_carlo_subsurface(image, colour_at, normals, views, samples=mc_samples)
    rows = []
    for k in counts:
        row = {"lights": k}
        if k:
            approx = lights.subsurface_from_lights(lights.median_cut(image, k), colour_at,
                                                   normals, views)
            de = cs.delta_E(lab(approx), lab(ref), method="CIE 2000")
            row.update(mean_de00=float(np.mean(de)), max_de00=float(np.max(de)))
        for shape in ("sphere", "car"):
            for map_size, path in ((0, "_loop"), (ENV_MAP_SIZE, "")):
                for preview, kind in ((False, ""), (True, "_preview")):
                    name = f"{shape}{path}{kind}_ms"
                    scene.set_settings(SceneSettings(shape=shape, yaw_deg=30.0, pitch_deg=15.0,
                                                     env_lights=k, preview=preview,
                                                     env_map_size=map_size))
                    scene.render()
                    row[name], row[name.replace("_ms", "_cpu_ms")] = _median_ms(
                        scene.render, frames, scene.finish)
        rows.append(row)
    return rows


def _sphere_pixels(settings, width, height, count, seed=5):
    """``count`` pixels well inside the unit sphere's silhouette: (rows, cols, normals,
    views), the normal and view of the ray through each pixel centre hitting the
    sphere (analytic, independent of the mesh and the shader)."""
    import numpy as np
    from gonio_fit.viewer.render.camera import camera

    view_proj, eye, _ = camera(settings, width / height)
    inv = np.linalg.inv(view_proj)
    rng = np.random.default_rng(seed)
    rows, cols, normals, views = [], [], [], []
    while len(rows) < count:
        r, c = int(rng.integers(height)), int(rng.integers(width))
        ndc = np.array([2.0 * (c + 0.5) / width - 1.0, 1.0 - 2.0 * (r + 0.5) / height, -1.0, 1.0])
        near = inv @ ndc
        far = inv @ (ndc + [0.0, 0.0, 2.0, 0.0])
        o = near[:3] / near[3]
        d = far[:3] / far[3] - o
        d /= np.linalg.norm(d)
        b = o @ d
        disc = b * b - (o @ o - 1.0)
        if disc <= 0.0:
            continue
        p = o + (-b - np.sqrt(disc)) * d
        v = eye - p
        v /= np.linalg.norm(v)
        if p @ v < 0.25:  # keep off the silhouette (the mesh's facets, multisampling)
            continue
        rows.append(r)
        cols.append(c)
        normals.append(p)
        views.append(v)
    return np.array(rows), np.array(cols), np.array(normals), np.array(views)


def _env_map_error(scene, design, size, mc_samples, counts, map_sizes=ENV_MAP_SIZES):
    """ΔE00 of the environment-lit subsurface map (:mod:`.envmap`) on the sphere lit
    by the booth alone (no key light, gloss 0, no sparkle, the default camera):
    against the per-pixel sum over the same lights (the frame's object pixels, mean /
    p99 / max), and, at 48 pixels inside the silhouette, the per-pixel sum and the map
    against the Monte Carlo integral of the booth (mean / max), per light count and
    map size."""
    import colour as cs
    import numpy as np
    from gonio_fit.viewer.render import lights
    from gonio_fit.viewer.render.lut import curve_lab
    from gonio_fit.viewer.render.scene import SceneSettings

    from gonio_fit import colorimetry as colour

    def colour_at(theta):
        return np.asarray(colour.lab_to_display_linear(curve_lab(theta, design)))

    def lab(rgb):
        return np.asarray(colour.linear_to_lab(rgb))

    scene.resize(size, size)
    scene.set_design(design, 0.0)
    base = dict(shape="sphere", key_light=False, background=0.0, sparkle=False)
    rows_px, cols_px, normals, views = _sphere_pixels(SceneSettings(**base), size, size, 48)
    ref = lights.monte_carlo_subsurface(scene.environment().image, colour_at, normals, views,
                                        samples=mc_samples)
    lab_ref = lab(ref)
    rows = []
    for k in [c for c in counts if c]:
        scene.set_settings(SceneSettings(**base, env_lights=k, env_map_size=0))
        loop = scene.render_hdr()
        mask = loop.max(axis=-1) > 1e-4
        lab_loop = lab(loop[mask])
        de_loop_mc = cs.delta_E(lab(loop[rows_px, cols_px]), lab_ref, method="CIE 2000")
        for n in map_sizes:
            scene.set_settings(SceneSettings(**base, env_lights=k, env_map_size=n))
            img = scene.render_hdr()
            de = cs.delta_E(lab(img[mask]), lab_loop, method="CIE 2000")
            de_mc = cs.delta_E(lab(img[rows_px, cols_px]), lab_ref, method="CIE 2000")
            rows.append({"lights": k, "map_size": n, "mean_de00": float(np.mean(de)),
                         "p99_de00": float(np.percentile(de, 99)), "max_de00": float(np.max(de)),
                         "map_mc_mean_de00": float(np.mean(de_mc)),
                         "map_mc_max_de00": float(np.max(de_mc)),
                         "loop_mc_mean_de00": float(np.mean(de_loop_mc)),
                         "loop_mc_max_de00": float(np.max(de_loop_mc))})
    return rows


def _interaction_rates(scene, frames, gloss_gu):
    """The viewer's loops at its default render size, timed end to end, each with full
    frames (what the viewer drew before previews) and with preview frames
    (SceneSettings.preview, what a drag or slider shows now): a data point dragged
    (refit of the three channels with fit_one, new design, displayed frame) and the
    gloss slider moved (new lobe and coat map, displayed frame). Wall and CPU ms."""
    import numpy as np
    from gonio_fit.viewer.render.camera import DEFAULT_DISTANCES, DEFAULT_VIEWS
    from gonio_fit.viewer.render.envmap import ENV_MAP_SIZE
    from gonio_fit.viewer.render.scene import SceneSettings

    import gonio_fit
    from gonio_fit.testing import samples

    angles = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
    lab = samples.PANELS[0].lab(angles).T.copy()
    out = {}
    step = [0]
    # the ladder levels the slider visits made beforehand, as Environment.make_ladder
    # makes them all once per environment (disk cache): a slider step prefilters nothing
    from gonio_fit.viewer.render.environment import ladder

    from gonio_fit import gloss

    env = scene.environment()
    for i in range(60):
        k_lo, k_hi, _ = ladder(gloss.lobe_from_gu(max(0.0, gloss_gu - 0.02 * i)).exponent)
        env.level(k_lo), env.level(k_hi)
    for shape in ("sphere", "car"):
        yaw, pitch = DEFAULT_VIEWS.get(shape, (0.0, 0.0))

        def drag():
            step[0] += 1
            edited = lab.copy()
            edited[0, 1] += 0.2 * (step[0] % 20)
            r = gonio_fit.fit_one(angles, edited)
            cp = np.stack([np.asarray(r.face), np.asarray(r.flop),
                           np.asarray(r.theta_c_deg)], axis=1)
            scene.set_design(cp, gloss_gu)
            scene.render()

        def slide():
            step[0] += 1
            # 60 steps of 0.02 GU below the design's gloss: a new coat map each time
            scene.set_design(scene.control_points, max(0.0, gloss_gu - 0.02 * (step[0] % 60)))
            scene.render()

        for preview, map_size, deferred, variant in INTERACTION_VARIANTS:
            scene.set_settings(SceneSettings(shape=shape, yaw_deg=yaw, pitch_deg=pitch,
                                             distance=DEFAULT_DISTANCES.get(shape, 3.0),
                                             preview=preview, deferred=deferred,
                                             env_map_size=ENV_MAP_SIZE if map_size else 0))
            drag()
            slide()
            for name, fn in (("drag_refit_render", drag), ("gloss_slider", slide)):
                key = f"{shape}_{name}{variant}"
                out[f"{key}_ms"], out[f"{key}_cpu_ms"] = _median_ms(fn, frames, scene.finish)
    return out


def _variations_grid(scene, tile, frames):
    """A Variations grid as the viewer draws it: 13 tiles of ``tile`` px, each a new
    design and a displayed frame (the sphere). Full frames of the fine mesh with the
    per-pixel light loop (two stops ago), of the coarse mesh with the loop (the last
    stop), and with the environment map (now); preview frames; all tiles in one pass
    (``Scene.render_tiles``, what the viewer's grid request draws: the sphere without a
    mesh; ``one_pass_mesh``: from its mesh, multisampled, as the last stop). Median over
    ``frames`` grids of (wall, CPU) ms for the whole grid."""
    from gonio_fit.viewer.render import scene as scene_module
    from gonio_fit.viewer.render.envmap import ENV_MAP_SIZE
    from gonio_fit.viewer.render.scene import SceneSettings

    base = _panel_designs()[0][1]
    scene.resize(tile, tile)
    count = [0]

    def grid():
        count[0] += 1
        for i in range(13):
            scene.set_design(base + 0.1 * (i + 13 * (count[0] % 7)), 85.0)
            scene.render()

    def one_pass():
        count[0] += 1
        scene.render_tiles([{"control_points": base + 0.1 * (i + 13 * (count[0] % 7)),
                             "gloss_gu": 85.0} for i in range(13)])

    out = {}
    coarse = scene_module.COARSE_MESH_PIXELS
    for name, preview, fine, map_size in (("full_fine_mesh", False, True, 0),
                                          ("full_loop", False, False, 0),
                                          ("full", False, False, ENV_MAP_SIZE),
                                          ("preview", True, False, ENV_MAP_SIZE),
                                          ("one_pass_mesh", False, False, ENV_MAP_SIZE),
                                          ("one_pass", False, False, ENV_MAP_SIZE)):
        scene_module.COARSE_MESH_PIXELS = 0 if fine else coarse
        scene.sphere_tiles = name != "one_pass_mesh"  # the last stop's one pass: the mesh
        try:
            scene.set_settings(SceneSettings(shape="sphere", preview=preview,
                                             env_map_size=map_size))
            wall, cpu = _median_ms(one_pass if name.startswith("one_pass") else grid,
                                   max(1, frames // 4), scene.finish)
        finally:
            scene_module.COARSE_MESH_PIXELS = coarse
            scene.sphere_tiles = True
        out[f"{name}_ms"], out[f"{name}_cpu_ms"] = wall, cpu
    return out


def _preview_error(scene):
    """ΔE00 of a preview frame against the full frame (displayed, sparkle off; object
    pixels 3 px inside the silhouette): median and 95th percentile, sphere and car."""
    import dataclasses

    import colour as cs
    import numpy as np
    from gonio_fit.viewer.render.camera import DEFAULT_DISTANCES, DEFAULT_VIEWS
    from gonio_fit.viewer.render.scene import SceneSettings

    from gonio_fit import colorimetry as colour

    def lab(img):
        return np.asarray(colour.linear_to_lab(colour.srgb_decode(img / 255.0)))

    out = {}
    for shape in ("sphere", "car"):
        yaw, pitch = DEFAULT_VIEWS.get(shape, (0.0, 0.0))
        full_settings = SceneSettings(shape=shape, yaw_deg=yaw, pitch_deg=pitch,
                                      distance=DEFAULT_DISTANCES.get(shape, 3.0), sparkle=False)
        scene.set_settings(dataclasses.replace(full_settings, background=0.0))
        inner = scene.render_hdr().max(axis=-1) > 0.0
        for _ in range(3):
            inner[1:-1, 1:-1] &= (inner[:-2, 1:-1] & inner[2:, 1:-1] & inner[1:-1, :-2]
                                  & inner[1:-1, 2:])
        scene.set_settings(full_settings)
        full = scene.render()[inner].astype(np.float64)
        scene.set_settings(dataclasses.replace(full_settings, preview=True))
        preview = scene.render()[inner].astype(np.float64)
        de = cs.delta_E(lab(preview), lab(full), method="CIE 2000")
        out[shape] = {"median_de00": float(np.median(de)), "p95_de00": float(np.percentile(de, 95)),
                      "max_de00": float(np.max(de))}
    return out


def _median_ms(fn, frames: int, finish) -> tuple[float, float]:
    """Median wall and process-CPU ms of single frames, each waited for (ctx.finish),
    after a warm-up. llvmpipe renders on this process's threads, so CPU time is the
    work done, whatever else the machine runs; wall time is what a user waits."""
    import statistics

    fn()
    finish()
    wall, cpu = [], []
    for _ in range(frames):
        t, c = time.perf_counter(), time.process_time()
        fn()
        finish()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return (round(1e3 * statistics.median(wall), 3), round(1e3 * statistics.median(cpu), 3))


def _frame_times(scene, shape, frames):
    """((wall, cpu) ms of a displayed frame: draw + 8-bit read-back, (wall, cpu) of the
    draw alone), medians."""
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_settings(SceneSettings(shape=shape, yaw_deg=30.0, pitch_deg=15.0))
    scene.render()  # warm: programs, LUT, environment levels
    full = _median_ms(scene.render, frames, scene.finish)
    draw = _median_ms(scene.draw, frames, scene.finish)
    return full, draw


def _pass_times(scene, shape, frames):
    """Median (wall, cpu) ms of each part of a displayed frame. A frame starts from a
    copy of the cached background (rendered only when the camera, environment or
    exposure change: "background render" times that, by moving the camera a little
    every frame), then draws the object over it; medians do not add up exactly."""
    import dataclasses

    from gonio_fit.viewer.render.scene import SceneSettings, rgba_to_rgb_top_down

    settings = SceneSettings(shape=shape, yaw_deg=30.0, pitch_deg=15.0)
    scene.set_settings(settings)
    scene.render()
    fbo = scene._display_fbo
    nudge = [0]

    def background_render():
        nudge[0] ^= 1
        scene.set_settings(dataclasses.replace(settings, yaw_deg=30.0 + 1e-3 * nudge[0]))
        scene.draw(surface=False)

    parts = {
        "clear (no background)": lambda: scene.draw(surface=False, background=False),
        "background copy": lambda: scene.draw(surface=False),
        "surface pass": lambda: scene.draw(background=False),
        "copy + surface": scene.draw,
        "read-back (8-bit)": lambda: rgba_to_rgb_top_down(
            fbo.read(components=4, dtype="f1"), scene.width, scene.height),
    }
    out = {name: _median_ms(fn, frames, scene.finish) for name, fn in parts.items()}
    out["background render"] = _median_ms(background_render, frames, scene.finish)
    scene.set_settings(settings)
    return out


_FIRST_FRAME_SCRIPT = """
import json, sys, time
t0 = time.perf_counter()
import numpy as np
from gonio_fit.viewer.render import environment as E
from gonio_fit.viewer.render.scene import Scene
if sys.argv[1] == "numpy":  # the previous path: full-width booth, numpy prefilter
    gen = E._generate_booth
    E._generate_booth = lambda w, symmetric=False: gen(w, symmetric=False)
    E._prefilter_gl = lambda ctx, *a: E._prefilter_compute(*a)
t1 = time.perf_counter()
scene = Scene(int(sys.argv[2]), int(sys.argv[3]))
scene.set_design(np.array([[50.0, 20.0, -30.0], [30.0, 10.0, -20.0], [60.0, 60.0, 60.0]]),
                 float(sys.argv[4]))
t2 = time.perf_counter()
scene.environment()
t3 = time.perf_counter()
scene.render()
t4 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "scene_s": t2 - t1, "environment_s": t3 - t2,
                  "render_s": t4 - t3, "first_frame_s": t4 - t1, "process_s": t4 - t0}))
"""


def _first_frame(width: int, height: int, gloss_gu: float) -> list[dict]:
    """The first frame of a Scene in a fresh process, with an empty cache directory (a
    fresh install) and again with the cache it left (warm), for the GL prefilter (now)
    and the numpy one with the full-width booth (before). first_frame_s runs from the
    Scene's creation to the read-back frame; process_s includes the imports."""
    import json
    import subprocess
    import sys
    import tempfile

    rows = []
    for variant in ("numpy", "gl"):
        with tempfile.TemporaryDirectory(prefix="gonio-first-frame-") as cache:
            env = {**os.environ, "GONIO_FIT_CACHE": cache}
            for state in ("cold", "warm"):
                out = subprocess.run(
                    [sys.executable, "-c", _FIRST_FRAME_SCRIPT, variant, str(width),
                     str(height), str(gloss_gu)], env=env, capture_output=True, text=True,
                    check=True)
                rows.append({"variant": variant, "cache": state,
                             **json.loads(out.stdout.strip().splitlines()[-1])})
    return rows


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("render")
    def bench_render(
        frames: Annotated[int, typer.Option("--frames", help="Frames timed per case.")] = 20,
        sizes: Annotated[str, typer.Option(
            "--sizes", help="Comma-separated WxH frame sizes.")] = "512x512,1280x720",
        error_size: Annotated[int, typer.Option(
            "--error-size", help="Square frame size for the error table.")] = 256,
        map_error_size: Annotated[int, typer.Option(
            "--map-error-size", help="Square frame size for the environment map's error.")
        ] = 420,
        gloss_gu: Annotated[float, typer.Option(
            "--gloss", help="60° gloss of the timed design, GU.")] = 88.0,
        panels: Annotated[int, typer.Option(
            "--panels", help="How many bundled sample panels the error table uses.")] = 7,
        env_light_counts: Annotated[str, typer.Option(
            "--env-lights", help="Comma-separated environment light counts.")] = ",".join(
                map(str, ENV_LIGHT_COUNTS)),
        viewer_size: Annotated[str, typer.Option(
            "--viewer-size", help="WxH of the viewer loops.")] = "420x420",
        tile_size: Annotated[int, typer.Option(
            "--tile-size", help="Side of a Variations tile, px.")] = 160,
        mc_samples: Annotated[int, typer.Option(
            "--mc-samples", help="Monte Carlo samples per pixel of the reference.")] = 65536,
        first_frame: Annotated[bool, typer.Option(
            "--first-frame/--no-first-frame",
            help="Time a fresh process's first frame, cold and warm cache.")] = True,
        json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout.")] = False,
    ) -> None:
        """Frame time (sphere, car) and error against exact per-pixel evaluation."""
        from gonio_fit.cli.render import parse_size
        from gonio_fit.viewer.render.scene import Scene

        designs = _panel_designs()[: max(1, panels)]
        frame_sizes = [parse_size(s) for s in sizes.split(",")]
        scene = Scene(*frame_sizes[0])
        renderer = scene.ctx.info.get("GL_RENDERER", "unknown")
        try:
            scene.set_design(designs[0][1], gloss_gu)
            timing = []
            for w, h in frame_sizes:
                scene.resize(w, h)
                for shape in ("sphere", "car"):
                    (full, full_cpu), (draw, draw_cpu) = _frame_times(scene, shape, frames)
                    timing.append({"shape": shape, "width": w, "height": h,
                                   "frame_ms": full, "frame_cpu_ms": full_cpu,
                                   "draw_ms": draw, "draw_cpu_ms": draw_cpu})
            scene.resize(*frame_sizes[0])
            counts = [int(c) for c in env_light_counts.split(",")]
            env_rows = _env_light_rows(scene, designs[0][1], frames, mc_samples, counts)
            map_rows = _env_map_error(scene, designs[0][1], map_error_size, mc_samples, counts)
            scene.resize(*parse_size(viewer_size))
            rates = _interaction_rates(scene, frames, gloss_gu)
            preview_error = _preview_error(scene)
            variations = _variations_grid(scene, tile_size, frames)
            scene.resize(*frame_sizes[0])
            passes = [{"shape": shape, "width": frame_sizes[0][0], "height": frame_sizes[0][1],
                       **{"pass": k, "ms": v}} for shape in ("sphere", "car")
                      for k, (v, _) in _pass_times(scene, shape, frames).items()]
            scene.resize(error_size, error_size)
            variants = [(f"lut {n}", {"lut_size": n}) for n in LUT_SIZES]
            variants.append(("per-vertex (paper)", {"evaluation": "per_vertex"}))
            errors = []
            for shape in ("sphere", "car"):
                res = _image_error(scene, designs, shape, variants)
                for name, (mx, p99) in res.items():
                    errors.append({"shape": shape, "variant": name, "max_de00": mx,
                                   "p99_de00": p99})
        finally:
            scene.release()
        curve = _lut_curve_error(designs, LUT_SIZES)
        first = _first_frame(*frame_sizes[0], gloss_gu) if first_frame else []
        doc = envelope(SCHEMA, VERSION, renderer=renderer, frames=frames, timing=timing,
                       passes=passes, env_lights=env_rows, env_map_error=map_rows,
                       viewer_size=viewer_size,
                       interaction_ms=rates, preview_error=preview_error,
                       variations_ms=variations, tile_size=tile_size,
                       load_average=list(os.getloadavg()), image_error=errors,
                       lut_curve_error=[{"lut_size": k, "max_de00": v} for k, v in curve.items()],
                       first_frame=first)
        if json_out:
            print_json(doc)
            return
        typer.echo(f"renderer: {renderer}")
        if first:
            typer.echo(f"first frame of a fresh process at {frame_sizes[0][0]}x"
                       f"{frame_sizes[0][1]}, gloss {gloss_gu:g} GU (s; cold = empty cache)")
            typer.echo(f"{'prefilter':10}{'cache':>6}{'first frame':>13}{'scene':>8}"
                       f"{'env':>8}{'render':>8}{'imports':>9}{'process':>9}")
            for r in first:
                typer.echo(f"{r['variant']:10}{r['cache']:>6}{r['first_frame_s']:>13.2f}"
                           f"{r['scene_s']:>8.2f}{r['environment_s']:>8.2f}"
                           f"{r['render_s']:>8.2f}{r['import_s']:>9.2f}{r['process_s']:>9.2f}")
            typer.echo("")
        typer.echo(f"{'shape':8}{'size':>11}{'frame ms':>10}{'(cpu)':>8}{'draw ms':>9}"
                   f"{'(cpu)':>8}{'fps':>8}")
        for t in timing:
            typer.echo(f"{t['shape']:8}{t['width']:>6}x{t['height']:<4}{t['frame_ms']:>10.2f}"
                       f"{t['frame_cpu_ms']:>8.2f}{t['draw_ms']:>9.2f}{t['draw_cpu_ms']:>8.2f}"
                       f"{1e3 / t['frame_ms']:>8.1f}")
        typer.echo("")
        typer.echo(f"environment lights (booth): error of the light set against a Monte Carlo "
                   f"integral ({mc_samples} samples), frame ms at {frame_sizes[0][0]}x"
                   f"{frame_sizes[0][1]} with sparkle")
        typer.echo("(full frames / previews; per-pixel light loop (before) and environment "
                   "map (now); wall ms, CPU ms in brackets)")
        for shape in ("sphere", "car"):
            typer.echo(f"{shape}:")
            typer.echo(f"{'lights':>7}{'mean dE00':>11}{'max dE00':>10}{'full loop':>20}"
                       f"{'full map':>18}{'preview loop':>20}{'preview map':>18}")
            for r in env_rows:
                err = (f"{r['mean_de00']:>11.3f}{r['max_de00']:>10.3f}" if r["lights"]
                       else f"{'-':>11}{'-':>10}")
                cells = "".join(
                    f"{r[k]:>{w}.1f} ({r[k.replace('_ms', '_cpu_ms')]:>6.1f})"
                    for k, w in ((f"{shape}_loop_ms", 11), (f"{shape}_ms", 9),
                                 (f"{shape}_loop_preview_ms", 11), (f"{shape}_preview_ms", 9)))
                typer.echo(f"{r['lights']:>7}{err}{cells}")
        typer.echo("")
        typer.echo(f"environment map against the per-pixel light loop (sphere, booth alone, "
                   f"{map_error_size}^2; dE00 over the object) and both against the Monte "
                   f"Carlo integral at 48 pixels (mean / max)")
        typer.echo(f"{'lights':>7}{'map':>5}{'mean':>8}{'p99':>8}{'max':>8}"
                   f"{'map vs MC':>16}{'loop vs MC':>16}")
        for r in map_rows:
            typer.echo(f"{r['lights']:>7}{r['map_size']:>5}{r['mean_de00']:>8.3f}"
                       f"{r['p99_de00']:>8.3f}{r['max_de00']:>8.3f}"
                       f"{r['map_mc_mean_de00']:>9.3f} /{r['map_mc_max_de00']:>5.2f}"
                       f"{r['loop_mc_mean_de00']:>9.3f} /{r['loop_mc_max_de00']:>5.2f}")
        typer.echo("")
        typer.echo(f"viewer loops at {viewer_size}: median ms (CPU ms) and rate /s; full "
                   "frames and previews, per-pixel light loop (before) and environment map (now), "
                   "forward (before) and deferred previews (now)")
        for shape in ("sphere", "car"):
            for name in ("drag_refit_render", "gloss_slider"):
                key = f"{shape}_{name}"
                cells = []
                for _, _, _, variant in INTERACTION_VARIANTS:
                    ms = rates[f"{key}{variant}_ms"]
                    cells.append(f"{(variant or '_full_map')[1:]:>13} {ms:>7.1f} "
                                 f"({rates[f'{key}{variant}_cpu_ms']:>6.1f}) {1e3 / ms:>5.1f}/s")
                typer.echo(f"  {key:26}" + "".join(cells))
        typer.echo("preview against the full frame (ΔE00, object pixels, sparkle off): "
                   + ", ".join(f"{k} median {v['median_de00']:.2f} p95 {v['p95_de00']:.2f}"
            for k, v in preview_error.items()))
        typer.echo(f"Variations grid (13 sphere tiles of {tile_size} px), ms (CPU ms): "
                   + ", ".join(f"{k.replace('_ms', '').replace('_', ' ')} {variations[k]:.0f} "
            f"({variations[k.replace('_ms', '_cpu_ms')]:.0f})"
            for k in variations if not k.endswith("_cpu_ms")))
        typer.echo("")
        typer.echo("parts of a displayed frame (median ms)")
        for p in passes:
            typer.echo(f"{p['shape']:8}{p['width']:>6}x{p['height']:<4}  {p['pass']:24}"
                       f"{p['ms']:>8.2f}")
        typer.echo("(the background is rendered once per camera, environment or exposure "
                   "change, then copied)")
        typer.echo(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        typer.echo("")
        typer.echo(f"error against exact per-pixel evaluation ({error_size}^2 frame, "
                   f"{len(designs)} sample panels, gloss 0)")
        typer.echo(f"{'shape':8}{'variant':20}{'max dE00':>10}{'p99 dE00':>10}")
        for e in errors:
            typer.echo(f"{e['shape']:8}{e['variant']:20}{e['max_de00']:>10.4f}"
                       f"{e['p99_de00']:>10.4f}")
        typer.echo("")
        typer.echo("LUT curve alone (CPU, 0..180°): " + ", ".join(
            f"{k}: {v:.4f}" for k, v in curve.items()) + " (max dE00)")
