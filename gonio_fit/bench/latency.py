"""What people wait for: every ``gonio`` entry point, whole process, cold and warm.

Each entry is run in a new process (the ``gonio`` console script), timed from
start to exit with :func:`time.perf_counter`:

- **cold**: a fresh, empty cache directory (``GONIO_FIT_CACHE``, ``XDG_CACHE_HOME``
  and the JAX compilation cache all pointed at it): the first run after install;
- **warm**: the same command again with a cache the first run filled (best of
  ``repeat`` runs).

Next to it, where one exists, the same job done by the plain script a lab would
write today (:mod:`gonio_fit.bench.lab_script`: scipy ``least_squares`` per curve,
matplotlib ``savefig`` per sample), reading the same files, timed the same way (its
"cold" run is its first). Ratios are plain-script time over gonio time (above 1:
gonio is faster), from the runs of one invocation, side by side.

The inputs are made here: the bundled X-Rite iQC .xlsx export (14 curves), a long
CSV of ``big`` synthetic samples x 5 angles, and ``batch`` real-size exports of 2 samples.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["Entry", "Row", "big_csv", "entries", "make_inputs", "measure", "table_text"]

SCHEMA = "gonio-fit.bench.latency"
VERSION = 1


@dataclasses.dataclass(frozen=True)
class Entry:
    """One entry point: ``gonio`` arguments and the plain script's (or None)."""

    name: str
    gonio: tuple[str, ...]
    plain: tuple[str, ...] | None = None
    #: Python code run with ``python -c`` instead of the CLI (a library call).
    python: bool = False
    #: The code prints the seconds of the part it times (then reported instead of the
    #: whole process).
    own_time: bool = False


@dataclasses.dataclass(frozen=True)
class Row:
    name: str
    gonio_cold_s: float
    gonio_warm_s: float
    plain_cold_s: float | None
    plain_warm_s: float | None
    exit_codes: tuple[int, ...]

    @property
    def ratio_cold(self) -> float | None:
        return None if self.plain_cold_s is None else self.plain_cold_s / self.gonio_cold_s

    @property
    def ratio_warm(self) -> float | None:
        return None if self.plain_warm_s is None else self.plain_warm_s / self.gonio_warm_s

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["exit_codes"] = list(self.exit_codes)
        d["ratio_cold"], d["ratio_warm"] = self.ratio_cold, self.ratio_warm
        return d


# The first fit: the caller's imports, then the call, which prints its own seconds (the
# call itself, the modules it loads included); the whole process is a row of its own.
FIRST_FIT = (
    "import time\n"
    "import numpy as np, gonio_fit\n"
    "t0 = time.perf_counter()\n"
    "gonio_fit.fit(np.array([15., 25., 45., 75., 110.]),"
    " np.array([[60., 40., 18., 7., 4.], [-3., -2., -1., -.8, -.6], [-24, -20, -15, -11, -9.]]))\n"
    "print(time.perf_counter() - t0)"
)
FIRST_FIT_PLAIN = (
    "import time\n"
    "import numpy as np\n"
    "from scipy.optimize import least_squares\n"
    "t0 = time.perf_counter()\n"
    "t = np.array([15., 25., 45., 75., 110.])\n"
    "for y in ([60., 40., 18., 7., 4.], [-3., -2., -1., -.8, -.6], [-24, -20, -15, -11, -9.]):\n"
    "    least_squares(lambda p: p[1] + (p[0] - p[1]) * (1 - np.minimum(t, p[2]) / p[2])**2"
    " - y, [y[0], y[-1], 100.], bounds=([-1e9, -1e9, 1e-3], [1e9, 1e9, 180.]))\n"
    "print(time.perf_counter() - t0)"
)


def big_csv(path: Path, big: int, seed: int = 13) -> Path:
    """A long CSV of ``big`` synthetic samples x 5 angles (the bundled panels' curves
    with noise), as a lab's software writes it: name, replicate, geometry, angle, Lab."""
    from gonio_fit.testing import samples

    rng = np.random.default_rng(seed)
    angles = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
    lines = ["sample,replicate,geometry,aspecular_deg,L*,a*,b*"]
    for k in range(big):
        panel = samples.PANELS[k % len(samples.PANELS)]
        lab = panel.lab(angles) + rng.normal(0.0, 0.3, size=(len(angles), 3))
        for a, (L, A, B) in zip(angles, lab, strict=True):
            lines.append(f"S{k:05d} {panel.name},1,45as{a:g},{a:g},{L:.2f},{A:.2f},{B:.2f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def make_inputs(folder: Path, big: int, batch: int, seed: int = 13) -> dict[str, Path]:
    """The input files: the bundled .xlsx, ``big.csv`` (:func:`big_csv`) and ``batch/``:
    ``batch`` real-size instrument exports (about 2 MB with their texture images) of 2
    samples each (one panel under 15° and 45° illumination), as issue 13 sizes the job."""
    from gonio_fit.testing import samples

    folder.mkdir(parents=True, exist_ok=True)
    xlsx = folder / "sample_panels_iqc.xlsx"
    xlsx.write_bytes(samples.iqc_xlsx_bytes())
    big_path = big_csv(folder / "big.csv", big, seed)
    batch_dir = folder / "batch"
    batch_dir.mkdir(exist_ok=True)
    export = samples.one_panel_export_bytes()
    for k in range(batch):
        (batch_dir / f"job_{k:04d}.xlsx").write_bytes(export)
    return {"xlsx": xlsx, "big": big_path, "batch": batch_dir}


def entries(files: dict[str, Path], work: Path, big: int, batch: int) -> list[Entry]:
    """Issue 13's entry points (the viewer's are in ``gonio bench viewer``)."""
    lab = str(Path(__file__).with_name("lab_script.py"))
    x, doc = str(files["xlsx"]), str(work / "controls.json")
    return [
        Entry("gonio --help", ("--help",)),
        Entry("gonio gloss 60", ("gloss", "60")),
        Entry("first fit() in a new process: whole process", (FIRST_FIT,),
              (FIRST_FIT_PLAIN,), python=True),
        Entry("first fit() in a new process: the call, after `import numpy, gonio_fit`",
              (FIRST_FIT,), (FIRST_FIT_PLAIN,), python=True, own_time=True),
        Entry("fit sample data -o (14 curves)", ("fit", x, "-o", doc, "-q"),
              (lab, x, "-o", str(work / "plain.json"))),
        Entry("README job: fit --sample-data -o --report", (
            "fit", "--sample-data", "-o", doc, "--report", str(work / "report")),
            (lab, x, "-o", str(work / "plain.json"), "--report", str(work / "plain_report"))),
        Entry(f"fit big.csv -o ({big} samples x 5 angles)",
              ("fit", str(files["big"]), "-o", str(work / "big.json")),
              (lab, str(files["big"]), "-o", str(work / "plain_big.json"))),
        Entry(f"fit {batch} xlsx exports --report", (
            "fit", str(files["batch"]), "-o", str(work / "batch.json"), "-q",
            "--report", str(work / "batch_report"))),
        Entry("check controls.json", ("check", doc)),
        Entry("export controls.json --to gltf", ("export", doc, "--to", "gltf", "-o",
                                                 str(work / "paints.gltf"))),
    ]


def _environment(cache: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(GONIO_FIT_CACHE=str(cache), XDG_CACHE_HOME=str(cache))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    return env


def _timed(argv: list[str], env: dict[str, str], cwd: Path, timeout: float,
           own_time: bool = False) -> tuple[float, int]:
    """Seconds from start to exit (or, with ``own_time``, the seconds the command
    printed last) and the exit code."""
    start = time.perf_counter()
    proc = subprocess.run(argv, env=env, cwd=cwd, stderr=subprocess.DEVNULL, timeout=timeout,
                          stdout=subprocess.PIPE if own_time else subprocess.DEVNULL, text=True)
    seconds = time.perf_counter() - start
    if own_time and proc.returncode == 0:
        seconds = float(proc.stdout.split()[-1])
    return seconds, proc.returncode


def _gonio_argv(entry: Entry) -> list[str]:
    if entry.python:
        return [sys.executable, "-c", entry.gonio[0]]
    # The console script a user runs (installed beside this interpreter).
    script = Path(sys.executable).with_name("gonio")
    return [str(script) if script.exists() else "gonio", *entry.gonio]


def _plain_argv(entry: Entry) -> list[str]:
    if entry.python:
        return [sys.executable, "-c", entry.plain[0]]
    return [sys.executable, *entry.plain]


def measure(*, big: int = 10_000, batch: int = 200, repeat: int = 2, timeout: float = 1800.0,
            only: Callable[[Entry], bool] | None = None,
            progress: Callable[[str], None] | None = None,
            on_row: Callable[[Row], None] | None = None) -> list[Row]:
    """Run every entry cold and warm (gonio) and the plain script beside it; ``on_row``
    sees each row as soon as it is measured."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="gonio-bench-latency-") as tmp:
        root = Path(tmp)
        files = make_inputs(root / "inputs", big, batch)
        work = root / "work"
        work.mkdir()
        warm_cache = root / "cache-warm"
        for k, entry in enumerate(entries(files, work, big, batch)):
            if only is not None and not only(entry):
                continue
            if progress:
                progress(entry.name)
            cold_env = _environment(root / f"cache-cold-{k}")
            codes = []
            own = entry.own_time
            cold, code = _timed(_gonio_argv(entry), cold_env, work, timeout, own)
            codes.append(code)
            env = _environment(warm_cache)
            _timed(_gonio_argv(entry), env, work, timeout, own)  # fills the warm cache
            warm_runs = []
            for _ in range(repeat):
                seconds, code = _timed(_gonio_argv(entry), env, work, timeout, own)
                warm_runs.append(seconds)
                codes.append(code)
            plain_cold = plain_warm = None
            if entry.plain is not None:
                plain_cold, _ = _timed(_plain_argv(entry), env, work, timeout, own)
                plain_warm = min(_timed(_plain_argv(entry), env, work, timeout, own)[0]
                                 for _ in range(repeat))
            rows.append(Row(entry.name, cold, min(warm_runs), plain_cold, plain_warm,
                            tuple(codes)))
            if on_row is not None:
                on_row(rows[-1])
    return rows


def _s(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def _ratio(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}x"


def table_text(rows: list[Row]) -> str:
    """A Markdown table (it reads as text in a terminal and renders in the README)."""
    head = ["entry point", "gonio cold (s)", "gonio warm (s)", "plain script cold (s)",
            "plain script warm (s)", "plain/gonio cold", "plain/gonio warm", "exit codes"]
    body = [[r.name, _s(r.gonio_cold_s), _s(r.gonio_warm_s), _s(r.plain_cold_s),
             _s(r.plain_warm_s), _ratio(r.ratio_cold), _ratio(r.ratio_warm),
             ",".join(map(str, sorted(set(r.exit_codes))))] for r in rows]
    widths = [max(len(str(row[i])) for row in [head, *body]) for i in range(len(head))]
    lines = ["| " + " | ".join(c.ljust(w) for c, w in zip(head, widths, strict=True)) + " |",
             "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    lines += ["| " + " | ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) + " |"
              for row in body]
    return "\n".join(lines)
