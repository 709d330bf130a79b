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

Floats are written as their shortest round-trip text (orjson for the required keys,
:mod:`json` for the rest, orjson there too where it writes the same text), so a loaded
curve reproduces the fitted one bit for bit.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import re
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gonio_fit._gc import gc_paused
from gonio_fit.io.atomic import write_text
from gonio_fit.io.errors import InputError

__all__ = [
    "CHANNELS",
    "DOCUMENT_SUFFIXES",
    "SCHEMA",
    "VERSION",
    "ChannelFit",
    "Sample",
    "dumps",
    "from_dict",
    "join_lines",
    "load",
    "loads",
    "sample_from_fit",
    "sample_line",
    "save",
    "schema",
    "to_dict",
    "utf8_pieces",
]

SCHEMA = "gonio-fit.control-points"
VERSION = 1
#: The files a document is written as: JSON (:func:`save`) and Parquet
#: (:mod:`gonio_fit.io.parquet`, ``gonio fit -o NAME.parquet``). :func:`load` tells
#: them apart by content (Parquet's leading magic bytes), not by name.
DOCUMENT_SUFFIXES = (".json", ".parquet")
_PARQUET_MAGIC = b"PAR1"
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
_SAMPLE_KEY_SET = frozenset(_SAMPLE_KEYS)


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
        from gonio_fit.model import evaluate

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
    between the data and the fitted curve at the measured angles
    (:func:`gonio_fit.colorimetry.delta_e00`).
    """
    from gonio_fit.colorimetry import delta_e00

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
    de = delta_e00(lab, fitted)
    return dataclasses.replace(sample, fit_rms_delta_e00=float(np.sqrt(np.mean(de**2))))


def _channel_dict(ch: ChannelFit) -> dict[str, Any]:
    return {"face": ch.face, "flop": ch.flop, "theta_c_deg": ch.theta_c_deg, "A": ch.A,
            "B": ch.B, "C": ch.C, "rss": ch.rss, "status": ch.status}


def _core(s: Sample) -> dict[str, Any]:
    """The required keys of one sample (:data:`_SAMPLE_KEYS`)."""
    return dict(
        name=s.name, source=s.source, illumination_deg=s.illumination_deg,
        illuminant=s.illuminant, observer=s.observer,
        angles_deg=list(s.angles_deg),
        lab=[list(row) for row in s.lab],
        excluded_angles_deg=list(s.excluded_angles_deg),
        clamp=s.clamp,
        channels={c: _channel_dict(s.channels[c]) for c in CHANNELS},
        fit_rms_delta_e00=s.fit_rms_delta_e00,
    )


def _extra(s: Sample) -> dict[str, Any]:
    """The optional keys (a required key of the same name wins)."""
    return {k: v for k, v in s.extra.items() if k not in _SAMPLE_KEYS}


def to_dict(samples: Iterable[Sample]) -> dict[str, Any]:
    """Plain JSON-ready data (values as stored; :func:`dumps` rejects NaN/inf)."""
    return {"schema": SCHEMA, "version": VERSION,
            "samples": [{**_extra(s), **_core(s)} for s in samples]}


def _non_finite(sample: Sample) -> ValueError:
    return ValueError(f"sample {sample.name!r} holds a non-finite number; a control-point "
                      "document holds finite values only")


_COMPACT = json.JSONEncoder(allow_nan=False, separators=(",", ":"))


def sample_line(sample: Sample) -> str:
    """One sample as compact JSON: the optional keys by :mod:`json` (which refuses NaN and
    inf), the required ones -- 42 floats, nearly all of the document's numbers -- by
    orjson (its float formatting is several times faster; its shortest round-trip
    text reads back to the same float), from the sample's own tuples and channel
    dataclasses, which orjson writes as lists and objects (nothing is copied first).
    orjson writes NaN and inf as ``null``: where that part holds a ``null``, its numbers
    are checked one by one."""
    import orjson

    own = sample.extra
    if own.keys() & _SAMPLE_KEY_SET:
        own = _extra(sample)
    extra = _plain_text(own, orjson)
    if extra is None:
        try:
            extra = _COMPACT.encode(own)
        except ValueError:
            raise _non_finite(sample) from None
    s = sample
    try:
        text = orjson.dumps(dict(
            name=s.name, source=s.source, illumination_deg=s.illumination_deg,
            illuminant=s.illuminant, observer=s.observer, angles_deg=s.angles_deg, lab=s.lab,
            excluded_angles_deg=s.excluded_angles_deg, clamp=s.clamp,
            channels={c: s.channels[c] for c in CHANNELS},
            fit_rms_delta_e00=s.fit_rms_delta_e00)).decode()
    except TypeError:  # a value orjson does not take as is (a numpy scalar, a subclass)
        try:
            text = _COMPACT.encode(_core(sample))
        except ValueError:
            raise _non_finite(sample) from None
    else:
        if "null" in text and not _core_finite(_core(sample)):
            raise _non_finite(sample)
    return text if extra == "{}" else extra[:-1] + "," + text[1:]


_PLAIN = frozenset((str, int, type(None)))


def _plain_text(own: dict[str, Any], orjson) -> str | None:
    """:mod:`json`'s compact text of ``own`` by orjson (several times faster), where the two
    write the same: its values str, int or None, or lists of them (a fitted sample's
    record: kind, replicates, timestamps, source rows; no float, which the two format
    differently, no bool) and the text plain ASCII without escapes or DEL (json writes
    non-ASCII and DEL as \\u escapes, orjson as they are); else None."""
    for v in own.values():
        if type(v) not in _PLAIN and (type(v) is not list or not _PLAIN.issuperset(map(type, v))):
            return None
    try:
        text = orjson.dumps(own)
    except TypeError:  # a key that is not a str, an int past 64 bits
        return None
    return text.decode() if text.isascii() and b"\\" not in text and b"\x7f" not in text \
        else None


def _core_finite(core: dict[str, Any]) -> bool:
    numbers = [core["illumination_deg"], core["fit_rms_delta_e00"], *core["angles_deg"],
               *core["excluded_angles_deg"], *(v for row in core["lab"] for v in row),
               *(ch[k] for ch in core["channels"].values() for k in _CHANNEL_KEYS[:-1])]
    return all(v is None or math.isfinite(v) for v in numbers)


@gc_paused()
def dumps(samples: Iterable[Sample]) -> str:
    """The document as text: one sample per line.

    Compact lines keep the encoders fast (``indent`` would switch json to its pure
    Python encoder, seconds for a 10,000-sample batch) and still diff line by line.
    Floats are written as their shortest round-trip text, so a loaded curve reproduces
    the fitted one bit for bit."""
    import orjson  # noqa: F401 - loaded here, before a fork, not again in each process

    from gonio_fit import _fork

    samples = list(samples)

    def body(lo: int, hi: int) -> str:
        return ",\n".join([sample_line(s) for s in samples[lo:hi]])

    # A big batch written by one process per core (the first error still comes first:
    # a failed child's part is redone here, where it raises).
    n, workers = len(samples), _fork.workers(len(samples), FORK_MIN_SAMPLES)
    bounds = [n * k // workers for k in range(workers + 1)]
    parts = _fork.run_parts(body, list(zip(bounds[:-1], bounds[1:], strict=True)))
    return join_lines([part for part in parts if part])


def join_lines(lines: list[str]) -> str:
    """The document of samples from their lines (:func:`sample_line`; or runs of lines
    joined by ``",\\n"``), as :func:`dumps` writes it."""
    head = json.dumps({"schema": SCHEMA, "version": VERSION})
    # One join of every piece: each + of a 10 MB text, or a join of joins, copies it
    # again (into memory that is new to the process, the costlier part: measured).
    start = head[:-1] + ', "samples": [\n'
    if not lines:
        return start + "]}\n"
    pieces = [",\n"] * (2 * len(lines) + 1)
    pieces[0], pieces[1::2], pieces[-1] = start, lines, "\n]}\n"
    return "".join(pieces)


def utf8_pieces(runs: list[bytes]) -> list[bytes]:
    """The document of samples from runs of their lines (each: lines joined by ``",\\n"``,
    in UTF-8), as pieces to write one after the other: ``b"".join(pieces)`` is
    ``join_lines(lines).encode()``, with none of the runs copied."""
    runs = [run for run in runs if run]
    if not runs:
        return [join_lines([]).encode()]
    start, end = join_lines(["\0"]).encode().split(b"\0")
    pieces = [b",\n"] * (2 * len(runs) + 1)
    pieces[0], pieces[1::2], pieces[-1] = start, runs, end
    return pieces


#: Samples per process from which a document is written by several processes (below it
#: a fork costs more than it saves)
FORK_MIN_SAMPLES = 2048


def save(path: str | os.PathLike, samples: Iterable[Sample]) -> None:
    """Write atomically (a failed run leaves no partial file)."""
    write_text(path, dumps(list(samples)))


SCHEMA_FILE = "gonio-fit.control-points.v1.schema.json"

#: Deeper JSON than this is refused before Python's parser recurses into it.
MAX_DEPTH = 64


def schema() -> dict[str, Any]:
    """The JSON Schema of the document (``docs/schema/`` in the source tree, installed
    as ``gonio_fit.schema``)."""
    return json.loads(_schema_text())


def _schema_text() -> str:
    from importlib.resources import files

    return files("gonio_fit.schema").joinpath(SCHEMA_FILE).read_text("utf-8")


@functools.cache
def _fast_validator():
    """The verdict: jsonschema-rs (compiled; 10,000 samples in about a second, where the
    pure-Python validator takes minutes -- measured)."""
    import jsonschema_rs

    return jsonschema_rs.validator_for(json.loads(_schema_text()))


@functools.cache
def _text_validator():
    """The same compiled validator, for JSON text (no Python objects converted)."""
    import jsonschema_rs

    return jsonschema_rs.JsonTextValidator(json.loads(_schema_text()))


@functools.cache
def _validator():
    """The message: the reference :mod:`jsonschema` validator, run only on a document
    that failed (its errors carry the key path and the schema keyword)."""
    import jsonschema

    base = jsonschema.Draft202012Validator
    # JSON numbers are finite here: NaN, Infinity and overflowing literals (1e400) are
    # not numbers of the document, so they fail "type" at their key.
    checker = base.TYPE_CHECKER.redefine_many({
        "number": lambda _, v: _finite_number(v),
        "integer": lambda _, v: _finite_number(v) and float(v).is_integer(),
    })
    return jsonschema.validators.extend(base, type_checker=checker)(json.loads(_schema_text()))


def _finite_number(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return True
    return isinstance(value, float) and math.isfinite(value)


def key_path(parts: Iterable[str | int]) -> str:
    """``samples[2].channels.L.face`` from ``("samples", 2, "channels", "L", "face")``."""
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "$"


def _short(value: Any) -> str:
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, float) and not math.isfinite(value):
        return "a number too large for a float" if math.isinf(value) else "NaN"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**15:
        return f"a {len(str(abs(value)))}-digit integer"
    text = json.dumps(value, allow_nan=True)
    return text if len(text) <= 40 else text[:37] + "..."


_TYPE_NAMES = {"number": "a finite number", "integer": "an integer", "string": "a string",
               "array": "a list", "object": "an object", "null": "null"}


def _schema_message(error) -> tuple[str, str]:
    """(message, key path) of one jsonschema error."""
    path = list(error.absolute_path)
    kind, expected, value = error.validator, error.validator_value, error.instance
    if kind == "required":
        missing = next(k for k in expected if k not in value)
        return f"missing key {missing!r}", key_path([*path, missing])
    if kind == "type":
        names = [expected] if isinstance(expected, str) else expected
        want = " or ".join(_TYPE_NAMES.get(t, t) for t in names)
        return f"expected {want}, got {_short(value)}", key_path(path)
    if kind in ("minimum", "maximum"):
        side = "at least" if kind == "minimum" else "at most"
        return f"{_short(value)} is out of range (expected {side} {expected!r})", key_path(path)
    if kind == "const":
        return f"expected {expected!r}, got {_short(value)}", key_path(path)
    if kind == "enum":
        return (f"expected one of {', '.join(map(repr, expected))}, got {_short(value)}",
                key_path(path))
    if kind in ("minItems", "maxItems"):
        return f"expected {expected} items, got {len(value)}", key_path(path)
    if kind in ("minLength", "maxLength"):
        side = "at least" if kind == "minLength" else "at most"
        return f"expected {side} {expected} characters, got {len(value)}", key_path(path)
    return error.message[:200], key_path(path)


def from_dict(doc: Any, file: str = "<document>", *, text: str | None = None) -> list[Sample]:
    """Validate (JSON Schema, :func:`schema`) and load a parsed document.

    ``text``: the JSON text ``doc`` was parsed from, which the compiled validator reads
    directly (twice as fast as converting the parsed objects, measured at 10,000
    samples). Errors are :class:`InputError` naming the file and the key path
    (``samples[2].channels.L.face``)."""
    if not isinstance(doc, dict):
        raise InputError("not a control-point document (expected a JSON object)", file=file,
                         where="$")
    if doc.get("schema") != SCHEMA:
        raise InputError(f"unknown schema {_short(doc.get('schema'))} (expected {SCHEMA!r})",
                         file=file, where="schema")
    if doc.get("version") != VERSION or isinstance(doc.get("version"), bool):
        raise InputError(f"unsupported version {_short(doc.get('version'))} (this gonio-fit "
                         f"reads {VERSION})", file=file, where="version")
    try:
        valid = (_text_validator().is_valid(text) if text is not None
                 else _fast_validator().is_valid(doc))
    except (ValueError, OverflowError, RecursionError):  # what it cannot convert
        valid = False
    if not valid:
        error = next(_validator().iter_errors(doc), None)
        if error is not None:
            message, where = _schema_message(error)
        else:  # the two validators disagree: say what the compiled one found
            rs_error = next(_fast_validator().iter_errors(doc))
            message, where = rs_error.message[:200], key_path(rs_error.instance_path)
        raise InputError(message, file=file, where=where)
    out = []
    for i, d in enumerate(doc["samples"]):
        if len(d["angles_deg"]) != len(d["lab"]):
            raise InputError(
                f"{len(d['lab'])} readings for {len(d['angles_deg'])} angles in 'angles_deg'",
                file=file, where=f"samples[{i}].lab")
        ch = d["channels"]
        channels = {c: _channel_fit(ch[c]) for c in CHANNELS}
        out.append(Sample(
            name=d["name"], source=d["source"],
            illumination_deg=_float_or_none(d["illumination_deg"]),
            illuminant=d["illuminant"], observer=d["observer"],
            angles_deg=tuple(map(float, d["angles_deg"])),
            lab=tuple((float(r[0]), float(r[1]), float(r[2])) for r in d["lab"]),
            excluded_angles_deg=tuple(map(float, d["excluded_angles_deg"])),
            clamp=d["clamp"], channels=channels,
            fit_rms_delta_e00=_float_or_none(d["fit_rms_delta_e00"]),
            extra={k: v for k, v in d.items() if k not in _SAMPLE_KEYS},
        ))
    return out


def _channel_fit(c: dict[str, Any]) -> ChannelFit:
    return ChannelFit(float(c["face"]), float(c["flop"]), float(c["theta_c_deg"]), float(c["A"]),
                      float(c["B"]), float(c["C"]), float(c["rss"]), str(c.get("status", "ok")))


def _float_or_none(value: Any) -> float | None:
    return None if value is None else float(value)


@gc_paused()
def loads(text: str, file: str = "<document>") -> list[Sample]:
    """Parse and validate a document's text (a leading UTF-8 byte-order mark is allowed).

    orjson parses (several times faster than :mod:`json`) and refuses by itself what no
    document may hold: NaN, numbers that overflow to inf, lone UTF-16 surrogates. Text
    it refuses is parsed again by :func:`_parse_located`, which names the key or the
    line and column."""
    import orjson

    text = text.removeprefix("\ufeff")
    try:
        doc = orjson.loads(text)
    except orjson.JSONDecodeError:
        return from_dict(_parse_located(text, file), file)
    return from_dict(doc, file, text=text)


def _parse_located(text: str, file: str) -> Any:
    """:mod:`json`'s parse, every refusal an InputError with a location."""
    constants: list[str] = []
    try:
        doc = json.loads(text, parse_constant=lambda name: constants.append(name) or float(name))
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON: {exc.msg}", file=file, line=exc.lineno,
                         column=exc.colno) from None
    except RecursionError:
        line, column = _line_column(text, _too_deep_at(text))
        raise InputError(f"JSON nested more than {MAX_DEPTH} levels deep", file=file,
                         line=line, column=column) from None
    except ValueError as exc:  # an integer longer than sys.get_int_max_str_digits()
        match = re.search(rf"\d{{{sys.get_int_max_str_digits() + 1},}}", text)
        line, column = _line_column(text, match.start() if match else 0)
        raise InputError(f"invalid JSON: {str(exc).split(';')[0]}", file=file, line=line,
                         column=column) from None
    if constants or _SUSPICIOUS.search(text):
        # NaN, an overflowed 1e400 or a lone UTF-16 surrogate: no document may hold
        # them, in any key (it could not be written back).
        found = _unwritable_value(doc)
        if found is not None:
            raise InputError(found[1], file=file, where=found[0])
    return doc


# A 3-digit exponent, a 300-digit run of digits, or a \\uD800-\\uDFFF escape.
_SUSPICIOUS = re.compile(r"[eE]\+?0*[1-9]\d\d|\d{300}|\\u[dD][89abAB]|\\u[dD][c-fC-F]")


def _unwritable_value(value: Any) -> tuple[str, str] | None:
    """(key path, what) of the first value :func:`dumps` could not write, or None."""
    stack: list[tuple[Any, tuple]] = [(value, ())]
    while stack:
        v, p = stack.pop()
        if isinstance(v, dict):
            for k in v:
                if not _encodable(k):
                    return key_path(p), f"a key holds an unpaired \\u surrogate: {k!r}"
            stack.extend((item, (*p, k)) for k, item in reversed(v.items()))
        elif isinstance(v, list):
            stack.extend((item, (*p, i)) for i, item in reversed(list(enumerate(v))))
        elif isinstance(v, float) and not math.isfinite(v):
            return key_path(p), f"expected a finite number, got {_short(v)}"
        elif isinstance(v, str) and not _encodable(v):
            return key_path(p), "an unpaired \\u surrogate escape (not Unicode text)"
    return None


def _encodable(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


_TOKENS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def _too_deep_at(text: str) -> int:
    """Offset of the first bracket deeper than :data:`MAX_DEPTH` (strings skipped)."""
    depth = 0
    for m in _TOKENS.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                return m.start()
        elif c in "]}":
            depth -= 1
    return 0


def _line_column(text: str, offset: int) -> tuple[int, int]:
    line = text.count("\n", 0, offset) + 1
    return line, offset - (text.rfind("\n", 0, offset) + 1) + 1


def load(path: str | os.PathLike) -> list[Sample]:
    """The samples of a document written as JSON or as Parquet (:data:`DOCUMENT_SUFFIXES`)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=str(p)) from None
    if data.startswith(_PARQUET_MAGIC):
        from gonio_fit.io import parquet

        return parquet.load(p)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[:exc.start].decode("utf-8")
        line, column = _line_column(before, len(before))
        raise InputError("not UTF-8 text", file=str(p), line=line, column=column) from None
    if not text.strip():
        raise InputError("empty file (expected a control-point document)", file=str(p),
                         line=1, column=1)
    return loads(text, str(p))
