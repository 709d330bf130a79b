"""The window's side of the render process (:mod:`.render_server`).

:class:`RenderClient` sends one request at a time and keeps the rest, newest view
frame first: a drag that outruns the renderer skips the frames it has moved past
instead of queueing them (the view shows the latest design as soon as the frame in
flight is done), then a wheel, then variation tiles in order. A reader thread waits
for the answers (``recv`` releases the GIL) and hands them to the UI thread through
a queued Qt signal, so the UI thread only ever sends and shows.
"""

from __future__ import annotations

import itertools
import pickle
import threading
import time
from collections.abc import Callable
from typing import Any

from gonio_fit.viewer.app import render_server
from gonio_fit.viewer.app.qt import QtCore

__all__ = ["RenderClient"]

Callback = Callable[[Any, float, str], None]


class RenderClient(QtCore.QObject):
    """A render process and its request queue. ``alive`` turns False if it dies."""

    _relay = QtCore.Signal(object)

    def __init__(self, method: str | None = None, launched: tuple | None = None) -> None:
        """``launched``: a render process already started (:func:`.render_server.launch`,
        its (process, connection, method)), adopted instead of starting one."""
        super().__init__()
        if launched is None:
            launched = render_server.launch(method=method)
        self._proc, self._conn, self.method = launched
        self._tags = itertools.count()
        self._send_lock = threading.Lock()
        #: (tag, callback, asked at, is a view frame, args) of the request in flight.
        self._in_flight: tuple | None = None
        self._view: tuple | None = None
        self._wheel: tuple | None = None
        self._tiles: list[tuple] = []
        self.alive = True
        self.error = ""
        #: Seconds from each view frame's request to its answer (the latest 200).
        self.view_latency_s: list[float] = []
        self._relay.connect(self._arrived, QtCore.Qt.ConnectionType.QueuedConnection)
        self._reader = threading.Thread(target=self._read, name="gonio-render-reader",
                                        daemon=True)
        self._reader.start()

    # -- requests ------------------------------------------------------------------

    @staticmethod
    def frame_args(role: str, size, settings_kw: dict, design: dict,
                   standard: dict | None) -> tuple:
        """A frame request; ``role`` names its scene in the child ("view": Variations
        tiles go as one :meth:`grid` request, in the tiles' own scene)."""
        return (role, tuple(size), settings_kw, pickle.dumps(design),
                None if standard is None else pickle.dumps(standard))

    def view(self, args: tuple, done: Callback) -> None:
        """Draw the 3-D view (replaces a view request not yet sent). The same frame as the
        one in flight is not drawn twice: its answer goes to ``done`` instead."""
        flight = self._in_flight
        if flight is not None and flight[3] and flight[4] == args:
            self._in_flight = (*flight[:1], done, *flight[2:])
            self._view = None
            return
        self._view = ("frame", args, done, time.perf_counter())
        self._pump()

    @staticmethod
    def grid_args(size, settings_kw: dict, designs: list[dict]) -> tuple:
        """A grid request: every design at ``size`` in one pass (Variations)."""
        return (tuple(size), settings_kw, [pickle.dumps(d) for d in designs])

    def grid(self, args: tuple, done: Callback) -> None:
        """Draw a Variations grid in one request (replaces the tiles and any grid not yet
        sent); ``done`` gets the list of images, one per design."""
        self._tiles = [("grid", args, done, time.perf_counter())]
        self._pump()

    def wheel(self, args: tuple, done: Callback) -> None:
        self._wheel = ("wheel", args, done, time.perf_counter())
        self._pump()

    @property
    def idle(self) -> bool:
        return self._in_flight is None and not (self._view or self._wheel or self._tiles)

    def _pump(self) -> None:
        if self._in_flight is not None or not self.alive:
            return
        is_view = self._view is not None
        if is_view:
            req, self._view = self._view, None
        elif self._wheel is not None:
            req, self._wheel = self._wheel, None
        elif self._tiles:
            req = self._tiles.pop(0)
        else:
            return
        kind, args, done, asked = req
        tag = next(self._tags)
        self._in_flight = (tag, done, asked, is_view, args)
        try:
            with self._send_lock:
                self._conn.send((kind, tag, args))
        except (OSError, BrokenPipeError, ValueError) as exc:
            self._died(f"render process gone: {exc}")

    # -- answers -------------------------------------------------------------------

    def _read(self) -> None:
        while True:
            try:
                msg = self._conn.recv()
            except (EOFError, OSError):
                msg = None
            try:
                self._relay.emit(msg)
            except RuntimeError:  # this object was deleted (the window closed): no one waits
                return
            if msg is None:
                return

    def _arrived(self, msg) -> None:
        if msg is None:
            self._died("render process ended")
            return
        tag, out, seconds, error = msg
        flight, self._in_flight = self._in_flight, None
        if flight is not None and flight[0] == tag:
            _, done, asked, is_view, _ = flight
            if is_view:
                self.view_latency_s = [*self.view_latency_s[-199:], time.perf_counter() - asked]
            done(out, seconds, error)
        self._pump()

    def _died(self, why: str) -> None:
        if not self.alive:
            return
        self.alive = False
        self.error = why
        flight, self._in_flight = self._in_flight, None
        pending = [r for r in (self._view, self._wheel, *self._tiles) if r is not None]
        self._view = self._wheel = None
        self._tiles = []
        if flight is not None:
            flight[1](None, 0.0, why)
        for _, _, done, _ in pending:
            done(None, 0.0, why)

    def close(self, timeout: float = 2.0) -> None:
        """Ask the process to quit, then make sure it has."""
        self.alive = False
        try:
            with self._send_lock:
                self._conn.send(None)
        except (OSError, BrokenPipeError, ValueError):
            pass
        self._proc.join(timeout)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout)
        self._conn.close()
