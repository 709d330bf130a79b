"""Header vocabulary of instrument exports: which column holds what.

Header matching ignores case, surrounding spaces, repeated spaces and the
degree sign. Recognised (column order is free):

- sample name: ``name``, ``sample``, ``sample name``, ``sample_name``, ``sample id``, ``specimen``
- geometry: ``geometry``, ``geo`` (strings such as ``45as15``)
- aspecular angle (degrees): ``aspecular_deg``, ``aspecular``, ``aspecular angle``, ``angle``,
  ``angle_deg``
- illumination angle (degrees): ``illumination_deg``, ``illumination``, ``incidence_deg``
- replicate index: ``replicate``, ``rep``, ``replicate_index``
- timestamp: ``date/time``, ``datetime``, ``timestamp``, ``date``, ``time``
- CIELAB, long layout: ``L``, ``L*``, ``L* (D65/10)`` (likewise a, b)
- CIELAB, wide layout: ``L15``, ``L*15``, ``L*_15``, ``L*45as15``, ``a-15`` ...
- spectra: wavelength columns ``400``, ``400 nm``, ``400nm``, ``R400`` (300-830 nm)
"""

from __future__ import annotations

import dataclasses
import re

__all__ = ["Columns", "classify", "is_header", "normalise"]

_ROLES = {
    "name": ("name", "sample", "sample name", "sample_name", "sample id", "specimen"),
    "geometry": ("geometry", "geo"),
    "aspecular": ("aspecular_deg", "aspecular", "aspecular angle", "angle", "angle_deg",
                  "aspecular_angle"),
    "illumination": ("illumination_deg", "illumination", "illumination angle", "incidence_deg"),
    "replicate": ("replicate", "rep", "replicate_index"),
    "timestamp": ("date/time", "datetime", "timestamp", "date", "time"),
}
_ROLE_OF = {syn: role for role, syns in _ROLES.items() for syn in syns}
_LAB_LONG = re.compile(r"(?P<ch>[lab])\*?(?:\s*\((?P<cond>[^)]*)\))?")
_LAB_WIDE = re.compile(
    r"(?P<ch>[lab])\*?[\s_]*(?:(?P<ill>\d+(?:\.\d+)?)\s*as\s*)?(?P<asp>[+-]?\d+(?:\.\d+)?)"
    r"(?:\s*\((?P<cond>[^)]*)\))?"
)
_WAVELENGTH = re.compile(r"(?:r\s*)?(?P<nm>\d{3}(?:\.0+)?)\s*(?:nm)?")


def normalise(cell: str) -> str:
    return " ".join(cell.replace("\ufeff", "").replace("°", "").strip().lower().split())


@dataclasses.dataclass
class Columns:
    """Column indices (0-based) by role, as found in one header."""

    roles: dict[str, int] = dataclasses.field(default_factory=dict)
    #: long layout: channel "L"/"a"/"b" -> column
    lab: dict[str, int] = dataclasses.field(default_factory=dict)
    #: condition strings of the long Lab columns, e.g. "d65/10"
    lab_conditions: dict[str, str] = dataclasses.field(default_factory=dict)
    #: wide layout: (channel, illumination or None, aspecular) -> column
    wide: dict[tuple[str, float | None, float], int] = dataclasses.field(default_factory=dict)
    wide_conditions: set[str] = dataclasses.field(default_factory=set)
    #: wavelength (nm) -> column
    wavelengths: dict[float, int] = dataclasses.field(default_factory=dict)
    #: (column, role) of a repeated role, the first one found
    duplicate: tuple[int, str] | None = None


def classify(header: list[str]) -> Columns:
    cols = Columns()

    def put(mapping: dict, key, index: int, label: str) -> None:
        if key in mapping:
            if cols.duplicate is None:
                cols.duplicate = (index, label)
            return
        mapping[key] = index

    for i, raw in enumerate(header):
        cell = normalise(raw)
        if not cell:
            continue
        if cell in _ROLE_OF:
            put(cols.roles, _ROLE_OF[cell], i, _ROLE_OF[cell])
            continue
        m = _LAB_LONG.fullmatch(cell)
        if m:
            ch = {"l": "L", "a": "a", "b": "b"}[m["ch"]]
            put(cols.lab, ch, i, f"{ch}*")
            if m["cond"]:
                cols.lab_conditions[ch] = m["cond"].strip()
            continue
        m = _LAB_WIDE.fullmatch(cell)
        if m:
            ch = {"l": "L", "a": "a", "b": "b"}[m["ch"]]
            ill = float(m["ill"]) if m["ill"] else None
            put(cols.wide, (ch, ill, float(m["asp"])), i, f"{ch}* at {m['asp']}°")
            if m["cond"]:
                cols.wide_conditions.add(m["cond"].strip())
            continue
        m = _WAVELENGTH.fullmatch(cell)
        if m and 300 <= float(m["nm"]) <= 830:
            put(cols.wavelengths, float(m["nm"]), i, f"{m['nm']} nm")
    return cols


def is_header(cells: list[str]) -> bool:
    """A row that names colour data columns (long or wide Lab, or >= 3 wavelengths)."""
    cols = classify(cells)
    return "L" in cols.lab or any(k[0] == "L" for k in cols.wide) or len(cols.wavelengths) >= 3
