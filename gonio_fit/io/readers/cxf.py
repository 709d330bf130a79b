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

Parsed with the standard library's ElementTree, element by element. colour-cxf
(xsdata dataclasses) writes the project's fixtures and is the reference the tests
compare this reader with, but binding with it costs 4-6x this whole reader per
object with spectra, two thirds of that in xsdata converting each spectrum value
token by token; a reused parser, the lxml handler or binding only the Object
subtrees do not close the gap, and 2 worker processes at most halve it (measured
side by side; ``gonio bench import`` has the colour-cxf rows).
"""

from __future__ import annotations

import dataclasses
import math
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


@dataclasses.dataclass
class _Reading:
    spec: _Spec
    lab: np.ndarray | None
    spectrum: tuple[float, float, np.ndarray] | None  # start, increment, values
    where: str
    spectrum_lab: np.ndarray | None = None


def _object_readings(obj: ET.Element, where: str, specs: dict[str, _Spec], file: str):
    values = _find(obj, "ColorValues")
    if values is None:
        raise InputError("object has no ColorValues", file=file, where=where)
    by_spec: dict[str, _Reading] = {}
    order = []
    for name, el, path in _Paths.children(values, where + "/ColorValues"):
        if name not in ("ColorCIELab", "ReflectanceSpectrum"):
            continue
        ref = el.get("ColorSpecification")
        if not ref or ref not in specs:
            raise InputError(f"{name} names no known ColorSpecification ({ref!r})", file=file,
                             where=path)
        spec = specs[ref]
        if spec.aspecular is None:
            raise InputError(f"ColorSpecification {ref!r} has no multi-angle geometry "
                             "(MeasurementSpec/GeometryChoice/MultiAngle/BRDFAngle)", file=file,
                             where=spec.where)
        reading = by_spec.get(ref)
        if reading is None:
            reading = by_spec[ref] = _Reading(spec, None, None, path)
            order.append(ref)
        if name == "ColorCIELab":
            lab = []
            for ch in ("L", "A", "B"):
                c = _find(el, ch)
                if c is None:
                    raise InputError(f"ColorCIELab without {ch}", file=file, where=path)
                v = _number(c.text, file, f"{path}/{ch}", f"{ch}")
                if abs(v) > LAB_LIMIT:
                    raise InputError(f"{ch} = {v:g} is outside the CIELAB range ±{LAB_LIMIT:g}",
                                     file=file, where=f"{path}/{ch}")
                lab.append(v)
            reading.lab = np.array(lab)
            reading.where = path
        else:
            text = (el.text or "").split()
            try:
                vals = [float(t) for t in text]
            except ValueError:
                bad = next(t for t in text if not _is_float(t))
                raise InputError(f"ReflectanceSpectrum: not a number ({bad[:40]!r})", file=file,
                                 where=path) from None
            if len(vals) < 3 or not (math.isfinite(sum(vals)) and min(vals) >= 0
                                     and max(vals) <= 1e3):
                raise InputError("ReflectanceSpectrum needs at least 3 finite, non-negative "
                                 "reflectance factors", file=file, where=path)
            start = el.get("StartWL")
            start = _number(start, file, path, "StartWL") if start else spec.start_wl
            if start is None:
                raise InputError("ReflectanceSpectrum without StartWL (nor a WavelengthRange in "
                                 "its ColorSpecification)", file=file, where=path)
            reading.spectrum = (start, spec.increment or 10.0, vals)
    return [by_spec[k] for k in order]


def _is_float(t: str) -> bool:
    try:
        float(t)
    except ValueError:
        return False
    return True


def read_cxf(data: bytes, file: str, options: Options) -> list[Measurement]:
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        line, col = exc.position
        raise InputError(f"malformed CxF XML ({str(exc).split(':')[0]})", file=file, line=line,
                         column=col + 1) from None
    if _local(root.tag) != "CxF":
        raise InputError(f"not a CxF document (root element {_local(root.tag)!r})", file=file,
                         where=_local(root.tag))
    specs = _specs(root, file)
    objects = _find(root, "Resources", "ObjectCollection")
    if objects is None:
        raise InputError("no Resources/ObjectCollection", file=file, where="CxF/Resources")
    meta = {"layout": "cxf"}
    info = _find(root, "FileInformation")
    if info is not None:
        for key in ("Creator", "Description"):
            text = (info.findtext("{*}" + key) or "").strip()
            if text:
                meta[f"cxf_{key.lower()}"] = text
    groups: dict[tuple[str, float], list] = {}
    bad_names: dict[str, InputError] = {}
    for name, obj, where in _Paths.children(objects, ""):
        if name != "Object":
            continue
        sample = (obj.get("Name") or obj.get("Id") or "").strip()
        try:
            if not sample:
                raise InputError("object without Name or Id", file=file, where=where)
            readings = _object_readings(obj, where, specs, file)
            if not readings:
                raise InputError("object has no ColorCIELab or ReflectanceSpectrum values",
                                 file=file, where=where + "/ColorValues")
        except InputError as exc:
            if not options.keep_going:
                raise
            bad_names.setdefault(sample or where, exc)
            continue
        for r in readings:
            groups.setdefault((sample, r.spec.illumination), []).append((obj, where, r))
    for sample, err in bad_names.items():
        options.on_skip and options.on_skip(f"skipped sample {sample!r}: {err}")
    groups = {k: v for k, v in groups.items() if k[0] not in bad_names}
    conditions = {k: _conditions(file, k[0], items, options) for k, items in groups.items()}
    _convert_spectra(groups, conditions)
    out = [_measurement(file, sample, illumination, items, meta, options,
                        conditions[(sample, illumination)])
           for (sample, illumination), items in groups.items()]
    if not out and not bad_names:
        raise InputError("no objects with colour values", file=file,
                         where="Resources/ObjectCollection")
    return _spectral_check(out)


def _conditions(file, sample, items, options) -> tuple[str, str]:
    conds = {(r.spec.illuminant, r.spec.observer) for _, _, r in items}
    if len(conds) > 1:
        raise InputError(f"sample {sample!r} mixes illuminant/observer {sorted(map(str, conds))}",
                         file=file, where=items[0][2].where)
    spec_ill, spec_obs = next(iter(conds))
    return ((options.illuminant or spec_ill or DEFAULT_ILLUMINANT).upper(),
            options.observer or spec_obs or DEFAULT_OBSERVER)


def _convert_spectra(groups, conditions) -> None:
    """CIELAB of every spectrum, one colour-science call per (wavelengths, conditions)."""
    from gonio_fit.io.readers.spectral import spectra_to_lab

    batches: dict[tuple, list[_Reading]] = {}
    for key, items in groups.items():
        for _, _, r in items:
            if r.spectrum is not None:
                start, step, vals = r.spectrum
                batches.setdefault((start, step, len(vals), *conditions[key]), []).append(r)
    for (start, step, n, illuminant, observer), readings in batches.items():
        wl = start + step * np.arange(n)
        labs = spectra_to_lab(wl, np.array([r.spectrum[2] for r in readings]), illuminant,
                              observer)
        for r, lab in zip(readings, labs, strict=True):
            r.spectrum_lab = lab


def _spectral_check(out: list[Measurement]) -> list[Measurement]:
    """Reported Lab vs the spectra's, every reading of every sample in one call."""
    pairs = [(k, m) for k, m in enumerate(out) if m.spectral_delta_e00 is not None]
    if not pairs:
        return out
    from gonio_fit.colorimetry import delta_e00

    lab = np.concatenate([m.lab for _, m in pairs])
    other = np.concatenate([m.spectral_delta_e00 for _, m in pairs])  # holds the spectra's Lab
    have = np.isfinite(other[:, 0])
    de = np.full(len(lab), np.nan)
    de[have] = delta_e00(lab[have], other[have])
    bounds = np.cumsum([0] + [len(m.lab) for _, m in pairs])
    for (k, m), a, b in zip(pairs, bounds[:-1], bounds[1:], strict=True):
        out[k] = dataclasses.replace(m, spectral_delta_e00=de[a:b])
    return out


def _measurement(file, sample, illumination, items, meta, options, conditions) -> Measurement:
    """One sample at one illumination; ``spectral_delta_e00`` holds the spectra's Lab
    (n, 3) until :func:`_spectral_check` replaces it by the colour difference."""
    where0 = items[0][2].where
    illuminant, observer = conditions
    lo, hi = ASPECULAR_RANGE_DEG
    asp = np.array([r.spec.aspecular for _, _, r in items])
    for (_, _, r), a in zip(items, asp, strict=True):
        if not lo <= a <= hi:
            raise InputError(f"aspecular angle {a:g}° outside [{lo:g}, {hi:g}]", file=file,
                             where=r.spec.where)
    if illumination is not None and not 0 <= illumination <= 90:
        raise InputError(f"illumination angle {illumination:g}° outside [0, 90]", file=file,
                         where=items[0][2].spec.where)
    use_spectra = options.format == "spectral" or all(r.lab is None for _, _, r in items)
    have_spec = [r.spectrum is not None for _, _, r in items]
    spectra_lab = np.array([r.spectrum_lab if r.spectrum_lab is not None else [np.nan] * 3
                            for _, _, r in items])
    spectral_de = None
    if use_spectra:
        missing = [r.where for (_, _, r), h in zip(items, have_spec, strict=True) if not h]
        if missing:
            raise InputError("no ReflectanceSpectrum for this geometry", file=file,
                             where=missing[0])
        lab = spectra_lab
    else:
        lab = np.zeros((len(items), 3))
        for k, (_, _, r) in enumerate(items):
            if r.lab is None:
                raise InputError("no ColorCIELab for this geometry (the object's other "
                                 "geometries have one)", file=file, where=r.where)
            lab[k] = r.lab
        if any(have_spec):
            spectral_de = spectra_lab
    seen: dict[float, int] = {}
    rep = []
    for a in asp.tolist():
        seen[a] = seen.get(a, 0) + 1
        rep.append(seen[a])
    devices = sorted({r.spec.device for _, _, r in items if r.spec.device})
    m = dict(meta)
    if devices:
        m["device"] = ", ".join(devices)
    if any(have_spec):
        m["spectral_conditions"] = f"{illuminant}/{observer}"
    dates: dict[int, str] = {}
    for obj, _, _ in items:
        if id(obj) not in dates:
            el = _find(obj, "CreationDate")
            dates[id(obj)] = (el.text or "").strip() if el is not None else ""
    stamps = tuple(dates[id(obj)] for obj, _, _ in items)
    ids = tuple(obj.get("Id") or "" for obj, _, _ in items)
    return Measurement(
        name=sample, source=file, illumination_deg=illumination, illuminant=illuminant,
        observer=observer, aspecular_deg=asp, lab=lab, replicate=np.array(rep, dtype=np.int64),
        timestamps=stamps, source_rows=tuple(r.where for _, _, r in items),
        location={"file": file, "where": where0}, metadata=m,
        spectral_delta_e00=spectral_de, columns={"cxf_object_id": ids} if any(ids) else {},
    )
