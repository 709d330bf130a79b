"""Compile the live-refit kernel off the UI thread while the window opens (issue 13, item 5).

:func:`gonio_fit.fit_one` compiles once per number of angles; the first refit of a
5-angle design would freeze the window for seconds. :class:`FitWarmup` runs one
dummy fit per angle count the editor can reach (every opened design's, the export's)
on a background thread; the window asks :meth:`ready` before a refit on the UI
thread and, while a count is still compiling, holds the edit until it is.

Then it loads the ΔE00 path (one :func:`gonio_fit.qc.delta_e00`: the variations'
steps and the comparison with a standard use it). Last it runs ``then`` (the window
passes the illuminant switch's white points, adaptation and display matrices: the
whites of A and F11 from the value cache, else computed by colour-science, whose
import costs seconds; D65's and the matrices need no colour-science) and
sets :attr:`FitWarmup.prepared`; the window shows the data's own light until then.

It does not load fit_one's compiled path (:func:`gonio_fit.fit.load_fit_one`): that is
about 1.5 s of imports (numba, its registries, scipy) holding the GIL, and done while a
designer dragged it stalled the drag by up to 193 ms (`gonio bench viewer`, alternating
with and without it), while the numpy refit costs about 4 ms of the 100 ms budget.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

import numpy as np

__all__ = ["FitWarmup"]


class FitWarmup:
    def __init__(self, angle_counts: Iterable[int],
                 then: Callable[[], None] | None = None, start: bool = True) -> None:
        """``start`` False: queue only, until :meth:`start` (the window lets its first
        frame have the cores first)."""
        self._lock = threading.Lock()
        self._then = then
        self.started = start
        self._done: set[int] = set()
        self._queue: list[int] = []
        self.seconds: dict[int, float] = {}
        #: How long importing the colour reference took (None until done).
        self.colour_s: float | None = None
        self.error = ""
        #: Set once the colour reference and ``then`` are done (an illuminant switch
        #: waits for it rather than computing on the UI thread).
        self.prepared = threading.Event()
        self._thread: threading.Thread | None = None
        self.add(angle_counts)

    def add(self, angle_counts: Iterable[int]) -> None:
        """Queue more angle counts (a newly opened file); starts the worker if idle."""
        with self._lock:
            for n in sorted(set(int(n) for n in angle_counts)):
                if n >= 3 and n not in self._done and n not in self._queue:
                    self._queue.append(n)
            start = (self.started and bool(self._queue)
                     and (self._thread is None or not self._thread.is_alive()))
            if start:
                self._thread = threading.Thread(target=self._run, name="gonio-warmup",
                                                daemon=True)
                self._thread.start()

    def start(self) -> None:
        """Begin the queued work (once; later calls do nothing)."""
        if not self.started:
            self.started = True
            self.add(())

    def _run(self) -> None:
        from gonio_fit.fit import fit_one

        while True:
            with self._lock:
                n = self._queue[0] if self._queue else None
            if n is None:
                if self.colour_s is None:
                    self._prepare_colour()
                    self._run_then()
                    self.prepared.set()
                with self._lock:
                    if not self._queue:
                        return
                continue
            t0 = time.perf_counter()
            try:
                angles = np.linspace(15.0, 110.0, n)
                lab = np.stack([80.0 - 0.5 * angles, 0.1 * angles, 20.0 - 0.1 * angles])
                fit_one(angles, lab)
            except Exception as exc:  # a failed warm-up only means the first edit compiles
                self.error = str(exc)
            with self._lock:
                self._queue.remove(n)
                self._done.add(n)
                self.seconds[n] = time.perf_counter() - t0

    def _prepare_colour(self) -> None:
        t0 = time.perf_counter()
        try:
            from gonio_fit.qc import delta_e00

            delta_e00(np.array([50.0, 10.0, 10.0]), np.array([50.0, 11.0, 10.0]))
        except Exception as exc:  # only means the first grid imports it
            self.error = str(exc)
        self.colour_s = time.perf_counter() - t0

    def _run_then(self) -> None:
        if self._then is not None:
            try:
                self._then()
            except Exception as exc:  # only means the first use computes it
                self.error = str(exc)

    def ready(self, n: int) -> bool:
        """Whether a refit of ``n`` angles runs without compiling (or cannot be helped)."""
        with self._lock:
            return n in self._done or n not in self._queue

    def wait(self, timeout: float | None = None) -> bool:
        self.start()
        t = self._thread
        if t is not None:
            t.join(timeout)
        return t is None or not t.is_alive()
