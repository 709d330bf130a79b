"""Text dialects of instrument exports: encoding, delimiter, decimal separator.

Instrument software writes CSV in several dialects: ``,`` ``;`` or tab
delimiters, decimal points or decimal commas (locale-dependent), UTF-8 with or
without a byte-order mark, UTF-16 with a byte-order mark. This module detects
them and never guesses silently:

- encoding: a BOM decides (UTF-8, UTF-16 LE/BE); without one the bytes must be
  valid UTF-8. NUL or other control bytes mean binary data, not an export.
- delimiter: the one (of ``,`` ``;`` tab) under which a header row with
  recognisable colour columns appears; two candidates are an error.
- decimal separator: with ``,`` delimiters it is ``.``. With ``;`` or tab it is
  whatever the numeric cells use; a file that mixes ``1,5`` and ``1.5`` is an
  error, because ``1.234`` reads differently under the two conventions (digit
  grouping is never accepted).

Locations: ``line`` is the 1-based physical line, ``column`` the 1-based field
number (spreadsheet column), so ``file:7:4`` is the 4th field of line 7. For
spreadsheets the location is the sheet and cell (``Color Data!D7``).
"""

from __future__ import annotations

import codecs
import csv
import dataclasses
import io
import operator
import re
from collections.abc import Callable, Sequence

import numpy as np

from gonio_fit.io.errors import InputError

__all__ = ["DELIMITERS", "Table", "cell_name", "decode", "plain_columns", "split_table"]

DELIMITERS = (",", ";", "\t")
_DELIMITER_NAMES = {",": "comma", ";": "semicolon", "\t": "tab"}
# Lines searched for the header row (preambles of instrument exports are short).
_HEADER_SEARCH_LINES = 100
_NUMBER = re.compile(r"[+-]?(?:\d+(?:[.,]\d*)?|[.,]\d+)(?:[eE][+-]?\d+)?")
#: Largest magnitude accepted in a numeric cell: far beyond any colour value or angle,
#: small enough that squares and sums of the fit stay finite (a 400-digit number or
#: 1e5000 would read as inf).
_LARGEST = 1e100
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")
_CONTROL_BYTES = bytes([*range(0x09), 0x0b, 0x0c, *range(0x0e, 0x20), 0x7f])


def _position(data: bytes | str, index: int) -> tuple[int, int]:
    """1-based (line, character column) of ``index`` in ``data``."""
    newline = b"\n" if isinstance(data, bytes) else "\n"
    line = data.count(newline, 0, index) + 1
    column = index - (data.rfind(newline, 0, index) + 1) + 1
    return line, column


def decode(data: bytes, file: str) -> tuple[str, str]:
    """Bytes of a text export -> (text, encoding name). Raises InputError."""
    if not data.strip():
        raise InputError("empty file", file=file, line=1, column=1)
    if data.startswith(codecs.BOM_UTF8):
        encoding, body = "utf-8-sig", data[len(codecs.BOM_UTF8):]
    elif data.startswith(codecs.BOM_UTF16_LE) or data.startswith(codecs.BOM_UTF16_BE):
        encoding, body = "utf-16", data
    else:
        encoding, body = "utf-8", data
        nul = data.find(b"\x00")
        if nul >= 0:
            line, col = _position(data, nul)
            raise InputError(
                "binary data (NUL byte), not a text export; UTF-16 text needs a byte-order mark",
                file=file, line=line, column=col,
            )
    try:
        text = body.decode(encoding)
    except UnicodeDecodeError as exc:
        if encoding == "utf-16":
            # The text before the bad code unit decodes: its lines place the error.
            good = body[:exc.start - exc.start % 2].decode("utf-16", errors="replace")
            line, col = _position(good.lstrip("\ufeff"), len(good.lstrip("\ufeff")))
            raise InputError(f"invalid UTF-16 text ({exc.reason})", file=file, line=line,
                             column=col) from None
        line, col = _position(body, exc.start)
        raise InputError(
            f"not UTF-8 text (byte 0x{body[exc.start]:02x}); save the export as UTF-8 or "
            "UTF-16 (or it is binary data)", file=file, line=line, column=col,
        ) from None
    # The byte test first (a table lookup, several times faster than the pattern on
    # the text); in UTF-8 a control character is its own byte.
    bad = (_CONTROL.search(text) if encoding == "utf-16"
           or len(body.translate(None, _CONTROL_BYTES)) != len(body) else None)
    if bad:
        line, col = _position(text, bad.start())
        raise InputError(
            f"binary data (control character {bad.group()!r}), not a text export",
            file=file, line=line, column=col,
        )
    if not text.strip("\ufeff \t\r\n"):
        raise InputError("empty file", file=file, line=1, column=1)
    return text, encoding


def cell_name(row: int, column: int) -> str:
    """Spreadsheet cell name of 1-based (row, column): (7, 4) -> 'D7'.

    The same as ``openpyxl.utils.get_column_letter``; written out because importing
    openpyxl.utils loads all of openpyxl (0.47 s measured, against 1.7 ms for
    python-calamine, which reads the workbooks and has no such helper)."""
    letters = ""
    while column:
        column, rem = divmod(column - 1, 26)
        letters = chr(65 + rem) + letters
    return f"{letters}{row}"


@dataclasses.dataclass
class Table:
    """A header and data rows of strings, from a text export or a spreadsheet sheet.

    ``rows[i]`` came from line (or sheet row) ``row_lines[i]``; rows have been
    checked to be no longer than the header except for empty trailing cells, and
    short rows are padded with ``None`` (reported by :meth:`short_rows`).
    """

    file: str
    header: list[str]
    header_line: int
    rows: list[list[str]]
    row_lines: np.ndarray
    preamble: list[list[str]]
    row_lengths: np.ndarray
    sheet: str | None = None
    delimiter: str = ","
    decimal: str | None = "."
    encoding: str = "utf-8"

    def error(self, message: str, line: int | None, column: int | None = None) -> InputError:
        """An InputError at a 1-based line (sheet row) and field (sheet column)."""
        if self.sheet is not None:
            where = self.sheet if line is None else (
                f"{self.sheet}!{cell_name(line, column)}" if column else f"{self.sheet}!row {line}"
            )
            return InputError(message, file=self.file, where=where)
        return InputError(message, file=self.file, line=line, column=column)

    def describe(self) -> str:
        if self.sheet is not None:
            return f"sheet {self.sheet!r}"
        decimal = "decimal comma" if self.decimal == "," else "decimal point"
        return f"{self.encoding}, {_DELIMITER_NAMES[self.delimiter]}-delimited, {decimal}"

    def column(self, index: int) -> list[str]:
        """Cells of one column (``""`` where a short row lacks it)."""
        if index < 0:
            return [""] * len(self.rows)
        if not self.rows or int(self.row_lengths.min()) > index:
            return list(map(operator.itemgetter(index), self.rows))
        return [r[index] if index < len(r) else "" for r in self.rows]

    def short_rows(self, needed: int) -> np.ndarray:
        """Row indices whose length is below ``needed`` fields."""
        return np.flatnonzero(self.row_lengths < needed)

    def numbers(self, columns: Sequence[int]) -> tuple[np.ndarray, list[InputError | None]]:
        """Parse numeric columns: values (n_rows, k) and the first error per row.

        Bad cells (empty, non-numeric, NaN/inf, ambiguous decimal) are NaN in the
        values and described in the per-row error list (None for a good row).
        The file's decimal separator is settled here from all these cells.
        """
        n, k = len(self.rows), len(columns)
        cells = [self.column(c) for c in columns]
        flat = [c for col in cells for c in col]
        joined = "\x1f".join(flat)
        if self.decimal is None:
            has_comma, has_dot = "," in joined, "." in joined
            if has_comma and not has_dot:
                self.decimal = ","
            elif not has_comma:
                self.decimal = "."
        # Fast path: one vectorised conversion when every cell uses the file's
        # separator; anything unusual goes to the cell-by-cell path that locates it.
        other = {".": ",", ",": "."}.get(self.decimal)
        if other is not None and other not in joined and "_" not in joined:
            text = flat if self.decimal == "." else [c.replace(",", ".") for c in flat]
            try:
                values = np.array(text, dtype=float).reshape(k, n).T
            except ValueError:
                values = None
            if values is not None and np.all(np.abs(values) <= _LARGEST):
                return values, [None] * n
        return self._numbers_slow(columns, cells)

    def _numbers_slow(self, columns: Sequence[int], cells: list[list[str]]):
        n = len(self.rows)
        values = np.full((n, len(columns)), np.nan)
        errors: list[InputError | None] = [None] * n
        first_sep: tuple[str, int, int] | None = None  # separator, line, column
        if self.decimal is not None:
            first_sep = (self.decimal, 0, 0)
        for i in range(n):
            line = int(self.row_lines[i])
            for j, col in enumerate(columns):
                raw = cells[j][i]
                s = raw.strip()
                if col >= self.row_lengths[i]:
                    continue  # reported as a short row by the caller
                problem = None
                if not s:
                    problem = f"empty cell in column {self.header[col]!r}"
                elif s.lower() in ("nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "n/a",
                                   "na", "#n/a", "#value!", "#div/0!", "#num!"):
                    problem = f"not a number ({s!r}) in column {self.header[col]!r}"
                elif not _NUMBER.fullmatch(s):
                    problem = f"non-numeric value {s!r} in column {self.header[col]!r}"
                else:
                    sep = "," if "," in s else "." if "." in s else None
                    if sep == "," and self.delimiter == "," and self.sheet is None:
                        problem = (f"ambiguous number {s!r} in column {self.header[col]!r}: a "
                                   "comma-delimited file uses decimal points")
                    elif sep == "," and self.sheet is not None:
                        problem = (f"ambiguous number {s!r} in column {self.header[col]!r}: "
                                   "decimal comma or digit grouping?")
                    elif sep is not None:
                        if first_sep is None:
                            first_sep = (sep, line, col + 1)
                        elif sep != first_sep[0]:
                            where = (f" (line {first_sep[1]} field {first_sep[2]})"
                                     if first_sep[1] else "")
                            problem = (
                                f"ambiguous number {s!r} in column {self.header[col]!r}: it uses "
                                f"{sep!r} as decimal separator but earlier cells{where} use "
                                f"{first_sep[0]!r}; '1{sep}234' would read differently under "
                                "the two conventions"
                            )
                    if problem is None:
                        value = float(s.replace(",", "."))
                        if abs(value) > _LARGEST:
                            problem = (f"number {_short(s)} in column {self.header[col]!r} is out "
                                       f"of range (magnitude above {_LARGEST:g})")
                        else:
                            values[i, j] = value
                if problem is not None and errors[i] is None:
                    errors[i] = self.error(problem, line, col + 1)
        if self.decimal is None:
            self.decimal = first_sep[0] if first_sep else "."
        return values, errors


def _short(text: str, limit: int = 40) -> str:
    """repr of a cell, shortened for a one-line message."""
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


def _rows_with_lines(text: str, delimiter: str) -> tuple[list[list[str]], list[int]]:
    """Non-blank rows and the 1-based line each starts on."""
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter, strict=False)
    try:
        if '"' not in text:
            # No quoting: one row per physical line, so the C reader does all the work.
            rows = list(reader)
            keep = [i for i, r in enumerate(rows)
                    if r and (r[0].strip() or any(c.strip() for c in r))]
            return [rows[i] for i in keep], [i + 1 for i in keep]
        rows, lines = [], []
        start = 1
        for row in reader:
            # reader.line_num is the line the row ended on (quoted cells may span lines).
            if row and any(c.strip() for c in row):
                rows.append(row)
                lines.append(start)
            start = reader.line_num + 1
    except csv.Error as exc:
        line = max(reader.line_num, 1)
        raise InputError(f"malformed delimited text: {exc}", line=line, column=1) from None
    return rows, lines


def _first_lines(text: str, n: int) -> list[str]:
    """``text.splitlines()[:n]`` without splitting all of a big text: a prefix with more
    than n lines has the same first n (its n-th line ends inside it, "\\r\\n" too)."""
    size = 1 << 14
    while True:
        lines = text[:size].splitlines()
        if len(lines) > n or size >= len(text):
            return lines[:n]
        size *= 4


def _find_header(text: str, file: str, is_header: Callable[[list[str]], bool]
                 ) -> tuple[str, int]:
    """(delimiter, 1-based header line) of a text export (see :func:`split_table`)."""
    head = "\n".join(_first_lines(text, _HEADER_SEARCH_LINES))
    found: dict[str, int] = {}
    malformed: InputError | None = None
    for delim in DELIMITERS:
        if delim not in head:
            continue
        try:
            rows, lines = _rows_with_lines(head, delim)
        except InputError as exc:
            malformed = malformed or exc
            continue
        for row, line in zip(rows, lines, strict=True):
            if len(row) >= 4 and is_header([c.strip() for c in row]):
                found[delim] = line
                break
    if not found and malformed is not None:
        raise InputError(malformed.message, file=file, line=malformed.line, column=1)
    if not found:
        raise InputError(
            "no header row with colour columns found (expected e.g. name, geometry or "
            "aspecular angle, L*, a*, b*; or L15, a15, b15 ...; or wavelength columns) "
            f"in the first {_HEADER_SEARCH_LINES} lines, with ',', ';' or tab delimiters",
            file=file, line=1, column=1,
        )
    if len(found) > 1:
        names = " and ".join(f"{_DELIMITER_NAMES[d]} (header at line {ln})"
                             for d, ln in found.items())
        raise InputError(f"ambiguous delimiter: the file reads as {names}", file=file, line=1,
                         column=1)
    return next(iter(found.items()))


def _header_cells(row: list[str]) -> list[str]:
    header = [c.strip().lstrip("\ufeff") for c in row]
    while header and not header[-1]:
        header.pop()
    return header


def split_table(
    text: str,
    file: str,
    is_header: Callable[[list[str]], bool],
    *,
    encoding: str = "utf-8",
) -> Table:
    """Find delimiter and header row of a text export and split it into a Table.

    ``is_header(cells)`` says whether a row of (stripped) cells is a header with
    recognisable colour columns.
    """
    text = text.lstrip("\ufeff")
    delim, header_line = _find_header(text, file, is_header)
    try:
        rows, lines = _rows_with_lines(text, delim)
    except InputError as exc:
        raise InputError(exc.message, file=file, line=exc.line, column=1) from None
    h = lines.index(header_line)
    header = _header_cells(rows[h])
    data = rows[h + 1:]
    data_lines = np.array(lines[h + 1:], dtype=np.int64)
    return Table(
        file=file, header=header, header_line=header_line, rows=data,
        row_lines=data_lines, preamble=rows[:h],
        row_lengths=_checked_lengths(data, data_lines, len(header), file),
        delimiter=delim, decimal="." if delim == "," else None, encoding=encoding,
    )


#: Characters that end a line for :meth:`str.splitlines` but not for the csv module,
#: and quotes: text holding any of them is split by :func:`split_table` only.
_NOT_PLAIN = ('"', "\r", "\x85", "\u2028", "\u2029")


def plain_columns(
    text: str,
    file: str,
    is_header: Callable[[list[str]], bool],
    numeric: Callable[[list[str]], Sequence[int] | None],
    *,
    encoding: str = "utf-8",
) -> tuple[Table, dict[int, np.ndarray | list[str]]] | None:
    """A plain comma-delimited export read column-wise by pyarrow's CSV reader.

    Plain: comma delimiters, no quotes, ``\n`` (or ``\r\n``) line ends, every data row
    with exactly the header's fields, no blank lines, and every cell of the columns
    ``numeric(header)`` names a finite number within the accepted range. Returns the
    header (a :class:`Table` with its ``row_lines`` and no ``rows``) and the columns
    (float64 arrays for the numeric ones, lists of strings for the others), or None
    for anything else, which :func:`split_table` then reads and locates cell by cell.
    ``numeric`` returns None where the header is not one for this path.
    """
    text = text.lstrip("\ufeff")
    body_text = text.replace("\r\n", "\n") if "\r\n" in text else text
    if any(c in body_text for c in _NOT_PLAIN):
        return None
    delim, header_line = _find_header(text, file, is_header)
    if delim != ",":
        return None
    start = 0
    for _ in range(header_line - 1):
        start = body_text.index("\n", start) + 1
    end = body_text.find("\n", start)
    if end < 0:
        return None
    raw = body_text[start:end].split(",")
    header = _header_cells(raw)
    wanted = numeric(header)
    if wanted is None or len(header) != len(raw):
        return None
    body = body_text[end + 1:]
    if not body.strip() or max(map(len, body.split("\n"))) > csv.field_size_limit():
        return None  # no rows, or a field the csv module refuses (and locates)
    preamble = [r for r in (line.split(",") for line in body_text[:start].split("\n"))
                if any(c.strip() for c in r)]
    import pyarrow as pa
    import pyarrow.csv as pacsv

    names = [f"f{i}" for i in range(len(header))]
    types = {n: (pa.float64() if i in wanted else pa.string()) for i, n in enumerate(names)}
    try:
        arrow = pacsv.read_csv(
            pa.py_buffer(body.encode("utf-8")),
            read_options=pacsv.ReadOptions(column_names=names),
            parse_options=pacsv.ParseOptions(delimiter=",", quote_char=False,
                                             ignore_empty_lines=False),
            convert_options=pacsv.ConvertOptions(column_types=types, strings_can_be_null=False,
                                                 null_values=[""]))
    except (pa.ArrowException, ValueError):
        return None
    columns: dict[int, np.ndarray | list[str]] = {}
    for i, name in enumerate(names):
        col = arrow.column(name)
        if i in wanted:
            if col.null_count:
                return None
            values = col.to_numpy()
            if not np.all(np.abs(values) <= _LARGEST):  # NaN and inf fail too
                return None
            columns[i] = values
        else:
            columns[i] = col.to_pylist()
    n = arrow.num_rows
    table = Table(
        file=file, header=header, header_line=header_line, rows=[],
        row_lines=np.arange(header_line + 1, header_line + 1 + n, dtype=np.int64),
        preamble=preamble, row_lengths=np.full(n, len(header), dtype=np.int64),
        delimiter=",", decimal=".", encoding=encoding)
    return table, columns


def _checked_lengths(rows: list[list[str]], lines: np.ndarray, width: int, file: str,
                     sheet_error: Callable[[str, int, int], InputError] | None = None):
    """Effective row lengths (trailing empty cells dropped); rows longer than the
    header with non-empty extra cells are an error (a misplaced delimiter)."""
    lengths = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
    for i in np.flatnonzero(lengths != width):
        row = rows[i]
        m = len(row)
        while m > width and not row[m - 1].strip():
            m -= 1
        if m > width:
            message = (f"row has {m} fields but the header has {width} (a stray delimiter, or a "
                       "decimal comma in a comma-delimited file?)")
            if sheet_error is not None:
                raise sheet_error(message, int(lines[i]), width + 1)
            raise InputError(message, file=file, line=int(lines[i]), column=width + 1)
        lengths[i] = m
    return lengths


def table_from_cells(
    cells: list[list[str]],
    row_numbers: list[int],
    file: str,
    sheet: str,
    is_header: Callable[[list[str]], bool],
) -> Table:
    """A Table from spreadsheet rows already converted to strings (see xrite.py)."""
    h = next((i for i, row in enumerate(cells[:_HEADER_SEARCH_LINES])
              if len(row) >= 4 and is_header([c.strip() for c in row])), None)
    if h is None:
        raise InputError(
            "no header row with colour columns found", file=file, where=f"{sheet}!A1"
        )
    header = [c.strip() for c in cells[h]]
    while header and not header[-1]:
        header.pop()
    data = [r for r in cells[h + 1:]]
    lines = np.array(row_numbers[h + 1:], dtype=np.int64)

    def sheet_error(message: str, row: int, col: int) -> InputError:
        return InputError(message, file=file, where=f"{sheet}!{cell_name(row, col)}")

    return Table(
        file=file, header=header, header_line=row_numbers[h], rows=data, row_lines=lines,
        preamble=cells[:h], row_lengths=_checked_lengths(data, lines, len(header), file,
                                                         sheet_error),
        sheet=sheet, delimiter=",", decimal=".", encoding="xlsx",
    )
