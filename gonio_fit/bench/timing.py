"""The one timing helper of the benchmarks (on :mod:`timeit`).

Speed goals are checked in benchmarks, never in timed unit tests. Report ratios
measured side by side in one run: the machines are noisy, so the best of several
repeats is the figure to compare, and the median says how noisy it was.
"""

from __future__ import annotations

import dataclasses
import statistics
import timeit
from collections.abc import Callable

__all__ = ["Timing", "time_call"]


@dataclasses.dataclass(frozen=True)
class Timing:
    """Seconds per call: best and median over the repeats, and the calls per repeat."""

    best_s: float
    median_s: float
    number: int
    repeat: int


def time_call(fn: Callable[[], object], *, repeat: int = 5, number: int | None = None,
              min_time_s: float = 0.2) -> Timing:
    """Time ``fn()``: ``number`` calls per repeat (chosen by ``timeit``'s autorange so
    one repeat lasts at least ``min_time_s`` when not given), ``repeat`` repeats."""
    timer = timeit.Timer(fn)
    if number is None:
        number = 1
        while True:
            if timer.timeit(number) >= min_time_s or number >= 1_000_000:
                break
            number *= 2
    runs = [t / number for t in timer.repeat(repeat=repeat, number=number)]
    return Timing(min(runs), statistics.median(runs), number, repeat)
