"""The package layout the developers' brief asks for: dependencies point inward."""

from __future__ import annotations

import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import gonio_fit

HEAVY = ("PySide6", "moderngl", "typer", "pyqtgraph", "OpenImageIO")


def _core_modules() -> list[str]:
    names = []
    for info in pkgutil.walk_packages(gonio_fit.__path__, "gonio_fit."):
        if info.name.split(".")[1] in ("cli", "viewer", "shaders", "data"):
            continue
        names.append(info.name)
    return names


def test_importing_the_core_loads_no_gui_gl_or_cli():
    code = (
        "import sys, importlib\n"
        f"mods = {_core_modules()!r}\n"
        "for m in mods: importlib.import_module(m)\n"
        f"bad = [h for h in {HEAVY!r} if h in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"core imports loaded: {out.stdout.strip()}"


def test_core_never_imports_cli_or_viewer():
    root = Path(gonio_fit.__file__).parent
    paths = sorted(root.rglob("*.py"))
    assert any(p.parent.name == "readers" for p in paths), "subpackages are not scanned"
    for path in paths:
        text = path.read_text()
        for bad in ("gonio_fit.cli", "gonio_fit.viewer", "from .cli", "from .viewer"):
            assert bad not in text, f"{path.relative_to(root)} imports {bad}"


def test_headless_rendering_imports_no_qt():
    code = (
        "import sys, importlib, pkgutil\n"
        "import gonio_fit.viewer.render as r\n"
        "for i in pkgutil.walk_packages(r.__path__, 'gonio_fit.viewer.render.'):\n"
        "    importlib.import_module(i.name)\n"
        "import gonio_fit.cli.render\n"
        "print(','.join(m for m in ('PySide6', 'pyqtgraph') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"headless rendering loaded: {out.stdout.strip()}"


def test_mapped_folders_are_subpackages():
    import gonio_fit.cli
    import gonio_fit.data
    import gonio_fit.shaders
    import gonio_fit.viewer

    repo = Path(gonio_fit.__file__).resolve().parent.parent
    for pkg, folder in [
        (gonio_fit.cli, "cli"),
        (gonio_fit.viewer, "viewer"),
        (gonio_fit.shaders, "shaders"),
        (gonio_fit.data, "data"),
    ]:
        assert Path(pkg.__file__).resolve() == (repo / folder / "__init__.py").resolve()


def test_import_is_light_and_leaves_jax_precision_alone():
    # `import gonio_fit` loads no JAX; fitting runs in float64 without switching the
    # process: jax_enable_x64 is still off afterwards, and JAX's default stays float32.
    code = (
        "import sys\n"
        "import gonio_fit\n"
        "print('jax' in sys.modules)\n"
        "import jax, jax.numpy as jnp\n"
        "print(bool(jax.config.jax_enable_x64))\n"
        "r = gonio_fit.fit([15, 25, 45, 75, 110], [61, 40, 19, 7, 4])\n"
        "print(r.face.dtype, r.rss.dtype)\n"
        "print(bool(jax.config.jax_enable_x64), jnp.zeros(1).dtype)\n"
        "print(sorted(gonio_fit.__all__))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "GONIO_FIT_CACHE": "off"})
    lines = out.stdout.strip().splitlines()
    assert lines[0] == "False", "import gonio_fit loaded jax"
    assert lines[1] == "False"
    assert lines[2] == "float64 float64"
    assert lines[3] == "False float32"
    assert lines[4] == str(sorted([
        "STATUS_VALUES", "FitResult", "__version__", "coefficients_to_control",
        "control_to_coefficients", "evaluate", "fit", "fit_one",
    ]))
