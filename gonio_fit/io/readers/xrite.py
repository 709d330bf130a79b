"""X-Rite Color iQC / MA-T "QC job" exports as .xlsx (and any .xlsx with a colour table).

The workbook of a QC job export has a sheet "Color Data" (optional preamble
rows ``QC JOB:``, ``STANDARD:``, ``ILLUMINANT/OBSERVER:``, then
``Name, Date/Time, Geometry, L* (D65/10), a* (D65/10), b* (D65/10)``) and
optionally:

- "Spectral Data" (``Name, Date/Time, Geometry, 400, ..., 700`` reflectance
  factors): when present the reported Lab is fitted and the spectra are
  converted (:mod:`.spectral`) and compared with it, reading by reading. Empty
  or missing (instrument set to colorimetric output only) is not an error: the
  colour data is read and a note says that no spectra were found.
- "Texture Data" (preamble, then ``Name, Date/Time, Geometry`` and one column
  per texture value: Sparkle Grade, Sparkle Intensity, Sparkle Area,
  Graininess): read into :attr:`Measurement.texture`; present with no value
  columns when texture was not measured.
- "Texture Images" (embedded pictures, most of a real export's 2 MB): never read.

Only these sheets are parsed (python-calamine: it parses the sheets asked for,
not the pictures; 7.9x faster than openpyxl's read-only mode on real exports).
Workbooks without these sheet names are read from their first sheet with a
recognisable header (long, wide or spectral layout). The text version of the
export is read by :mod:`.generic` (same columns, preamble included).

Cells are located as ``Sheet!D7``; a workbook whose internals are corrupt (zip,
workbook, styles or sheet XML, shared strings) is refused naming the sheet.
"""

from __future__ import annotations

import datetime as _dt
import io

from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import Measurement
from gonio_fit.io.readers.columns import classify, is_header
from gonio_fit.io.readers.dialect import Table, table_from_cells
from gonio_fit.io.readers.generic import Options, read_table, texture_table

__all__ = ["COLOR_SHEET", "SPECTRAL_SHEET", "TEXTURE_SHEET", "read_xlsx"]

COLOR_SHEET = "Color Data"
SPECTRAL_SHEET = "Spectral Data"
TEXTURE_SHEET = "Texture Data"


def _cell_text(value) -> str:
    kind = type(value)
    if kind is str:
        return value
    if kind is float and not value.is_integer():
        return repr(value)
    if value is None:
        return ""
    if isinstance(value, bool | int | str):
        return str(value)
    if isinstance(value, float):
        # calamine gives every number as a float; an integral one reads as the integer
        # Excel shows (a sample named 123, a wavelength header 400).
        if value.is_integer() and abs(value) < 1e15:
            return str(int(value))
        return repr(value)
    if isinstance(value, _dt.datetime):
        return value.isoformat(sep=" ")
    if isinstance(value, _dt.date | _dt.time):
        return value.isoformat()
    if isinstance(value, _dt.timedelta):
        return str(value)
    return str(value)


def _corrupt(file: str, where: str, exc: BaseException) -> InputError:
    detail = " ".join(str(exc).split())[:160] or type(exc).__name__
    return InputError(f"corrupt .xlsx workbook ({detail})", file=file, where=where)


def _rows(workbook, name: str, file: str) -> tuple[list[list[str]], list[int]]:
    """Non-empty rows of one sheet as strings, with their 1-based row numbers."""
    try:
        values = workbook.get_sheet_by_name(name).to_python(skip_empty_area=False)
    except Exception as exc:  # noqa: BLE001 - any failure of the XML parser is a bad file
        raise _corrupt(file, name, exc) from None
    cells, numbers = [], []
    for r, row in enumerate(values, start=1):
        texts = [_cell_text(v) for v in row]
        if any(t.strip() for t in texts):
            while texts and not texts[-1].strip():
                texts.pop()
            cells.append(texts)
            numbers.append(r)
    return cells, numbers


def _sheet_table(workbook, name: str, file: str) -> Table:
    cells, numbers = _rows(workbook, name, file)
    if not cells:
        raise InputError("empty sheet", file=file, where=f"{name}!A1")
    return table_from_cells(cells, numbers, file, name, is_header)


def _is_texture_header(cells: list[str]) -> bool:
    cols = classify(cells)
    return "name" in cols.roles and ("geometry" in cols.roles or bool(cols.texture))


def _optional(workbook, names, name: str, file: str, options: Options,
              what: str) -> Table | None:
    """A sheet that may be missing or empty: None (and a note) then."""
    if name not in names:
        return None
    cells, numbers = _rows(workbook, name, file)
    if not cells:
        options.note(f"{file} [{name}!A1]: sheet is empty; {what}")
        return None
    return table_from_cells(cells, numbers, file, name, is_header)


def _texture(workbook, names, file: str, options: Options) -> dict:
    """Texture values of the "Texture Data" sheet; {} when it is missing, empty, or has
    only ``Name, Date/Time, Geometry`` (texture not measured)."""
    if TEXTURE_SHEET not in names:
        return {}
    cells, numbers = _rows(workbook, TEXTURE_SHEET, file)
    head = next((k for k, row in enumerate(cells) if _is_texture_header(row)), None)
    if head is None or not classify(cells[head]).texture:
        return {}
    cells = [row + [""] * (4 - len(row)) for row in cells]  # the Table needs 4 fields
    table = table_from_cells(cells[head:], numbers[head:], file, TEXTURE_SHEET,
                             _is_texture_header)
    return texture_table(table, options)


def read_xlsx(path, file: str, options: Options) -> list[Measurement]:
    """``path`` a file (opened by calamine, which reads only the zip members it needs:
    never the pictures) or the workbook's bytes."""
    from python_calamine import CalamineWorkbook

    try:
        if isinstance(path, bytes):
            workbook = CalamineWorkbook.from_filelike(io.BytesIO(path))
        else:
            workbook = CalamineWorkbook.from_path(str(path))
        names = list(workbook.sheet_names)
    except Exception as exc:  # noqa: BLE001 - zip, workbook.xml, styles, shared strings
        raise InputError(f"not a readable .xlsx workbook ({' '.join(str(exc).split())[:160]})",
                         file=file, where="workbook") from None
    try:
        if COLOR_SHEET in names or SPECTRAL_SHEET in names:
            if options.format == "spectral" or COLOR_SHEET not in names:
                spectra = _optional(workbook, names, SPECTRAL_SHEET, file, options,
                                    "no spectra found")
                if spectra is None:
                    where = f"{SPECTRAL_SHEET}!A1" if SPECTRAL_SHEET in names else "workbook"
                    raise InputError(f"no spectra: sheet {SPECTRAL_SHEET!r} is missing or empty",
                                     file=file, where=where)
                return read_table(spectra, Options(**{**vars(options), "format": "spectral"}))
            table = _sheet_table(workbook, COLOR_SHEET, file)
            spectra = _optional(workbook, names, SPECTRAL_SHEET, file, options,
                                "no spectra found, the reported colour data is fitted")
            texture = _texture(workbook, names, file, options)
            return read_table(table, options, spectra=spectra, texture=texture)
        first_error = None
        for name in names:
            try:
                table = _sheet_table(workbook, name, file)
            except InputError as exc:
                first_error = first_error or exc
                continue
            return read_table(table, options)
        raise first_error or InputError("workbook has no sheets", file=file, where="workbook")
    finally:
        workbook.close()
