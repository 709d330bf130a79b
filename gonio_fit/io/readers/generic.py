"""Long and wide tables (generic CSV, X-Rite QC job text and sheets) -> measurements.

The same table logic serves delimited text and spreadsheet sheets: a
:class:`~.dialect.Table` of strings, columns found by :mod:`.columns`, numbers
parsed column-wise in one vectorised step (:meth:`Table.numbers`), rows grouped
into samples with dictionaries and numpy index arithmetic, so a 50,000-row file
does not become 50,000 Python objects.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Sequence

import numpy as np

from gonio_fit._records import build
from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import ASPECULAR_RANGE_DEG, Batch, Measurement
from gonio_fit.io.readers.columns import Columns, classify, is_header
from gonio_fit.io.readers.dialect import (
    _NOT_PLAIN,
    Table,
    _find_header,
    _header_cells,
    cell_name,
    decode,
    plain_columns,
    split_table,
)

__all__ = ["Options", "parse_conditions", "plain_long_parts", "read_plain_long", "read_table",
           "read_text"]

_GEOMETRY = re.compile(r"\s*(\d+(?:\.\d+)?)\s*as\s*([+-]?\d+(?:\.\d+)?)\s*", re.IGNORECASE)
_CONDITIONS = re.compile(r"\s*([A-Za-z][A-Za-z0-9]*)\s*[/\- ]\s*(2|10)\s*(?:°|deg)?\s*")
DEFAULT_ILLUMINANT, DEFAULT_OBSERVER = "D65", "10"


@dataclasses.dataclass
class Options:
    format: str | None = None
    illuminant: str | None = None
    observer: str | None = None
    keep_going: bool = False
    on_skip: Callable[[str], None] | None = None
    on_note: Callable[[str], None] | None = None

    def note(self, message: str) -> None:
        if self.on_note is not None:
            self.on_note(message)


def parse_conditions(text: str) -> tuple[str, str] | None:
    """'D65/10' -> ('D65', '10'); None when not recognisable, or when the illuminant is
    not one the colour path knows (:func:`gonio_fit.colorimetry.parse_illuminant`), so
    it is refused here, at the file's cell, rather than later."""
    from gonio_fit.colorimetry import parse_illuminant

    m = _CONDITIONS.fullmatch(text)
    if not m:
        return None
    try:
        parse_illuminant(m[1])
    except ValueError:
        return None
    return m[1].upper(), m[2]


#: Text exports from this size on try the column-wise path (:func:`read_plain_long`)
#: first: below it, importing pyarrow costs about what it saves (CPU of the first read
#: in a new process, measured: even at 0.5 MB, 10-25 % less at 1 MB, 40 % less at 2.6 MB).
PLAIN_MIN_BYTES = 1 << 20


def read_text(data: bytes, file: str, options: Options) -> list[Measurement]:
    text, encoding = decode(data, file)
    if len(data) >= PLAIN_MIN_BYTES:
        found = read_plain_long(text, file, options, encoding=encoding)
        if found is not None:
            return found
    table = split_table(text, file, is_header, encoding=encoding)
    return read_table(table, options)


#: Header roles the column-wise path reads (any other column: the table path)
_PLAIN_ROLES = {"name", "geometry", "aspecular", "illumination", "replicate", "timestamp"}


def _plain_numeric(header: list[str]) -> list[int] | None:
    """The numeric columns of a long table with nothing but colour data, else None."""
    cols = classify(header)
    if (cols.duplicate or cols.ambiguous or cols.demoted or cols.extra or cols.texture
            or cols.wavelengths or cols.wide or set(cols.lab) != {"L", "a", "b"}
            or not set(cols.roles) <= _PLAIN_ROLES):
        return None
    r = cols.roles
    return [cols.lab[c] for c in "Lab"] + [r[k] for k in ("aspecular", "illumination",
                                                          "replicate") if k in r]


def read_plain_long(text: str, file: str, options: Options, *, encoding: str = "utf-8",
                    rows_before: int = 0, batch: bool = False
                    ) -> list[Measurement] | Batch | None:
    """A plain long table (:func:`~.dialect.plain_columns`: comma-delimited, unquoted,
    a name, an angle, L*, a*, b* and optionally illumination, replicate and timestamp
    columns, nothing else) read column-wise: the same measurements as
    :func:`read_table`, or None where any cell or row needs a look (a bad cell, a
    range, a duplicate), which the table path then reads and locates. ``rows_before``:
    rows of the file above ``text``'s (a part of :func:`plain_long_parts`), which
    number its lines; ``batch``: the measurements as a :class:`Batch` (made on first
    access)."""
    if options.format not in (None, "long", "xrite"):
        return None
    found = plain_columns(text, file, is_header, _plain_numeric, encoding=encoding)
    if found is None:
        return None
    table, columns = found
    if rows_before:
        table = dataclasses.replace(table, row_lines=table.row_lines + rows_before)
    cols = classify(table.header)
    r = cols.roles
    if "name" not in r or ("geometry" not in r and "aspecular" not in r):
        return None
    if options.format == "xrite" and "geometry" not in r:
        return None
    meta = preamble_metadata(table)
    conditions = _table_conditions(table, cols, meta) or (DEFAULT_ILLUMINANT, DEFAULT_OBSERVER)
    n = len(table.row_lines)
    lab = np.column_stack([columns[cols.lab[c]] for c in "Lab"])
    ill = np.full(n, np.nan)
    asp = np.full(n, np.nan)
    if "geometry" in r:
        angles = _plain_geometry(columns[r["geometry"]])
        if angles is None:
            return None
        ill, asp = angles
    for key, from_geometry in (("aspecular", asp), ("illumination", ill)):
        if key in r:
            given = columns[r[key]]
            if "geometry" in r and np.any(np.isfinite(from_geometry) & (given != from_geometry)):
                return None
            if "geometry" not in r:
                if key == "aspecular":
                    asp = given
                else:
                    ill = given
    names = [s.strip() for s in columns[r["name"]]]
    rec = _Records(
        row=np.arange(n), name=names, illumination=ill, aspecular=asp, lab=lab,
        replicate=columns[r["replicate"]] if "replicate" in r else None,
        timestamp=[s.strip() for s in columns[r["timestamp"]]] if "timestamp" in r
        else [""] * n,
        angle_column=np.full(n, r.get("geometry", r.get("aspecular")) + 1),
    )
    bad: list[InputError] = []
    _check_values(table, cols, rec, lambda i, err: bad.append(err))
    if bad:
        return None
    meta["layout"] = "long"
    return _group(table, rec, np.ones(n, bool), conditions, meta, None, cols, None, {}, batch)


#: Lines searched past a cut of :func:`plain_long_parts` for a change of sample name
_CUT_SEARCH_LINES = 10_000


def plain_long_parts(data: bytes, file: str, options: Options, shares: Sequence[float]
                     ) -> tuple[list[tuple[str, int]], str] | None:
    """A text export of :data:`PLAIN_MIN_BYTES` or more that :func:`read_plain_long`
    may read, cut into parts of about ``shares`` of its rows, between two rows of
    different sample names: ``([(text, rows_before), ...], encoding)``, each text the
    file's lines down to its header and a run of its rows, which :func:`read_plain_long`
    reads (``rows_before`` numbering its lines) as the same measurements as the whole
    file's, provided no sample name is in two parts (the caller checks). None where it
    cannot be cut so (or is not such a file); nothing is raised."""
    if options.format not in (None, "long", "xrite") or len(data) < PLAIN_MIN_BYTES:
        return None
    try:
        text, encoding = decode(data, file)
        text = text.lstrip("\ufeff")
        if any(c in text for c in _NOT_PLAIN):
            return None
        delim, header_line = _find_header(text, file, is_header)
    except InputError:
        return None
    lines = text.split("\n", header_line)  # the lines down to the header, and the rest
    if delim != "," or len(lines) <= header_line:
        return None
    cols = classify(_header_cells(lines[header_line - 1].split(",")))
    if "name" not in cols.roles:
        return None
    field = cols.roles["name"]

    def name_at(line_start: int) -> str | None:
        cells = text[line_start:text.find("\n", line_start)].split(",")
        return cells[field].strip() if field < len(cells) else None

    body = len(text) - len(lines[-1])
    head, cuts = text[:body], [body]
    total, done = float(sum(shares)), 0.0
    for share in shares[:-1]:
        done += share
        cut = text.find("\n", body + int((len(text) - body) * done / total))
        previous = text.rfind("\n", 0, cut) + 1
        for _ in range(_CUT_SEARCH_LINES):
            if cut < 0 or cut + 1 >= len(text):
                return None
            if name_at(cut + 1) != name_at(previous):
                break
            previous, cut = cut + 1, text.find("\n", cut + 1)
        else:
            return None
        if cut + 1 <= cuts[-1]:
            return None
        cuts.append(cut + 1)
    cuts.append(len(text))
    parts = [(head + text[a:b], text.count("\n", body, a))
             for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    return parts, encoding


def _plain_geometry(cells: list[str]) -> tuple[np.ndarray, np.ndarray] | None:
    """(illumination, aspecular) per cell of a geometry column; None if one is not a
    geometry (the table path says where)."""
    index = {s: k for k, s in enumerate(dict.fromkeys(cells))}
    codes = np.fromiter(map(index.__getitem__, cells), np.int64, count=len(cells))
    parsed = np.empty((len(index), 2))
    for k, s in enumerate(index):
        m = _GEOMETRY.fullmatch(s) if len(s) <= 40 else None
        if m is None:
            return None
        parsed[k] = float(m[1]), float(m[2])
    return parsed[codes, 0], parsed[codes, 1]


def preamble_metadata(table: Table) -> dict[str, str]:
    """``KEY:,value`` rows above the header (X-Rite QC job exports)."""
    meta = {}
    for row in table.preamble:
        cells = [c.strip() for c in row]
        if cells and cells[0].endswith(":"):
            key = cells[0][:-1].strip().lower().replace(" ", "_").replace("/", "_")
            meta[key] = next((c for c in cells[1:] if c), "")
    return meta


def _table_conditions(table: Table, cols: Columns, meta: dict[str, str]) -> tuple[str, str] | None:
    """Illuminant/observer stated by the file (header suffixes or preamble); they must agree."""
    stated: list[tuple[tuple[str, str], int, int | None]] = []
    for ch, cond in cols.lab_conditions.items():
        parsed = parse_conditions(cond)
        if parsed is None:
            raise table.error(f"unknown illuminant/observer {cond!r} in column header",
                              table.header_line, cols.lab[ch] + 1)
        stated.append((parsed, table.header_line, cols.lab[ch] + 1))
    for cond in cols.wide_conditions:
        parsed = parse_conditions(cond)
        if parsed is None:
            raise table.error(f"unknown illuminant/observer {cond!r} in column header",
                              table.header_line, 1)
        stated.append((parsed, table.header_line, None))
    if "illuminant_observer" in meta:
        parsed = parse_conditions(meta["illuminant_observer"])
        if parsed is None:
            raise table.error(
                f"unknown illuminant/observer {meta['illuminant_observer']!r} in the preamble",
                None)
        stated.append((parsed, None, None))
    if not stated:
        return None
    first = stated[0][0]
    for cond, line, col in stated[1:]:
        if cond != first:
            raise table.error(
                f"illuminant/observer {'/'.join(cond)} disagrees with {'/'.join(first)} stated "
                "elsewhere in the file", line, col)
    return first


@dataclasses.dataclass
class _Records:
    """Readings flattened to parallel arrays (one per row of a long table, or per
    row x angle of a wide one)."""

    row: np.ndarray  # index into table.rows
    name: list[str]
    illumination: np.ndarray  # NaN = unknown
    aspecular: np.ndarray
    lab: np.ndarray  # (n, 3)
    replicate: np.ndarray | None
    timestamp: list[str]
    angle_column: np.ndarray  # 1-based field of the angle (or first Lab) cell


def read_table(
    table: Table,
    options: Options,
    *,
    spectra: Table | None = None,
    metadata: dict[str, str] | None = None,
    texture: dict[str, dict[str, dict[str, float]]] | None = None,
) -> list[Measurement]:
    """Measurements of one table; ``spectra`` is a separate spectral table
    (xlsx "Spectral Data") matched to the rows by name, timestamp and geometry;
    ``texture`` sample name -> texture values of a separate texture table."""
    cols = classify(table.header)
    if cols.duplicate is not None:
        col, label = cols.duplicate
        raise table.error(f"second column for {label} ({table.header[col]!r})", table.header_line,
                          col + 1)
    if cols.ambiguous is not None:
        col, other, ch = cols.ambiguous
        raise table.error(
            f"two columns could be {ch}*: {table.header[other]!r} (field {other + 1}) and "
            f"{table.header[col]!r} (field {col + 1}); rename one", table.header_line, col + 1)
    for col, chosen, ch in cols.demoted:
        options.note(
            f"{_place(table, col)}: column {table.header[col]!r} kept as metadata; "
            f"{table.header[chosen]!r} is the {ch}* channel")
    if not table.rows:
        raise table.error("no data rows below the header", table.header_line, 1)
    meta = dict(metadata or {})
    meta.update(preamble_metadata(table))
    stated = _table_conditions(table, cols, meta)
    kind = _layout(table, cols, options.format)
    errors: list[InputError | None] = [None] * len(table.rows)

    def note(i: int, err: InputError) -> None:
        if errors[i] is None:
            errors[i] = err

    if kind == "wide":
        rec = _wide_records(table, cols, note)
    else:
        rec = _long_records(table, cols, note, spectral=kind == "spectral")
    spectral_de = None
    conditions = stated or (DEFAULT_ILLUMINANT, DEFAULT_OBSERVER)
    if kind == "spectral" or cols.wavelengths and kind == "long" or spectra is not None:
        from gonio_fit.io.readers.spectral import spectra_to_lab, table_spectra

        illuminant = options.illuminant or conditions[0]
        observer = options.observer or conditions[1]
        if kind == "spectral":
            wl, refl = table_spectra(table, cols, note)
            rec.lab = spectra_to_lab(wl, refl[rec.row], illuminant, observer)
            conditions = (illuminant, observer)
        else:
            if spectra is not None:
                wl, refl, have = _matched_spectra(table, cols, spectra, rec, note)
            else:
                wl, refl = table_spectra(table, cols, note)
                refl, have = refl[rec.row], np.ones(len(rec.row), bool)
            spectral_de = np.full(len(rec.row), np.nan)
            if have.any():
                from gonio_fit.colorimetry import delta_e00

                lab_s = spectra_to_lab(wl, refl[have], illuminant, observer)
                spectral_de[have] = delta_e00(rec.lab[have], lab_s)
            meta["spectral_conditions"] = f"{illuminant}/{observer}"
    _check_values(table, cols, rec, note)
    row_texture = _row_texture(table, cols, note) if cols.texture else None
    keep = _resolve_errors(table, errors, rec, options)
    meta["layout"] = kind
    return _group(table, rec, keep, conditions, meta, spectral_de, cols, row_texture,
                  texture or {})


def _place(table: Table, column: int) -> str:
    """'file:line:field' or 'file [Sheet!C5]' of a header cell."""
    return str(table.error("", table.header_line, column + 1))[:-2]


def _texture_number(table: Table, i: int, col: int, note) -> float:
    s = table.rows[i][col].strip() if col < table.row_lengths[i] else ""
    if not s:
        return float("nan")
    try:
        v = float(s)
    except ValueError:
        v = float("nan")
    if not np.isfinite(v) or abs(v) > 1e6:
        note(i, table.error(f"not a texture value ({s[:40]!r}) in column {table.header[col]!r}",
                            int(table.row_lines[i]), col + 1))
        return float("nan")
    return v


def _row_texture(table: Table, cols: Columns, note) -> np.ndarray:
    """(n_rows, n_texture_columns) values, NaN where a cell is empty."""
    out = np.full((len(table.rows), len(cols.texture)), np.nan)
    for j, col in enumerate(cols.texture):
        for i in range(len(table.rows)):
            out[i, j] = _texture_number(table, i, col, note)
    return out


def texture_table(table: Table, options: Options) -> dict[str, dict[str, dict[str, float]]]:
    """A "Texture Data" table (``Name, Date/Time, Geometry``, then one column per
    texture value) -> sample name -> geometry -> {key: mean value}. No value
    columns (texture not measured): ``{}``."""
    cols = classify(table.header)
    if not cols.texture or not table.rows:
        return {}
    if "name" not in cols.roles:
        raise table.error("missing column: Name in the texture sheet", table.header_line, 1)
    errors: list[InputError | None] = [None] * len(table.rows)

    def note(i, e):
        if errors[i] is None:
            errors[i] = e

    values = _row_texture(table, cols, note)
    bad = next((e for e in errors if e is not None), None)
    if bad is not None:
        if not options.keep_going:
            raise bad
        options.note(f"texture values left out: {bad}")
        return {}
    names = [s.strip() for s in table.column(cols.roles["name"])]
    geos = ([s.strip() for s in table.column(cols.roles["geometry"])] if "geometry" in cols.roles
            else [""] * len(names))
    return _texture_means(names, geos, values, list(cols.texture.values()))


def _texture_means(names, geos, values, keys) -> dict[str, dict[str, dict[str, float]]]:
    sums: dict[tuple[str, str, str], list[float]] = {}
    for i, name in enumerate(names):
        for j, (key, fixed) in enumerate(keys):
            v = values[i, j]
            if v == v:
                g = fixed or geos[i] or "all"
                sums.setdefault((name, g, key), []).append(v)
    out: dict[str, dict[str, dict[str, float]]] = {}
    for (name, g, key), vs in sums.items():
        out.setdefault(name, {}).setdefault(g, {})[key] = float(sum(vs) / len(vs))
    return out


def _layout(table: Table, cols: Columns, forced: str | None) -> str:
    has_long = bool(cols.lab)
    has_wide = bool(cols.wide)
    has_spectra = len(cols.wavelengths) >= 3
    line = table.header_line
    if forced == "spectral":
        if not has_spectra:
            raise table.error("--format spectral: no wavelength columns in the header", line, 1)
        return "spectral"
    if forced == "wide":
        if not has_wide:
            raise table.error("--format wide: no columns like L15, a15, b15 in the header", line, 1)
        return "wide"
    if forced in ("long", "xrite"):
        if not has_long:
            raise table.error(f"--format {forced}: no L*, a*, b* columns in the header", line, 1)
        if forced == "xrite" and "geometry" not in cols.roles:
            raise table.error("--format xrite: no Geometry column in the header", line, 1)
        return "long"
    if has_long and has_wide:
        raise table.error("header has both long (L*) and wide (L15 ...) colour columns; use "
                          "--format long or --format wide", line, 1)
    if has_long:
        return "long"
    if has_wide:
        return "wide"
    return "spectral"


def _require(table: Table, cols: Columns, roles: Sequence[str], what: str) -> None:
    for role in roles:
        if role not in cols.roles:
            raise table.error(f"missing column: {what[role]}", table.header_line, 1)


_MISSING = {
    "name": "sample name (a 'name' or 'sample' column)",
    "angle": "geometry (e.g. 45as15) or aspecular angle (an 'aspecular_deg' or 'angle' column)",
}


def _short_rows(table: Table, needed_cols: Sequence[int], note) -> None:
    needed = max(needed_cols) + 1
    for i in table.short_rows(needed):
        n = int(table.row_lengths[i])
        note(i, table.error(f"short row: {n} field(s), the header has {len(table.header)}",
                            int(table.row_lines[i]), n + 1))


def _geometry_angles(table: Table, column: int, note) -> tuple[np.ndarray, np.ndarray]:
    """Parse geometry strings of a column: (illumination, aspecular) per row."""
    cells = table.column(column)
    uniq, inverse = np.unique(np.array(cells, dtype=object).astype(str), return_inverse=True)
    parsed = np.full((len(uniq), 2), np.nan)
    bad = np.zeros(len(uniq), bool)
    for k, s in enumerate(uniq):
        m = _GEOMETRY.fullmatch(s) if len(s) <= 40 else None
        if m:
            parsed[k] = float(m[1]), float(m[2])
        else:
            bad[k] = True
    for i in np.flatnonzero(bad[inverse]):
        if column < table.row_lengths[i]:
            s = cells[i].strip()
            s = s if len(s) <= 40 else s[:37] + "..."
            msg = (f"unknown geometry {s!r} (expected <illumination>as<aspecular>, e.g. 45as15 "
                   "or 15as-45)") if s else "empty geometry cell"
            note(i, table.error(msg, int(table.row_lines[i]), column + 1))
    return parsed[inverse, 0], parsed[inverse, 1]


def _long_records(table: Table, cols: Columns, note, *, spectral: bool) -> _Records:
    r = cols.roles
    _require(table, cols, ["name"], _MISSING)
    if "geometry" not in r and "aspecular" not in r:
        raise table.error(f"missing column: {_MISSING['angle']}", table.header_line, 1)
    lab_cols = []
    if not spectral:
        for ch in ("L", "a", "b"):
            if ch not in cols.lab:
                raise table.error(f"missing column: {ch}* (e.g. '{ch}', '{ch}*' or "
                                  f"'{ch}* (D65/10)')", table.header_line, 1)
        lab_cols = [cols.lab[c] for c in ("L", "a", "b")]
    used = [r[k] for k in ("name", "geometry", "aspecular", "illumination", "replicate",
                           "timestamp") if k in r] + lab_cols
    if spectral:
        used += list(cols.wavelengths.values())
    _short_rows(table, used, note)
    numeric = lab_cols + [r[k] for k in ("aspecular", "illumination", "replicate") if k in r]
    values, errs = table.numbers(numeric) if numeric else (np.zeros((len(table.rows), 0)), [])
    for i, e in enumerate(errs):
        if e is not None:
            note(i, e)
    n = len(table.rows)
    pos = {c: j for j, c in enumerate(numeric)}
    lab = values[:, :3] if not spectral else np.zeros((n, 3))
    ill = np.full(n, np.nan)
    asp = np.full(n, np.nan)
    if "geometry" in r:
        ill, asp = _geometry_angles(table, r["geometry"], note)

    def given_or_checked(key: str, what: str, from_geometry: np.ndarray) -> np.ndarray:
        """The column's angles; with a geometry column too, a row where they differ is bad."""
        given = values[:, pos[r[key]]]
        if "geometry" not in r:
            return given
        clash = np.flatnonzero(np.isfinite(given) & np.isfinite(from_geometry)
                               & (given != from_geometry))
        for i in clash:
            note(i, table.error(
                f"{what} angle {given[i]:g} disagrees with geometry "
                f"{table.rows[i][r['geometry']].strip()!r}", int(table.row_lines[i]),
                r[key] + 1))
        return from_geometry

    if "aspecular" in r:
        asp = given_or_checked("aspecular", "aspecular", asp)
    if "illumination" in r:
        ill = given_or_checked("illumination", "illumination", ill)
    angle_col = r.get("geometry", r.get("aspecular"))
    return _Records(
        row=np.arange(n), name=[s.strip() for s in table.column(r["name"])], illumination=ill,
        aspecular=asp, lab=lab,
        replicate=values[:, pos[r["replicate"]]] if "replicate" in r else None,
        timestamp=[s.strip() for s in table.column(r["timestamp"])] if "timestamp" in r
        else [""] * n,
        angle_column=np.full(n, angle_col + 1),
    )


def _wide_records(table: Table, cols: Columns, note) -> _Records:
    r = cols.roles
    _require(table, cols, ["name"], _MISSING)
    angles = sorted({(ill, asp) for (_, ill, asp) in cols.wide},
                    key=lambda k: (-1.0 if k[0] is None else k[0], k[1]))
    numeric = []
    for ill, asp in angles:
        for ch in ("L", "a", "b"):
            if (ch, ill, asp) not in cols.wide:
                label = f"{ch}*{'' if ill is None else f'{ill:g}as'}{asp:g}"
                raise table.error(f"missing column: {label} (the other channels at this angle "
                                  "are present)", table.header_line, 1)
            numeric.append(cols.wide[(ch, ill, asp)])
    extra = [r[k] for k in ("replicate", "illumination") if k in r]
    used = [r[k] for k in ("name", "replicate", "timestamp", "illumination") if k in r] + numeric
    _short_rows(table, used, note)
    values, errs = table.numbers(numeric + extra)
    for i, e in enumerate(errs):
        if e is not None:
            note(i, e)
    n, m = len(table.rows), len(angles)
    lab = values[:, : 3 * m].reshape(n, m, 3).reshape(n * m, 3)
    ill_col = np.array([np.nan if ill is None else ill for ill, _ in angles])
    if "illumination" in r:
        given = values[:, 3 * m + extra.index(r["illumination"])]
        ill_col = np.where(np.isnan(ill_col)[None], given[:, None], ill_col[None])
    ill_arr = np.broadcast_to(ill_col, (n, m)).reshape(-1)
    rep = None
    if "replicate" in r:
        rep = np.repeat(values[:, 3 * m + extra.index(r["replicate"])], m)
    names = [s.strip() for s in table.column(r["name"])]
    stamps = [s.strip() for s in table.column(r["timestamp"])] if "timestamp" in r else [""] * n
    return _Records(
        row=np.repeat(np.arange(n), m),
        name=[s for s in names for _ in range(m)],
        illumination=np.asarray(ill_arr, float),
        aspecular=np.tile(np.array([a for _, a in angles]), n),
        lab=lab, replicate=rep,
        timestamp=[s for s in stamps for _ in range(m)],
        angle_column=np.tile(np.array([cols.wide[("L", ill, a)] + 1 for ill, a in angles]), n),
    )


#: |L*|, |a*|, |b*| above this are not colours (effect paints reach L* 150-200 near specular)
LAB_LIMIT = 1000.0


def _check_values(table: Table, cols: Columns, rec: _Records, note) -> None:
    lo, hi = ASPECULAR_RANGE_DEG
    lines = table.row_lines[rec.row]
    big = np.argwhere(np.abs(rec.lab) > LAB_LIMIT)
    for k, j in big:
        ch = "Lab"[j]
        if ch in cols.lab:
            col = cols.lab[ch] + 1
        else:
            col = int(rec.angle_column[k]) + (j if cols.wide else 0)
        note(int(rec.row[k]), table.error(
            f"{ch}* = {rec.lab[k, j]:g} is outside the CIELAB range ±{LAB_LIMIT:g}",
            int(lines[k]), col))
    bad = np.flatnonzero(np.isfinite(rec.aspecular) & ((rec.aspecular < lo) | (rec.aspecular > hi)))
    for k in bad:
        note(int(rec.row[k]), table.error(
            f"aspecular angle {rec.aspecular[k]:g}° outside [{lo:g}, {hi:g}]", int(lines[k]),
            int(rec.angle_column[k])))
    bad = np.flatnonzero(np.isfinite(rec.illumination)
                         & ((rec.illumination < 0) | (rec.illumination > 90)))
    for k in bad:
        note(int(rec.row[k]), table.error(
            f"illumination angle {rec.illumination[k]:g}° outside [0, 90]", int(lines[k]),
            int(rec.angle_column[k])))
    if rec.replicate is not None:
        rc = cols.roles["replicate"] + 1
        rep = rec.replicate
        bad = np.flatnonzero(np.isfinite(rep) & ((rep < 1) | (rep != np.round(rep))))
        for k in bad:
            note(int(rec.row[k]), table.error(
                f"replicate index {rep[k]:g} is not a positive integer", int(lines[k]), rc))
    nc = cols.roles["name"] + 1
    for k, name in enumerate(rec.name):
        if not name and cols.roles["name"] < table.row_lengths[rec.row[k]]:
            note(int(rec.row[k]), table.error("empty sample name", int(lines[k]), nc))


def _resolve_errors(table: Table, errors: list[InputError | None], rec: _Records,
                    options: Options) -> np.ndarray:
    """Strict: raise the first error in file order. Keep going: drop bad samples."""
    bad_rows = [i for i, e in enumerate(errors) if e is not None]
    keep = np.ones(len(rec.row), bool)
    if not bad_rows:
        return keep
    if not options.keep_going:
        raise errors[bad_rows[0]]
    name_of_row = {}
    for k, row in enumerate(rec.row.tolist()):
        name_of_row.setdefault(row, rec.name[k])
    bad_names: dict[str, InputError] = {}
    for i in bad_rows:
        name = name_of_row.get(i, "")
        if name:
            bad_names.setdefault(name, errors[i])
        elif options.on_skip is not None:
            options.on_skip(f"skipped row: {errors[i]}")
    for name, err in bad_names.items():
        if options.on_skip is not None:
            options.on_skip(f"skipped sample {name!r}: {err}")
    bad_set = set(bad_names)
    bad_row_set = set(bad_rows)
    keep &= np.fromiter((n not in bad_set for n in rec.name), bool, count=len(rec.name))
    keep &= np.fromiter((r not in bad_row_set for r in rec.row.tolist()), bool,
                        count=len(rec.row))
    return keep


def _group(table: Table, rec: _Records, keep: np.ndarray, conditions: tuple[str, str],
           meta: dict[str, str], spectral_de: np.ndarray | None,
           cols: Columns, row_texture: np.ndarray | None,
           texture: dict[str, dict[str, dict[str, float]]], batch: bool = False
           ) -> list[Measurement] | Batch:
    """The table's measurements, as a :class:`~gonio_fit.io.readers.Batch` where
    ``batch`` and its samples allow one."""
    idx = np.flatnonzero(keep)
    ill = rec.illumination[idx]
    names = rec.name if len(idx) == len(rec.name) else [rec.name[i] for i in idx.tolist()]
    # Samples (name, illumination) numbered in order of first appearance.
    keys: list[tuple[str, float | None]] = []
    gid = np.zeros(len(idx), np.int64)
    if len(idx):
        first_seen = {s: k for k, s in enumerate(dict.fromkeys(names))}
        name_code = np.fromiter(map(first_seen.__getitem__, names), np.int64, count=len(names))
        ill_code = np.unique(ill, return_inverse=True)[1].reshape(-1)  # NaNs: one code
        if ill_code.max() == 0:  # one illumination: the names' order is the samples'
            gid = name_code
            first = np.unique(gid, return_index=True)[1]
        else:
            pair = name_code * (int(ill_code.max()) + 1) + ill_code
            _, first, inverse = np.unique(pair, return_index=True, return_inverse=True)
            rank = np.empty(len(first), np.int64)
            rank[np.argsort(first, kind="stable")] = np.arange(len(first))
            gid = rank[inverse.reshape(-1)]
            first = np.sort(first)
        first_l = first.tolist()
        keys = list(zip([names[i] for i in first_l],
                        [None if x != x else x for x in ill[first].tolist()], strict=True))
    asp = rec.aspecular[idx]
    lines = table.row_lines[rec.row[idx]]
    n = len(idx)
    if rec.replicate is None:
        # Replicates numbered by order of appearance per (sample, angle): sorted by
        # (sample, angle) with ties in file order, each run counted from 1.
        by = np.lexsort((asp, gid))
        new_run = np.ones(n, bool)
        new_run[1:] = (gid[by][1:] != gid[by][:-1]) | (asp[by][1:] != asp[by][:-1])
        run_start = np.maximum.accumulate(np.where(new_run, np.arange(n), 0))
        rep = np.empty(n, dtype=np.int64)
        rep[by] = np.arange(n) - run_start + 1
    else:
        rep = rec.replicate[idx].astype(np.int64)
        by = np.lexsort((np.arange(n), rep, asp, gid))
        same = ((gid[by][1:] == gid[by][:-1]) & (asp[by][1:] == asp[by][:-1])
                & (rep[by][1:] == rep[by][:-1]))
        if same.any():
            k = int(by[1:][same].min())  # the first repeated reading in file order
            raise table.error(
                f"duplicate reading: sample {names[k]!r} at {asp[k]:g}° replicate {rep[k]}",
                int(lines[k]), cols.roles["replicate"] + 1)
    # Reorder everything once by sample; each sample is then a slice.
    order = np.argsort(gid, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(np.bincount(gid, minlength=len(keys)))]).tolist()
    lab = rec.lab[idx][order]
    asp, rep, lines = asp[order], rep[order], lines[order]
    stamps = tuple(map(rec.timestamp.__getitem__, idx[order].tolist()))  # tuples: slices are
    prefix = f"{table.sheet}!row " if table.sheet is not None else "line "
    lines_l = lines.tolist()
    where = tuple([f"{prefix}{ln}" for ln in lines_l])
    angle_col = rec.angle_column[idx][order].tolist()
    de = None if spectral_de is None else spectral_de[idx][order]
    rows_sorted = rec.row[idx][order]
    extra_cols = {table.header[c]: table.column(c) for c in cols.extra}
    per_row = row_texture is not None or bool(extra_cols)
    illuminant, observer, file = *conditions, table.file

    def one(g: int) -> Measurement:
        """Sample g."""
        (name, ill_g), a, b = keys[g], bounds[g], bounds[g + 1]
        if table.sheet is not None:
            location = {"file": file,
                        "where": f"{table.sheet}!{cell_name(lines_l[a], angle_col[a])}"}
        else:
            location = {"file": file, "line": lines_l[a], "column": angle_col[a]}
        tex = dict(texture[name]) if name in texture else {}
        columns = {}
        if per_row:
            rows_g = rows_sorted[a:b].tolist()
            if row_texture is not None:
                own = _texture_means([name] * len(rows_g), ["all"] * len(rows_g),
                                     row_texture[rows_g], list(cols.texture.values())
                                     ).get(name, {})
                for g_key, values in own.items():
                    tex[g_key] = {**tex.get(g_key, {}), **values}
            columns = {h: tuple(vals[r].strip() for r in rows_g) for h, vals in extra_cols.items()}
        return build(Measurement, {
            "name": name, "source": file, "illumination_deg": ill_g, "illuminant": illuminant,
            "observer": observer, "aspecular_deg": asp[a:b], "lab": lab[a:b],
            "replicate": rep[a:b], "timestamps": stamps[a:b], "source_rows": where[a:b],
            "location": location, "metadata": meta,
            "spectral_delta_e00": None if de is None else de[a:b], "texture": tex,
            "columns": columns})

    if batch and not per_row and de is None and not texture and table.sheet is None:
        return Batch(one, names=[k[0] for k in keys], illumination=[k[1] for k in keys],
                     bounds=bounds, aspecular=asp, lab=lab, replicate=rep, timestamps=stamps,
                     source_rows=where)
    return [one(g) for g in range(len(keys))]


def _matched_spectra(table: Table, cols: Columns, spectra: Table, rec: _Records, note):
    """Spectra of a separate sheet matched to the colour rows by (name, timestamp,
    geometry, occurrence)."""
    from gonio_fit.io.readers.spectral import table_spectra

    scols = classify(spectra.header)
    errors: list[InputError | None] = [None] * len(spectra.rows)

    def snote(i, e):
        if errors[i] is None:
            errors[i] = e

    wl, refl = table_spectra(spectra, scols, snote)
    first_bad = next((e for e in errors if e is not None), None)
    if first_bad is not None:
        raise first_bad
    if "name" not in scols.roles or "geometry" not in scols.roles:
        raise spectra.error("missing column: Name or Geometry in the spectral sheet",
                            spectra.header_line, 1)

    def keys(t: Table, c: Columns) -> list[tuple]:
        out, seen = [], {}
        ts = t.column(c.roles["timestamp"]) if "timestamp" in c.roles else [""] * len(t.rows)
        for n, s, g in zip(t.column(c.roles["name"]), ts, t.column(c.roles["geometry"]),
                           strict=True):
            k = (n.strip(), s.strip(), g.strip().lower())
            seen[k] = seen.get(k, 0) + 1
            out.append((*k, seen[k]))
        return out

    if "geometry" not in cols.roles:
        raise table.error("spectra can be matched only by a Geometry column", table.header_line, 1)
    index = {k: i for i, k in enumerate(keys(spectra, scols))}
    row_keys = keys(table, cols)
    match = np.array([index.get(row_keys[r], -1) for r in rec.row.tolist()], dtype=np.int64)
    have = match >= 0
    out = np.zeros((len(match), refl.shape[1]))
    out[have] = refl[match[have]]
    return wl, out, have
