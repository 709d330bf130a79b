"""``gonio view``: the interactive goniochromatic design window.

``gonio view [FILE] [--sample NAME] [--screenshot OUT.png]``. FILE is a control-point
document, a design saved by the viewer, or an instrument export (read and fitted by
the lab pipeline); with no FILE the bundled sample set opens. ``--screenshot`` builds
the window offscreen, renders once, saves a grab of the whole window and exits.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import typer
from gonio_fit.cli._common import ExitCode, fail

from gonio_fit.io.errors import InputError


def _is_document(path: Path) -> bool:
    if path.suffix.lower() == ".json":
        return True
    try:
        head = path.read_bytes()[:4096].lstrip()
    except OSError:
        return False
    if not head.startswith(b"{"):
        return False
    try:
        return '"gonio-fit.control-points"' in head.decode("utf-8", "replace") or bool(
            json.loads(path.read_text(encoding="utf-8")).get("schema")
        )
    except (ValueError, OSError, AttributeError):
        return False


def load_designs_any(path: Path | None):
    """Designs from a control-point document / saved design / instrument export.

    ``None`` gives the bundled sample set. Raises :class:`InputError` on bad input.
    """
    from gonio_fit.viewer import design as D

    from gonio_fit.io import document

    if path is None:
        try:
            from gonio_fit import pipeline
            from gonio_fit.testing.samples import data_dir

            samples = pipeline.fit_paths([data_dir() / "sample_panels_long.csv"])
        except ImportError:
            samples = D.bundled_samples()
    elif not path.exists():
        raise InputError("no such file", file=str(path))
    elif _is_document(path):
        samples = document.load(path)
    else:
        from gonio_fit import pipeline

        samples = pipeline.fit_paths([path])
    designs = D.designs_from_samples(samples)
    if not designs:
        where = str(path) if path is not None else "the bundled sample set"
        raise InputError("no sample with at least three usable angles", file=where)
    return designs


def register(app: typer.Typer) -> None:
    @app.command("view")
    def view(
        file: Path | None = typer.Argument(  # noqa: B008
            None, help="Control-point document, saved design or instrument export "
            "(default: the bundled sample set)."
        ),
        sample: str | None = typer.Option(
            None, "--sample", help="Name of the sample to open first."
        ),
        screenshot: Path | None = typer.Option(  # noqa: B008
            None, "--screenshot", help="Render once offscreen, save a PNG of the window, exit."
        ),
        shape: str = typer.Option("sphere", "--shape", help="sphere, panel or car."),
        mode: str = typer.Option(
            "data", "--mode", help="Editor mode shown: data, hsb, fft or variations."
        ),
    ) -> None:
        """Open the interactive design window (paper section 5)."""
        if screenshot is not None:
            os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        elif not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
                  or os.environ.get("QT_QPA_PLATFORM")):
            raise fail(
                "no display: run with a display, use --screenshot OUT.png, "
                "or set QT_QPA_PLATFORM=offscreen"
            )
        if shape not in ("sphere", "panel", "car"):
            raise fail(f"--shape must be sphere, panel or car, not {shape!r}")
        if mode not in ("data", "hsb", "fft", "variations"):
            raise fail(f"--mode must be data, hsb, fft or variations, not {mode!r}")
        try:
            designs = load_designs_any(file)
        except InputError as exc:
            raise fail(str(exc)) from None
        if sample is not None:
            names = [d.name for d in designs]
            if sample not in names:
                raise fail(f"no sample named {sample!r} (have: {', '.join(names)})")
            designs = [designs[names.index(sample)]] + [d for d in designs if d.name != sample]

        from gonio_fit.viewer.app import ViewerWindow, ensure_app

        qapp = ensure_app()
        win = ViewerWindow(designs, path=file)
        win.shape_combo.setCurrentText(shape)
        if mode == "variations":
            win.tabs.setCurrentIndex(1)
        else:
            win.set_mode(mode)
        win.show()
        if screenshot is not None:
            qapp.processEvents()
            if win.render_now() is None:
                raise fail(f"render failed: {win.last_error}", ExitCode.PROBLEMS)
            if mode == "variations":
                win.render_variations()
            qapp.processEvents()
            try:
                win.screenshot(screenshot)
            except OSError as exc:
                raise fail(str(exc)) from None
            typer.echo(str(screenshot))
            win.close()
            return
        qapp.exec()
