"""The plain script a colour lab would write today: the baseline of ``gonio bench latency``.

It reads the same files as ``gonio fit`` (an X-Rite iQC .xlsx export with a "Color
Data" sheet, or a long CSV ``sample,replicate,geometry,aspecular_deg,L*,a*,b*``),
fits each channel of each sample with ``scipy.optimize.least_squares`` (face, flop,
travel; one call per curve, the paper's clamped quadratic), writes the control points
as JSON and, with ``--report DIR``, one matplotlib ``savefig`` per sample.

Deliberately ordinary: no batching, no caching, no imports of gonio_fit. Run it as
``python lab_script.py INPUT -o OUT.json [--report DIR]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
from collections import defaultdict
from pathlib import Path


def read_rows(path: Path) -> dict[tuple[str, float], list[tuple[float, float, float, float]]]:
    """(sample, illumination) -> [(aspecular, L, a, b), ...], negative angles left out."""
    groups: dict[tuple[str, float], list] = defaultdict(list)
    if path.suffix.lower() == ".xlsx":
        import openpyxl

        book = openpyxl.load_workbook(path, read_only=True, data_only=True)
        rows = list(book["Color Data"].iter_rows(values_only=True))
        book.close()
        started = False
        for row in rows:
            if not started:
                started = row[0] == "Name"
                continue
            if not row or row[0] is None:
                continue
            m = re.match(r"(\d+)as(-?\d+)", str(row[2]))
            if m and float(m.group(2)) >= 0:
                groups[(str(row[0]), float(m.group(1)))].append(
                    (float(m.group(2)), float(row[3]), float(row[4]), float(row[5])))
    else:
        with open(path, newline="", encoding="utf-8-sig") as f:
            for rec in csv.DictReader(f):
                angle = float(rec["aspecular_deg"])
                if angle >= 0:
                    groups[(rec["sample"], 45.0)].append(
                        (angle, float(rec["L*"]), float(rec["a*"]), float(rec["b*"])))
    return groups


def curve(params, theta):
    import numpy as np

    face, flop, tc = params
    t = np.minimum(theta, tc) / tc
    return flop + (face - flop) * (1.0 - t) ** 2


def fit_channel(theta, y):
    import numpy as np
    from scipy.optimize import least_squares

    start = [y[np.argmin(theta)], y[np.argmax(theta)], float(np.max(theta))]
    result = least_squares(lambda p: curve(p, theta) - y, start,
                           bounds=([-np.inf, -np.inf, 1e-3], [np.inf, np.inf, 180.0]))
    return [float(v) for v in result.x] + [float(2 * result.cost)]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("input", type=Path)
    parser.add_argument("-o", "--output", type=Path, required=True)
    parser.add_argument("--report", type=Path)
    args = parser.parse_args(argv)

    import numpy as np

    samples = []
    for (name, illumination), rows in read_rows(args.input).items():
        data = np.array(rows)
        fits = {c: fit_channel(data[:, 0], data[:, 1 + k]) for k, c in enumerate("Lab")}
        samples.append({"name": name, "illumination_deg": illumination,
                        "angles_deg": data[:, 0].tolist(), "lab": data[:, 1:].tolist(),
                        "channels": {c: dict(zip(("face", "flop", "theta_c_deg", "rss"), f,
                                                 strict=True)) for c, f in fits.items()}})
    args.output.write_text(json.dumps({"samples": samples}, indent=1))
    if args.report:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        args.report.mkdir(parents=True, exist_ok=True)
        grid = np.linspace(0, 110, 221)
        for k, s in enumerate(samples):
            fig, ax = plt.subplots(figsize=(8, 5))
            lab = np.array(s["lab"])
            for j, c in enumerate("Lab"):
                ch = s["channels"][c]
                ax.plot(s["angles_deg"], lab[:, j], "o")
                ax.plot(grid, curve((ch["face"], ch["flop"], ch["theta_c_deg"]), grid),
                        label=f"{c}*")
            ax.set_title(f"{s['name']} ({s['illumination_deg']:g}°)")
            ax.set_xlabel("aspecular angle (°)")
            ax.legend()
            fig.savefig(args.report / f"sample_{k:04d}.png", dpi=100)
            plt.close(fig)


if __name__ == "__main__":
    main()
