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
- texture (MA-T "Texture Data" sheet): ``Sparkle Grade``, ``Sparkle Intensity``,
  ``Sparkle Area``, ``Graininess``; BYK-mac: ``Si15``, ``Sa15``, ``Si 45`` ... and
  ``G`` (graininess; only beside Si/Sa columns, where it cannot be device green)

Every other column is kept as per-reading metadata (device RGB, ΔE, comments,
batch codes). Two headers that could name the same CIELAB channel are resolved
by how explicitly they say it: ``L* (D65/10)`` over ``L*`` over ``L``; the
less explicit one becomes metadata (:attr:`Columns.demoted`). Two equally
explicit candidates are refused, naming both columns.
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
_TEXTURE = {"sparkle grade": "sparkle_grade", "sparkle intensity": "sparkle_intensity",
            "sparkle area": "sparkle_area", "graininess": "graininess"}
_BYK_SPARKLE = re.compile(r"(?P<kind>si|sa)[\s_]*(?P<angle>\d+(?:\.\d+)?)")
_BYK_KEYS = {"si": "sparkle_intensity", "sa": "sparkle_area"}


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
    #: (column, other column, channel) of two equally explicit headers for one channel
    ambiguous: tuple[int, int, str] | None = None
    #: (column, preferred column, channel): a less explicit channel header kept as metadata
    demoted: list[tuple[int, int, str]] = dataclasses.field(default_factory=list)
    #: texture value columns: column -> (key, geometry or None for the row's / "all")
    texture: dict[int, tuple[str, str | None]] = dataclasses.field(default_factory=dict)
    #: every column that is none of the above: kept per reading as metadata
    extra: list[int] = dataclasses.field(default_factory=list)


def _explicitness(cell: str) -> int:
    """2: with illuminant/observer, 1: starred, 0: a bare letter."""
    return 2 if "(" in cell else 1 if "*" in cell else 0


def classify(header: list[str]) -> Columns:
    cols = Columns()
    lab_candidates: dict[str, list[tuple[int, int]]] = {}
    cells = [normalise(raw) for raw in header]
    sparkle = any(_BYK_SPARKLE.fullmatch(c) for c in cells)

    def put(mapping: dict, key, index: int, label: str) -> None:
        if key in mapping:
            if cols.duplicate is None:
                cols.duplicate = (index, label)
            return
        mapping[key] = index

    for i, cell in enumerate(cells):
        if not cell:
            continue
        if cell in _ROLE_OF:
            put(cols.roles, _ROLE_OF[cell], i, _ROLE_OF[cell])
            continue
        if cell in _TEXTURE:
            cols.texture[i] = (_TEXTURE[cell], None)
            continue
        if cell == "g" and sparkle:
            cols.texture[i] = ("graininess", None)
            continue
        m = _BYK_SPARKLE.fullmatch(cell)
        if m:
            cols.texture[i] = (_BYK_KEYS[m["kind"]], f"{float(m['angle']):g}")
            continue
        m = _LAB_LONG.fullmatch(cell)
        if m:
            ch = {"l": "L", "a": "a", "b": "b"}[m["ch"]]
            lab_candidates.setdefault(ch, []).append((_explicitness(cell), i))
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
            continue
        cols.extra.append(i)
    for ch, found in lab_candidates.items():
        best = max(rank for rank, _ in found)
        top = [i for rank, i in found if rank == best]
        if len(top) > 1 and cols.ambiguous is None:
            cols.ambiguous = (top[1], top[0], ch)
        cols.lab[ch] = top[0]
        m = _LAB_LONG.fullmatch(cells[top[0]])
        if m["cond"]:
            cols.lab_conditions[ch] = m["cond"].strip()
        for rank, i in found:
            if rank < best:
                cols.demoted.append((i, top[0], ch))
                cols.extra.append(i)
    cols.extra.sort()
    return cols


def is_header(cells: list[str]) -> bool:
    """A row that names colour data columns (long or wide Lab, or >= 3 wavelengths)."""
    cols = classify(cells)
    return "L" in cols.lab or any(k[0] == "L" for k in cols.wide) or len(cols.wavelengths) >= 3
