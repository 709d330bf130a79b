"""Environment maps: booth generator, prefiltering, cache, image I/O."""

from __future__ import annotations

import numpy as np
import pytest
from gonio_fit.viewer.render import environment as E

from gonio_fit.io import images


def linear_map(h=32, w=64):
    d = E.directions(h, w)
    return (1.0 + 0.5 * d[..., 1:2] + 0.3 * d[..., 0:1] * np.array([1.0, 0.5, 0.2])).astype(
        np.float32
    )


def test_booth_is_made_cached_and_has_strip_lights(gonio_cache):
    img = E.booth(64)
    assert img.shape == (32, 64, 3) and img.dtype == np.float32 and np.all(img > 0)
    files = list(gonio_cache.glob("booth-64-*.exr"))
    assert len(files) == 1
    assert np.allclose(E.booth(64), img, atol=1e-6)  # read back from the cache
    top, bottom = img[: 32 // 4].max(), img[-32 // 4 :].max()
    assert top > 5.0 and bottom < 0.1  # bright strips above a dim floor


def test_furnace_is_reproduced_exactly():
    c = np.full((16, 32, 3), 0.37, dtype=np.float32)
    for n in (1.0, 16.0, 4096.0):
        assert np.allclose(E.prefilter(c, n, use_cache=False), 0.37, rtol=1e-6)


@pytest.mark.parametrize("n", [2.0, 16.0, 128.0])
def test_prefilter_of_linear_map_matches_analytic_convolution(n):
    # For L(w) = a + b . w the normalised Phong lobe gives a + (n+1)/(n+2) b . r.
    img = linear_map()
    out = E.prefilter(img, n, use_cache=False)
    r = E.directions(*out.shape[:2])
    b_dot_r = 0.5 * r[..., 1:2] + 0.3 * r[..., 0:1] * np.array([1.0, 0.5, 0.2])
    want = 1.0 + (n + 1) / (n + 2) * b_dot_r
    assert np.abs(out - want).max() < 0.01


def test_prefilter_cache_keyed_by_content(gonio_cache):
    img = linear_map()
    a = E.prefilter(img, 8.0)
    n_files = len(list(gonio_cache.glob("prefilter-*.exr")))
    b = E.prefilter(img, 8.0)
    assert np.allclose(a, b, atol=1e-6)
    assert len(list(gonio_cache.glob("prefilter-*.exr"))) == n_files
    E.prefilter(img * 2.0, 8.0)
    assert len(list(gonio_cache.glob("prefilter-*.exr"))) == n_files + 1


def test_ladder_brackets_the_exponent():
    assert E.ladder(1.0) == (0, 1, 0.0)
    lo, hi, t = E.ladder(48.0)
    assert (lo, hi) == (5, 6) and 0 < t < 1 and abs(2 ** (lo + t) - 48.0) < 1e-9
    assert E.ladder(1e6) == (E.MIRROR_LEVEL - 1, E.MIRROR_LEVEL, 1.0)


@pytest.mark.parametrize("suffix", [".exr", ".hdr"])
def test_image_round_trip(tmp_path, suffix):
    img = linear_map(8, 16) * 3.0
    path = tmp_path / f"env{suffix}"
    images.save_image(path, img)
    back = images.load_image(path)
    assert back.shape == img.shape
    assert np.allclose(back, img, rtol=1e-2 if suffix == ".hdr" else 1e-6)
    env = E.Environment.from_spec(path)
    assert env.level(E.MIRROR_LEVEL) is env.image


def test_load_missing_image_raises(tmp_path):
    with pytest.raises(ValueError):
        images.load_image(tmp_path / "missing.exr")


def test_environment_module_does_not_import_openimageio_at_import():
    import subprocess
    import sys

    code = "import sys, gonio_fit.viewer.render.environment; print('OpenImageIO' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_neighbouring_levels_share_a_grid():
    """Level widths differ by an odd factor (1 or 3), also from level 12 to the booth."""
    widths = [E._level_width(2.0**k, E.BOOTH_WIDTH) for k in range(E.LADDER_TOP + 1)]
    widths.append(E.BOOTH_WIDTH)
    for k in range(len(widths) - 1):
        ratio = widths[k + 1] / widths[k]
        assert ratio in (1.0, 3.0)
        assert widths[k] >= 2 * np.pi * np.sqrt(2.0**k + 1) or widths[k] == E.BOOTH_WIDTH


def test_blend_exact_equals_blend_of_bilinear_lookups():
    rng = np.random.default_rng(2)
    lo = rng.uniform(0, 1, (8, 16, 3)).astype(np.float32)
    hi = rng.uniform(0, 1, (24, 48, 3)).astype(np.float32)
    blended = E.blend_exact(lo, hi, 0.3)
    assert blended.shape == hi.shape
    u, v = rng.uniform(0, 1, 500), rng.uniform(0, 1, 500)
    want = 0.7 * E._bilinear(lo, u, v) + 0.3 * E._bilinear(hi, u, v)
    assert np.allclose(E._bilinear(blended, u, v), want, atol=1e-5)
    assert np.allclose(E.blend_exact(hi, hi, 0.25), hi, atol=1e-6)
    assert E.blend_exact(lo, rng.uniform(0, 1, (16, 32, 3)), 0.5) is None  # even ratio
    assert E.blend_exact(lo, rng.uniform(0, 1, (20, 40, 3)), 0.5) is None


def test_environment_blend_picks_levels():
    env = E.Environment(linear_map(72, 144))
    one, (k_lo, k_hi, mix) = env.blend(45.0)
    assert (k_lo, k_hi) == (5, 6) and 0 < mix < 1 and one.shape == env.level(6).shape
    level, (_, _, t) = env.blend(64.0)
    assert t == 0.0 and level is env.level(6)


def test_make_ladder_makes_every_level_once_and_a_new_process_reads_them(gonio_cache,
                                                                         monkeypatch):
    img = linear_map()[::4, ::4] * 0.5 + 0.25  # small: the levels are quick
    env = E.Environment(img, "ladder test")
    env.make_ladder()
    assert set(env._levels) == set(range(E.MIRROR_LEVEL))

    def no_compute(*args, **kwargs):
        raise AssertionError("a level was prefiltered again")

    monkeypatch.setattr(E, "_prefilter_compute", no_compute)
    again = E.Environment(img, "ladder test")  # as a new process would: from the disk cache
    again.make_ladder()
    for k in range(E.MIRROR_LEVEL):
        assert np.allclose(again.level(k), env.level(k), atol=1e-6)
    blended, (lo, hi, mix) = again.blend(2.0**6.5)
    assert (lo, hi) == (6, 7) and blended is not None


def test_booth_mirrored_quarter_equals_the_full_computation():
    for width in (64, 72):
        full = E._generate_booth(width, symmetric=False)
        assert np.array_equal(E._generate_booth(width), full)


@pytest.fixture(scope="module")
def gl_ctx():
    from gonio_fit.viewer.render import context as gl

    return gl.standalone_context()


@pytest.mark.parametrize("n", [1.0, 64.0, 4096.0])
def test_gl_prefilter_matches_numpy(gl_ctx, n):
    # The accepted difference of the two implementations sharing one cache key:
    # 2e-3 relative on average and 2 % in the worst texel (booth strip edges).
    img = E.booth(144, use_cache=False)
    width, samples = E._level_width(n, 144), E._samples_for(n)
    cpu = E._prefilter_compute(img, n, width, samples)
    gpu = E._prefilter_gl(gl_ctx, img, n, width, samples)
    rel = np.abs(gpu - cpu) / np.maximum(np.abs(cpu), 1e-3)
    assert gpu.shape == cpu.shape and rel.mean() < 2e-3 and rel.max() < 2e-2


def test_gl_prefilter_furnace_and_linear_map(gl_ctx):
    c = np.full((16, 32, 3), 0.37, dtype=np.float32)
    assert np.allclose(E.prefilter(c, 16.0, use_cache=False, ctx=gl_ctx), 0.37, rtol=1e-5)
    n = 16.0
    out = E.prefilter(linear_map(), n, use_cache=False, ctx=gl_ctx)
    r = E.directions(*out.shape[:2])
    want = 1.0 + (n + 1) / (n + 2) * (0.5 * r[..., 1:2] + 0.3 * r[..., 0:1] * [1.0, 0.5, 0.2])
    assert np.abs(out - want).max() < 0.01


def test_booth_by_rows_is_bit_identical_to_the_radiance_per_direction():
    """The fast booth (row quantities once per row, outer products, ceiling only above
    the horizon) against :func:`_booth_radiance` on every direction: the same bits, with
    and without the mirrored quarter (66 is not a multiple of 4)."""
    for width in (64, 66, 216):
        for symmetric in (True, False):
            fast = E._generate_booth(width, symmetric=symmetric)
            ref = E._generate_booth(width, symmetric=symmetric, fast=False)
            assert fast.dtype == np.float32 and np.array_equal(fast, ref), (width, symmetric)


def test_the_booth_is_named_in_the_cache_by_its_version_not_its_bytes(gonio_cache):
    env = E.Environment.from_spec("booth")
    assert env.key == f"booth-{E.booth_key()}" != E.Environment(env.image).key
    assert E.Environment(env.image, key="k").key == "k"


def test_mip_chain_defined_level_by_level_equals_gls_own_allocation(gl_ctx, monkeypatch):
    """The prefilter's source texture made without glGenerateMipmap (context.mip_texture)
    gives the same bits as the chain GL allocates and the levels written over it."""
    from gonio_fit.viewer.render import context as gl

    img = E.booth(144, use_cache=False)
    assert gl._gl_calls()  # this process's EGL context: the direct path is the one tested
    direct = [E._prefilter_gl(gl_ctx, img, n, E._level_width(n, 144), E._samples_for(n))
              for n in (1.0, 256.0)]
    monkeypatch.setattr(gl, "_GL_CALLS", {})
    allocated = [E._prefilter_gl(gl_ctx, img, n, E._level_width(n, 144), E._samples_for(n))
                 for n in (1.0, 256.0)]
    for a, b in zip(direct, allocated, strict=True):
        np.testing.assert_array_equal(a, b)


def test_booth_radiance_in_float32_is_within_1e3_of_float64():
    d = E.directions(96, 192)
    exact = E._booth_radiance(d)
    fast = E._booth_radiance(d.astype(np.float32))
    assert fast.dtype == np.float32 and np.max(np.abs(fast - exact) / exact) < 1e-3


def test_make_ladder_in_a_gl_context_matches_numpy(gl_ctx):
    img = linear_map()
    gpu, cpu = E.Environment(img), E.Environment(img)
    gpu.make_ladder(use_cache=False, ctx=gl_ctx)
    cpu.make_ladder(use_cache=False)
    for k in range(E.MIRROR_LEVEL):
        assert np.abs(gpu._levels[k] - cpu._levels[k]).max() < 2e-3
