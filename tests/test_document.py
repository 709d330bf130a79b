"""The control-point document (gonio_fit.io.document): its JSON Schema, located errors,
and atomic writes (gonio_fit.io.atomic). The command-line promises are tested through
the real process in test_cli_process.py."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from importlib.resources import files
from pathlib import Path

import jsonschema
import pytest
from test_cli_process import BAD_DOCUMENTS, BASE, _mutate, _set, _text

from gonio_fit.io import atomic, document
from gonio_fit.io.errors import InputError

ROOT = Path(__file__).resolve().parent.parent


def test_schema_is_a_valid_draft_2020_12_schema_and_installed():
    jsonschema.Draft202012Validator.check_schema(document.schema())
    installed = files("gonio_fit.schema").joinpath(document.SCHEMA_FILE).read_bytes()
    assert installed == (ROOT / "docs" / "schema" / document.SCHEMA_FILE).read_bytes()


def test_written_documents_validate_and_round_trip(design_document):
    doc = json.loads(design_document.read_text())
    jsonschema.Draft202012Validator(document.schema()).validate(doc)
    samples = document.load(design_document)
    assert document.dumps(samples) == design_document.read_text()
    assert samples[0].extra["gloss_gu"] == 88.0


def test_hand_written_base_document_loads():
    samples = document.loads(_text(BASE), "base.json")
    assert [s.name for s in samples] == ["Blue Metallic", 'Silver, "new"']
    assert samples[0].channels["L"].face == 90.0
    assert samples[0].excluded_angles_deg == (-15.0,)


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + _text(BASE).encode())
    assert len(document.load(path)) == 2


@pytest.mark.parametrize(("mutation", "where"), [
    (lambda d: _set(d, ["samples", 0, "excluded_angles_deg"], 7), "samples[0].excluded_angles_deg"),
    (lambda d: _set(d, ["samples", 0, "excluded_angles_deg"], None),
     "samples[0].excluded_angles_deg"),
    (lambda d: _set(d, ["samples", 0, "channels", "L", "face"], 1e308),
     "samples[0].channels.L.face"),
    (lambda d: _set(d, ["samples", 1, "replicate"], [1, 1e300, 1, 1, 1]),
     "samples[1].replicate[1]"),
    (lambda d: _set(d, ["samples", 0, "channels", "b", "A"], 10**400), "samples[0].channels.b.A"),
    (lambda d: _set(d, ["samples", 1, "angles_deg", 4], "110"), "samples[1].angles_deg[4]"),
    (lambda d: _set(d, ["samples", 1, "lab"], [[1.0, 2.0, 3.0]]), "samples[1].lab"),
    (lambda d: _set(d, ["samples", 0, "kind"], "guessed"), "samples[0].kind"),
])
def test_errors_name_the_key_path(mutation, where):
    with pytest.raises(InputError) as info:
        document.loads(_text(mutation(BASE)), "doc.json")
    assert info.value.where == where
    assert str(info.value).startswith(f"doc.json [{where}]: ")
    assert len(str(info.value)) < 200


def test_every_bad_document_is_located():
    for name, text in BAD_DOCUMENTS.items():
        if name == "unknown illuminant":  # valid JSON and schema; refused by the exporter
            document.loads(text, "doc.json")
            continue
        with pytest.raises(InputError) as info:
            document.loads(text, "doc.json")
        error = info.value
        assert error.file == "doc.json", name
        assert error.where or error.line, f"{name}: no location in {error}"
        assert "\n" not in str(error) and len(str(error)) < 300, name


def test_deep_nesting_points_at_the_line_and_column():
    text = '{\n  "schema": ' + "[" * 100_000 + "]" * 100_000 + "}"
    with pytest.raises(InputError) as info:
        document.loads(text, "deep.json")
    assert (info.value.line, info.value.column) == (2, 13 + document.MAX_DEPTH - 1)


def test_compiled_and_reference_validators_agree():
    """jsonschema-rs gives the verdict, jsonschema the message: over 300 mutated
    documents they agree on which are valid."""
    reference = document._validator()
    fast = document._fast_validator()
    rng = random.Random(7)
    agreed = valid = 0
    for _ in range(300):
        try:
            doc = json.loads(_mutate(rng).decode("utf-8"))
        except (ValueError, UnicodeDecodeError):
            continue
        try:
            verdict = fast.is_valid(doc)
        except (ValueError, OverflowError):
            verdict = False
        assert verdict == reference.is_valid(doc), _text(doc)[:300]
        agreed += 1
        valid += verdict
    assert agreed > 150 and 0 < valid < agreed


# ---------------------------------------------------------------------- atomic writes


def _temps(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if atomic.TEMP_MARK in p.name]


def test_atomic_write_leaves_only_the_target(tmp_path):
    atomic.write_text(tmp_path / "a.json", "{}")
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]
    with pytest.raises(RuntimeError), atomic.atomic_path(tmp_path / "b.png") as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("writer failed")
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_an_interrupt_swallowed_elsewhere_still_stops_the_commit(tmp_path, monkeypatch):
    monkeypatch.setattr(atomic, "_interrupts", [])
    atomic.note_interrupt("SIGINT")
    with pytest.raises(KeyboardInterrupt):
        atomic.write_text(tmp_path / "late.csv", "x\n")
    assert list(tmp_path.iterdir()) == []


def test_stale_temporary_files_of_dead_processes_are_swept(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".out.csv{atomic.TEMP_MARK}{dead.pid}-abc.csv"
    mine = tmp_path / f".out.csv{atomic.TEMP_MARK}{os.getpid()}-def.csv"
    unrelated = tmp_path / ".hidden"
    for p in (stale, mine, unrelated):
        p.write_text("x")
    assert atomic.sweep_stale(tmp_path) == [stale]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, unrelated.name])


def test_exit_cleanup_removes_live_temporary_files(tmp_path):
    with atomic.atomic_path(tmp_path / "x.bin") as tmp:
        tmp.write_bytes(b"1")
        atomic._cleanup_live()  # what atexit runs if the interpreter ends here
        assert not tmp.exists()
        tmp.write_bytes(b"2")  # the writer carries on; the commit still works
    assert (tmp_path / "x.bin").read_bytes() == b"2"


def test_records_built_in_bulk_equal_and_stay_frozen():
    import dataclasses

    import numpy as np

    from gonio_fit._records import build
    from gonio_fit.io.document import ChannelFit, Sample
    from gonio_fit.io.readers import Measurement

    ch = dict(face=60.0, flop=4.0, theta_c_deg=90.0, A=1.0, B=-2.0, C=60.0, rss=0.1,
              status="ok")
    sample = dict(name="x", source="f.csv", illumination_deg=45.0, illuminant="D65",
                  observer="10", angles_deg=(15.0, 45.0, 110.0), lab=((1.0, 2.0, 3.0),) * 3,
                  excluded_angles_deg=(), clamp="per-channel",
                  channels={c: ChannelFit(**ch) for c in "Lab"}, fit_rms_delta_e00=0.2,
                  extra={"kind": "measured"})
    angles = np.array([15.0, 45.0, 110.0])
    measurement = dict(name="x", source="f.csv", illumination_deg=45.0, illuminant="D65",
                       observer="10", aspecular_deg=angles, lab=np.ones((3, 3)),
                       replicate=np.ones(3, int), timestamps=("",) * 3,
                       source_rows=("line 2", "line 3", "line 4"), location={"line": 2},
                       metadata={}, spectral_delta_e00=None, texture={}, columns={})
    for cls, fields in ((ChannelFit, ch), (Sample, sample), (Measurement, measurement)):
        assert set(fields) == {f.name for f in dataclasses.fields(cls)}
        made, built = cls(**fields), build(cls, fields)
        assert vars(made) == vars(built) and list(vars(made)) == list(vars(built))
        with pytest.raises(dataclasses.FrozenInstanceError):
            built.name = "y"
    assert build(ChannelFit, ch) == ChannelFit(**ch)
    assert build(Sample, sample) == Sample(**sample)


def test_optional_keys_by_orjson_only_where_json_writes_the_same_text():
    import orjson

    strings = [chr(c) for c in range(160)] + ["é", "Δ", "\u2028", "😀", 'a"b', "a\\b", "", "line 2"]
    values = [*strings, 0, -7, 2**63 - 1, 2**63, 2**64, -(2**63) - 1, True, False, None, 1.5,
              1e16, 1e-5, float("nan"), [1, "x", None], [1, 2.0], [True], ["é"], ["a\x7f"],
              {"a": 1}, (1, 2), []]
    plain = 0
    for v in values:
        for own in ({"k": v}, {"kind": "measured", "v": v, "n": [3, v]}, {v: 1} if isinstance(
                v, (str, int, type(None))) else {"w": v}):
            got = document._plain_text(own, orjson)
            if got is not None:
                plain += 1
                assert got == document._COMPACT.encode(own), own
    assert plain > 200
    record = {"kind": "measured", "replicate": [1, 1, 2], "timestamps": [None, "2024-01-02"],
              "source_rows": ["line 2", "line 3"], "negative": "exclude"}
    assert document._plain_text(record, orjson) == document._COMPACT.encode(record)
