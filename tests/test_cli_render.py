"""`gonio render`, `gonio gloss` and a smoke run of `gonio bench render`."""

from __future__ import annotations

import json

import numpy as np
import pytest
from gonio_fit.cli.main import app
from typer.testing import CliRunner

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def test_render_png_and_exr_match_the_scene(tmp_path, design_document, gl_context, gonio_cache):
    from gonio_fit.viewer.render.environment import Environment, booth
    from gonio_fit.viewer.render.scene import Scene, SceneSettings

    from gonio_fit.io import document
    from gonio_fit.io.images import load_image, save_image

    png, exr, env = tmp_path / "out.png", tmp_path / "out.exr", tmp_path / "env.exr"
    save_image(env, booth(128, use_cache=False))  # a small HDR map loaded from a file
    common = ["--sample", "Silver Metallic", "--shape", "panel", "--env", env,
              "--light-dir", "0.2,0.7,0.6", "--size", "40x32", "--gloss", "30"]
    assert invoke("render", design_document, *common, "-o", png).exit_code == 0
    assert invoke("render", design_document, *common, "-o", exr).exit_code == 0
    sample = document.load(design_document)[1]
    scene = Scene(40, 32, ctx=gl_context)
    try:
        scene.set_environment(str(env), Environment.from_spec(env))
        scene.set_design(sample.control_points(), 30.0, sample.illuminant, sample.observer)
        scene.set_settings(SceneSettings(shape="panel", env=str(env), light_dir=(0.2, 0.7, 0.6)))
        hdr, img = scene.render_hdr(), scene.render()
    finally:
        scene.release()
    assert np.allclose(load_image(exr), hdr, rtol=1e-6, atol=1e-7)
    assert np.array_equal(np.round(load_image(png) * 255).astype(np.uint8), img)


def test_render_strip(tmp_path, design_document):
    from gonio_fit.viewer.render.scene import strip_image

    from gonio_fit.io import document
    from gonio_fit.io.images import load_image

    out = tmp_path / "strip.png"
    r = invoke("render", design_document, "--strip", "--strip-max", "90", "--size", "64x20",
               "-o", out)
    assert r.exit_code == 0
    sample = document.load(design_document)[0]
    want = strip_image(sample.control_points(), 88.0, 64, 20, 90.0)  # the sample's gloss_gu
    assert np.array_equal(np.round(load_image(out) * 255).astype(np.uint8), want)


@pytest.mark.parametrize("args,needle", [
    (["--sample", "Nope"], "no sample named"),
    (["--size", "12"], "--size"),
    (["--light-dir", "0,0,0"], "--light-dir"),
    (["--env", "missing.exr"], "no such file"),
    (["--shape", "teapot"], "--shape"),
    (["--curve", "spline"], "--curve must be one of"),
])
def test_render_bad_input_is_one_line_exit_2(tmp_path, design_document, args, needle):
    r = runner.invoke(app, ["render", str(design_document), *args, "-o",
                            str(tmp_path / "x.png")])
    assert r.exit_code == 2
    assert needle in r.output and not (tmp_path / "x.png").exists()


def test_gloss_json_keys_and_round_trip():
    r = invoke("gloss", "60", "--json")
    doc = json.loads(r.stdout)
    assert doc["schema"] == "gonio-fit.gloss" and doc["version"] == 1
    assert {"gloss_60", "exponent", "weight", "gloss_20", "gloss_85"} <= set(doc)
    assert abs(doc["gloss_60"] - 60.0) < 0.5
    m = json.loads(invoke("gloss", "--measure", "--exponent", doc["exponent"], "--weight",
                          doc["weight"], "--json").stdout)
    assert abs(m["gloss_60"] - 60.0) < 0.5 and m["exponent"] == doc["exponent"]


def test_gloss_clamps_above_smooth_coat_and_rejects_bad_weight():
    r = invoke("gloss", "97", "--json")
    doc = json.loads(r.stdout)
    assert doc["clamped"] is True and doc["gloss_60"] < 89.5
    bad = runner.invoke(app, ["gloss", "--measure", "--exponent", "10", "--weight", "2"])
    assert bad.exit_code == 2


def test_bench_render_smoke(gonio_cache):
    r = invoke("bench", "render", "--frames", "1", "--sizes", "32x24", "--error-size", "24",
               "--panels", "1", "--gloss", "5", "--mc-samples", "4096", "--viewer-size", "32x32",
               "--env-lights", "0,4,16", "--tile-size", "24", "--no-first-frame",
               "--map-error-size", "32", "--json")
    assert r.exit_code == 0
    doc = json.loads(r.stdout)
    assert doc["schema"] == "gonio-fit.bench-render"
    assert len(doc["timing"]) == 2 and len(doc["image_error"]) == 12
    assert [r["lights"] for r in doc["env_lights"]] == [0, 4, 16]
    assert doc["env_lights"][-1]["mean_de00"] < doc["env_lights"][1]["mean_de00"]
    assert set(doc["interaction_ms"]) >= {"car_drag_refit_render_ms", "car_gloss_slider_ms",
                                          "car_drag_refit_render_preview_ms"}
    assert set(doc["variations_ms"]) >= {"full_fine_mesh_ms", "full_loop_ms", "full_ms",
                                         "preview_ms", "one_pass_ms"}
    assert {(r["lights"], r["map_size"]) for r in doc["env_map_error"]} == {
        (k, n) for k in (4, 16) for n in (32, 64, 128)}
    assert all(r["mean_de00"] < 1.0 for r in doc["env_map_error"])
    assert doc["preview_error"]["sphere"]["median_de00"] >= 0.0
    curve = {row["lut_size"]: row["max_de00"] for row in doc["lut_curve_error"]}
    assert curve[256] < 0.1 and curve[16] > curve[256]


def test_render_no_key_light_and_the_cars_default_view(tmp_path, design_document, gonio_cache):
    from gonio_fit.io.images import load_image

    common = ["--sample", "Silver Metallic", "--size", "48x40", "--env-lights", "8"]
    with_key, alone = tmp_path / "key.exr", tmp_path / "alone.exr"
    assert invoke("render", design_document, *common, "-o", with_key).exit_code == 0
    assert invoke("render", design_document, *common, "--no-key-light",
                  "-o", alone).exit_code == 0
    a, b = load_image(with_key), load_image(alone)
    assert np.all(b <= a + 1e-4) and (a - b).max() > 0.05  # the key light's share is gone
    assert b[20, 24].max() > 0.0  # the environment still lights the paint
    car, side = tmp_path / "car.png", tmp_path / "side.png"
    assert invoke("render", design_document, *common, "--shape", "car", "-o", car).exit_code == 0
    assert invoke("render", design_document, *common, "--shape", "car", "--yaw", "0",
                  "--pitch", "0", "-o", side).exit_code == 0
    assert not np.array_equal(load_image(car), load_image(side))
    bad = runner.invoke(app, ["render", str(design_document), "-o", str(car),
                              "--env-lights", "12"])
    assert bad.exit_code == 2


def test_render_measured_curve_is_the_samples_readings(tmp_path, design_document, gl_context,
                                                       gonio_cache):
    """--curve measured renders the colour table from the sample's MeasuredCurve: the same
    pixels as a Scene given that curve, and not the model's where the model misses."""
    from gonio_fit.viewer.render.scene import Scene, SceneSettings

    from gonio_fit import measured
    from gonio_fit.io import document
    from gonio_fit.io.images import load_image

    common = ["--sample", "Silver Metallic", "--shape", "panel", "--size", "40x32",
              "--env-lights", "4", "--no-sparkle"]
    model, meas = tmp_path / "model.exr", tmp_path / "measured.exr"
    assert invoke("render", design_document, *common, "-o", model).exit_code == 0
    assert invoke("render", design_document, *common, "--curve", "measured",
                  "-o", meas).exit_code == 0
    sample = next(s for s in document.load(design_document) if s.name == "Silver Metallic")
    scene = Scene(40, 32, ctx=gl_context)
    try:
        scene.set_design(sample.control_points(), sample.extra["gloss_gu"], sample.illuminant,
                         sample.observer, curve=measured.measured_curve(sample))
        scene.set_settings(SceneSettings(shape="panel", env_lights=4, sparkle=False))
        want = scene.render_hdr()
    finally:
        scene.release()
    got = load_image(meas)
    assert np.allclose(got, want, rtol=1e-6, atol=1e-7)
    assert np.abs(got - load_image(model)).max() > 1e-3


def test_render_measured_curve_of_a_design_is_one_line_exit_2(tmp_path, design_document):
    """Through the real process: a design (no readings) cannot be drawn from readings."""
    import subprocess
    import sys

    from gonio_fit.io import document

    samples = document.load(design_document)
    samples[0].extra["kind"] = "designed"
    doc = tmp_path / "designed.json"
    document.save(doc, samples[:1])
    proc = subprocess.run([sys.executable, "-m", "gonio_fit.cli", "render", str(doc), "-o",
                           str(tmp_path / "x.png"), "--curve", "measured"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "has no readings" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()
