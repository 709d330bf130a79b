"""``gonio gloss``: 60° gloss units <-> the renderer's Phong lobe, via the virtual glossmeter."""

from __future__ import annotations

import math
import sys
from typing import Annotated

import typer
from gonio_fit.cli._common import ExitCode, envelope, fail, print_json

SCHEMA = "gonio-fit.gloss"
VERSION = 1

GLOSS_HELP = """Convert a 60° gloss value (GU) to the first-surface lobe, or measure a lobe.

`gonio gloss GU` prints the Phong exponent and weight that read GU at 60° on the
virtual ASTM D523 glossmeter, and the lobe's 20° and 85° readings. Values above the
smooth n = 1.5 coat's maximum (about 89.15 GU) are clamped to it (reported as
"clamped"). `gonio gloss --measure --exponent N --weight W` prints the readings of
a given lobe.
"""


def register(app: typer.Typer) -> None:
    @app.command("gloss", help=GLOSS_HELP)
    def gloss_command(
        gu: Annotated[float | None, typer.Argument(help="60° gloss in GU (0..100).")] = None,
        measure: Annotated[bool, typer.Option(
            "--measure", help="Measure the lobe given by --exponent and --weight.")] = False,
        exponent: Annotated[float | None, typer.Option(
            "--exponent", help="Phong exponent n (with --measure).")] = None,
        weight: Annotated[float, typer.Option(
            "--weight", help="Lobe weight 0..1 (with --measure).")] = 1.0,
        json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout.")] = False,
    ) -> None:
        from gonio_fit import gloss

        if measure:
            if gu is not None:
                raise fail("give either GU or --measure --exponent N, not both")
            if exponent is None:
                raise fail("--measure needs --exponent N")
            if not (math.isfinite(exponent) and exponent >= 0):
                raise fail(f"--exponent must be finite and >= 0, not {exponent}")
            if not (0.0 <= weight <= 1.0):
                raise fail(f"--weight must be in 0..1 (energy conservation), not {weight}")
            payload = {
                "exponent": float(exponent),
                "weight": float(weight),
                "gloss_20": gloss.measure(exponent, weight, 20),
                "gloss_60": gloss.measure(exponent, weight, 60),
                "gloss_85": gloss.measure(exponent, weight, 85),
            }
        else:
            if gu is None:
                raise fail("give a gloss value in GU, or --measure --exponent N")
            if not (math.isfinite(gu) and gu >= 0):
                raise fail(f"gloss must be a finite value >= 0 GU, not {gu}")
            lobe = gloss.lobe_from_gu(gu)
            payload = {
                "requested_gu": lobe.requested_gu,
                "clamped": lobe.clamped,
                "exponent": lobe.exponent,
                "weight": lobe.weight,
                "gloss_20": lobe.gloss_20,
                "gloss_60": lobe.gloss_60,
                "gloss_85": lobe.gloss_85,
            }
            if lobe.clamped:
                sys.stderr.write(
                    f"gonio: note: {gu:g} GU is above the smooth n = 1.5 coat's maximum "
                    f"({lobe.gloss_60:.2f} GU); clamped to it\n"
                )
        if json_out:
            print_json(envelope(SCHEMA, VERSION, **payload))
        else:
            for key in ("gloss_60", "exponent", "weight", "gloss_20", "gloss_85"):
                typer.echo(f"{key:9} {payload[key]:.6g}")
            if payload.get("clamped"):
                typer.echo("clamped   true")
        raise typer.Exit(int(ExitCode.OK))
