"""Undo/redo and the palette (paper section 5.6), as immutable values."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence

from gonio_fit.viewer.design.state import Design

__all__ = ["History", "Palette", "display_names"]


@dataclasses.dataclass(frozen=True)
class History:
    """Undo/redo: ``past`` (oldest first), ``present``, ``future`` (next redo first)."""

    present: Design
    past: tuple[Design, ...] = ()
    future: tuple[Design, ...] = ()
    limit: int = 500

    def commit(self, design: Design) -> History:
        """Make ``design`` current; a no-op when it equals the present one."""
        if design == self.present:
            return self
        past = (self.past + (self.present,))[-self.limit :]
        return History(design, past, (), self.limit)

    @property
    def can_undo(self) -> bool:
        return bool(self.past)

    @property
    def can_redo(self) -> bool:
        return bool(self.future)

    def undo(self) -> History:
        if not self.past:
            return self
        return History(self.past[-1], self.past[:-1], (self.present,) + self.future, self.limit)

    def redo(self) -> History:
        if not self.future:
            return self
        return History(self.future[0], self.past + (self.present,), self.future[1:], self.limit)


@dataclasses.dataclass(frozen=True)
class Palette:
    """The designs kept in this session (paper 5.6), in the user's order."""

    entries: tuple[Design, ...] = ()

    def add(self, design: Design) -> Palette:
        """Append ``design`` unless an equal design is already there."""
        if design in self.entries:
            return self
        return Palette(self.entries + (design,))

    def remove(self, index: int) -> Palette:
        return Palette(self.entries[:index] + self.entries[index + 1 :])

    def rename(self, index: int, name: str) -> Palette:
        """Entry ``index`` under a new name (blank names are refused: kept as it was)."""
        name = name.strip()
        if not name or not 0 <= index < len(self.entries):
            return self
        entries = list(self.entries)
        entries[index] = dataclasses.replace(entries[index], name=name)
        return Palette(tuple(entries))

    def move(self, index: int, to: int) -> Palette:
        """Entry ``index`` moved to position ``to`` (clamped to the ends)."""
        if not 0 <= index < len(self.entries):
            return self
        entries = list(self.entries)
        d = entries.pop(index)
        entries.insert(max(0, min(int(to), len(entries))), d)
        return Palette(tuple(entries))

    def names(self) -> list[str]:
        return display_names(self.entries)

    def __len__(self) -> int:
        return len(self.entries)

    def save(self, path: str | os.PathLike) -> None:
        from gonio_fit.viewer.design.library import save_designs

        save_designs(path, self.entries)

    @staticmethod
    def load(path: str | os.PathLike) -> Palette:
        from gonio_fit.viewer.design.library import load_designs

        return Palette(tuple(load_designs(path)))


def display_names(designs: Sequence[Design]) -> list[str]:
    """Names a person can tell apart: a name shared by several designs gets their
    illumination angle ("Red Metallic · 15° ill."), and a number where that is shared too.
    """
    def with_illumination(d: Design) -> str:
        if d.illumination_deg is None:
            return d.name
        return f"{d.name} · {d.illumination_deg:g}° ill."

    count: dict[str, int] = {}
    for d in designs:
        count[d.name] = count.get(d.name, 0) + 1
    first = [with_illumination(d) if count[d.name] > 1 else d.name for d in designs]
    seen: dict[str, int] = {}
    total = {n: first.count(n) for n in first}
    out = []
    for n in first:
        seen[n] = seen.get(n, 0) + 1
        out.append(f"{n} ({seen[n]})" if total[n] > 1 else n)
    return out
