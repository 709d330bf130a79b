"""``gonio check``: QC and manufacturability checks on a control-point document."""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Annotated

import typer
from gonio_fit.cli._common import ExitCode, envelope, fail, print_json

SCHEMA = "gonio-fit.check"
VERSION = 1

CHECK_HELP = """QC checks of every sample (design) in FILE.

FILE is a control-point document (.json or .parquet, from `gonio fit -o`) or an instrument export
that the lab pipeline reads and fits (X-Rite iQC .csv/.xlsx, CxF3, long or wide CSV).

Per sample: the X-Rite/DuPont flop index (from the fitted L* at 15/45/110°), travel
per channel, face and flop chroma and hue; against --standard the per-angle ΔE00,
ΔL*, ΔC*, ΔH* at the sample's instrument angles with pass/fail from the per-angle
ΔE00 tolerance (default 15°: 1.5, 25°: 1.2, 45°: 1.0, 75°: 1.2, 110°: 1.5, -15°: 2.0,
linear in between); whether the colour at 25..110° is inside the object-colour solid
of the data's illuminant (near-specular angles are only reported); L* >= 0; sRGB and
Display P3 coverage; and the nearest paints of the library (--library files; the
bundled demo panels only with --demo-library) by RMS ΔE00 over the fitted curves at
15, 25, 45, 75, 110° (within the range both were measured over).

Every comparison respects the measurement geometry: a sample is compared with the
standard's curve of the same illumination angle (and illuminant/observer), at the
angles both were measured at, never across illuminations; a sample without such a
standard curve is said so (warn). Rows and messages name the illumination.

Verdict per sample: pass, warn (reverse/undefined flop index, fit status, no library
paint within 5 RMS ΔE00) or fail (tolerance, L* < 0, outside the solid at 25..110°).

--standard NAME picks the curves (one per illumination) of that name in FILE (or in a
--library file, or with --demo-library a bundled panel); --standard FILE uses the
curves of FILE's only panel; --standard FILE#NAME one of several.
--tolerance: a number (every angle), 'angle:dE,angle:dE,...', or a JSON file
{"schema": "gonio-fit.tolerance", "version": 1, "delta_e00": {"15": 1.5, ...}}.

Exit codes: 0 every sample passes (warnings allowed); 1 some sample fails; 2 bad input
or usage (one line naming the file and key).
"""


def _resolve_standard(spec: str, samples, libraries) -> list:
    """The standard's curves (one per illumination) for ``--standard NAME|FILE|FILE#NAME``."""
    from gonio_fit.io.errors import InputError
    from gonio_fit.qc import load_samples

    path_part, _, name_part = spec.partition("#")
    if Path(spec).is_file() or (name_part and Path(path_part).is_file()):
        file = spec if Path(spec).is_file() else path_part
        found = load_samples(file)
        if Path(spec).is_file():
            names = list(dict.fromkeys(s.name for s in found))
            if len(names) != 1:
                listed = ", ".join(repr(n) for n in names)
                raise InputError(f"holds {len(names)} panels ({listed}); pick one with "
                                 f"--standard '{file}#NAME'", file=file, where="samples")
            return found
        curves = [s for s in found if s.name == name_part]
        if not curves:
            raise InputError(f"no sample named {name_part!r}", file=file, where="samples")
        return curves
    pools = [list(samples)] + [list(lib.samples) for lib in libraries]
    for pool in pools:
        curves = [s for s in pool if s.name == spec]
        if curves:
            return curves
    known = sorted({s.name for pool in pools for s in pool})
    raise InputError(f"no standard named {spec!r} (known: {', '.join(known)})",
                     where="--standard")


def _label(sample) -> str:
    """'Blue Metallic (45° illum.)': the name and the illumination, in every row."""
    ill = sample.illumination_deg
    return sample.name if ill is None else f"{sample.name} ({ill:g}° illum.)"


def _slug(name: str, used: set[str]) -> str:
    slug = re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").lower() or "sample"
    out, k = slug, 2
    while out in used:
        out, k = f"{slug}_{k}", k + 1
    used.add(out)
    return out


def write_report(directory: Path, results) -> list[Path]:
    """One PNG page per design: curves vs its standard curve, ΔE00 bars vs tolerance,
    swatches in the sample's own illuminant/observer, verdict."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from gonio_fit.colorimetry import lab_to_display_linear, srgb_encode
    from gonio_fit.io.atomic import atomic_path

    def swatch(sample, angles):
        return np.asarray(srgb_encode(lab_to_display_linear(
            sample.evaluate(angles), sample.illuminant, sample.observer)))

    directory.mkdir(parents=True, exist_ok=True)
    angles = np.linspace(0.0, 110.0, 221)
    strip_angles = np.arange(15.0, 111.0, 5.0)
    used: set[str] = set()
    written = []
    for r in results:
        s, standard = r.sample, r.standard
        fig = plt.figure(figsize=(11, 8.5), dpi=100)
        grid = fig.add_gridspec(3, 2, height_ratios=[3, 1, 1.4])
        ax_curve = fig.add_subplot(grid[0, 0])
        lab = s.evaluate(angles)
        colours = {"L": "0.2", "a": "tab:red", "b": "tab:blue"}
        for j, c in enumerate("Lab"):
            ax_curve.plot(angles, lab[:, j], color=colours[c], label=f"{c}* {s.name}")
            data = np.array(s.lab)
            if len(data):
                ax_curve.plot(s.angles_deg, data[:, j], "o", ms=3, color=colours[c])
            if standard is not None:
                ax_curve.plot(angles, standard.evaluate(angles)[:, j], "--", color=colours[c],
                              label=f"{c}* standard")
        ax_curve.set_xlabel("aspecular angle (°)")
        ax_curve.set_ylabel(f"CIELAB ({s.illuminant}/{s.observer}°)")
        ax_curve.set_title("fitted curves" + (f" vs standard {_label(standard)!r}"
                                               if standard is not None else ""))
        ax_curve.legend(fontsize=7, ncol=2)
        ax_curve.grid(alpha=0.3)

        ax_bar = fig.add_subplot(grid[0, 1])
        if r.comparison is not None and len(r.comparison.angles_deg):
            cmp = r.comparison
            x = np.arange(len(cmp.angles_deg))
            bar_colours = ["tab:green" if p else "tab:red" for p in cmp.passed]
            ax_bar.bar(x, cmp.delta_e00, color=bar_colours, label="ΔE00")
            ax_bar.plot(x, cmp.tolerance, "k_", ms=30, mew=2, label="tolerance")
            ax_bar.set_xticks(x, [f"{a:g}°" for a in cmp.angles_deg])
            ax_bar.set_ylabel("ΔE00")
            ax_bar.set_title("per-angle ΔE00 against tolerance")
            ax_bar.legend(fontsize=8)
        else:
            ax_bar.text(0.5, 0.5, "not compared with a standard", ha="center", va="center")
            ax_bar.set_axis_off()

        ax_strip = fig.add_subplot(grid[1, :])
        rows = [swatch(s, strip_angles)]
        labels = [_label(s)]
        if standard is not None:
            rows.append(swatch(standard, strip_angles))
            labels.append(f"standard {_label(standard)}")
        ax_strip.imshow(np.stack(rows), aspect="auto", interpolation="nearest",
                        extent=(strip_angles[0] - 2.5, strip_angles[-1] + 2.5, len(rows), 0))
        ax_strip.set_yticks(np.arange(len(rows)) + 0.5, labels, fontsize=8)
        ax_strip.set_xlabel("aspecular angle (°) — sRGB, clipped")

        ax_text = fig.add_subplot(grid[2, :])
        ax_text.set_axis_off()
        ind = r.indices
        fi = "undefined" if not np.isfinite(ind.flop_index) else f"{ind.flop_index:.2f}"
        lines = [
            f"verdict: {r.verdict.upper()}",
            f"flop index {fi} ({ind.flop_index_status}); travel θc L {ind.travel_deg['L']:.0f}°, "
            f"a {ind.travel_deg['a']:.0f}°, b {ind.travel_deg['b']:.0f}°",
            "nearest: " + (", ".join(f"{n.name} ({n.difference:.2f}, {n.library})"
                                     for n in r.nearest) or "-"),
            *r.reasons,
            *[f"note: {note}" for note in r.notes],
        ]
        colour = {"pass": "tab:green", "warn": "tab:orange", "fail": "tab:red"}[r.verdict]
        ax_text.text(0.0, 1.0, "\n".join(_wrap(line) for line in lines), va="top",
                     fontsize=8, family="monospace", transform=ax_text.transAxes)
        fig.suptitle(f"{_label(s)} — {r.verdict.upper()}", color=colour, fontsize=14)
        fig.tight_layout()
        target = directory / f"{_slug(_label(s), used)}.png"
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format="png")
        plt.close(fig)
        written.append(target)
    return written


def _wrap(line: str, width: int = 150) -> str:
    import textwrap

    return "\n  ".join(textwrap.wrap(line, width)) or line


def _print_human(results, standard_name) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(highlight=False)
    table = Table(title="gonio check" + (f" against {standard_name!r}" if standard_name else ""))
    for col in ("sample", "illumination", "flop index", "worst ΔE00", "nearest (RMS ΔE00)",
                "verdict"):
        table.add_column(col)
    for r in results:
        fi = r.indices.flop_index
        worst = "-"
        if r.comparison is not None and len(r.comparison.delta_e00):
            i = int(r.comparison.delta_e00.argmax())
            worst = f"{r.comparison.delta_e00[i]:.2f} @ {r.comparison.angles_deg[i]:g}°"
        near = ", ".join(f"{n.name} ({n.difference:.2f})" for n in r.nearest[:2])
        ill = r.sample.illumination_deg
        table.add_row(r.sample.name, "-" if ill is None else f"{ill:g}°",
                      "undefined" if fi != fi else f"{fi:.2f}", worst, near, r.verdict)
    console.print(table)
    for r in results:
        for reason in r.reasons:
            console.print(f"{_label(r.sample)}: {reason}")
        for note in r.notes:
            console.print(f"{_label(r.sample)}: note: {note}")


def register(app: typer.Typer) -> None:
    @app.command("check", help=CHECK_HELP, no_args_is_help=True)
    def check_command(
        file: Annotated[Path, typer.Argument(metavar="FILE", help="Control-point document "
                                             "or instrument export.")],
        standard: Annotated[str | None, typer.Option(
            "--standard", help="NAME, FILE or FILE#NAME of the standard.")] = None,
        tolerance: Annotated[str | None, typer.Option(
            "--tolerance", help="ΔE00 tolerance: number, 'angle:dE,...' or JSON file.")] = None,
        library: Annotated[list[Path] | None, typer.Option(
            "--library", help="Library of measured paints (repeat for several files).")] = None,
        demo_library: Annotated[bool, typer.Option(
            "--demo-library", help="Also compare with the bundled demo panels (generated, "
            "not real paints).")] = False,
        k: Annotated[int, typer.Option("--nearest", help="How many nearest paints.")] = 3,
        json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout.")] = False,
        report: Annotated[Path | None, typer.Option(
            "--report", help="Write one PNG page per sample to this folder.")] = None,
    ) -> None:
        from gonio_fit import qc as checks
        from gonio_fit.io.errors import InputError

        if k < 1:
            raise fail(f"--nearest: expected a positive number, got {k}")
        try:
            tol = checks.parse_tolerance(tolerance)
            samples = checks.load_samples(file)
            if not samples:
                raise InputError("no samples", file=str(file), where="samples")
            libraries = []
            if library:
                libraries.append(checks.load_library(library))
            if demo_library:
                libraries.append(checks.demo_library())
            std = None if standard is None else _resolve_standard(standard, samples, libraries)
            results = [checks.check_sample(s, standard=std, tolerance=tol, library=libraries,
                                           k=k)
                       for s in samples]
        except InputError as exc:
            raise fail(str(exc)) from None
        except ValueError as exc:
            raise fail(f"{file}: {exc}") from None

        if report is not None:
            write_report(report, results)
        if json_out:
            counts = {v: sum(r.verdict == v for r in results) for v in ("pass", "warn", "fail")}
            out = []
            for r in results:
                d = r.to_json()
                d["is_standard"] = std is not None and any(r.sample is c for c in std)
                out.append(d)
            print_json(envelope(
                SCHEMA, VERSION, file=str(file),
                standard=None if std is None else {
                    "name": std[0].name, "source": std[0].source,
                    "illuminations_deg": [c.illumination_deg for c in std]},
                libraries=[{"label": lib.label, "paints": len(lib.samples)}
                           for lib in libraries],
                tolerance_delta_e00=[[a, t] for a, t in tol.table],
                nearest_difference="RMS CIEDE2000 between fitted curves at "
                                   + ", ".join(f"{a:g}" for a in checks.REACH_ANGLES_DEG) + "°",
                samples=out, summary=counts,
            ))
        else:
            _print_human(results, None if std is None else std[0].name)
        if any(r.verdict == "fail" for r in results):
            sys.stderr.write("gonio: some samples fail their checks\n")
            raise typer.Exit(int(ExitCode.PROBLEMS))
