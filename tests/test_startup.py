"""What a ``gonio`` process imports (real processes, ``python -X importtime``), and the
colour-science values kept in the user cache against colour-science itself."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

LONG_CSV = "sample,geometry,L*,a*,b*\n" + "".join(
    f"P{s},45as{a},{60 - a / 4 + s:.2f},{-3 + a / 50:.2f},{8 - a / 30:.2f}\n"
    for s in range(2) for a in (15, 25, 45, 75, 110))


def _imported(args: list[str], cwd: Path, env: dict | None = None) -> tuple[set[str], int]:
    """Top-level packages a real ``gonio`` process imported, and its exit code."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "gonio_fit.cli", *args],
                          cwd=cwd, capture_output=True, text=True, env=env, timeout=600)
    names = {line.rsplit("|", 1)[1].strip().split(".")[0]
             for line in done.stderr.splitlines() if line.startswith("import time:")}
    return names, done.returncode


def _fill_colour_cache(*files: Path) -> None:
    """What a check and a fit take from colour-science, stored in the session's cache
    (the processes inherit it) by this process."""
    from gonio_fit import colorimetry
    from gonio_fit.io import document
    from gonio_fit.io.readers import read
    from gonio_fit.qc import check_sample

    for file in files:
        if file.suffix == ".json":
            for sample in document.load(file):
                check_sample(sample)
        else:
            read(file)
    colorimetry.display_matrix("D65", "10", "srgb")


def test_commands_that_do_not_fit_load_no_jax(tmp_path, design_document):
    # With a filled colour cache, none of these loads JAX, colour-science or matplotlib.
    _fill_colour_cache(design_document)
    commands = [["--help"], ["gloss", "50"], ["check", str(design_document)],
                ["export", str(design_document), "--to", "gltf", "-o", str(tmp_path / "t.gltf")]]
    for args in commands:
        names, code = _imported(args, tmp_path)
        assert code in (0, 1), (args, code)
        assert "jax" not in names and "jaxlib" not in names, args
        assert "colour" not in names, args
        assert "matplotlib" not in names, args


def test_a_fit_with_a_filled_cache_loads_no_colour_science(tmp_path):
    path = tmp_path / "long.csv"
    path.write_text(LONG_CSV)
    out = tmp_path / "out.json"
    _fill_colour_cache(path)
    names, code = _imported(["fit", str(path), "-o", str(out), "-q"], tmp_path)
    assert code == 0 and out.exists()
    assert "colour" not in names and "matplotlib" not in names


@pytest.fixture()
def fresh_colour_cache(tmp_path, monkeypatch):
    """An empty cache folder and empty in-process memos (restored afterwards)."""
    from gonio_fit import colorimetry
    from gonio_fit.io.readers import spectral

    memos = [colorimetry._illuminant_names, colorimetry._white, colorimetry._display_matrix,
             colorimetry._solid_halfspaces, spectral.astm_e308_weights]

    def clear():
        for memo in memos:
            memo.cache_clear()

    monkeypatch.setenv("GONIO_FIT_CACHE", str(tmp_path / "cache"))
    clear()
    yield tmp_path / "cache", clear
    clear()


PAIRS = [("D65", "10"), ("A", "2"), ("ISO 7589 Studio Tungsten", "10")]


def test_cached_values_are_colour_sciences(fresh_colour_cache):
    import colour as cs
    from colour.colorimetry import SPECTRAL_SHAPE_ASTME308

    from gonio_fit import colorimetry
    from gonio_fit.io.readers import spectral

    folder, clear = fresh_colour_cache
    wl = tuple(float(w) for w in range(400, 701, 10))

    def values():
        out = [np.array(sorted(colorimetry.illuminants()), dtype=str)]
        for ill, obs in PAIRS:
            out += [colorimetry.white_xyz(ill, obs), colorimetry.display_matrix(ill, obs, "p3"),
                    spectral.astm_e308_weights(wl, ill, obs)]
        out.append(colorimetry._solid_halfspaces("D65", "10"))
        return out

    computed = values()  # by colour-science, stored on the way
    stored = sorted(p.name for p in folder.rglob("*.npy"))
    computed_whites = [p for p in PAIRS if p not in colorimetry.STANDARD_WHITES]  # D65: constants
    assert len(stored) == 1 + len(PAIRS) + len(computed_whites) + 1
    assert all(p.parent.name == cs.__version__ for p in folder.rglob("*.npy"))
    clear()
    loaded = values()  # from the files
    for a, b in zip(computed, loaded, strict=True):
        np.testing.assert_array_equal(a, b)
    # and the values are colour-science's own, computed here independently
    assert set(cs.SDS_ILLUMINANTS) == set(loaded[0].tolist())
    for k, (ill, obs) in enumerate(PAIRS):
        name = colorimetry.parse_illuminant(ill)
        cmfs = cs.MSDS_CMFS[colorimetry.OBSERVERS[obs]].copy().align(SPECTRAL_SHAPE_ASTME308)
        sd = cs.SDS_ILLUMINANTS[name].copy().align(SPECTRAL_SHAPE_ASTME308)
        xyz = cs.sd_to_XYZ(cs.sd_ones(SPECTRAL_SHAPE_ASTME308), cmfs, sd)
        np.testing.assert_allclose(loaded[1 + 3 * k], xyz / xyz[1],
                                   rtol=1e-12 if (ill, obs) in computed_whites else 1e-5)
        refl = np.random.default_rng(k).uniform(0, 1, len(wl))
        with warnings.catch_warnings():  # the standard's trimming of the tables, narrated
            warnings.simplefilter("ignore", cs.utilities.ColourRuntimeWarning)
            ref = cs.sd_to_XYZ(cs.SpectralDistribution(refl, wl), cmfs, sd)
        np.testing.assert_allclose(refl @ loaded[3 + 3 * k], ref, rtol=1e-10)


def test_a_damaged_cache_file_is_recomputed(fresh_colour_cache):
    from gonio_fit import colorimetry

    folder, clear = fresh_colour_cache
    good = colorimetry.white_xyz("D50", "2")
    (path,) = folder.rglob("white-D50-2.npy")
    path.write_bytes(b"not an array")
    clear()
    np.testing.assert_array_equal(colorimetry.white_xyz("D50", "2"), good)


def test_cache_off_computes_and_writes_nothing(fresh_colour_cache, monkeypatch):
    from gonio_fit import colorimetry

    folder, clear = fresh_colour_cache
    monkeypatch.setenv("GONIO_FIT_CACHE", "off")
    white = colorimetry.white_xyz("D65", "2")
    assert not folder.exists()
    np.testing.assert_allclose(white, [0.95047, 1.0, 1.08883], atol=2e-5)
    assert os.environ["GONIO_FIT_CACHE"] == "off"


def test_a_first_small_fit_imports_no_scipy_jax_colour_or_matplotlib(tmp_path):
    from gonio_fit.bench.latency import FIRST_FIT

    code = FIRST_FIT + "\nimport sys\nprint(' '.join(sorted(sys.modules)))\n"
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    names = {n.split(".")[0] for n in done.stdout.split()}
    assert {"numpy", "gonio_fit"} <= names
    assert not names & {"scipy", "jax", "jaxlib", "colour", "matplotlib", "typer", "numba"}, names


def _modules_after(argv: list[str], cwd: Path) -> tuple[set[str], str]:
    """The modules a ``gonio`` command line leaves loaded (``sys.modules``: -X importtime
    does not see modules loaded by importlib.import_module), and its stdout."""
    code = ("import sys\n"
            f"sys.argv = ['gonio', *{argv!r}]\n"
            "from gonio_fit.cli.main import _main\n"
            "code = _main()\n"
            "print('MODULES', ' '.join(sorted(sys.modules)))\n"
            "sys.exit(code)\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    out, _, names = done.stdout.rpartition("MODULES ")
    return set(names.split()), out


def test_a_command_imports_its_own_subcommand_module_only(tmp_path):
    path = tmp_path / "long.csv"
    path.write_text(LONG_CSV)
    modules, _ = _modules_after(["fit", str(path), "-o", str(tmp_path / "out.json"), "-q"],
                                tmp_path)
    assert {m for m in modules if m.startswith("gonio_fit.cli.")} == {
        "gonio_fit.cli.main", "gonio_fit.cli._common", "gonio_fit.cli.fit"}
    # the help still lists every command, without rich's markdown rendering
    modules, out = _modules_after(["--help"], tmp_path)
    for command in ("check", "export", "fit", "gloss", "predict", "render", "view", "bench"):
        assert f"  {command} " in out, command
    assert "markdown_it" not in modules and "typer.rich_utils" not in modules
