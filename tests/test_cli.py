"""The ``gonio`` entry point: version, help for every command."""

from __future__ import annotations

import json
import subprocess
import sys

import typer
from gonio_fit.cli.main import app
from typer.testing import CliRunner

import gonio_fit

runner = CliRunner()


def _all_commands(group, prefix=()):
    # typer ships its own copy of click, so walk the command tree by its ``commands``
    # mapping rather than by click's classes.
    for name, cmd in sorted(group.commands.items()):
        yield (*prefix, name), cmd
        if hasattr(cmd, "commands"):
            yield from _all_commands(cmd, (*prefix, name))


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert gonio_fit.__version__ in result.stdout


def test_every_command_has_help():
    group = typer.main.get_command(app)
    commands = list(_all_commands(group))
    assert commands, "no subcommands registered"
    for path, cmd in commands:
        assert (cmd.help or cmd.short_help or "").strip(), f"gonio {' '.join(path)} has no help"
        result = runner.invoke(app, [*path, "--help"])
        assert result.exit_code == 0, (path, result.output)
        assert "Usage" in result.output


def test_console_script_runs():
    out = subprocess.run(
        [sys.executable, "-c", "from gonio_fit.cli.main import run; run()", "--version"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0
    assert out.stdout.strip() == f"gonio-fit {gonio_fit.__version__}"


def test_bench_latency_quick_json(tmp_path):
    """``gonio bench latency --quick --only ... --json`` through the real process: one
    entry cold and warm, the versioned envelope (timings are reported, not asserted)."""
    out = subprocess.run(
        [sys.executable, "-m", "gonio_fit.cli", "bench", "latency", "--quick", "--only",
         "gonio --help", "--json"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert (doc["schema"], doc["version"], doc["quick"]) == ("gonio-fit.bench.latency", 1, True)
    [row] = doc["rows"]
    assert row["name"] == "gonio --help" and set(row["exit_codes"]) == {0}
    assert row["gonio_cold_s"] > 0 and row["gonio_warm_s"] > 0 and row["plain_warm_s"] is None


def test_bench_latency_covers_the_entry_points_and_prints_a_table(tmp_path):
    from gonio_fit.bench import latency

    files = latency.make_inputs(tmp_path / "in", big=3, batch=1)
    assert files["big"].read_text().count("\n") == 1 + 3 * 5
    names = [e.name for e in latency.entries(files, tmp_path, big=3, batch=1)]
    for needle in ("--help", "gloss", "first fit", "README job", "big.csv", "xlsx exports",
                   "check", "export"):
        assert any(needle in n for n in names), needle
    row = latency.Row("x", 2.0, 0.5, 4.0, 1.0, (0, 0))
    assert (row.ratio_cold, row.ratio_warm) == (2.0, 2.0)
    text = latency.table_text([row, latency.Row("y", 1.0, 1.0, None, None, (0,))])
    assert text.splitlines()[2].split("|")[6].strip() == "2.00x"
    assert text.count("\n") == 3


def test_plain_lab_script_does_the_same_job(tmp_path):
    """The baseline reads the same X-Rite export and finds the same samples and similar
    curves as gonio fit."""
    from gonio_fit.cli.fit import sample_data_files

    from gonio_fit.bench import lab_script
    from gonio_fit.pipeline import fit_paths

    xlsx = sample_data_files()[0]
    lab_script.main([str(xlsx), "-o", str(tmp_path / "plain.json"), "--report",
                     str(tmp_path / "report")])
    plain = {(s["name"], s["illumination_deg"]): s
             for s in json.loads((tmp_path / "plain.json").read_text())["samples"]}
    ours = {(s.name, s.illumination_deg): s for s in fit_paths([xlsx])}
    assert plain.keys() == ours.keys()
    assert len(list((tmp_path / "report").glob("*.png"))) == len(plain)
    for key, s in ours.items():
        # least_squares from a plain start finds the exact fit's RSS or a worse one
        assert plain[key]["channels"]["L"]["rss"] >= s.channels["L"].rss * (1 - 1e-6) - 1e-9


def test_fit_help_names_every_format_the_readers_take():
    from gonio_fit.io.readers import FORMATS

    option = next(p for p in typer.main.get_command(app).commands["fit"].params
                  if p.name == "format")
    assert all(f in option.help for f in FORMATS), (option.help, FORMATS)
