"""``gonio fit``: instrument exports -> control-point document, table and report."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
from pathlib import Path
from typing import Annotated

import typer
from gonio_fit.cli._common import ExitCode, fail, keep_to_exit, print_json, stderr_is_terminal

from gonio_fit._gc import gc_paused, gc_resumed

FIT_HELP = """Fit clamped-quadratic control points to multi-angle measurements.

INPUT is one or more export files or folders of them (searched recursively; --glob
chooses files by name): X-Rite Color iQC / MA-T QC job exports (.csv/.txt or .xlsx
with "Color Data", "Spectral Data" and "Texture Data" sheets), CxF3 files, generic
long or wide CSV, or reflectance spectra (one column per wavelength). Formats and text
dialects (, ; tab delimiters, decimal commas, UTF-8/UTF-16) are detected; --format
forces one. Many files are read in parallel processes; all samples are fitted in one
batch. -o writes the JSON document, or a Parquet table (one row per sample x channel)
when the name ends .parquet. Each sample and illumination angle is one curve; replicates are fitted
together; negative aspecular angles are left out unless --negative fold.

Exit codes: 0 all samples fitted; 1 the run finished but some samples were skipped
(--keep-going) or a fit has a status named in --fail-on; 2 bad input or usage (one
line naming file:line:field or sheet!cell; nothing is written).
"""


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


#: Up to this many samples the console shows one table per sample (else a summary)
TABLES_UP_TO = 20
#: Rows of the summary table (problem samples first)
SUMMARY_ROWS = 40
#: Notes printed before the rest are counted
NOTES_SHOWN = 10


def _worst(statuses: tuple[str, str, str]) -> str:
    if statuses == ("ok", "ok", "ok"):  # nearly every sample of a big batch
        return "ok"
    order = ("flat", "at_bound", "non_unique")
    return next((s for s in order if s in statuses),
                next(iter(sorted(set(statuses) - {"ok"})), "ok"))


def _print_summary(samples, destination: str, file=None) -> None:
    """One table for many samples (their :func:`gonio_fit.pipeline.briefs`: a forked
    child's samples are not built for it): problem rows first, capped; totals by status.
    Printed as rich prints it, by rich or, where the text is the same, without it
    (rich's import and layout were 0.07-0.16 s of a 10,000-sample ``gonio fit``)."""
    import heapq
    from collections import Counter

    from gonio_fit.pipeline import briefs

    file = file or sys.stdout
    samples = briefs(samples)

    statuses = [s.statuses for s in samples]
    worst = {t: _worst(t) for t in set(statuses)}  # a few distinct ones in a big batch
    status = list(map(worst.__getitem__, statuses))
    # The rows in the order of sorted(key=(status == "ok", -RMS))[:SUMMARY_ROWS]: the
    # problem samples (in sample order) by RMS, then as many others as fit.
    by_rms = [-s.fit_rms_delta_e00 for s in samples].__getitem__
    problems = [i for i, st in enumerate(status) if st != "ok"]
    shown = heapq.nsmallest(SUMMARY_ROWS, problems, key=by_rms)
    if len(shown) < SUMMARY_ROWS:
        others = (i for i, st in enumerate(status) if st == "ok")
        shown += heapq.nsmallest(SUMMARY_ROWS - len(shown), others, key=by_rms)
    title = f"{len(samples)} samples fitted (problem samples first)"
    columns = ("sample", "illum.", "status", "fit RMS ΔE00", "source")
    right = [col in ("illum.", "fit RMS ΔE00") for col in columns]
    rows = [(samples[i].name, "" if samples[i].illumination_deg is None
             else f"{samples[i].illumination_deg:g}°", status[i],
             f"{samples[i].fit_rms_delta_e00:.3f}", Path(samples[i].source).name)
            for i in shown]
    after = []
    if len(samples) > len(shown):
        after.append(f"... and {len(samples) - len(shown)} more samples (--verbose shows "
                     "every sample)")
    counts = Counter(status)
    after.append("by status: " + ", ".join(f"{k} {v}" for k, v in sorted(
        counts.items(), key=lambda kv: (kv[0] != "ok", kv[0]))))
    text = _plain_table(file, title, columns, right, rows, after, destination)
    if text is not None:
        file.write(text)
        return
    from rich.console import Console
    from rich.table import Table

    console = Console(file=file, highlight=False, markup=False, emoji=False)
    table = Table(title=title, title_justify="left")
    for col, r in zip(columns, right, strict=True):
        table.add_column(col, justify="right" if r else "left")
    for row in rows:
        table.add_row(*row)
    console.print(table)
    for line in after:
        console.print(line, highlight=False)
    console.print(destination, highlight=False, soft_wrap=True)


#: Characters whose width rich counts as one cell, besides printable ASCII
_ONE_CELL = frozenset("°Δ")
_ASCII = frozenset(chr(c) for c in range(32, 127))


def _plain_table(file, title, columns, right, rows, after, destination) -> str | None:
    """The text rich prints for this table (heavy-head box, one space of padding, title
    on the left) and lines on a console ``file`` that is not a terminal, where no cell
    or line needs more than the console's width or holds a character rich might count
    otherwise; else None. Console width and terminal detection as rich's Console."""
    import builtins

    env = os.environ
    tty = env.get("TTY_COMPATIBLE", "")
    if tty == "1" or (tty != "0" and env.get("FORCE_COLOR") not in (None, "")):
        return None
    try:
        if (tty != "0" and env.get("FORCE_COLOR") is None and file.isatty()) \
                or not (getattr(file, "encoding", None) or "utf-8").lower().startswith("utf"):
            return None
    except (AttributeError, ValueError):
        return None
    if sys.platform == "win32" or hasattr(builtins, "get_ipython"):
        return None
    cells = [title, *columns, *after, *(c for row in rows for c in row)]
    if not all(c.isprintable() and (c.isascii() or set(c) - _ONE_CELL <= _ASCII)
               for c in cells) or not destination.isprintable():
        return None
    width = 0
    for fd in (0, 1, 2):
        try:
            width = os.get_terminal_size(fd).columns
        except (AttributeError, ValueError, OSError):
            continue
        break
    columns_env = env.get("COLUMNS")
    if columns_env is not None and columns_env.isdigit():
        width = int(columns_env)
    width = width or 80
    widths = [max([len(col), *(len(row[k]) for row in rows)]) for k, col in enumerate(columns)]
    total = sum(widths) + 3 * len(widths) + 1
    if total > width or len(title) > total or any(len(line) > width for line in after):
        return None

    def rule(left: str, mid: str, end: str, fill: str) -> str:
        return left + mid.join(fill * (w + 2) for w in widths) + end + "\n"

    def row(cells, bar: str) -> str:
        return bar + bar.join(f" {c.rjust(w) if r else c.ljust(w)} " for c, w, r in
                              zip(cells, widths, right, strict=True)) + bar + "\n"

    return "".join([title.ljust(total) + "\n", rule("┏", "┳", "┓", "━"), row(columns, "┃"),
                    rule("┡", "╇", "┩", "━"), *(row(r, "│") for r in rows),
                    rule("└", "┴", "┘", "─"), *(line + "\n" for line in after),
                    destination + "\n"])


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
    @gc_paused()  # the job's few million objects live to its end: no collection walks them
    def fit_command(
        inputs: Annotated[list[Path] | None, typer.Argument(
            metavar="INPUT...", help="Export files or folders.")] = None,
        format: Annotated[str | None, typer.Option(
            "--format", help="Force a format: xrite, long, wide, spectral, cxf.")] = None,
        clamp: Annotated[str, typer.Option(
            "--clamp", help="per-channel (one θc per channel) or shared.")] = "per-channel",
        negative: Annotated[str, typer.Option(
            "--negative", help="Negative aspecular angles: exclude or fold (at |θ|).")] = "exclude",
        json_out: Annotated[bool, typer.Option(
            "--json", help="Write the document to stdout.")] = False,
        output: Annotated[Path | None, typer.Option(
            "-o", "--output", help="Write the control-point document here.")] = None,
        report: Annotated[Path | None, typer.Option(
            "--report", help="Write an SVG page per sample and index.html to this folder.")] = None,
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
        verbose: Annotated[bool, typer.Option(
            "-v", "--verbose", help=f"One table per sample even past {TABLES_UP_TO} samples.")
        ] = False,
        glob: Annotated[list[str] | None, typer.Option(
            "--glob", help="In folders, read files whose name matches (e.g. '*.xlsx'; "
            "repeatable). Default: every .csv .txt .tsv .xlsx .cxf .xml file.")] = None,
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
                   "--format": (format, (None, "xrite", "long", "wide", "spectral", "cxf")),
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

        from gonio_fit import pipeline
        from gonio_fit.io import atomic

        skipped: list[str] = []
        notes: list[str] = []

        def on_skip(message: str) -> None:
            skipped.append(message)
            sys.stderr.write(f"gonio: {message}\n")

        def on_note(message: str) -> None:
            notes.append(message)
            if len(notes) <= NOTES_SHOWN:
                sys.stderr.write(f"gonio: note: {message}\n")

        # The document's text made with the fits, in the processes that fit (unless
        # --bands changes the samples first).
        with_text = output is not None and output.suffix.lower() != ".parquet" \
            and bands is None
        try:
            # One big CSV read in parts too, where only the document and a summary are
            # asked for (what else reads the samples would build them again).
            found = pipeline.fit_file_document(
                paths, format=format, patterns=glob or None, clamp=clamp, negative=negative
            ) if with_text and not json_out and report is None and not verbose else None
            measurements: list = []
            if found is not None:
                samples, text = found
            else:
                with _progress_bar("reading") as on_progress:
                    measurements = pipeline.read_paths(
                        paths, format=format, keep_going=keep_going, on_skip=on_skip,
                        on_note=on_note, illuminant=illuminant, observer=observer,
                        patterns=glob or None, on_progress=on_progress)
                if len(notes) > NOTES_SHOWN:
                    sys.stderr.write(f"gonio: note: ... and {len(notes) - NOTES_SHOWN} more "
                                     "notes like these\n")
                atomic.raise_if_interrupted()
                samples, text = (pipeline.fit_document if with_text else _no_text)(
                    measurements, clamp=clamp, negative=negative, keep_going=keep_going,
                    on_skip=on_skip)
            atomic.raise_if_interrupted()  # one that came while JAX was being imported
        except InputError as exc:
            raise fail(str(exc)) from None
        if not samples:
            where = ", ".join(map(str, paths[:3])) + (" ..." if len(paths) > 3 else "")
            raise fail(f"{where}: " + ("no sample could be fitted" if skipped
                                       else "no samples in the input"))

        band_objects = {}
        if bands is not None:
            from gonio_fit import uncertainty

            try:
                with _progress_bar("bands") as tick, gc_resumed():  # long, with temporaries
                    found = uncertainty.bands_for_samples(
                        samples, method=bands, sigma=sigma_value, scheduler=scheduler,
                        progress=tick, keep_draws=corner)
            except OSError as exc:  # the scheduler cannot be reached
                raise fail(f"--scheduler {scheduler}: {exc}") from None
            band_objects = dict(enumerate(found))
            samples = [dataclasses.replace(s, extra={**s.extra, **b.to_document()})
                       for s, b in zip(samples, found, strict=True)]

        from gonio_fit.io import document

        if output is not None:
            if output.suffix.lower() == ".parquet":
                from gonio_fit.io import parquet

                parquet.save(output, samples)
            elif isinstance(text, list):  # a big CSV's document, in UTF-8 pieces
                with atomic.atomic_path(output) as tmp, open(tmp, "wb") as out:
                    out.writelines(text)
            elif text is not None:
                atomic.write_text(output, text)
            else:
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
            if verbose or len(samples) <= TABLES_UP_TO:
                from rich.console import Console

                # Names print as they are (markup would eat a name's "[A]").
                _print_tables(samples, Console(highlight=False, markup=False, emoji=False))
            else:
                _print_summary(samples, f"document: {output}" if output is not None
                               else "no document written (use -o FILE or --json)")
        problems = [f"{s.name} {c}*: {status}" for s in pipeline.briefs(samples)
                    for c, status in zip("Lab", s.statuses, strict=True)
                    if status in fail_statuses] if fail_statuses else []
        for p in problems[:SUMMARY_ROWS]:
            sys.stderr.write(f"gonio: fit problem: {p}\n")
        if len(problems) > SUMMARY_ROWS:
            sys.stderr.write(f"gonio: ... and {len(problems) - SUMMARY_ROWS} more fit problems\n")
        keep_to_exit(measurements, samples, text)
        if skipped or problems:
            raise typer.Exit(int(ExitCode.PROBLEMS))


def _no_text(measurements, **options):
    from gonio_fit import pipeline

    return pipeline.fit_measurements(measurements, **options), None


@contextlib.contextmanager
def _progress_bar(label: str):
    """A rich progress bar on stderr, only for a terminal; yields the core's
    ``progress(done, total)`` callback (None: no bar)."""
    if not stderr_is_terminal():
        yield None
        return
    from rich.console import Console
    from rich.progress import Progress

    # Refreshed twice a second: rich's default 10 cost 18-23 CPU ms a second (5 at 2), in
    # the process that runs the serial samples or holds a local cluster's scheduler.
    with Progress(console=Console(stderr=True), transient=True, refresh_per_second=2) as bar:
        task = bar.add_task(label, total=None)

        def on_progress(done: int, total: int) -> None:
            if total > 1:
                bar.update(task, completed=done, total=total)

        yield on_progress


def _progress(items, label: str):
    """Iterate with a rich progress bar on stderr, only when stderr is a terminal."""
    items = list(items)
    if not stderr_is_terminal() or len(items) < 2:
        yield from items
        return
    from rich.console import Console
    from rich.progress import track

    yield from track(items, description=label, console=Console(stderr=True), transient=True)
