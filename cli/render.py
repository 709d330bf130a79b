"""``gonio render``: render a paint design headless to PNG/EXR, or draw its palette strip."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from gonio_fit.cli._common import ExitCode, fail

RENDER_HELP = """Render a control-point document (or a design saved by the viewer) headless.

The design is the sample --sample NAME (default: the first) of FILE, with its
illuminant/observer; gloss from --gloss, else the sample's "gloss_gu", else 85 GU.
The colour table follows the control points' clamped quadratic (--curve model) or
the sample's readings interpolated monotonically (--curve measured).
The environment (--env) lights the paint through --env-lights lights, with the key
light placed in it (--no-key-light: the environment alone); metallic flakes sparkle
unless the paint is a solid (measured sparkle values in the document drive them).
The car is seen from the front three-quarter above unless --yaw/--pitch are given,
from close enough to fill the frame's width.
Output by extension: .png (display-encoded: tone map + sRGB curve) or .exr (linear
HDR display RGB, float). With --strip, the paper's palette bar instead: column x is
the colour at strip_max*(x+0.5)/W, plain sRGB with clipping; the frame above and
below (8 % of the height) shows the gloss as grey level 255*GU/100.
"""

STRIP_SUFFIXES = (".png", ".tif", ".tiff")


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise fail(f"--size must be WxH (e.g. 512x512), not {text!r}") from None
    if w < 1 or h < 1 or w > 16384 or h > 16384:
        raise fail(f"--size must be between 1x1 and 16384x16384, not {text!r}")
    return w, h


def parse_vector(text: str) -> tuple[float, float, float]:
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise fail(f"--light-dir must be X,Y,Z (e.g. 0.3,0.6,0.7), not {text!r}") from None
    if not all(map(math.isfinite, (x, y, z))) or (x, y, z) == (0.0, 0.0, 0.0):
        raise fail(f"--light-dir must be a finite non-zero vector, not {text!r}")
    return x, y, z


def load_design(path: Path, sample_name: str | None):
    """(sample, control points (3, 3)) from a control-point document."""
    from gonio_fit.io import document

    samples = document.load(path)
    if not samples:
        raise fail(f"{path}: the document has no samples")
    if sample_name is None:
        return samples[0]
    for s in samples:
        if s.name == sample_name:
            return s
    names = ", ".join(repr(s.name) for s in samples)
    raise fail(f"{path}: no sample named {sample_name!r}; samples: {names}")


CURVES = ("model", "measured")


def _curve(sample, name: str, path: Path):
    """None (the control points' curve) or the sample's measured curve for --curve."""
    if name not in CURVES:
        raise fail(f"--curve must be one of {', '.join(CURVES)}, not {name!r}")
    if name == "model":
        return None
    from gonio_fit import measured

    if not measured.has_readings(sample):
        raise fail(f"{path}: sample {sample.name!r} has no readings; --curve measured "
                   "needs a measured sample")
    try:
        return measured.measured_curve(sample)
    except ValueError as exc:
        raise fail(f"{path}: sample {sample.name!r}: {exc}") from None


def register(app: typer.Typer) -> None:
    @app.command("render", help=RENDER_HELP, no_args_is_help=True)
    def render_command(
        file: Annotated[Path, typer.Argument(help="Control-point document (.json or .parquet).")],
        output: Annotated[Path, typer.Option("-o", "--output", help="out.png or out.exr")],
        sample: Annotated[str | None, typer.Option("--sample", help="Sample name.")] = None,
        shape: Annotated[str, typer.Option(
            "--shape", help="sphere, panel, car, flat, or an .obj file.")] = "sphere",
        gloss_gu: Annotated[float | None, typer.Option("--gloss", help="60° gloss, GU.")] = None,
        env: Annotated[str, typer.Option(
            "--env", help="booth (procedural light booth) or an .hdr/.exr file.")] = "booth",
        light_dir: Annotated[str | None, typer.Option(
            "--light-dir", help="Direction to the key light X,Y,Z (y up, camera on +z).")] = None,
        size: Annotated[str, typer.Option("--size", help="WxH in pixels.")] = "512x512",
        yaw: Annotated[float | None, typer.Option(
            "--yaw", help="Camera yaw, degrees (default: the shape's view).")] = None,
        pitch: Annotated[float | None, typer.Option(
            "--pitch", help="Camera pitch, degrees (default: the shape's view).")] = None,
        key_light: Annotated[bool, typer.Option(
            "--key-light/--no-key-light", help="The key light, or the environment alone.")] = True,
        env_lights: Annotated[int, typer.Option(
            "--env-lights", help="Lights the environment lights the paint with (0, 1, 2, 4 ...)."
        )] = 64,
        sparkle: Annotated[bool, typer.Option(
            "--sparkle/--no-sparkle", help="Metallic flakes (never on solids).")] = True,
        display: Annotated[str, typer.Option("--display", help="srgb or p3.")] = "srgb",
        debug_gamut: Annotated[bool, typer.Option(
            "--debug-gamut", help="Show out-of-gamut colours as magenta stripes.")] = False,
        curve: Annotated[str, typer.Option(
            "--curve", help="The colour table's curve: model (the control points' clamped "
            "quadratic) or measured (the sample's readings, monotone interpolation).")] = "model",
        strip: Annotated[bool, typer.Option("--strip", help="Draw the palette strip.")] = False,
        strip_max: Annotated[float, typer.Option(
            "--strip-max", help="Strip's largest aspecular angle, degrees.")] = 110.0,
    ) -> None:
        import numpy as np
        from gonio_fit.viewer.render.meshes import SHAPES

        from gonio_fit import colorimetry as colour
        from gonio_fit.gloss import DEFAULT_GLOSS_GU
        from gonio_fit.io.images import save_image

        width, height = parse_size(size)
        design = load_design(file, sample)
        cp = design.control_points()
        if not np.all(np.isfinite(cp)):
            raise fail(f"{file}: sample {design.name!r} has non-finite control points")
        gu = gloss_gu if gloss_gu is not None else design.extra.get("gloss_gu", DEFAULT_GLOSS_GU)
        try:
            gu = float(gu)
        except (TypeError, ValueError):
            raise fail(f"{file}: sample {design.name!r}: gloss_gu is not a number") from None
        if not (math.isfinite(gu) and gu >= 0):
            raise fail(f"gloss must be a finite value >= 0 GU, not {gu}")
        try:
            colour.white_xyz(design.illuminant, design.observer)
        except ValueError as exc:
            raise fail(f"{file}: sample {design.name!r}: {exc}") from None
        if display not in colour.DISPLAYS:
            raise fail(f"--display must be one of {', '.join(colour.DISPLAYS)}, not {display!r}")
        suffix = output.suffix.lower()
        curve_fn = _curve(design, curve, file)

        if strip:
            if not (math.isfinite(strip_max) and strip_max > 0):
                raise fail(f"--strip-max must be > 0 degrees, not {strip_max}")
            if suffix not in STRIP_SUFFIXES:
                raise fail(f"the strip is an 8-bit image: use {', '.join(STRIP_SUFFIXES)}")
            from gonio_fit.viewer.render.scene import strip_image

            img = strip_image(cp, gu, width, height, strip_max, design.illuminant,
                              design.observer, display)
            save_image(output, img)
            raise typer.Exit(int(ExitCode.OK))

        if suffix not in (".png", ".exr"):
            raise fail(f"output must be .png or .exr, not {output.name!r}")
        if shape not in SHAPES and not shape.lower().endswith(".obj"):
            raise fail(f"--shape must be one of {', '.join(SHAPES)} or an .obj file")
        for path in (shape, env):
            if path.lower().endswith((".obj", ".hdr", ".exr")) and not Path(path).is_file():
                raise fail(f"{path}: no such file")
        if env_lights < 0 or env_lights > 256 or env_lights & (env_lights - 1):
            raise fail(f"--env-lights must be 0 or a power of two up to 256, not {env_lights}")
        from gonio_fit.viewer.render.camera import DEFAULT_DISTANCES, DEFAULT_VIEWS
        from gonio_fit.viewer.render.scene import Scene, SceneSettings

        kwargs = {}
        if light_dir is not None:
            kwargs["light_dir"] = parse_vector(light_dir)
        view_yaw, view_pitch = DEFAULT_VIEWS.get(shape, (0.0, 0.0))
        settings = SceneSettings(
            shape=shape, env=env, yaw_deg=view_yaw if yaw is None else yaw,
            pitch_deg=view_pitch if pitch is None else pitch, display=display,
            debug_gamut=debug_gamut, key_light=key_light, env_lights=env_lights,
            sparkle=sparkle, distance=DEFAULT_DISTANCES.get(shape, 3.0), **kwargs)
        texture = design.extra.get("texture")
        scene = Scene(width, height)
        try:
            scene.set_design(cp, gu, design.illuminant, design.observer,
                             texture=texture if isinstance(texture, dict) else None,
                             curve=curve_fn)
            scene.set_settings(settings)
            try:
                img = scene.render_hdr() if suffix == ".exr" else scene.render()
            except ValueError as exc:
                raise fail(str(exc)) from None
            save_image(output, img)
        finally:
            scene.release()
        raise typer.Exit(int(ExitCode.OK))
