"""``gonio export``: fitted colour curves for renderers (table CSV, glTF, MDL)."""

from __future__ import annotations

import enum
import sys
from pathlib import Path
from typing import Annotated

import typer
from gonio_fit.cli._common import fail

EXPORT_HELP = """Export the fitted colour curves of FILE for renderers.

FILE is a control-point document (.json or .parquet) or an instrument export that the lab
pipeline reads and fits.

--to table-csv: one row per sample and aspecular angle 0..180° (1° steps): L*, a*, b*
and linear sRGB (unclipped; Bradford-adapted to D65).
--to gltf: a glTF 2.0 document, one material per sample; the extension
GONIOFIT_materials_aspecular_color carries the curve (schema in
docs/schema/GONIOFIT_materials_aspecular_color.schema.json); baseColorFactor is the
colour at 45°.
--to mdl: an NVIDIA MDL module, one material per sample, the colour curve as
df::measured_curve_factor values (mapped from aspecular angle for the instrument's
in-plane illumination geometry; see docs/export.md).

Output goes to -o OUT (written atomically) or stdout. Exit codes: 0 written; 2 bad
input or usage.
"""

class Format(enum.StrEnum):
    """What ``--to`` writes."""

    TABLE_CSV = "table-csv"
    GLTF = "gltf"
    MDL = "mdl"


def register(app: typer.Typer) -> None:
    @app.command("export", help=EXPORT_HELP, no_args_is_help=True)
    def export_command(
        file: Annotated[Path, typer.Argument(metavar="FILE", help="Control-point document "
                                             "or instrument export.")],
        to: Annotated[Format, typer.Option("--to", help="What to write.")] = Format.TABLE_CSV,
        output: Annotated[Path | None, typer.Option(
            "-o", "--output", help="Write here (atomically) instead of stdout.")] = None,
        sample: Annotated[list[str] | None, typer.Option(
            "--sample", help="Only this sample (repeat for several).")] = None,
    ) -> None:
        from gonio_fit.io import export
        from gonio_fit.qc import load_samples

        samples = load_samples(file)
        indices = list(range(len(samples)))
        if sample:
            names = {s.name for s in samples}
            missing = [n for n in sample if n not in names]
            if missing:
                raise fail(f"{file} [samples]: no sample named {missing[0]!r} "
                           f"(known: {', '.join(sorted(names))})")
            indices = [i for i, s in enumerate(samples) if s.name in set(sample)]
        if not indices:
            raise fail(f"{file} [samples]: no samples")
        chosen = [samples[i] for i in indices]
        writers = {Format.TABLE_CSV: export.table_csv, Format.GLTF: export.gltf_text,
                   Format.MDL: export.mdl_module}
        try:
            text = writers[to](chosen)
        except export.ExportError as exc:
            where = f"samples[{indices[exc.index]}]" + (f".{exc.key}" if exc.key else "")
            raise fail(f"{file} [{where}]: {exc}") from None
        if output is None:
            sys.stdout.write(text)
        else:
            from gonio_fit.io.atomic import write_text

            write_text(output, text)
