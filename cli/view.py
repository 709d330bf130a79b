"""``gonio view``: the interactive goniochromatic design window.

``gonio view [FILE] [--sample NAME] [--standard FILE] [--illuminant D65|A|F11]
[--screenshot OUT.png]``. FILE is a control-point
document, a design saved by the viewer, or an instrument export (read and fitted by
the lab pipeline); with no FILE the bundled sample set opens. ``--screenshot`` builds
the window offscreen, renders once, saves a grab of the whole window and exits.
"""

from __future__ import annotations

import os
from pathlib import Path

import typer
from gonio_fit.cli._common import ExitCode, fail

from gonio_fit.io.errors import InputError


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
            "data", "--mode", help="Editor mode shown: data, hsb, face-flop or variations."
        ),
        standard: Path | None = typer.Option(  # noqa: B008
            None, "--standard", help="Document or export whose first sample is the standard "
            "to compare against (shown split: standard left, design right)."
        ),
        illuminant: str = typer.Option(
            "data", "--illuminant", help="See and report under: data (the data's own), "
            "D65, A or F11."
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
        if mode not in ("data", "hsb", "face-flop", "variations"):
            raise fail(f"--mode must be data, hsb, face-flop or variations, not {mode!r}")
        launched = None
        if screenshot is None:
            # The render process starts first: it makes the scene, the environment and
            # its lights while this process reads the documents and imports the widgets.
            from gonio_fit.viewer.app.startup import launch_renderer

            launched = launch_renderer(shape)
        from gonio_fit.viewer.design.compare import VIEW_ILLUMINANTS
        from gonio_fit.viewer.design.library import load_designs_any

        if illuminant != "data" and illuminant not in VIEW_ILLUMINANTS:
            raise fail(f"--illuminant must be data, {', '.join(VIEW_ILLUMINANTS)}, "
                       f"not {illuminant!r}")
        try:
            designs = load_designs_any(file)
            standards = load_designs_any(standard) if standard is not None else None
        except InputError as exc:
            raise fail(str(exc)) from None
        if sample is not None:
            names = [d.name for d in designs]
            if sample not in names:
                raise fail(f"no sample named {sample!r} (have: {', '.join(names)})")
            designs = [designs[names.index(sample)]] + [d for d in designs if d.name != sample]

        renderer = None
        if screenshot is None:
            # The first frame is asked for now and drawn while this process imports the
            # widgets and builds the window (the child needs no widgets).
            from gonio_fit.viewer.app.startup import start_renderer

            try:
                renderer = start_renderer(designs[0], shape, launched=launched)
            except Exception:  # the window starts its own, or draws here
                renderer = None
                if launched is not None:
                    launched[0].terminate()
        from gonio_fit.viewer.app import ViewerWindow, ensure_app

        qapp = ensure_app()
        # A screenshot is drawn here, once; the live window draws in its render process.
        win = ViewerWindow(designs, path=file, background_render=screenshot is None,
                           shape=shape, renderer=renderer)
        if standards:
            win.extra_standards = standards
            win.set_standard(standards[0])
            win.compare_panel.split_check.setChecked(True)
        if illuminant != "data":
            combo = win.view_panel.illuminant_combo
            combo.setCurrentIndex(combo.findData(illuminant))
        if mode == "variations":
            win.tabs.setCurrentIndex(1)
        else:
            win.set_mode(mode)
        win.show()
        if screenshot is not None:
            qapp.processEvents()
            win.warmup.wait()
            win.refresh()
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
