"""Variations (paper section 5.4): a grid of edited designs around the current one.

The current design sits once, in the centre; every other tile is one change, sized
so that its colour differs from the current design by the step the user set, in
CIEDE2000 (:class:`VariationSteps`): the largest ΔE00 over the instrument angles
15-110° (:data:`~gonio_fit.viewer.design.state.MANUFACTURE_ANGLES_DEG`), the QC
module's :func:`gonio_fit.qc.delta_e00`. A step in ΔE00 reads the same on a dark
blue and on a pale pearl, where a fixed step in CIELAB units does not.

``face`` / ``flop`` (3 rows x 5 columns)::

    lighter   greener+yellower  yellower  redder+yellower  more chroma
    hue -     greener           CURRENT   redder           hue +
    darker    greener+bluer     bluer     redder+bluer     less chroma

``travel_gloss`` (3 x 3): travel θc shorter / same / longer across, gloss higher /
same / lower down (gloss is no colour: its step is in gloss units).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from gonio_fit.viewer.design.edits import set_ab, set_control, set_gloss, set_travel
from gonio_fit.viewer.design.state import (
    MANUFACTURE_ANGLES_DEG,
    Design,
    clamped_control,
    regenerate,
)

__all__ = ["VARIATION_CATEGORIES", "Variation", "VariationSteps", "design_delta_e00",
           "variations"]

VARIATION_CATEGORIES = ("face", "flop", "travel_gloss")


@dataclasses.dataclass(frozen=True)
class VariationSteps:
    """How far one variation goes: ``delta_e00`` for colour and travel, ``gloss_gu``."""

    delta_e00: float = 3.0
    gloss_gu: float = 10.0


@dataclasses.dataclass(frozen=True)
class Variation:
    """One tile: ``row``/``col`` place it, ``design`` is the edit, ``delta_e00`` its
    colour difference to the current design (largest over 15-110°)."""

    label: str
    row: int
    col: int
    design: Design
    is_current: bool = False
    delta_e00: float = 0.0
    gloss_change_gu: float = 0.0

    def caption(self) -> str:
        """What the tile says, on two lines: the change (the grid names the category),
        then how far it is from the current design."""
        if self.is_current:
            return "current"
        change = self.label.removeprefix("face ").removeprefix("flop ")
        numbers = []
        if self.delta_e00 > 0.005 or not self.gloss_change_gu:
            numbers.append(f"ΔE00 {self.delta_e00:.1f}")
        if self.gloss_change_gu:
            numbers.append(f"{self.gloss_change_gu:+.0f} GU")
        return f"{change}\n{' · '.join(numbers)}"


def design_delta_e00(a: Design, b: Design) -> float:
    """Largest CIEDE2000 between the two curves at the instrument angles 15-110°."""
    from gonio_fit.qc import delta_e00

    angles = np.asarray(MANUFACTURE_ANGLES_DEG)
    return float(np.max(delta_e00(a.curve(angles), b.curve(angles))))


def _sized(base: np.ndarray, edit: Callable[[float], Design], target: float
           ) -> tuple[Design, float]:
    """``edit(s)`` with ``s`` scaled so its ΔE00 to the current design (curve ``base`` at
    the instrument angles) is ``target``.

    ΔE00 grows about linearly with a small change, so one probe and one or two secant
    steps land within 2 % (the edits are control-point edits: no fit).
    """
    from gonio_fit.qc import delta_e00

    angles = np.asarray(MANUFACTURE_ANGLES_DEG)
    s = 1.0
    new = edit(s)
    de = float(np.max(delta_e00(new.curve(angles), base)))
    for _ in range(2):
        if de <= 1e-9 or abs(de - target) <= 0.02 * target:
            break
        s *= target / de
        new = edit(s)
        de = float(np.max(delta_e00(new.curve(angles), base)))
    return new, de


def _colour_variations(design: Design, column: int, target: float) -> list[Variation]:
    what = "face" if column == 0 else "flop"
    cp = design.handles()
    L, a, b = cp[:, column]
    chroma = math.hypot(a, b)
    hue = math.atan2(b, a)

    def ab_edit(da: float, db: float) -> Callable[[float], Design]:
        return lambda s: set_ab(design, column, a + da * s, b + db * s)

    def light_edit(dl: float) -> Callable[[float], Design]:
        key = "face" if column == 0 else "flop"
        return lambda s: set_control(design, 0, **{key: L + dl * s})

    def chroma_edit(sign: float) -> Callable[[float], Design]:
        if chroma < 0.5:  # neutral: no hue direction; push along +a* instead
            return ab_edit(sign, 0.0)
        return lambda s: set_ab(design, column, a + sign * s * a / chroma,
                                b + sign * s * b / chroma)

    def hue_edit(sign: float) -> Callable[[float], Design]:
        r = max(chroma, 1.0)
        return lambda s: set_ab(design, column, r * math.cos(hue + sign * s / r),
                                r * math.sin(hue + sign * s / r))

    tiles: list[tuple[str, int, int, Callable[[float], Design]]] = [
        ("lighter", 0, 0, light_edit(1.0)),
        ("darker", 2, 0, light_edit(-1.0)),
        ("hue −", 1, 0, hue_edit(-1.0)),
        ("hue +", 1, 4, hue_edit(1.0)),
        ("more chroma", 0, 4, chroma_edit(1.0)),
        ("less chroma", 2, 4, chroma_edit(-1.0)),
    ]
    for row, db in enumerate((1, 0, -1)):
        for col, da in zip((1, 2, 3), (-1, 0, 1), strict=True):
            if da == 0 and db == 0:
                continue
            words = [w for w, d in (("greener", da < 0), ("redder", da > 0),
                                    ("yellower", db > 0), ("bluer", db < 0)) if d]
            norm = 1.0 / math.hypot(da, db)
            tiles.append((" ".join(words), row, col, ab_edit(da * norm, db * norm)))
    out = [Variation("current", 1, 2, design, True)]
    base = design.curve(np.asarray(MANUFACTURE_ANGLES_DEG))
    for label, row, col, edit in tiles:
        new, de = _sized(base, edit, target)
        out.append(Variation(f"{what} {label}", row, col, new, delta_e00=de))
    return out


def _travel_gloss_variations(design: Design, steps: VariationSteps) -> list[Variation]:
    def travel(sign: int) -> Callable[[float], Design]:
        def edit(s: float) -> Design:
            if design.stretched is not None:
                return set_travel(design, design.stretched.tau_deg * (1.0 + 0.1 * s) ** sign)
            control = design.control_points()
            control[:, 2] = control[:, 2] * (1.0 + 0.1 * s) ** sign
            control, flags = clamped_control(control)
            return regenerate(design, control, flags & {"travel_clamped"})
        return edit

    base = design.curve(np.asarray(MANUFACTURE_ANGLES_DEG))
    sized = {dt: _sized(base, travel(dt), steps.delta_e00) for dt in (-1, 1)}
    out = []
    for row, dg in enumerate((1, 0, -1)):
        for col, dt in enumerate((-1, 0, 1)):
            if dt == 0 and dg == 0:
                out.append(Variation("current", row, col, design, True))
                continue
            new, de, words = design, 0.0, []
            if dt:
                new, de = sized[dt]
                words.append("longer travel θc" if dt > 0 else "shorter travel θc")
            gloss_change = 0.0
            if dg:
                new = set_gloss(new, design.gloss_gu + dg * steps.gloss_gu)
                gloss_change = new.gloss_gu - design.gloss_gu
                words.append("glossier" if dg > 0 else "less gloss")
            out.append(Variation(", ".join(words), row, col, new, delta_e00=de,
                                 gloss_change_gu=gloss_change))
    return out


def variations(design: Design, category: str, steps: VariationSteps = VariationSteps()
               ) -> list[Variation]:
    """The variations grid of one category (paper 5.4), the current design once, in the
    centre (see the module docstring for the layout)."""
    if category == "face":
        return _colour_variations(design, 0, steps.delta_e00)
    if category == "flop":
        return _colour_variations(design, 1, steps.delta_e00)
    if category == "travel_gloss":
        return _travel_gloss_variations(design, steps)
    raise ValueError(f"unknown variations category {category!r} (one of {VARIATION_CATEGORIES})")


def grid_shape(category: str) -> tuple[int, int]:
    """(rows, columns) of a category's grid."""
    return (3, 3) if category == "travel_gloss" else (3, 5)
