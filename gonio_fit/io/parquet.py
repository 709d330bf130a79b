"""Control points as a Parquet table: one row per sample x channel.

For the tools labs use on archives (pandas, polars, DuckDB): every row holds the
sample's identity (``sample`` index, name, source, illumination, illuminant,
observer, clamp, fit RMS ΔE00), the ``channel`` (L, a, b), its fit (face, flop,
theta_c_deg, A, B, C, rss, status) and the channel's readings (``angles_deg``,
``values``). ``sample_json`` carries the rest of the sample (the document's
optional keys) as JSON, so :func:`load` gives back exactly the samples of
:func:`gonio_fit.io.document.save` (float64 columns hold every float bit for bit).
The file's metadata names the schema of the JSON document and its version.
"""

from __future__ import annotations

import json
import os

from gonio_fit.io import document
from gonio_fit.io.atomic import atomic_path
from gonio_fit.io.errors import InputError

__all__ = ["load", "save"]

_IDENTITY = ("name", "source", "illumination_deg", "illuminant", "observer", "clamp",
             "fit_rms_delta_e00")
_FIT = ("face", "flop", "theta_c_deg", "A", "B", "C", "rss", "status")
_COVERED = {*_IDENTITY, "angles_deg", "lab", "channels"}


def _table(samples):
    import pyarrow as pa

    doc = document.to_dict(samples)
    cols: dict[str, list] = {k: [] for k in ("sample", *_IDENTITY, "channel", *_FIT,
                                             "angles_deg", "values", "sample_json")}
    for i, d in enumerate(doc["samples"]):
        rest = json.dumps({k: v for k, v in d.items() if k not in _COVERED}, allow_nan=False,
                          separators=(",", ":"))
        for j, ch in enumerate(document.CHANNELS):
            cols["sample"].append(i)
            for k in _IDENTITY:
                cols[k].append(d[k])
            cols["channel"].append(ch)
            for k in _FIT:
                cols[k].append(d["channels"][ch][k])
            cols["angles_deg"].append(d["angles_deg"])
            cols["values"].append([row[j] for row in d["lab"]])
            cols["sample_json"].append(rest)
    f64, text = pa.float64(), pa.string()
    types = {"sample": pa.int64(), "illumination_deg": f64, "fit_rms_delta_e00": f64,
             "angles_deg": pa.list_(f64), "values": pa.list_(f64), **dict.fromkeys(_FIT, f64),
             "status": text}
    schema = pa.schema([(k, types.get(k, text)) for k in cols],
                       metadata={"schema": document.SCHEMA, "version": str(document.VERSION)})
    return pa.Table.from_pydict(cols, schema=schema)


def save(path: str | os.PathLike, samples) -> None:
    """Write atomically (a failed run leaves no partial file)."""
    import pyarrow.parquet as pq

    table = _table(list(samples))
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def load(path: str | os.PathLike) -> list[document.Sample]:
    """The samples of a file written by :func:`save` (validated as a document)."""
    import pyarrow.parquet as pq

    file = str(path)
    try:
        rows = pq.read_table(path).to_pylist()
    except Exception as exc:  # noqa: BLE001 - any reader failure is a bad file
        raise InputError(f"not a readable Parquet file ({exc})", file=file) from None
    samples: dict[int, dict] = {}
    for r in rows:
        d = samples.get(r["sample"])
        if d is None:
            d = {**json.loads(r["sample_json"]), **{k: r[k] for k in _IDENTITY},
                 "angles_deg": r["angles_deg"], "channels": {}, "values": {}}
            samples[r["sample"]] = d
        d["channels"][r["channel"]] = {k: r[k] for k in _FIT}
        d["values"][r["channel"]] = r["values"]
    out = []
    for i in sorted(samples):
        d = samples[i]
        v = d.pop("values")
        d["lab"] = [list(t) for t in zip(*(v[c] for c in document.CHANNELS), strict=True)]
        out.append(d)
    return document.from_dict({"schema": document.SCHEMA, "version": document.VERSION,
                               "samples": out}, file)
