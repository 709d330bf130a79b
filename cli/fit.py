"""``gonio fit``: instrument exports -> control-point document, table and report."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
from pathlib import Path
from typing import Annotated

import typer
from gonio_fit.cli._common import ExitCode, fail, print_json, stderr_is_terminal

FIT_HELP = """Fit clamped-quadratic control points to multi-angle measurements.

INPUT is one or more export files or folders of them: X-Rite Color iQC / MA-T QC job
exports (.csv/.txt or .xlsx with "Color Data" and "Spectral Data" sheets), generic long
or wide CSV, or reflectance spectra (one column per wavelength). Formats and text
dialects (, ; tab delimiters, decimal commas, UTF-8/UTF-16) are detected; --format
forces one. Each sample and illumination angle is one curve; replicates are fitted
together; negative aspecular angles are left out unless --negative fold.

Exit codes: 0 all samples fitted; 1 the run finished but some samples were skipped
(--keep-going) or a fit has a status named in --fail-on; 2 bad input or usage (one
line naming file:line:field or sheet!cell; nothing is written).
"""


def _compilation_cache() -> None:
    """Persist XLA compilations between runs (the fit kernel takes seconds to compile).

    GONIO_FIT_JAX_CACHE=off disables it, =DIR moves it; a JAX_COMPILATION_CACHE_DIR
    set by the user wins."""
    import jax

    setting = os.environ.get("GONIO_FIT_JAX_CACHE", "")
    if setting.lower() in ("off", "0", "no") or os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return
    if setting:
        directory = Path(setting)
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        directory = base / "gonio-fit" / f"jax-{jax.__version__}"
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    jax.config.update("jax_compilation_cache_dir", str(directory))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def sample_data_files() -> list[Path]:
    """The bundled sample exports that ``--sample-data`` fits (installed with the package)."""
    from importlib.resources import files

    return [Path(str(files("gonio_fit.data") / "sample_panels_iqc.xlsx"))]


def _parse_sigma(text: str | None):
    if text is None:
        return None
    if text.strip().lower() == "fit":
        return "fit"
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(v > 0 and v < float("inf") for v in values):
        raise fail(f"--sigma: expected three positive numbers L,a,b or 'fit', got {text!r}")
    return values


def _fmt(x: float) -> str:
    return f"{x:.3f}"


def _print_tables(samples, console) -> None:
    from rich.table import Table

    for s in samples:
        ill = "" if s.illumination_deg is None else f", {s.illumination_deg:g}° illumination"
        table = Table(title=f"{s.name}{ill}", title_justify="left",
                      caption=f"fit RMS ΔE00 {s.fit_rms_delta_e00:.3f} at {len(s.angles_deg)} "
                      f"readings; {s.source}", caption_justify="left")
        for col in ("", "face", "flop", "θc (°)", "RSS", "status"):
            table.add_column(col, justify="left" if col in ("", "status") else "right")
        for c in ("L", "a", "b"):
            ch = s.channels[c]
            table.add_row(f"{c}*", _fmt(ch.face), _fmt(ch.flop), f"{ch.theta_c_deg:.2f}",
                          f"{ch.rss:.4g}", ch.status)
        console.print(table)
        notes = []
        if s.excluded_angles_deg:
            angles = sorted(set(s.excluded_angles_deg))
            notes.append("excluded negative angles " + ", ".join(f"{a:g}°" for a in angles))
        check = s.extra.get("spectral_check")
        if check and check.get("readings"):
            notes.append(f"spectra vs reported Lab ({check['conditions']}): mean ΔE00 "
                         f"{check['delta_e00_mean']:.3f}, max {check['delta_e00_max']:.3f} over "
                         f"{check['readings']} readings")
        for note in notes:
            console.print(f"  {note}", highlight=False)


def register(app: typer.Typer) -> None:
    @app.command("fit", help=FIT_HELP, no_args_is_help=True)
    def fit_command(
        inputs: Annotated[list[Path] | None, typer.Argument(
            metavar="INPUT...", help="Export files or folders.")] = None,
        format: Annotated[str | None, typer.Option(
            "--format", help="Force a format: xrite, long, wide, spectral.")] = None,
        clamp: Annotated[str, typer.Option(
            "--clamp", help="per-channel (one θc per channel) or shared.")] = "per-channel",
        negative: Annotated[str, typer.Option(
            "--negative", help="Negative aspecular angles: exclude or fold (at |θ|).")] = "exclude",
        json_out: Annotated[bool, typer.Option(
            "--json", help="Write the document to stdout.")] = False,
        output: Annotated[Path | None, typer.Option(
            "-o", "--output", help="Write the control-point document here.")] = None,
        report: Annotated[Path | None, typer.Option(
            "--report", help="Write PNG plots and index.html to this folder.")] = None,
        keep_going: Annotated[bool, typer.Option(
            "--keep-going", help="Skip bad samples/files (say so) and fit the rest.")] = False,
        bands: Annotated[str | None, typer.Option(
            "--bands", help="Uncertainty bands: emcee or laplace.")] = None,
        scheduler: Annotated[str | None, typer.Option(
            "--scheduler", metavar="ADDRESS", help="Compute --bands on this Dask scheduler, "
            "or 'local' for a LocalCluster on all cores (same results as without).")] = None,
        sigma: Annotated[str | None, typer.Option(
            "--sigma", help="Noise σ for --bands: L,a,b or 'fit' (default: from replicates, "
            "else the instrument default).")] = None,
        corner: Annotated[bool, typer.Option(
            "--corner", help="With --bands and --report: a corner plot per sample.")] = False,
        illuminant: Annotated[str | None, typer.Option(
            "--illuminant", help="For spectra: CIE illuminant (default: the file's, else "
            "D65).")] = None,
        observer: Annotated[str | None, typer.Option(
            "--observer", help="For spectra: 2 or 10 (default: the file's, else 10).")] = None,
        fail_on: Annotated[str, typer.Option(
            "--fail-on", help="Exit 1 if a channel has one of these statuses (comma list of "
            "non_unique, at_bound, flat).")] = "",
        sample_data: Annotated[bool, typer.Option(
            "--sample-data", help="Fit the bundled sample exports (X-Rite .xlsx).")] = False,
        quiet: Annotated[bool, typer.Option("-q", "--quiet", help="No tables on stdout.")] = False,
    ) -> None:
        from gonio_fit import STATUS_VALUES
        from gonio_fit.io.errors import InputError

        paths = list(inputs or [])
        if sample_data:
            paths += sample_data_files()
        if not paths:
            raise fail("no INPUT given (or use --sample-data)")
        choices = {"--clamp": (clamp, ("per-channel", "shared")),
                   "--negative": (negative, ("exclude", "fold")),
                   "--format": (format, (None, "xrite", "long", "wide", "spectral")),
                   "--bands": (bands, (None, "emcee", "laplace")),
                   "--observer": (observer, (None, "2", "10"))}
        for option, (value, allowed) in choices.items():
            if value not in allowed:
                names = ", ".join(a for a in allowed if a)
                raise fail(f"{option}: expected one of {names}, got {value!r}")
        fail_statuses = {s.strip() for s in fail_on.split(",") if s.strip()}
        if fail_statuses - set(STATUS_VALUES):
            raise fail(f"--fail-on: unknown status {sorted(fail_statuses - set(STATUS_VALUES))}")
        if (sigma is not None or corner or scheduler is not None) and bands is None:
            raise fail("--sigma, --corner and --scheduler need --bands")
        if corner and report is None:
            raise fail("--corner needs --report DIR")
        sigma_value = _parse_sigma(sigma)

        _compilation_cache()
        from gonio_fit import pipeline

        skipped: list[str] = []

        def on_skip(message: str) -> None:
            skipped.append(message)
            sys.stderr.write(f"gonio: {message}\n")

        try:
            measurements = pipeline.read_paths(
                paths, format=format, keep_going=keep_going, on_skip=on_skip,
                illuminant=illuminant, observer=observer)
            samples = pipeline.fit_measurements(
                measurements, clamp=clamp, negative=negative, keep_going=keep_going,
                on_skip=on_skip)
        except InputError as exc:
            raise fail(str(exc)) from None
        if not samples:
            raise fail("no sample could be fitted" if skipped else "no samples in the input")

        band_objects = {}
        if bands is not None:
            from gonio_fit import uncertainty

            try:
                with _progress_callback(len(samples), "bands") as tick:
                    found = uncertainty.bands_for_samples(
                        samples, method=bands, sigma=sigma_value, scheduler=scheduler,
                        progress=tick)
            except OSError as exc:  # the scheduler cannot be reached
                raise fail(f"--scheduler {scheduler}: {exc}") from None
            band_objects = dict(enumerate(found))
            samples = [dataclasses.replace(s, extra={**s.extra, **b.to_document()})
                       for s, b in zip(samples, found, strict=True)]

        from gonio_fit.io import document

        if output is not None:
            document.save(output, samples)
        if report is not None:
            from gonio_fit.io import report as report_module

            report_module.write_report(report, samples, progress=_progress)
            if corner:
                from gonio_fit.io.atomic import atomic_path
                from gonio_fit.uncertainty import corner_figure

                names = report_module.file_names(samples)
                for i, s in enumerate(samples):
                    fig = corner_figure(band_objects[i], s.name)
                    with atomic_path(report / f"{names[i]}_corner.png") as tmp:
                        fig.savefig(tmp, format="png", dpi=100)
        if json_out:
            print_json(document.to_dict(samples))
        elif not quiet:
            from rich.console import Console

            _print_tables(samples, Console(highlight=False))
        problems = [f"{s.name} {c}*: {s.channels[c].status}" for s in samples for c in "Lab"
                    if s.channels[c].status in fail_statuses]
        for p in problems:
            sys.stderr.write(f"gonio: fit problem: {p}\n")
        if skipped or problems:
            raise typer.Exit(int(ExitCode.PROBLEMS))


@contextlib.contextmanager
def _progress_callback(total: int, label: str):
    """A ``progress(done, total)`` callback drawing a rich bar on stderr, for a terminal."""
    if not stderr_is_terminal() or total < 2:
        yield None
        return
    from rich.console import Console
    from rich.progress import Progress

    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(label, total=total)
        yield lambda done, _total: bar.update(task, completed=done)


def _progress(items, label: str):
    """Iterate with a rich progress bar on stderr, only when stderr is a terminal."""
    items = list(items)
    if not stderr_is_terminal() or len(items) < 2:
        yield from items
        return
    from rich.console import Console
    from rich.progress import track

    yield from track(items, description=label, console=Console(stderr=True), transient=True)
