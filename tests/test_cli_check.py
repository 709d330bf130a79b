"""``gonio check`` and ``gonio export`` end to end: exit codes, JSON envelope, report
pages, library files through the lab pipeline, bad input."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import pytest
from gonio_fit.cli.main import app
from typer.testing import CliRunner

from gonio_fit.io import document
from gonio_fit.qc import bundled_library
from gonio_fit.testing import samples

runner = CliRunner()


@pytest.fixture(scope="module")
def controls(tmp_path_factory):
    """The bundled panels under both illuminations, as `gonio fit -o` would write them."""
    path = tmp_path_factory.mktemp("check") / "controls.json"
    document.save(path, bundled_library())
    return path


@pytest.fixture(scope="module")
def controls45(tmp_path_factory):
    """The bundled panels under 45° illumination only."""
    path = tmp_path_factory.mktemp("check45") / "controls.json"
    document.save(path, [s for s in bundled_library() if s.illumination_deg == 45.0])
    return path


@pytest.fixture(scope="module")
def passing(tmp_path_factory):
    """A batch of Green-Purple Shift a little off, and the standard in its own file."""
    std = next(s for s in bundled_library() if s.name == "Green-Purple Shift")
    d = tmp_path_factory.mktemp("pass")
    document.save(d / "standard.json", [std])
    ch = dict(std.channels)
    ch["L"] = dataclasses.replace(ch["L"], face=ch["L"].face + 0.3, C=ch["L"].C + 0.3)
    document.save(d / "batch.json", [dataclasses.replace(std, name="batch 7", channels=ch)])
    return d


def _json(result):
    assert result.stdout, result.output
    return json.loads(result.stdout)


def test_check_bundled_against_standard_json(controls):
    result = runner.invoke(app, ["check", str(controls), "--standard", "Blue Metallic",
                                 "--demo-library", "--json"])
    # The other panels are far from the Blue standard: some fail -> exit 1.
    assert result.exit_code == 1, result.output
    doc = _json(result)
    assert doc["schema"] == "gonio-fit.check" and doc["version"] == 1
    assert doc["standard"]["name"] == "Blue Metallic"
    assert doc["standard"]["illuminations_deg"] == [45.0, 15.0]
    assert doc["libraries"] == [{"label": "demo library", "paints": 14}]
    assert "RMS CIEDE2000" in doc["nearest_difference"]
    by_key = {(s["name"], s["illumination_deg"]): s for s in doc["samples"]}
    assert list(by_key) == [(p.name, ill) for ill in (45.0, 15.0) for p in samples.PANELS]
    # The standard passes against itself under both illuminations, at its own angles.
    for ill, angles in ((45.0, [15.0, 25.0, 45.0, 75.0, 110.0]), (15.0, [15.0, 45.0, 80.0])):
        blue = by_key[("Blue Metallic", ill)]
        assert blue["is_standard"] is True
        assert [p["angle_deg"] for p in blue["per_angle"]] == angles
        assert all(p["delta_e00"] == 0.0 and p["pass"] and p["illumination_deg"] == ill
                   for p in blue["per_angle"])
        assert blue["nearest"][0]["difference"] == 0.0
        assert blue["nearest"][0]["library"] == "demo library"
        assert blue["nearest"][0]["illumination_deg"] == ill
        assert blue["verdict"] == "pass", blue["reasons"]
    blue = by_key[("Blue Metallic", 45.0)]
    assert set(blue["per_angle"][0]) >= {"angle_deg", "delta_e00", "dL", "dC", "dH", "pass"}
    assert blue["flop_index"] == pytest.approx(19.56, abs=0.01)
    assert all(a["inside"] for a in blue["in_object_colour_solid"] if a["counts"])
    silver = by_key[("Silver Metallic", 15.0)]
    assert not any(p["pass"] for p in silver["per_angle"]) and silver["verdict"] == "fail"
    assert any("(15° illumination, D65/10°)" in r for r in silver["reasons"])
    assert doc["summary"]["fail"] == 12  # every panel but the standard itself


def test_check_sample_without_a_standard_curve_of_its_illumination(controls, controls45):
    result = runner.invoke(app, ["check", str(controls), "--standard",
                                 f"{controls45}#Blue Metallic", "--json"])
    doc = _json(result)
    blue15 = next(s for s in doc["samples"]
                  if s["name"] == "Blue Metallic" and s["illumination_deg"] == 15.0)
    assert blue15["per_angle"] == [] and blue15["verdict"] == "warn"
    assert any("no curve of the standard 'Blue Metallic' under 15° illumination" in r
               for r in blue15["reasons"])
    # no library given: reachability is not checked, and nobody is called unreachable
    assert all(s["nearest"] == [] for s in doc["samples"])
    assert not any("unreachable" in r for s in doc["samples"] for r in s["reasons"])


def test_check_passing_batch_exit_0_and_report(passing, tmp_path):
    report = tmp_path / "report"
    result = runner.invoke(app, ["check", str(passing / "batch.json"), "--standard",
                                 str(passing / "standard.json"), "--report", str(report),
                                 "--tolerance", "15:1.5,45:1.0,110:1.5", "--demo-library",
                                 "--json"])
    assert result.exit_code == 0, result.output
    doc = _json(result)
    (sample,) = doc["samples"]
    assert sample["verdict"] == "pass" and sample["reasons"] == []
    assert doc["tolerance_delta_e00"] == [[15.0, 1.5], [45.0, 1.0], [110.0, 1.5]]
    assert sample["nearest"][0]["name"] == "Green-Purple Shift"
    pages = sorted(p.name for p in report.iterdir())
    assert pages == ["batch_7_45_illum.png"]
    assert (report / "batch_7_45_illum.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_check_tight_tolerance_fails_exit_1(passing):
    result = runner.invoke(app, ["check", str(passing / "batch.json"), "--standard",
                                 f"{passing / 'standard.json'}#Green-Purple Shift",
                                 "--tolerance", "0.05"])
    assert result.exit_code == 1
    assert "out of tolerance" in result.stdout


def test_check_export_file_and_library_through_pipeline(tmp_path, passing):
    # An instrument export (generic long CSV) read by the lab pipeline, as FILE and as
    # --library: a renamed Copper Pearl.
    rows = [dataclasses.replace(r, name="Our Copper") for r in samples.readings()
            if r.name == "Copper Pearl"]
    export_csv = tmp_path / "lab_export.csv"
    export_csv.write_text(samples.long_csv_text(rows))
    result = runner.invoke(app, ["check", str(export_csv), "--library", str(export_csv),
                                 "--library", str(passing / "standard.json"), "--demo-library",
                                 "--json"])
    assert result.exit_code in (0, 1), result.output
    (sample,) = _json(result)["samples"]
    assert sample["name"] == "Our Copper"
    names = [n["name"] for n in sample["nearest"]]
    assert names[0] == "Our Copper" and sample["nearest"][0]["difference"] == 0.0
    assert "Copper Pearl" in names  # the bundled twin, a tiny difference away
    assert sample["nearest"][1]["difference"] < 0.5
    assert sample["nearest"][1]["library"] == "demo library"
    assert sample["nearest"][0]["library"] == "library lab_export.csv, standard.json"


@pytest.mark.parametrize("mutate, key", [
    (lambda d: d.update(schema="other.thing"), "schema"),
    (lambda d: d.update(version=99), "version"),
    (lambda d: d["samples"][0]["channels"].pop("b"), "samples[0].channels.b"),
    (lambda d: d["samples"][0]["channels"]["L"].update(face=float("nan")),
     "samples[0].channels.L.face"),
])
def test_check_bad_input_exit_2(tmp_path, controls, mutate, key):
    doc = json.loads(controls.read_text())
    mutate(doc)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))  # json writes NaN as the (invalid) token NaN
    result = runner.invoke(app, ["check", str(bad)])
    assert result.exit_code == 2
    assert str(bad) in result.stderr and key in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_check_bad_options_exit_2(controls45, tmp_path):
    controls = controls45
    for args, text in (
        (["--standard", "No Such Paint"], "no standard named"),
        (["--tolerance", "fifteen"], "--tolerance"),
        (["--standard", f"{controls}"], "pick one"),
        (["--nearest", "0"], "--nearest"),
    ):
        result = runner.invoke(app, ["check", str(controls), *args])
        assert result.exit_code == 2, (args, result.output)
        assert text in result.stderr
    result = runner.invoke(app, ["check", str(tmp_path / "missing.json")])
    assert result.exit_code == 2 and "missing.json" in result.stderr


def test_export_commands(controls45, tmp_path):
    controls = controls45
    out = tmp_path / "m.gltf"
    result = runner.invoke(app, ["export", str(controls), "--to", "gltf", "-o", str(out),
                                 "--sample", "Red Metallic"])
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert [m["name"] for m in doc["materials"]] == ["Red Metallic"]
    assert not list(tmp_path.glob(".m.gltf*"))  # no temporary file left behind
    result = runner.invoke(app, ["export", str(controls), "--to", "table-csv"])
    assert result.exit_code == 0
    assert result.stdout.count("\n") == 1 + 7 * 181
    mdl = tmp_path / "m.mdl"
    result = runner.invoke(app, ["export", str(controls), "--to", "mdl", "-o", str(mdl)])
    assert result.exit_code == 0
    assert mdl.read_text().count("export material") == 7
    for args, text in ((["--to", "usd"], "--to"), (["--sample", "Nope"], "Nope")):
        result = runner.invoke(app, ["export", str(controls), *args])
        assert result.exit_code == 2 and text in result.stderr
    # Bad input is turned into one line and exit 2 by the real entry point, not by typer:
    # ask the real process.
    proc = subprocess.run([sys.executable, "-m", "gonio_fit.cli", "export",
                           str(tmp_path / "none.json"), "--to", "mdl"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "none.json" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def test_check_bad_tolerance_file_through_the_real_process(tmp_path, controls45):
    import subprocess
    import sys

    bad = tmp_path / "tol.json"
    bad.write_text(json.dumps({"schema": "gonio-fit.tolerance", "version": 1,
                               "delta_e00": {"45": "tight"}}))
    proc = subprocess.run([sys.executable, "-m", "gonio_fit.cli", "check", str(controls45),
                           "--tolerance", str(bad)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    (line,) = proc.stderr.strip().splitlines()
    assert str(bad) in line and "delta_e00.45" in line and "Traceback" not in proc.stderr
