"""``gonio predict``: L*, a*, b* of every sample at angles of your choice."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated

import typer
from gonio_fit.cli._common import envelope, fail, print_json

SCHEMA = "gonio-fit.prediction"
VERSION = 1

PREDICT_HELP = """Predict L*, a*, b* of every sample of DOC at the given aspecular angles.

DOC is a control-point document (.json or .parquet, e.g. from `gonio fit -o`) or an instrument
export (read and fitted by the lab pipeline).

--model measured: the measured curve, a monotone cubic Hermite through the readings
(replicates averaged), blending into the fitted clamped quadratic's ends outside the
measured range (the default for measured samples). --model clamped: the paper's
clamped quadratic from the control points (the default for designs, which have no
readings). --model sexp: the stretched exponential fitted to the readings.

--json prints {"schema": "gonio-fit.prediction", "version": 1, "samples": [{"name",
"illumination_deg", "model", "angles_deg", "lab"}]}. Exit codes: 0 done; 2 bad
input or usage.
"""


def parse_angles(text: str) -> list[float]:
    """"20,30,35" -> [20.0, 30.0, 35.0]; each a finite angle in 0..180°."""
    out = []
    for item in text.split(","):
        item = item.strip()
        try:
            value = float(item)
        except ValueError:
            raise ValueError(f"--angles: cannot read {item!r} as an angle in degrees") from None
        if not (math.isfinite(value) and 0.0 <= value <= 180.0):
            raise ValueError(f"--angles: {item!r} is not an aspecular angle in 0..180°")
        out.append(value)
    return out


def register(app: typer.Typer) -> None:
    @app.command("predict", help=PREDICT_HELP, no_args_is_help=True)
    def predict_command(
        doc: Annotated[Path, typer.Argument(metavar="DOC", help="Control-point document "
                                            "or instrument export.")],
        angles: Annotated[str, typer.Option(
            "--angles", help="Comma-separated aspecular angles in degrees, e.g. 20,30,35.")],
        model: Annotated[str | None, typer.Option(
            "--model", help="measured, clamped or sexp (default: measured for measured "
            "samples, clamped for designs).")] = None,
        json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout.")] = False,
    ) -> None:
        from gonio_fit.io.errors import InputError
        from gonio_fit.measured import MODELS, predict
        from gonio_fit.qc import load_samples

        try:
            wanted = parse_angles(angles)
        except ValueError as exc:
            raise fail(str(exc)) from None
        if model is not None and model not in MODELS:
            raise fail(f"--model: expected one of {', '.join(MODELS)}, got {model!r}")
        try:
            samples = load_samples(doc)
        except InputError as exc:
            raise fail(str(exc)) from None
        if not samples:
            raise fail(f"{doc} [samples]: no samples")
        try:
            predicted = predict(samples, wanted, model)
        except ValueError as exc:
            raise fail(f"{doc} [samples]: {exc}") from None
        rows = [
            {"name": s.name, "illumination_deg": s.illumination_deg, "model": used,
             "angles_deg": wanted, "lab": lab.tolist()}
            for s, (used, lab) in zip(samples, predicted, strict=True)
        ]
        if json_out:
            print_json(envelope(SCHEMA, VERSION, samples=rows))
            return
        out = []
        for r in rows:
            ill = "" if r["illumination_deg"] is None else f" at {r['illumination_deg']:g}°"
            out.append(f"{r['name']}{ill} ({r['model']})")
            out.append(f"  {'angle':>7}  {'L*':>8} {'a*':>8} {'b*':>8}")
            for a, (L, A, B) in zip(r["angles_deg"], r["lab"], strict=True):
                out.append(f"  {a:>6g}°  {L:8.2f} {A:8.2f} {B:8.2f}")
        sys.stdout.write("\n".join(out) + "\n")
