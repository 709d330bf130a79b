"""Per-angle ΔE00 tolerances (``gonio check --tolerance``).

A tolerance is a table aspecular angle -> CIEDE2000, interpolated linearly between
its angles and held beyond its ends. :data:`DEFAULT_TOLERANCE_DE00` is a project
default in the spirit of automotive multi-angle QC -- looser near the specular
direction where readings scatter most (flake sparkle, gloss), tightest at 45° --
and not any OEM's specification.

Angle-dependent tolerance formulas such as DIN 6175-2 or Audi2000 are *not*
implemented: their published definitions were not available to us to implement
and test from, so the toolkit offers a per-angle ΔE00 table instead.

Tolerance files are JSON documents of schema ``gonio-fit.tolerance`` version 1,
validated with ``jsonschema`` against :data:`SCHEMA_FILE`
(``gonio_fit/qc/tolerance.schema.json``); errors name the file and the key path.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from importlib import resources
from pathlib import Path

import numpy as np

from gonio_fit.io.errors import InputError

__all__ = ["DEFAULT_TOLERANCE_DE00", "SCHEMA_FILE", "Tolerance", "parse_tolerance",
           "tolerance_schema"]

SCHEMA_FILE = "tolerance.schema.json"

#: Default per-angle CIEDE2000 tolerance (aspecular angle -> ΔE00); see the module docstring.
DEFAULT_TOLERANCE_DE00: tuple[tuple[float, float], ...] = (
    (-15.0, 2.0),
    (15.0, 1.5),
    (25.0, 1.2),
    (45.0, 1.0),
    (75.0, 1.2),
    (110.0, 1.5),
)


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """Per-angle ΔE00 tolerance: a table interpolated linearly, held beyond its ends."""

    table: tuple[tuple[float, float], ...] = DEFAULT_TOLERANCE_DE00

    def __post_init__(self):
        if not self.table:
            raise ValueError("a tolerance table needs at least one angle")
        angles = [a for a, _ in self.table]
        if sorted(angles) != angles or len(set(angles)) != len(angles):
            raise ValueError("tolerance angles must be distinct and increasing")
        for a, t in self.table:
            if not (math.isfinite(a) and math.isfinite(t) and t > 0):
                raise ValueError(f"tolerance at {a:g}° must be a positive number, got {t!r}")

    def at(self, angles_deg) -> np.ndarray:
        a = np.array([x for x, _ in self.table])
        t = np.array([y for _, y in self.table])
        return np.interp(np.asarray(angles_deg, float), a, t)

    def describe(self) -> str:
        return ", ".join(f"{a:g}°: {t:g}" for a, t in self.table)


@functools.lru_cache(maxsize=1)
def tolerance_schema() -> dict:
    """The JSON Schema of tolerance files (packaged beside this module)."""
    return json.loads(resources.files("gonio_fit.qc").joinpath(SCHEMA_FILE).read_text("utf-8"))


def _key_path(path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _validate(doc, file: str) -> None:
    import jsonschema

    validator = jsonschema.Draft202012Validator(tolerance_schema())
    error = jsonschema.exceptions.best_match(validator.iter_errors(doc))
    if error is None:
        return
    where = _key_path(error.absolute_path)
    if "propertyNames" in error.absolute_schema_path:  # the offending key itself
        where = _key_path([*error.absolute_path, error.instance])
        message = f"angle {error.instance!r} is not a number"
    elif error.validator == "const":
        message = f"expected {error.validator_value!r}, got {error.instance!r}"
    elif error.validator == "required":
        missing = next(k for k in error.validator_value if k not in error.instance)
        where = _key_path([*error.absolute_path, missing])
        message = f"missing key {missing!r}"
    else:
        message = f"{error.message}"
    raise InputError(message, file=file, where=where or None)


def _read_file(path: Path) -> list[tuple[float, float]]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"cannot read tolerance file: {exc}", file=str(path)) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON: {exc.msg}", file=str(path), line=exc.lineno,
                         column=exc.colno) from None
    _validate(doc, str(path))
    return [(float(k), float(v)) for k, v in doc["delta_e00"].items()]


def parse_tolerance(spec: str | None) -> Tolerance:
    """A tolerance from ``--tolerance SPEC``.

    SPEC is one of: a number (ΔE00 at every angle), a table ``"15:1.5,45:1.0,110:1.5"``
    (angle:ΔE00 pairs), or a JSON file ``{"schema": "gonio-fit.tolerance",
    "version": 1, "delta_e00": {"15": 1.5, "45": 1.0, ...}}``. ``None``: the default.
    """
    if spec is None:
        return Tolerance()
    text = spec.strip()
    where = "--tolerance"
    if text.endswith(".json") or (os.path.sep in text) or Path(text).is_file():
        source, place = str(text), "delta_e00"
        pairs = _read_file(Path(text))
    else:
        source, place = None, where
        try:
            if ":" not in text:
                pairs = [(0.0, float(text))]
            else:
                pairs = []
                for item in text.split(","):
                    a, t = item.split(":")
                    pairs.append((float(a), float(t)))
        except ValueError:
            raise InputError(
                f"cannot read tolerance {spec!r} (expected a number, 'angle:dE,...' or a "
                "JSON file)", where=where) from None
    angles = [a for a, _ in pairs]
    if len(set(angles)) != len(angles):
        raise InputError("the same angle is given twice", file=source, where=place)
    try:
        return Tolerance(tuple(sorted(pairs)))
    except ValueError as exc:
        raise InputError(str(exc), file=source, where=place) from None
