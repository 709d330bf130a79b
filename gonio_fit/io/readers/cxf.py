"""CxF3 (ISO 17972-1) colour exchange files -> measurements.

A multi-angle CxF3 file describes each geometry once, as a ``ColorSpecification``
(``MeasurementSpec/GeometryChoice/MultiAngle/BRDFAngle`` with
``IlluminationAngle`` and ``Aspecular``; ``TristimulusSpec`` with the
``Illuminant`` and ``Observer``; ``WavelengthRange`` with ``StartWL`` and
``Increment``), and each measured panel as an ``Object`` whose ``ColorValues``
hold one ``ColorCIELab`` (``L``, ``A``, ``B``) and/or one ``ReflectanceSpectrum``
per geometry, each naming its specification. Objects with the same ``Name`` are
one sample (replicates in order of appearance); several illumination angles give
separate measurements, as with the other readers. With CIELAB values the
reported Lab is fitted and the spectra are compared with it; spectra alone (or
``format="spectral"``) are converted with colour-science (:mod:`.spectral`).

Locations are element paths, e.g. ``Object[3]/ColorCIELab[2]/L`` (1-based among
siblings of that name), and ``file:line:column`` for malformed XML.

Parsed with the standard library's ElementTree (expat, the tree built in C), then read
column by column: one comprehension per attribute over every value element of every
object, every number converted in one call (the spectra joined and parsed by numpy, a
-1 after each: reflectance is never negative), and the measurements cut as slices of
arrays laid out sample after sample. Only when that finds something wrong (a bad
number, an unknown specification ...) are the objects walked one by one, to name the
first problem of each exactly. colour-cxf (xsdata dataclasses) writes the project's
fixtures and is the reference the tests compare this reader with; binding with it
costs several times this whole reader per object with spectra, most of it in xsdata
converting each spectrum value token by token (``gonio bench import`` measures both,
side by side).
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
import xml.etree.ElementTree as ET

import numpy as np

from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import ASPECULAR_RANGE_DEG, Measurement
from gonio_fit.io.readers.generic import DEFAULT_ILLUMINANT, DEFAULT_OBSERVER, LAB_LIMIT, Options

__all__ = ["read_cxf"]

_OBSERVERS = {"2_degree": "2", "10_degree": "10", "2": "2", "10": "10"}


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


@dataclasses.dataclass
class _Spec:
    illumination: float | None
    aspecular: float | None
    illuminant: str | None
    observer: str | None
    start_wl: float | None
    increment: float | None
    device: str
    where: str


class _Paths:
    """1-based element paths ``Name[k]`` among same-named siblings."""

    @staticmethod
    def children(parent: ET.Element, base: str):
        counts: dict[str, int] = {}
        for child in parent:
            name = _local(child.tag)
            counts[name] = counts.get(name, 0) + 1
            path = f"{name}[{counts[name]}]"
            yield name, child, f"{base}/{path}" if base else path


def _find(el: ET.Element, *names: str) -> ET.Element | None:
    for name in names:
        if el is None:
            return None
        el = next((c for c in el if _local(c.tag) == name), None)
    return el


def _number(text: str | None, file: str, where: str, what: str) -> float:
    s = (text or "").strip()
    try:
        v = float(s)
    except ValueError:
        raise InputError(f"{what}: not a number ({s[:40]!r})", file=file, where=where) from None
    if not abs(v) <= 1e100:  # also NaN and inf
        raise InputError(f"{what}: number {s[:40]!r} is out of range", file=file, where=where)
    return v


def _child_or_attribute(el: ET.Element, name: str) -> str | None:
    child = _find(el, name)
    return child.text if child is not None else el.get(name)


def _specs(root: ET.Element, file: str) -> dict[str, _Spec]:
    out = {}
    coll = _find(root, "Resources", "ColorSpecificationCollection")
    if coll is None:
        return out
    for name, spec, where in _Paths.children(coll, "Resources/ColorSpecificationCollection"):
        if name != "ColorSpecification":
            continue
        ident = spec.get("Id")
        if not ident:
            raise InputError("ColorSpecification without an Id", file=file, where=where)
        angle = _find(spec, "MeasurementSpec", "GeometryChoice", "MultiAngle", "BRDFAngle")
        ill = asp = None
        if angle is not None:
            at = where + "/MeasurementSpec/GeometryChoice/MultiAngle/BRDFAngle"
            ill = _number(_child_or_attribute(angle, "IlluminationAngle"), file,
                          at + "/IlluminationAngle", "IlluminationAngle")
            asp = _number(_child_or_attribute(angle, "Aspecular"), file, at + "/Aspecular",
                          "Aspecular")
        illum = _find(spec, "TristimulusSpec", "Illuminant")
        obs = _find(spec, "TristimulusSpec", "Observer")
        observer = None
        if obs is not None and (obs.text or "").strip():
            observer = _OBSERVERS.get(obs.text.strip().lower())
            if observer is None:
                raise InputError(f"unknown observer {obs.text.strip()!r} (2_Degree or 10_Degree)",
                                 file=file, where=where + "/TristimulusSpec/Observer")
        wr = _find(spec, "MeasurementSpec", "WavelengthRange")
        dev = _find(spec, "MeasurementSpec", "Device")
        device = " ".join(t for t in ((dev.findtext("{*}Manufacturer") or "").strip(),
                                      (dev.findtext("{*}Model") or "").strip()) if t) \
            if dev is not None else ""
        out[ident] = _Spec(
            illumination=ill, aspecular=asp,
            illuminant=(illum.text or "").strip() or None if illum is not None else None,
            observer=observer,
            start_wl=_number(wr.get("StartWL"), file, where, "StartWL") if wr is not None
            and wr.get("StartWL") else None,
            increment=_number(wr.get("Increment"), file, where, "Increment") if wr is not None
            and wr.get("Increment") else None,
            device=device, where=where)
    return out


# -- the objects, column by column ------------------------------------------------------

_LAB, _SPECTRUM, _VALUES, _DATE, _OBJECT, _OTHER, _L = range(7)  # _L, _L + 1, _L + 2: A, B
_LOCAL_KINDS = {"ColorCIELab": _LAB, "ReflectanceSpectrum": _SPECTRUM, "ColorValues": _VALUES,
                "CreationDate": _DATE, "Object": _OBJECT, "L": _L, "A": _L + 1, "B": _L + 2}
_ABSENT = object()  # a ColorCIELab channel element that is not there (None: no text)


class _Kinds(dict):
    """Tag (``{namespace}local``) -> what the reader makes of it, by local name."""

    def __missing__(self, tag: str) -> int:
        kind = self[tag] = _LOCAL_KINDS.get(_local(tag), _OTHER)
        return kind


_KIND_OF = _Kinds()


@dataclasses.dataclass
class _Scan:
    """The ``Object`` elements of the collection as raw strings, flat, in document order.

    Values stay text until :func:`_numbers` converts them all at once. Per object: Name,
    Id, CreationDate, whether it has ColorValues, and its first value and reading. Per
    value element (``ColorCIELab`` or ``ReflectanceSpectrum``): kind, 1-based index
    among same-named siblings, the ColorSpecification it names, its position among the
    values of its kind, and its text (3 L, A, B texts per ColorCIELab; the spectrum and
    its StartWL). A reading is one geometry of one object: its values merged (a later
    value of the same kind replaces an earlier one). Built with one comprehension per
    column: a Python statement per element would cost more than the XML parse."""

    names: list
    ids: list
    dates: list
    has_values: list
    first_value: list
    first_reading: list
    kind: list
    index: list
    ref: list
    value_pos: list
    lab_text: list
    spectrum_text: list
    start_text: list
    reading_object: list
    reading_ref: list
    reading_first: list  # value element
    reading_lab: list  # value element or -1
    reading_spectrum: list

    @classmethod
    def of(cls, objects: list[ET.Element]) -> _Scan:
        kinds = _KIND_OF
        values, dates = [], []
        for obj in objects:
            found = date = None
            for child in obj:
                kind = kinds[child.tag]
                if kind == _VALUES and found is None:
                    found = child
                elif kind == _DATE and date is None:
                    date = (child.text or "").strip()
            values.append(found)
            dates.append(date or "")
        per_object = [[c for c in v if kinds[c.tag] <= _SPECTRUM] if v is not None else []
                      for v in values]
        elements = [c for cs in per_object for c in cs]
        counts = np.array([len(cs) for cs in per_object], dtype=np.int64)
        first_value = np.cumsum(counts) - counts
        owner = np.repeat(np.arange(len(objects)), counts)
        kind = np.array([kinds[c.tag] for c in elements], dtype=np.int64)
        ref = [c.get("ColorSpecification") for c in elements]
        index = np.zeros(len(elements), dtype=np.int64)
        value_pos = np.zeros(len(elements), dtype=np.int64)
        of_kind = [np.flatnonzero(kind == k) for k in (_LAB, _SPECTRUM)]
        for sel in of_kind:  # index among the object's values of that kind, from 1
            o = owner[sel]
            index[sel] = np.arange(len(sel)) - np.searchsorted(o, o) + 1
            value_pos[sel] = np.arange(len(sel))
        seen: dict = {}
        keys = zip(owner.tolist(), ref, strict=True)
        reading = np.array([seen.setdefault(k, len(seen)) for k in keys], dtype=np.int64)
        new = reading > np.maximum.accumulate(np.concatenate(([-1], reading[:-1])))
        reading_object = [o for o, _ in seen]
        latest = [cls._latest(reading, sel, len(seen)) for sel in of_kind]
        labs = [elements[e] for e in of_kind[0]]
        channels = [kinds[c.tag] for lab in labs for c in lab]
        if channels == [_L, _L + 1, _L + 2] * len(labs):
            lab_text = [c.text for lab in labs for c in lab]
        else:
            lab_text = [t for lab in labs for t in cls._channels(lab)]
        spectra = [elements[e] for e in of_kind[1]]
        return cls(
            names=[obj.get("Name") for obj in objects], ids=[obj.get("Id") for obj in objects],
            dates=dates, has_values=[v is not None for v in values],
            first_value=first_value.tolist(),
            first_reading=np.searchsorted(np.array(reading_object, dtype=np.int64),
                                          np.arange(len(objects))).tolist(),
            kind=kind.tolist(), index=index.tolist(), ref=ref, value_pos=value_pos.tolist(),
            lab_text=lab_text, spectrum_text=[s.text or "" for s in spectra],
            start_text=[s.get("StartWL") for s in spectra], reading_object=reading_object,
            reading_ref=[r for _, r in seen], reading_first=np.flatnonzero(new).tolist(),
            reading_lab=latest[0], reading_spectrum=latest[1])

    @classmethod
    def joined(cls, scans: list[_Scan]) -> _Scan:
        """The scans of consecutive parts of one collection as one (texts left out)."""
        out = {f.name: [] for f in dataclasses.fields(cls)}
        n = dict.fromkeys(("objects", "values", "readings", "labs", "spectra"), 0)
        for s in scans:
            for name in ("names", "ids", "dates", "has_values", "kind", "index", "ref",
                         "start_text", "reading_ref"):
                out[name] += getattr(s, name)
            out["first_value"] += [v + n["values"] for v in s.first_value]
            out["first_reading"] += [r + n["readings"] for r in s.first_reading]
            out["value_pos"] += [p + (n["labs"] if k == _LAB else n["spectra"])
                                 for k, p in zip(s.kind, s.value_pos, strict=True)]
            out["reading_object"] += [o + n["objects"] for o in s.reading_object]
            for name in ("reading_first", "reading_lab", "reading_spectrum"):
                out[name] += [e + n["values"] if e >= 0 else -1 for e in getattr(s, name)]
            n["objects"] += len(s.names)
            n["values"] += len(s.kind)
            n["readings"] += len(s.reading_ref)
            n["spectra"] += len(s.start_text)
            n["labs"] += len(s.kind) - len(s.start_text)
        out["lab_text"] = out["spectrum_text"] = None
        return cls(**out)

    @staticmethod
    def _latest(reading: np.ndarray, sel: np.ndarray, n: int) -> list[int]:
        """Per reading, the last of the elements ``sel`` that belong to it (-1: none)."""
        out = np.full(n, -1, dtype=np.int64)
        r = reading[sel]
        if len(r) and np.bincount(r, minlength=n).max() > 1:
            for e, k in zip(sel.tolist(), r.tolist(), strict=True):  # repeated: in order
                out[k] = e
        else:
            out[r] = sel
        return out.tolist()

    @staticmethod
    def _channels(lab: ET.Element) -> list:
        texts = [_ABSENT, _ABSENT, _ABSENT]
        for ch in lab:
            k = _KIND_OF[ch.tag] - _L
            if k >= 0 and texts[k] is _ABSENT:
                texts[k] = ch.text
        return texts


def _parse(chunks: list, file: str) -> ET.Element:
    """The document given as consecutive byte chunks (bytes or memoryviews)."""
    parser = ET.XMLParser()
    try:
        for chunk in chunks:
            parser.feed(chunk)
        return parser.close()
    except ET.ParseError as exc:
        line, col = exc.position
        raise InputError(f"malformed CxF XML ({str(exc).split(':')[0]})", file=file, line=line,
                         column=col + 1) from None


@dataclasses.dataclass
class _Values:
    """The numbers of a scan: Lab per ColorCIELab element (NaN where not read), the
    spectra flat with each element's offset, length and StartWL, and per object the
    first error (None: none)."""

    lab: np.ndarray
    flat: np.ndarray
    offset: np.ndarray
    length: np.ndarray
    start: list  # first wavelength of each spectrum (the specification's where not given)
    errors: list


def _converted(scan: _Scan) -> tuple[np.ndarray, np.ndarray] | None:
    """Every Lab value (n, 3) and every spectrum, flat, each ended by a -1 (reflectance
    is never negative), each in one call; None where a text is not a plain number."""
    try:
        lab = np.array(list(map(float, scan.lab_text)), dtype=np.float64).reshape(-1, 3)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            flat = np.fromstring(" -1 ".join(scan.spectrum_text), sep=" ")
    except (TypeError, ValueError, DeprecationWarning):
        return None
    return lab, flat


def _numbers(scan: _Scan, converted, order, specs: dict[str, _Spec]) -> _Values | None:
    """The converted values checked all at once; None where anything is off (rare: the
    objects are then walked one by one, :func:`_numbers_one_by_one`)."""
    if converted is None:
        return None
    lab, flat = converted
    n_spectra = len(scan.start_text)
    ends = np.flatnonzero(flat < 0)
    start = _starts(scan, specs)
    ok = (np.all(np.abs(lab) <= LAB_LIMIT) and len(ends) == max(n_spectra - 1, 0)
          and np.all(flat[ends] == -1) and bool(np.isfinite(flat).all())
          and (flat.size == 0 or flat.max() <= 1e3) and start is not None
          and all(s in specs and specs[s].aspecular is not None for s in set(scan.ref))
          and all((scan.names[o] or "").strip() or (scan.ids[o] or "").strip() for o in order)
          and all(scan.has_values) and _every_object_has_readings(scan))
    if not ok:
        return None
    bounds = np.concatenate(([-1], ends, [len(flat)]))
    offset, length = bounds[:-1] + 1, np.diff(bounds) - 1
    if n_spectra and length.min() < 3:
        return None
    return _Values(lab, flat, offset, length, start, [None] * len(scan.names))


def _starts(scan: _Scan, specs: dict[str, _Spec]) -> list[float] | None:
    """Each spectrum's first wavelength (its StartWL, else its specification's); None
    where one is not a number or missing (or names no known specification)."""
    number = {}
    for text in dict.fromkeys(scan.start_text):
        try:
            number[text] = _number(text, "", "", "StartWL") if text else None
        except InputError:
            return None
    out = [number[t] for t in scan.start_text]
    if None in out:
        for k, e in enumerate(_spectrum_elements(scan)):
            spec = specs.get(scan.ref[e])
            out[k] = out[k] if out[k] is not None else spec and spec.start_wl
            if out[k] is None:
                return None
    return out


def _spectrum_elements(scan: _Scan) -> list[int]:
    return [e for e, k in enumerate(scan.kind) if k == _SPECTRUM]


def _every_object_has_readings(scan: _Scan) -> bool:
    return all(b > a for a, b in zip(scan.first_reading, _ends(scan.first_reading,
                                                               scan.reading_ref), strict=True))


def _ends(firsts: list[int], items: list) -> list[int]:
    """Where each run starting at ``firsts`` ends (the next one's start, else the end)."""
    return [*firsts[1:], len(items)] if firsts else []


def _numbers_one_by_one(scan: _Scan, order: list[int], paths: list[str],
                        specs: dict[str, _Spec], file: str) -> _Values:
    """The values element by element with the checks in document order, the first
    failing one of each object kept as that object's error."""
    lab = np.full((len(scan.lab_text) // 3, 3), np.nan)
    rows: list = [None] * len(scan.spectrum_text)
    start: list = [None] * len(scan.spectrum_text)
    errors: list = [None] * len(scan.names)
    ends = _ends(scan.first_value, scan.kind)
    for o, where in zip(order, paths, strict=True):
        try:
            if not ((scan.names[o] or "").strip() or (scan.ids[o] or "").strip()):
                raise InputError("object without Name or Id", file=file, where=where)
            if not scan.has_values[o]:
                raise InputError("object has no ColorValues", file=file, where=where)
            for e in range(scan.first_value[o], ends[o]):
                _check_value(scan, e, where, specs, file, lab, rows, start)
            if scan.first_value[o] == ends[o]:
                raise InputError("object has no ColorCIELab or ReflectanceSpectrum values",
                                 file=file, where=where + "/ColorValues")
        except InputError as exc:
            errors[o] = exc
    lengths = np.array([0 if r is None else len(r) for r in rows], dtype=np.int64)
    offset = np.concatenate(([0], np.cumsum(lengths)[:-1])) if rows else lengths
    flat = np.array([v for r in rows if r is not None for v in r], dtype=np.float64)
    return _Values(lab, flat, offset, lengths, start, errors)


def _check_value(scan, e, where, specs, file, lab, rows, start) -> None:
    kind, pos, ref = scan.kind[e], scan.value_pos[e], scan.ref[e]
    name = "ColorCIELab" if kind == _LAB else "ReflectanceSpectrum"
    path = f"{where}/ColorValues/{name}[{scan.index[e]}]"
    if not ref or ref not in specs:
        raise InputError(f"{name} names no known ColorSpecification ({ref!r})", file=file,
                         where=path)
    spec = specs[ref]
    if spec.aspecular is None:
        raise InputError(f"ColorSpecification {ref!r} has no multi-angle geometry "
                         "(MeasurementSpec/GeometryChoice/MultiAngle/BRDFAngle)", file=file,
                         where=spec.where)
    if kind == _LAB:
        for k, ch in enumerate("LAB"):
            text = scan.lab_text[3 * pos + k]
            if text is _ABSENT:
                raise InputError(f"ColorCIELab without {ch}", file=file, where=path)
            v = _number(text, file, f"{path}/{ch}", f"{ch}")
            if abs(v) > LAB_LIMIT:
                raise InputError(f"{ch} = {v:g} is outside the CIELAB range ±{LAB_LIMIT:g}",
                                 file=file, where=f"{path}/{ch}")
            lab[pos, k] = v
        return
    text = scan.spectrum_text[pos].split()
    try:
        vals = [float(t) for t in text]
    except ValueError:
        bad = next(t for t in text if not _is_float(t))
        raise InputError(f"ReflectanceSpectrum: not a number ({bad[:40]!r})", file=file,
                         where=path) from None
    if len(vals) < 3 or not (math.isfinite(sum(vals)) and min(vals) >= 0 and max(vals) <= 1e3):
        raise InputError("ReflectanceSpectrum needs at least 3 finite, non-negative "
                         "reflectance factors", file=file, where=path)
    s = scan.start_text[pos]
    s = _number(s, file, path, "StartWL") if s else spec.start_wl
    if s is None:
        raise InputError("ReflectanceSpectrum without StartWL (nor a WavelengthRange in "
                         "its ColorSpecification)", file=file, where=path)
    rows[pos], start[pos] = vals, s


def _is_float(t: str) -> bool:
    try:
        float(t)
    except ValueError:
        return False
    return True


def _document(chunks: list, file: str) -> tuple[dict[str, _Spec], dict, _Scan]:
    """The specifications, the file's metadata and the objects' scan of a document."""
    root = _parse(chunks, file)
    if _local(root.tag) != "CxF":
        raise InputError(f"not a CxF document (root element {_local(root.tag)!r})", file=file,
                         where=_local(root.tag))
    specs = _specs(root, file)
    collection = _find(root, "Resources", "ObjectCollection")
    if collection is None:
        raise InputError("no Resources/ObjectCollection", file=file, where="CxF/Resources")
    meta = {"layout": "cxf"}
    info = _find(root, "FileInformation")
    if info is not None:
        for key in ("Creator", "Description"):
            text = (info.findtext("{*}" + key) or "").strip()
            if text:
                meta[f"cxf_{key.lower()}"] = text
    return specs, meta, _Scan.of([obj for obj in collection if _KIND_OF[obj.tag] == _OBJECT])


#: Bytes per process from which a file is read in parts, one per core (about 750
#: objects with spectra each; chosen, not tuned: at 10,000 objects the split, the fork
#: and the results' trip back cost about 0.2 s of the parent's 2 s, on a loaded machine)
PART_MIN_BYTES = 2_000_000


def _read_in_parts(data: bytes, file: str):
    """A big file read as one document per core, each the file's head and tail around
    a share of its objects (:func:`_parts`), parsed and scanned in this process and
    forks of it, then joined: the same scan, numbers and so the same measurements as
    one document. None where the file does not split that way or anything in it needs
    a closer look (an error, a number to check one by one): it is then read whole."""
    from gonio_fit import _fork

    parts = _parts(data, _fork.workers(len(data), PART_MIN_BYTES))
    if parts is None:
        return None
    found = _fork.run_parts(lambda chunks: _part(chunks, file), [(doc,) for doc in parts])
    if not all(found):
        return None
    specs, meta, *_ = found[-1]  # the last part holds everything around the objects
    scan = _Scan.joined([f[2] for f in found])
    flats = [f[3][1] for f in found if f[2].start_text]
    converted = (np.concatenate([f[3][0] for f in found]),
                 np.concatenate([x for k, flat in enumerate(flats)
                                 for x in ((flat,) if k == 0 else (_END, flat))])
                 if flats else np.zeros(0))
    values = _numbers(scan, converted, range(len(scan.names)), specs)
    return None if values is None else (specs, meta, scan, values)


_END = np.array([-1.0])


def _part(chunks: list, file: str):
    """One part's specifications, metadata, scan (its texts left out) and numbers; False
    where anything in it is off (None is a child that failed: redone here)."""
    try:
        specs, meta, scan = _document(chunks, file)
    except InputError:
        return False
    converted = _converted(scan)
    if converted is None:
        return False
    scan.lab_text = scan.spectrum_text = None  # converted: not sent back
    return specs, meta, scan, converted


_COLLECTION = re.compile(rb"<((?:[A-Za-z_][\w.-]*:)?)ObjectCollection>")


def _parts(data: bytes, count: int) -> list[list] | None:
    """``count`` documents, as chunks of the file: each the file's head (up to the
    ObjectCollection start tag) with a share of its ``Object`` elements, cut after an
    Object end tag; all but the last closed by the end tags of the collection,
    Resources and root, the last holding the rest of the file. Only for files with one
    ObjectCollection, one Resources before it and a root the text names plainly. A cut
    anywhere but between two of the collection's objects (in a comment, CDATA, deeper
    down) leaves a part that does not parse (nothing but tags holds a ``<``), and the
    file is then read whole."""
    if count < 2 or data.count(b"ObjectCollection") != 2:
        return None
    found = _COLLECTION.search(data)
    root = re.match(rb"\s*(?:<\?[^>]*\?>)?\s*<([^\s>/]+)", data)
    if found is None or root is None:
        return None
    resources = re.findall(rb"<((?:[A-Za-z_][\w.-]*:)?Resources)[\s>]", data[:found.start()])
    if len(resources) != 1:
        return None
    view, prefix, body = memoryview(data), found[1], found.end()
    end_tag = b"</" + prefix + b"Object>"
    cuts = [body]
    for k in range(1, count):
        cut = data.find(end_tag, max(cuts[-1], body + (len(data) - body) * k // count))
        if cut < 0:
            return None
        cuts.append(cut + len(end_tag))
    closers = b"</" + prefix + b"ObjectCollection></" + resources[0] + b"></" + root[1] + b">"
    head = view[:body]
    return [*([head, view[a:b], closers] for a, b in zip(cuts[:-1], cuts[1:], strict=True)),
            [head, view[cuts[-1]:]]]


def read_cxf(data: bytes, file: str, options: Options) -> list[Measurement]:
    found = _read_in_parts(data, file)
    if found is None:
        specs, meta, scan = _document([data], file)
        values = _numbers(scan, _converted(scan), range(len(scan.names)), specs)
    else:
        specs, meta, scan, values = found
    order = range(len(scan.names))
    paths = [f"Object[{k}]" for k in range(1, len(order) + 1)]
    if values is None:
        values = _numbers_one_by_one(scan, order, paths, specs, file)
    path_of = dict(zip(order, paths, strict=True))
    groups: dict[tuple[str, float], list[int]] = {}
    bad_names: dict[str, InputError] = {}
    reading_ends = _ends(scan.first_reading, scan.reading_ref)
    for o in order:
        sample = (scan.names[o] or scan.ids[o] or "").strip()
        err = values.errors[o]
        if err is not None:
            if not options.keep_going:
                raise err
            bad_names.setdefault(sample or path_of[o], err)
            continue
        for r in range(scan.first_reading[o], reading_ends[o]):
            groups.setdefault((sample, specs[scan.reading_ref[r]].illumination), []).append(r)
    for sample, err in bad_names.items():
        options.on_skip and options.on_skip(f"skipped sample {sample!r}: {err}")
    groups = {k: v for k, v in groups.items() if k[0] not in bad_names}
    readings = _Readings(scan, values, specs, path_of)
    conditions = {k: _conditions(file, k[0], readings, items, options)
                  for k, items in groups.items()}
    spectra_lab = _convert_spectra(readings, groups, conditions)
    out = _measurements(file, groups, readings, spectra_lab, meta, options, conditions)
    if not out and not bad_names:
        raise InputError("no objects with colour values", file=file,
                         where="Resources/ObjectCollection")
    return out


class _Readings:
    """Per reading (one geometry of one object), parallel: its specification, aspecular
    angle, Lab row (-1: none) and spectrum element (-1: none), and its element path (of
    the ColorCIELab, else of the first value)."""

    def __init__(self, scan: _Scan, values: _Values, specs: dict[str, _Spec], path_of):
        self.scan, self.values = scan, values
        self.spec = [specs.get(ref) for ref in scan.reading_ref]
        self.aspecular = np.array([np.nan if s is None or s.aspecular is None else s.aspecular
                                   for s in self.spec])
        pos = scan.value_pos
        self.lab_row = np.array([pos[e] if e >= 0 else -1 for e in scan.reading_lab],
                                dtype=np.int64)
        self.spectrum = scan.reading_spectrum
        kind, index, names = scan.kind, scan.index, ("ColorCIELab", "ReflectanceSpectrum")
        self.where = [
            f"{path_of.get(o)}/ColorValues/{names[kind[e]]}[{index[e]}]"
            for o, e in zip(scan.reading_object, [lab if lab >= 0 else first for lab, first in
                                                  zip(scan.reading_lab, scan.reading_first,
                                                      strict=True)], strict=True)]


def _conditions(file, sample, readings: _Readings, items, options) -> tuple[str, str]:
    conds = {(readings.spec[r].illuminant, readings.spec[r].observer) for r in items}
    if len(conds) > 1:
        raise InputError(f"sample {sample!r} mixes illuminant/observer {sorted(map(str, conds))}",
                         file=file, where=readings.where[items[0]])
    spec_ill, spec_obs = next(iter(conds))
    return ((options.illuminant or spec_ill or DEFAULT_ILLUMINANT).upper(),
            options.observer or spec_obs or DEFAULT_OBSERVER)


def _convert_spectra(readings: _Readings, groups, conditions) -> np.ndarray:
    """CIELAB of every reading's spectrum (NaN: none), one colour-science call per
    (wavelengths, conditions)."""
    from gonio_fit.io.readers.spectral import spectra_to_lab

    scan, values = readings.scan, readings.values
    out = np.full((len(readings.spec), 3), np.nan)
    batches: dict[tuple, list[int]] = {}
    for key, items in groups.items():
        for r in items:
            e = readings.spectrum[r]
            if e >= 0:
                pos = scan.value_pos[e]
                batches.setdefault((values.start[pos], readings.spec[r].increment or 10.0,
                                    int(values.length[pos]), *conditions[key]), []).append(r)
    for (start, step, n, illuminant, observer), rs in batches.items():
        pos = np.array([scan.value_pos[readings.spectrum[r]] for r in rs])
        rows = values.flat[values.offset[pos][:, None] + np.arange(n)]
        out[rs] = spectra_to_lab(start + step * np.arange(n), rows, illuminant, observer)
    return out


def _measurements(file, groups, readings: _Readings, spectra_lab, meta, options,
                  conditions) -> list[Measurement]:
    """One measurement per sample and illumination, the readings of all of them laid
    out group after group so that each measurement's arrays are slices; where the file
    gives both, the reported Lab is checked against the spectra's (CIEDE2000) in one
    call for every reading."""
    if not groups:
        return []
    scan = readings.scan
    sizes = np.array([len(items) for items in groups.values()], dtype=np.int64)
    bounds = np.concatenate(([0], np.cumsum(sizes))).tolist()
    starts = np.array(bounds[:-1])
    perm = np.array([r for items in groups.values() for r in items], dtype=np.int64)
    asp = readings.aspecular[perm]
    lab_row = readings.lab_row[perm]
    has_spectrum = np.array(readings.spectrum, dtype=np.int64)[perm] >= 0
    lo, hi = ASPECULAR_RANGE_DEG
    bad_asp = np.logical_or.reduceat((asp < lo) | (asp > hi), starts)
    any_lab = np.logical_or.reduceat(lab_row >= 0, starts)
    all_lab = np.logical_and.reduceat(lab_row >= 0, starts)
    any_spectrum = np.logical_or.reduceat(has_spectrum, starts)
    all_spectra = np.logical_and.reduceat(has_spectrum, starts)
    from_spectra = ~any_lab | (options.format == "spectral")
    bad_illumination = np.array([ill is not None and not 0 <= ill <= 90 for _, ill in groups])
    bad = bad_asp | bad_illumination | np.where(from_spectra, ~all_spectra, ~all_lab)
    if bad.any():
        g = int(np.argmax(bad))
        _refuse(file, list(groups)[g][1], perm[bounds[g]:bounds[g + 1]].tolist(), readings,
                bool(from_spectra[g]))
    per_reading = np.repeat(from_spectra, sizes)
    reported = (readings.values.lab[np.maximum(lab_row, 0)] if len(readings.values.lab)
                else np.zeros((len(perm), 3)))
    spectra = spectra_lab[perm]
    lab = np.where(per_reading[:, None], spectra, reported)
    checked = ~from_spectra & any_spectrum
    de = np.full(len(perm), np.nan)
    rows = np.repeat(checked, sizes)
    if checked.any():
        from gonio_fit.colorimetry import delta_e00

        other = spectra[rows]
        have = np.isfinite(other[:, 0])
        de_rows = np.full(len(other), np.nan)
        de_rows[have] = delta_e00(lab[rows][have], other[have])
        de[rows] = de_rows
    group = np.repeat(np.arange(len(sizes)), sizes)
    by_angle = np.lexsort((asp, group))  # stable: the file's order within an angle
    same = np.concatenate(([False], (group[by_angle][1:] == group[by_angle][:-1])
                           & (asp[by_angle][1:] == asp[by_angle][:-1])))
    run_start = np.maximum.accumulate(np.where(same, 0, np.arange(len(perm))))
    replicate = np.empty(len(perm), dtype=np.int64)
    replicate[by_angle] = np.arange(len(perm)) - run_start + 1
    perm_list = perm.tolist()
    obj = [scan.reading_object[r] for r in perm_list]
    ids = [scan.ids[o] or "" for o in obj]
    dates = [scan.dates[o] for o in obj]
    where = [readings.where[r] for r in perm_list]
    device = [readings.spec[r].device for r in perm_list]
    out = []
    for g, ((sample, illumination), (illuminant, observer)) in enumerate(conditions.items()):
        a, b = bounds[g], bounds[g + 1]
        m = dict(meta)
        devices = sorted(d for d in set(device[a:b]) if d)
        if devices:
            m["device"] = ", ".join(devices)
        if any_spectrum[g]:
            m["spectral_conditions"] = f"{illuminant}/{observer}"
        object_ids = tuple(ids[a:b])
        out.append(Measurement(
            name=sample, source=file, illumination_deg=illumination, illuminant=illuminant,
            observer=observer, aspecular_deg=asp[a:b], lab=lab[a:b],
            replicate=replicate[a:b], timestamps=tuple(dates[a:b]),
            source_rows=tuple(where[a:b]), location={"file": file, "where": where[a]},
            metadata=m, spectral_delta_e00=de[a:b] if checked[g] else None,
            columns={"cxf_object_id": object_ids} if any(object_ids) else {}))
    return out


def _refuse(file, illumination, items, readings: _Readings, from_spectra: bool):
    """The first problem of one sample at one illumination, as an error."""
    lo, hi = ASPECULAR_RANGE_DEG
    for r in items:
        a = readings.aspecular[r]
        if not lo <= a <= hi:
            raise InputError(f"aspecular angle {a:g}° outside [{lo:g}, {hi:g}]", file=file,
                             where=readings.spec[r].where)
    if illumination is not None and not 0 <= illumination <= 90:
        raise InputError(f"illumination angle {illumination:g}° outside [0, 90]", file=file,
                         where=readings.spec[items[0]].where)
    if from_spectra:
        missing = [r for r in items if readings.spectrum[r] < 0]
        raise InputError("no ReflectanceSpectrum for this geometry", file=file,
                         where=readings.where[missing[0]])
    missing = [r for r in items if readings.lab_row[r] < 0]
    raise InputError("no ColorCIELab for this geometry (the object's other geometries have "
                     "one)", file=file, where=readings.where[missing[0]])
