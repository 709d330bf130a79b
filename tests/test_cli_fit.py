"""``gonio fit`` and ``gonio bench import``: outputs, exit codes, errors, round trip."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import resources

import numpy as np
import pytest
from gonio_fit.cli.main import app
from typer.testing import CliRunner

from gonio_fit.io import document

DATA = resources.files("gonio_fit.data")
LONG = str(DATA.joinpath("sample_panels_long.csv"))
LONG_TEXT = DATA.joinpath("sample_panels_long.csv").read_text(encoding="utf-8")




def run(*args):
    return CliRunner().invoke(app, ["fit", *map(str, args)])


def test_table_output_and_document(tmp_path):
    out = tmp_path / "controls.json"
    result = run(LONG, "-o", out)
    assert result.exit_code == 0, result.output
    assert "Blue Metallic, 45° illumination" in result.stdout
    assert "fit RMS ΔE00" in result.stdout and "θc" in result.stdout
    samples = document.load(out)
    assert len(samples) == 7
    assert [p.name for p in tmp_path.iterdir()] == ["controls.json"]


def test_names_print_as_they_are(tmp_path):
    # rich markup would read "[A]" as a style and drop it, ":smile:" as an emoji
    lines = LONG_TEXT.splitlines()
    for many in (False, True):
        path = tmp_path / f"brackets{many}.csv"
        rows = [x for x in lines[1:] if x.startswith("Blue")]
        names = [f"Panel [A] :smile: {k}" for k in range(25 if many else 1)]
        path.write_text("\n".join([lines[0]] + [r.replace("Blue Metallic", n, 1) for n in names
                                                for r in rows]) + "\n", encoding="utf-8")
        result = run(path)
        assert result.exit_code == 0, result.output
        assert "Panel [A] :smile: 0" in result.stdout
        assert ("samples fitted" in result.stdout) == many


def test_json_round_trip_reproduces_curves_exactly(tmp_path):
    result = run(LONG, str(DATA.joinpath("sample_panels_iqc.xlsx")), "--json")
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert (doc["schema"], doc["version"]) == ("gonio-fit.control-points", 1)
    first = doc["samples"][0]
    for key in ("name", "source", "illumination_deg", "illuminant", "observer", "angles_deg",
                "lab", "excluded_angles_deg", "clamp", "channels", "fit_rms_delta_e00"):
        assert key in first
    assert set(first["channels"]["L"]) >= {"face", "flop", "theta_c_deg", "A", "B", "C", "rss",
                                           "status"}
    loaded = document.loads(result.stdout)
    from gonio_fit import pipeline

    direct = pipeline.fit_paths([LONG, DATA.joinpath("sample_panels_iqc.xlsx")])
    grid = np.linspace(0, 180, 181)
    for a, b in zip(loaded, direct, strict=True):
        assert a.channels == b.channels
        np.testing.assert_array_equal(a.evaluate(grid), b.evaluate(grid))
        assert a.lab == b.lab and a.angles_deg == b.angles_deg
        assert a.extra["replicate"] == b.extra["replicate"]
    assert "spectral_check" in loaded[-1].extra


@pytest.mark.parametrize(("content", "where"), [
    ("sample,geometry,L*,a*,b*\nP1,45as15,1,2,3\nP1,45as45,1,abc,3\n", ":3:4: non-numeric"),
    ("sample,geometry,L*,a*\nP1,45as15,1,2\n", ":1:1: missing column: b*"),
    ("", ":1:1: empty file"),
    ("sample,geometry,L*,a*,b*\nP1,45as15,1,2,3\nP1,45as45,1,2,3\nP1,45as75,1\n",
     ":4:4: short row"),
])
def test_bad_input_exit_2_one_line_nothing_written(tmp_path, content, where):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    out, rep = tmp_path / "out.json", tmp_path / "report"
    result = run(LONG, bad, "-o", out, "--report", rep)
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"gonio: error: {bad}{where}")
    assert "Traceback" not in result.output
    assert not out.exists() and not rep.exists()
    assert result.stdout == ""


def test_keep_going_skips_and_exits_1(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("sample,geometry,L*,a*,b*\nP1,45as15,1,2,3\nP1,45as45,1,abc,3\n")
    out = tmp_path / "out.json"
    result = run(LONG, bad, "--keep-going", "-o", out, "-q")
    assert result.exit_code == 1
    assert f"gonio: skipped sample 'P1': {bad}:3:4: non-numeric" in result.stderr
    assert len(document.load(out)) == 7


def test_fail_on_status_and_usage_errors(tmp_path):
    result = run(LONG, "-q", "--fail-on", "non_unique")
    assert result.exit_code == 1 and "fit problem: Silver Metallic b*: non_unique" in result.stderr
    for args, message in [
        ((LONG, "--clamp", "sometimes"), "--clamp: expected one of per-channel, shared"),
        ((LONG, "--corner"), "--sigma, --corner and --scheduler need --bands"),
        ((LONG, "--bands", "laplace", "--sigma", "1,2"), "--sigma: expected three positive"),
        ((LONG, "--fail-on", "bad"), "--fail-on: unknown status"),
        ((tmp_path / "missing.csv",), "cannot read"),
    ]:
        result = run(*args)
        assert result.exit_code == 2 and message in result.stderr, (args, result.stderr)


def test_negative_fold_and_shared_clamp(tmp_path):
    result = run(LONG, "--negative", "fold", "--clamp", "shared", "--json")
    assert result.exit_code == 0, result.stderr
    s = json.loads(result.stdout)["samples"][0]
    assert s["excluded_angles_deg"] == [] and s["clamp"] == "shared"
    assert s["measured_angles_deg"][0] == -15.0 and s["angles_deg"][0] == 15.0


def test_sample_data(tmp_path):
    out = tmp_path / "controls.json"
    result = run("--sample-data", "-o", out, "-q")
    assert result.exit_code == 0, result.stderr
    samples = document.load(out)
    assert len(samples) == 14 and samples[0].source.endswith("sample_panels_iqc.xlsx")


def test_report_with_laplace_bands(tmp_path):
    one = tmp_path / "blue.csv"
    lines = DATA.joinpath("sample_panels_long.csv").read_text(encoding="utf-8").splitlines()
    one.write_text("\n".join([lines[0]] + [x for x in lines if x.startswith("Blue")]) + "\n")
    out, rep = tmp_path / "controls.json", tmp_path / "report"
    result = run(one, "-o", out, "--report", rep, "--bands", "laplace", "-q")
    assert result.exit_code == 0, result.stderr
    (s,) = document.load(out)
    assert {"levels", "angles_deg", "L", "a", "b"} <= set(s.extra["bands"])
    assert "intervals" in s.extra
    assert sorted(p.name for p in rep.iterdir()) == ["blue-metallic_45.svg", "index.html"]


def test_bench_import_smoke(tmp_path):
    env = {**os.environ, "GONIO_FIT_CACHE": str(tmp_path / "cache")}
    done = subprocess.run(
        [sys.executable, "-m", "gonio_fit.cli", "bench", "import", "--samples", "40",
         "--exports", "0", "--objects", "20", "--json"],
        capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["schema"] == "gonio-fit.bench-import" and doc["curves"] == 120
    assert doc["seconds"]["csv phase: parse (readers.read)"] > 0
    assert any(k.startswith("cxf: gonio reader") for k in doc["speedup"])


def _summary_samples(names, rms_step=0.01, illumination=45.0):
    from types import SimpleNamespace

    statuses = ("ok", "at_bound", "non_unique", "flat")
    out = []
    for k, name in enumerate(names):
        ch = SimpleNamespace(status=statuses[k % 4] if k % 3 else "ok")
        out.append(SimpleNamespace(
            name=name, illumination_deg=None if k % 5 == 4 else illumination,
            channels={"L": ch, "a": SimpleNamespace(status="ok"),
                      "b": SimpleNamespace(status="ok")},
            fit_rms_delta_e00=k * rms_step, source=f"/data/run {k % 2}/export.csv"))
    return out


def test_summary_prints_what_rich_prints(monkeypatch):
    """The summary table written without rich is rich's text, character for character;
    where it might not be (a narrow console, characters rich may count otherwise, a
    terminal) rich prints it."""
    import io

    from gonio_fit.cli import fit as fit_cli

    cases = [
        ([f"S{k:06d}" for k in range(10_000)], {}),
        ([f"Panel [A] {k}" for k in range(25)], {}),
        (["a very long sample name " * 3 + str(k) for k in range(30)], {}),  # wider than 80
        ([f"P{k}" for k in range(60)], {"COLUMNS": "50"}),
        ([f"P{k}" for k in range(60)], {"COLUMNS": "200"}),
        ([f"Bleu métallisé {k}" for k in range(30)], {}),  # not ASCII: rich
        ([f"青 {k}" for k in range(30)], {}),
        ([f"P{k}" for k in range(30)], {"FORCE_COLOR": "1"}),
    ]
    real = fit_cli._plain_table
    for names, env in cases:
        for key in ("COLUMNS", "FORCE_COLOR", "TTY_COMPATIBLE"):
            monkeypatch.delenv(key, raising=False)
        for key, value in env.items():
            monkeypatch.setenv(key, value)
        samples = _summary_samples(names)
        texts = []
        used = []
        for plain in (real, lambda *a: None):
            monkeypatch.setattr(fit_cli, "_plain_table", lambda *a, plain=plain, used=used:
                                used.append(plain(*a)) or used[-1])
            buf = io.StringIO()
            fit_cli._print_summary(samples, "document: out dir/x.json", buf)
            texts.append(buf.getvalue())
        assert texts[0] == texts[1], (names[0], env)
        plain_expected = names[0].isascii() and not env.get("FORCE_COLOR") and (
            len(names[0]) < 40 and env.get("COLUMNS") != "50")
        assert (used[0] is not None) == plain_expected, (names[0], env)
    assert len(texts[0].splitlines()) <= 100


def test_summary_rows_problems_first_by_rms():
    """The summary's rows: sorted by (status ok, -RMS), ties in sample order, capped;
    every mix of problem and ok samples (fewer problems than rows, none, all)."""
    import io
    import random

    from gonio_fit.cli import fit as fit_cli

    from gonio_fit.pipeline import Brief, _SplitSamples

    statuses = ("flat", "at_bound", "non_unique")
    for share in (0.0, 0.001, 0.05, 0.5, 1.0):
        rng = random.Random(share)
        briefs = [Brief(f"S{i}", 45.0, "x.csv", (
            rng.choice(statuses) if rng.random() < share else "ok", "ok",
            "flat" if rng.random() < 0.01 else "ok"), rng.randrange(30) / 10)
            for i in range(2000)]
        buf = io.StringIO()
        fit_cli._print_summary(_SplitSamples(briefs, list), "document: x.json", buf)
        shown = [line.split()[1] for line in buf.getvalue().splitlines()
                 if line.startswith("│ S")]
        key = [(fit_cli._worst(b.statuses) == "ok", -b.fit_rms_delta_e00) for b in briefs]
        expected = sorted(range(len(briefs)), key=key.__getitem__)[:fit_cli.SUMMARY_ROWS]
        assert shown == [briefs[i].name for i in expected], share


def test_forked_batch_same_outputs_with_and_without_the_document(tmp_path):
    """A batch big enough to be fitted in two processes: the samples of the forked child
    come back as fits and lines (built here only for --json, the summary from their
    briefs); with -o alone the file is also read in parts (big enough for it); every
    output the same as from the samples of one list."""
    from gonio_fit.cli.bench_import import synthetic_long_csv

    from gonio_fit.io.readers import generic

    big = tmp_path / "big.csv"
    synthetic_long_csv(big, 2400, 13)
    assert big.stat().st_size >= generic.PLAIN_MIN_BYTES
    env = {**os.environ, "GONIO_FIT_CACHE": str(tmp_path / "cache")}

    def gonio(*args):
        done = subprocess.run([sys.executable, "-m", "gonio_fit.cli", "fit", str(big), *args,
                               "--fail-on", "at_bound,non_unique,flat"], capture_output=True,
                              text=True, env=env, timeout=600, cwd=tmp_path)
        assert done.returncode in (0, 1), done.stderr
        return done

    with_json = gonio("-o", "a.json", "--json")
    summary = gonio("-o", "b.json")
    plain = gonio()
    a, b = (tmp_path / "a.json").read_bytes(), (tmp_path / "b.json").read_bytes()
    assert a == b and document.loads(a.decode())[-1].name.startswith("S")
    assert json.loads(with_json.stdout) == json.loads(a)
    assert summary.stdout.splitlines()[:-1] == plain.stdout.splitlines()[:-1]
    assert summary.stdout.splitlines()[-1] == "document: b.json"
    assert "2400 samples fitted" in plain.stdout
    assert summary.stderr == plain.stderr == with_json.stderr
