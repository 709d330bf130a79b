"""X-Rite Color iQC / MA-T "QC job" exports as .xlsx (and any .xlsx with a colour table).

The workbook of a QC job export has a sheet "Color Data" (optional preamble
rows ``QC JOB:``, ``STANDARD:``, ``ILLUMINANT/OBSERVER:``, then
``Name, Date/Time, Geometry, L* (D65/10), a* (D65/10), b* (D65/10)``) and
optionally a sheet "Spectral Data" (``Name, Date/Time, Geometry, 400, ..., 700``
reflectance factors). When both are present the reported Lab is fitted and the
spectra are converted (:mod:`.spectral`) and compared with it, reading by
reading. Workbooks without these sheet names are read from their first sheet
with a recognisable header (long, wide or spectral layout). The text version of
the export is read by :mod:`.generic` (same columns, preamble included).

Cells are located as ``Sheet!D7``.
"""

from __future__ import annotations

import datetime as _dt
import io
import zipfile

from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import Measurement
from gonio_fit.io.readers.columns import is_header
from gonio_fit.io.readers.dialect import Table, table_from_cells
from gonio_fit.io.readers.generic import Options, read_table

__all__ = ["COLOR_SHEET", "SPECTRAL_SHEET", "read_xlsx"]

COLOR_SHEET = "Color Data"
SPECTRAL_SHEET = "Spectral Data"


def _cell_text(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, _dt.datetime | _dt.date | _dt.time):
        return value.isoformat(sep=" ") if isinstance(value, _dt.datetime) else value.isoformat()
    return str(value)


def _sheet_table(workbook, name: str, file: str) -> Table:
    ws = workbook[name]
    cells, numbers = [], []
    for r, row in enumerate(ws.iter_rows(min_row=1, values_only=True), start=1):
        texts = [_cell_text(v) for v in row]
        if any(t.strip() for t in texts):
            cells.append(texts)
            numbers.append(r)
    if not cells:
        raise InputError("empty sheet", file=file, where=f"{name}!A1")
    return table_from_cells(cells, numbers, file, name, is_header)


def read_xlsx(data: bytes, file: str, options: Options) -> list[Measurement]:
    import openpyxl

    try:
        workbook = openpyxl.load_workbook(io.BytesIO(data), read_only=True, data_only=True)
    except (zipfile.BadZipFile, KeyError, OSError, ValueError) as exc:
        raise InputError(f"not a readable .xlsx workbook ({exc})", file=file) from None
    try:
        names = workbook.sheetnames
        if COLOR_SHEET in names or SPECTRAL_SHEET in names:
            if options.format == "spectral" or COLOR_SHEET not in names:
                if SPECTRAL_SHEET not in names:
                    raise InputError(f"--format spectral: no {SPECTRAL_SHEET!r} sheet", file=file)
                table = _sheet_table(workbook, SPECTRAL_SHEET, file)
                return read_table(table, Options(**{**vars(options), "format": "spectral"}))
            table = _sheet_table(workbook, COLOR_SHEET, file)
            spectra = (_sheet_table(workbook, SPECTRAL_SHEET, file)
                       if SPECTRAL_SHEET in names else None)
            return read_table(table, options, spectra=spectra)
        first_error = None
        for name in names:
            try:
                table = _sheet_table(workbook, name, file)
            except InputError as exc:
                first_error = first_error or exc
                continue
            return read_table(table, options)
        raise first_error or InputError("workbook has no sheets", file=file)
    finally:
        workbook.close()
