"""The control-point document: schema ``gonio-fit.control-points``, version 1.

The file that lab staff produce (``gonio fit -o``), that QC checks read
(``gonio check``), that renderers and the viewer load, and that the viewer saves
designs in. Minimum contract per sample (extra keys are kept and welcome)::

    {"schema": "gonio-fit.control-points", "version": 1, "samples": [
      {"name", "source", "illumination_deg", "illuminant", "observer",
       "angles_deg": [...], "lab": [[L, a, b], ...]   (same order as angles_deg),
       "excluded_angles_deg": [...], "clamp",
       "channels": {"L": {"face", "flop", "theta_c_deg", "A", "B", "C", "rss", "status"},
                    "a": {...}, "b": {...}},
       "fit_rms_delta_e00"}]}

Optional keys used by the toolkit: ``"kind"`` (``"measured"`` or ``"designed"``),
``"gloss_gu"`` (60° gloss units), ``"bands"``, ``"intervals"``, ``"replicates"``.

Floats are written by :mod:`json` with Python's shortest round-trip repr, so a
loaded curve reproduces the fitted one bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gonio_fit.io.atomic import write_text
from gonio_fit.io.errors import InputError
from gonio_fit.model import evaluate

__all__ = [
    "CHANNELS",
    "SCHEMA",
    "VERSION",
    "ChannelFit",
    "Sample",
    "dumps",
    "from_dict",
    "load",
    "loads",
    "sample_from_fit",
    "save",
    "to_dict",
]

SCHEMA = "gonio-fit.control-points"
VERSION = 1
CHANNELS = ("L", "a", "b")
_CHANNEL_KEYS = ("face", "flop", "theta_c_deg", "A", "B", "C", "rss", "status")
_SAMPLE_KEYS = (
    "name",
    "source",
    "illumination_deg",
    "illuminant",
    "observer",
    "angles_deg",
    "lab",
    "excluded_angles_deg",
    "clamp",
    "channels",
    "fit_rms_delta_e00",
)


@dataclasses.dataclass(frozen=True)
class ChannelFit:
    """The fitted clamped quadratic of one channel (both control points and coefficients)."""

    face: float
    flop: float
    theta_c_deg: float
    A: float
    B: float
    C: float
    rss: float
    status: str


@dataclasses.dataclass(frozen=True)
class Sample:
    """One fitted (or designed) colour: data points, control points, metadata."""

    name: str
    source: str
    illumination_deg: float | None
    illuminant: str
    observer: str
    angles_deg: tuple[float, ...]
    lab: tuple[tuple[float, float, float], ...]
    excluded_angles_deg: tuple[float, ...]
    clamp: str
    channels: Mapping[str, ChannelFit]
    fit_rms_delta_e00: float | None
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def kind(self) -> str:
        return str(self.extra.get("kind", "measured"))

    def control_points(self) -> np.ndarray:
        """(3, 3) array: rows L, a, b; columns face, flop, theta_c_deg."""
        return np.array(
            [[self.channels[c].face, self.channels[c].flop, self.channels[c].theta_c_deg]
             for c in CHANNELS]
        )

    def evaluate(self, angles_deg) -> np.ndarray:
        """The fitted L*, a*, b* at ``angles_deg``: shape (..., 3)."""
        cp = self.control_points()
        theta = np.asarray(angles_deg, dtype=float)[..., None]
        return np.asarray(evaluate(theta, cp[:, 0], cp[:, 1], cp[:, 2]))


def sample_from_fit(
    *,
    name: str,
    angles_deg: Iterable[float],
    lab: np.ndarray,
    fit_result,
    source: str = "",
    illumination_deg: float | None = None,
    illuminant: str = "D65",
    observer: str = "10",
    excluded_angles_deg: Iterable[float] = (),
    **extra: Any,
) -> Sample:
    """Build a :class:`Sample` from data and a 3-channel ``FitResult`` (shape (3,)).

    ``lab`` has shape (n, 3). ``fit_rms_delta_e00`` is the RMS CIEDE2000 difference
    between the data and the fitted curve at the measured angles (colour-science).
    """
    import colour

    angles = tuple(float(a) for a in angles_deg)
    lab = np.asarray(lab, dtype=float).reshape(len(angles), 3)
    channels = {}
    for k, c in enumerate(CHANNELS):
        r = fit_result[k] if fit_result.shape else fit_result
        channels[c] = ChannelFit(
            face=float(r.face), flop=float(r.flop), theta_c_deg=float(r.theta_c_deg),
            A=float(r.A), B=float(r.B), C=float(r.C), rss=float(r.rss), status=str(r.status),
        )
    sample = Sample(
        name=str(name), source=str(source),
        illumination_deg=None if illumination_deg is None else float(illumination_deg),
        illuminant=str(illuminant), observer=str(observer), angles_deg=angles,
        lab=tuple(tuple(float(v) for v in row) for row in lab),
        excluded_angles_deg=tuple(float(a) for a in excluded_angles_deg),
        clamp=str(fit_result.clamp), channels=channels, fit_rms_delta_e00=None, extra=dict(extra),
    )
    fitted = sample.evaluate(np.array(angles))
    de = np.asarray(colour.delta_E(lab, fitted, method="CIE 2000"))
    return dataclasses.replace(sample, fit_rms_delta_e00=float(np.sqrt(np.mean(de**2))))


def _channel_dict(ch: ChannelFit) -> dict[str, Any]:
    return {"face": ch.face, "flop": ch.flop, "theta_c_deg": ch.theta_c_deg, "A": ch.A,
            "B": ch.B, "C": ch.C, "rss": ch.rss, "status": ch.status}


def to_dict(samples: Iterable[Sample]) -> dict[str, Any]:
    """Plain JSON-ready data (values as stored; :func:`dumps` rejects NaN/inf)."""
    out = []
    for s in samples:
        d: dict[str, Any] = dict(s.extra)
        d.update(
            name=s.name, source=s.source, illumination_deg=s.illumination_deg,
            illuminant=s.illuminant, observer=s.observer,
            angles_deg=list(s.angles_deg),
            lab=[list(row) for row in s.lab],
            excluded_angles_deg=list(s.excluded_angles_deg),
            clamp=s.clamp,
            channels={c: _channel_dict(s.channels[c]) for c in CHANNELS},
            fit_rms_delta_e00=s.fit_rms_delta_e00,
        )
        out.append(d)
    return {"schema": SCHEMA, "version": VERSION, "samples": out}


def _sample_line(sample: dict[str, Any]) -> str:
    try:
        return json.dumps(sample, allow_nan=False, separators=(",", ":"))
    except ValueError:
        raise ValueError(
            f"sample {sample.get('name')!r} holds a non-finite number; a control-point "
            "document holds finite values only"
        ) from None


def dumps(samples: Iterable[Sample]) -> str:
    """The document as text: one sample per line.

    Compact lines keep json's fast C encoder (``indent`` would switch to the pure
    Python one, seconds for a 10,000-sample batch) and still diff line by line."""
    doc = to_dict(samples)
    head = json.dumps({k: v for k, v in doc.items() if k != "samples"}, allow_nan=False)
    lines = [_sample_line(s) for s in doc["samples"]]
    body = ",\n".join(lines)
    return head[:-1] + ', "samples": [\n' + body + ("\n" if lines else "") + "]}\n"


def save(path: str | os.PathLike, samples: Iterable[Sample]) -> None:
    """Write atomically (a failed run leaves no partial file)."""
    write_text(path, dumps(list(samples)))


def _number(value: Any, file: str, key: str, *, allow_none: bool = False) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"expected a number, got {value!r}", file=file, where=key)
    if not math.isfinite(value):
        raise InputError(f"non-finite number {value!r}", file=file, where=key)
    return float(value)


def from_dict(doc: Any, file: str = "<document>") -> list[Sample]:
    """Validate and load a parsed document; errors name the file and the key."""
    if not isinstance(doc, dict):
        raise InputError("not a control-point document (expected a JSON object)", file=file)
    if doc.get("schema") != SCHEMA:
        raise InputError(
            f"unknown schema {doc.get('schema')!r} (expected {SCHEMA!r})", file=file, where="schema"
        )
    if doc.get("version") != VERSION:
        raise InputError(
            f"unsupported version {doc.get('version')!r} (this gonio-fit reads {VERSION})",
            file=file, where="version",
        )
    samples = doc.get("samples")
    if not isinstance(samples, list):
        raise InputError("missing list 'samples'", file=file, where="samples")
    out = []
    for i, d in enumerate(samples):
        at = f"samples[{i}]"
        if not isinstance(d, dict):
            raise InputError("expected an object", file=file, where=at)
        for key in _SAMPLE_KEYS:
            if key not in d:
                raise InputError(f"missing key {key!r}", file=file, where=f"{at}.{key}")
        chans = d["channels"]
        if not isinstance(chans, dict):
            raise InputError("expected an object", file=file, where=f"{at}.channels")
        channels = {}
        for c in CHANNELS:
            if c not in chans or not isinstance(chans[c], dict):
                raise InputError(f"missing channel {c!r}", file=file, where=f"{at}.channels.{c}")
            ch = chans[c]
            vals = {}
            for k in _CHANNEL_KEYS[:-1]:
                if k not in ch:
                    raise InputError(
                        f"missing key {k!r}", file=file, where=f"{at}.channels.{c}.{k}"
                    )
                vals[k] = _number(ch[k], file, f"{at}.channels.{c}.{k}")
            channels[c] = ChannelFit(**vals, status=str(ch.get("status", "ok")))
        angles = d["angles_deg"]
        lab = d["lab"]
        if not isinstance(angles, list) or not isinstance(lab, list) or len(angles) != len(lab):
            raise InputError(
                "'angles_deg' and 'lab' must be lists of the same length", file=file,
                where=f"{at}.lab",
            )
        rows = []
        for j, row in enumerate(lab):
            if not isinstance(row, list) or len(row) != 3:
                raise InputError("expected [L, a, b]", file=file, where=f"{at}.lab[{j}]")
            rows.append(tuple(_number(v, file, f"{at}.lab[{j}]") for v in row))
        extra = {k: v for k, v in d.items() if k not in _SAMPLE_KEYS}
        out.append(
            Sample(
                name=str(d["name"]), source=str(d["source"]),
                illumination_deg=_number(d["illumination_deg"], file, f"{at}.illumination_deg",
                                         allow_none=True),
                illuminant=str(d["illuminant"]), observer=str(d["observer"]),
                angles_deg=tuple(_number(a, file, f"{at}.angles_deg[{j}]")
                                 for j, a in enumerate(angles)),
                lab=tuple(rows),
                excluded_angles_deg=tuple(
                    _number(a, file, f"{at}.excluded_angles_deg") for a in d["excluded_angles_deg"]
                ),
                clamp=str(d["clamp"]), channels=channels,
                fit_rms_delta_e00=_number(d["fit_rms_delta_e00"], file, f"{at}.fit_rms_delta_e00",
                                          allow_none=True),
                extra=extra,
            )
        )
    return out


def loads(text: str, file: str = "<document>") -> list[Sample]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON: {exc.msg}", file=file, line=exc.lineno,
                         column=exc.colno) from None
    return from_dict(doc, file)


def load(path: str | os.PathLike) -> list[Sample]:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", file=str(p)) from None
    return loads(text, str(p))
