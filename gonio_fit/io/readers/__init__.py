"""Readers of multi-angle spectrophotometer exports -> :class:`Measurement` lists.

Formats (auto-detected from the content, not the file name; ``format=`` forces one):

``xrite``
    X-Rite Color iQC / MA-T "QC job" exports: preamble rows (``QC JOB:,<job>``,
    ``STANDARD:,<name>``, ``ILLUMINANT/OBSERVER:,D65/10``), then
    ``Name,Date/Time,Geometry,L* (D65/10),a* (D65/10),b* (D65/10)``, one row per
    sample x geometry; as delimited text or .xlsx (sheet "Color Data", and a
    "Spectral Data" sheet ``Name,Date/Time,Geometry,400,...,700``).
``long``
    generic long CSV: one row per sample x angle (name, geometry or aspecular
    angle, L*, a*, b*; header synonyms in :mod:`.columns`).
``wide``
    generic wide CSV: one row per sample reading, columns ``L15, a15, b15, L25 ...``.
``cxf``
    CxF3 (ISO 17972-1) colour exchange files, multi-angle CIELAB or reflectance
    objects (:mod:`.cxf`).
``spectral``
    reflectance factors per sample x geometry, one column per wavelength, turned
    into CIELAB with colour-science (:mod:`.spectral`); forcing it on a file
    that also holds L*, a*, b* fits the spectra's Lab instead of the reported one.

Text dialects (delimiter, decimal separator, encoding) are detected by
:mod:`.dialect`. Geometry strings are ``<illumination>as<aspecular>`` (``45as15``,
``15as-45``); aspecular angles are measured from the specular direction,
positive towards the illuminator, and read with the sign as given. Several
illumination angles in one file give separate measurements. Rows with the same
name and illumination are one sample; repeated readings at one angle are
replicates (numbered by the ``replicate`` column, else by order of appearance).

All problems raise :class:`gonio_fit.errors.InputError` naming the file and the
line and field (or sheet and cell). With ``keep_going=True`` a sample with a bad
row is left out and reported through ``on_skip(message)`` instead.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from gonio_fit._gc import gc_paused
from gonio_fit.io.errors import InputError

__all__ = ["FORMATS", "Batch", "Measurement", "read", "read_collecting"]

FORMATS = ("xrite", "long", "wide", "spectral", "cxf")
ASPECULAR_RANGE_DEG = (-90.0, 180.0)


@dataclasses.dataclass(frozen=True, eq=False)
class Measurement:
    """All readings of one sample at one illumination angle, from one file.

    Arrays are parallel, one entry per reading (angle x replicate), in file order.
    """

    name: str
    source: str
    illumination_deg: float | None
    illuminant: str
    observer: str
    aspecular_deg: np.ndarray  # (n,)
    lab: np.ndarray  # (n, 3)
    replicate: np.ndarray  # (n,) int, 1-based
    timestamps: tuple[str, ...]  # "" where the file has none
    source_rows: tuple[str, ...]  # "line 12" or "Color Data!A12"
    #: where to point at when the sample as a whole is rejected (first row, angle cell)
    location: Mapping[str, object] = dataclasses.field(default_factory=dict)
    metadata: Mapping[str, str] = dataclasses.field(default_factory=dict)
    #: CIEDE2000 between reported Lab and the file's spectra, per reading (NaN: no spectrum)
    spectral_delta_e00: np.ndarray | None = None
    #: sparkle/graininess: {"<geometry or 'all'>": {"sparkle_grade": ..., ...}}, keys only
    #: where measured (mean over the sample's readings); empty when the file has none
    texture: Mapping[str, Mapping[str, float]] = dataclasses.field(default_factory=dict)
    #: columns that are not colour data (device RGB, ΔE, comments ...): header -> one
    #: string per reading, parallel to the arrays
    columns: Mapping[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)

    def error(self, message: str) -> InputError:
        return InputError(message, **self.location)


class Batch(Sequence):
    """The measurements of one table read column-wise (:func:`.generic.read_plain_long`
    with ``batch=True``), sample after sample: every reading in flat arrays and tuples
    (sample g's are ``bounds[g]:bounds[g + 1]``), each sample's name and illumination
    angle in lists, and one sample's :class:`Measurement` made on first access (the
    one the reader's list holds). Its samples share their source, conditions and
    metadata, and have no texture, extra columns or spectra."""

    def __init__(self, make: Callable[[int], Measurement], *, names: list[str],
                 illumination: list[float | None], bounds: list[int], aspecular: np.ndarray,
                 lab: np.ndarray, replicate: np.ndarray, timestamps: Sequence[str],
                 source_rows: Sequence[str]):
        self._make, self._items = make, [None] * len(names)
        self.names, self.illumination, self.bounds = names, illumination, bounds
        self.aspecular, self.lab, self.replicate = aspecular, lab, replicate
        self.timestamps, self.source_rows = timestamps, source_rows

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        index = range(len(self))[index]
        item = self._items[index]
        if item is None:
            item = self._items[index] = self._make(index)
        return item


def _looks_like_cxf(data: bytes) -> bool:
    """An XML document (the CxF reader says when its root is not CxF, ISO 17972-1)."""
    return data[:64].lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"<")


@gc_paused()
def read(
    path: str | os.PathLike,
    format: str | None = None,
    *,
    illuminant: str | None = None,
    observer: str | None = None,
    keep_going: bool = False,
    on_skip: Callable[[str], None] | None = None,
    on_note: Callable[[str], None] | None = None,
) -> list[Measurement]:
    """Read one export file into measurements (see the module docstring).

    ``illuminant``/``observer`` (e.g. ``"D65"``, ``"10"``) choose the conditions
    for spectral input; by default they come from the file (``ILLUMINANT/OBSERVER``
    preamble or ``L* (D65/10)`` headers), else D65 and the CIE 1964 10° observer.
    ``on_note(message)`` hears what the reader decided for the user (a column kept as
    metadata, an empty spectral sheet): one line each, naming the file.
    """
    from gonio_fit.io.readers import generic, xrite

    if format is not None and format not in FORMATS:
        raise InputError(f"unknown format {format!r} (choose from {', '.join(FORMATS)})")
    p = Path(path)
    file = str(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(4)
            if head == b"PK\x03\x04":
                data = b""  # a zip: calamine reads only the members it needs from the file
            else:
                data = head + fh.read()
    except IsADirectoryError:
        raise InputError("is a directory, not an export file", file=file) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=file) from None
    options = generic.Options(
        format=format, illuminant=illuminant, observer=observer, keep_going=keep_going,
        on_skip=on_skip, on_note=on_note,
    )
    if head == b"PK\x03\x04":
        return xrite.read_xlsx(p, file, options)
    if format == "cxf" or _looks_like_cxf(data):
        from gonio_fit.io.readers import cxf

        return cxf.read_cxf(data, file, options)
    if data.startswith(b"\xd0\xcf\x11\xe0"):
        raise InputError(
            "legacy Excel .xls (or another OLE file) is not read; save it as .xlsx or CSV",
            file=file, line=1, column=1,
        )
    return generic.read_text(data, file, options)


def read_collecting(path: str, format: str | None = None, **options):
    """:func:`read` for a worker process: ``(measurements, messages, error)``, where
    messages are ``("skip" | "note", text)`` in the order they arose and error is the
    :class:`InputError` that stopped the file, as a dict of its fields (it crosses a
    process boundary), None when the file was read."""
    messages: list[tuple[str, str]] = []
    try:
        found = read(path, format, on_skip=lambda m: messages.append(("skip", m)),
                     on_note=lambda m: messages.append(("note", m)), **options)
    except InputError as exc:
        fields = {k: getattr(exc, k) for k in ("file", "line", "column", "where")}
        return [], messages, {"message": exc.message, **fields}
    return found, messages, None
