"""The bundled sample panels: a deterministic generator of multi-angle measurements.

The project's sample data (``gonio_fit.data``) is made here, not downloaded. Each
panel is a smooth *physical-looking* angular colour curve -- not the clamped
quadratic itself, so fits have honest residuals -- sampled at the instrument
geometries of a 45° multi-angle spectrophotometer (X-Rite MA-T/MA9x style:
45as-15, 45as15, 45as25, 45as45, 45as75, 45as110) with replicate noise.

Curve shape per panel (θ aspecular angle in degrees)::

    L*(θ) = L_flop + (L_face - L_flop) · exp(-(θ / tau_L) ** shape_L)
    C*(θ) = C_flop + (C_face - C_flop) · exp(-θ / tau_C)          (chroma)
    h(θ)  = h_face + (h_flop - h_face) · (1 - exp(-θ / tau_h))    (hue angle, deg)

``L_face`` etc. are the limits at θ = 0 and θ → ∞, so the steep metallic fall-off
(a blue metallic reads L* ≈ 61, 40, 19, 7, 4 at 15, 25, 45, 75, 110°) and the hue
travel of pearlescent and colour-shifting paints are both represented. For
negative aspecular angles (45as-15, on the far side of the specular direction)
the curve is evaluated at |θ| + 10° as a plausible stand-in; the fit leaves
those readings out.

Replicate noise: independent Gaussian, σ = (0.12, 0.08, 0.08) for (L*, a*, b*),
a typical short-term repeatability of handheld multi-angle instruments, from a
fixed seed (:data:`SEED`). Regenerate the bundled files with
``python -m gonio_fit.samples`` (tests check the files match this generator).
"""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np

__all__ = [
    "ANGLES_DEG",
    "GEOMETRIES",
    "PANELS",
    "REPLICATES",
    "SEED",
    "SIGMA_LAB",
    "Panel",
    "Reading",
    "long_csv_text",
    "readings",
]

SEED = 20261213
REPLICATES = 3
SIGMA_LAB = (0.12, 0.08, 0.08)
ILLUMINATION_DEG = 45
ANGLES_DEG = (-15.0, 15.0, 25.0, 45.0, 75.0, 110.0)
GEOMETRIES = tuple(f"{ILLUMINATION_DEG}as{int(a)}" for a in ANGLES_DEG)


@dataclasses.dataclass(frozen=True)
class Panel:
    """Parameters of one sample panel's angular colour curve (see module docstring)."""

    name: str
    kind: str  # "metallic", "pearlescent", "colour-shifting", "solid"
    L_face: float
    L_flop: float
    tau_L: float
    shape_L: float
    C_face: float
    C_flop: float
    tau_C: float
    h_face: float
    h_flop: float
    tau_h: float

    def lab(self, theta_deg: np.ndarray) -> np.ndarray:
        """Noise-free L*, a*, b* at aspecular angles; shape (..., 3)."""
        t = np.abs(np.asarray(theta_deg, dtype=float))
        t = np.where(np.asarray(theta_deg) < 0, t + 10.0, t)
        L = self.L_flop + (self.L_face - self.L_flop) * np.exp(-((t / self.tau_L) ** self.shape_L))
        C = self.C_flop + (self.C_face - self.C_flop) * np.exp(-t / self.tau_C)
        h = np.deg2rad(self.h_face + (self.h_flop - self.h_face) * (1 - np.exp(-t / self.tau_h)))
        return np.stack([L, C * np.cos(h), C * np.sin(h)], axis=-1)


PANELS: tuple[Panel, ...] = (
    # L* 61, 40, 19, 7, 4 at 15..110 deg: the blue metallic.
    Panel("Blue Metallic", "metallic", 98.0, 3.6, 26.8, 1.2, 26.0, 30.0, 40.0, 262.0, 268.0, 60.0),
    Panel("Silver Metallic", "metallic", 150.0, 31.0, 24.0, 0.9, 1.5, 1.2, 30.0, 250.0, 260.0, 40.0),
    Panel("Red Metallic", "metallic", 70.0, 9.0, 28.0, 1.0, 55.0, 34.0, 45.0, 28.0, 38.0, 50.0),
    Panel("White Pearl", "pearlescent", 97.0, 83.0, 35.0, 1.2, 5.0, 2.5, 30.0, 95.0, 250.0, 35.0),
    Panel("Green-Purple Shift", "colour-shifting", 62.0, 18.0, 32.0, 1.1, 48.0, 30.0, 50.0, 150.0, 320.0, 40.0),
    Panel("Copper Pearl", "pearlescent", 78.0, 35.0, 40.0, 1.0, 38.0, 26.0, 60.0, 55.0, 30.0, 45.0),
    # Nearly flat: a solid (non-effect) black, a hard case for the fitter.
    Panel("Jet Black Solid", "solid", 25.6, 25.2, 30.0, 1.0, 0.6, 0.5, 30.0, 250.0, 255.0, 30.0),
)


@dataclasses.dataclass(frozen=True)
class Reading:
    """One instrument reading: a panel at one geometry, one replicate."""

    name: str
    replicate: int
    geometry: str
    illumination_deg: float
    aspecular_deg: float
    lab: tuple[float, float, float]


def readings(panels: tuple[Panel, ...] = PANELS, seed: int = SEED) -> list[Reading]:
    """All readings, deterministic for a given seed (panel, replicate, geometry order)."""
    rng = np.random.default_rng(seed)
    out = []
    angles = np.array(ANGLES_DEG)
    for panel in panels:
        truth = panel.lab(angles)
        for rep in range(1, REPLICATES + 1):
            noisy = truth + rng.normal(0.0, SIGMA_LAB, size=truth.shape)
            for geo, ang, lab in zip(GEOMETRIES, ANGLES_DEG, noisy, strict=True):
                vals = tuple(float(round(v, 2)) for v in lab)
                out.append(Reading(panel.name, rep, geo, ILLUMINATION_DEG, ang, vals))
    return out


def long_csv_text(rows: list[Reading] | None = None) -> str:
    """The generic long CSV: one row per sample x replicate x geometry."""
    rows = readings() if rows is None else rows
    buf = io.StringIO()
    buf.write("sample,replicate,geometry,aspecular_deg,L*,a*,b*\n")
    for r in rows:
        buf.write(
            f"{r.name},{r.replicate},{r.geometry},{r.aspecular_deg:g},"
            f"{r.lab[0]:.2f},{r.lab[1]:.2f},{r.lab[2]:.2f}\n"
        )
    return buf.getvalue()


def data_dir() -> Path:
    return Path(__file__).resolve().parent.parent / "data"


def bundled_files() -> dict[str, bytes]:
    """File name -> content of every generated file in data/."""
    return {"sample_panels_long.csv": long_csv_text().encode("utf-8")}


def write_bundled(directory: Path | None = None) -> list[Path]:
    from .atomic import write_bytes

    directory = data_dir() if directory is None else Path(directory)
    written = []
    for name, content in bundled_files().items():
        write_bytes(directory / name, content)
        written.append(directory / name)
    return written


if __name__ == "__main__":
    for path in write_bundled():
        print(path)
