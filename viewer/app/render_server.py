"""The viewer's frames drawn in a child process, so the UI thread never waits for one
(issue 13, item 5). No Qt here: the child imports only the renderer.

Why a process and not a thread: moderngl holds the GIL while llvmpipe draws. Measured
on the project's machine, a Python loop on the main thread stopped for the whole
0.9-1.1 s of each 420² frame a worker *thread* drew, so a render thread would still
freeze the window; a process does not.

The protocol is three kinds of request on one :mod:`multiprocessing` connection, each
``(kind, tag, args)`` answered by ``(tag, result, seconds, error)``:

- ``"frame"``: ``(role, size, settings, design, standard)`` -> (H, W, 3) uint8 image
  in the role's own scene (the view's, resized for a drag's preview), drawn
  by :func:`draw_frame` (the same function the window's synchronous path uses);
  ``design``/``standard`` are pickled :func:`scene_design` dictionaries: the child
  keeps the last few unpickled, so an unchanged design keeps its colour table;
- ``"grid"``: ``(size, settings, designs)`` -> a list of (H, W, 3) uint8 images, one
  per pickled design, drawn in one pass by :func:`draw_grid` in the tiles' scene (a
  Variations grid: one request instead of one frame per tile);
- ``"wheel"``: the a*-b* wheel image (:func:`gonio_fit.viewer.design.gamut.wheel_rgb`);
- ``None``: quit.

After its first frame of an environment the child makes that environment's whole
gloss ladder on a thread (:func:`_ladder_in_background`), so no gloss change waits
for a prefilter; that, and writing the cache files its first frame made, wait for
its first full frame (or grid), then until the window has asked for nothing for
:data:`BACKGROUND_IDLE_S` (the wheel and the full frame that follow the first
preview have the process to themselves).

The child is forked where that is safe (Linux, and no OpenGL context yet in the
parent, whose driver state a fork would copy half-alive): it then starts at once,
with every module already imported. Otherwise it is spawned and imports the renderer
first (seconds). It exits when the window's end of the connection closes.

:func:`launch` starts it without Qt, before the window's process has read its
documents (``gonio view``), with what its first frame will need whatever the design:
the scene of that role, size and settings, its environment and the environment's
lights (``prepare``), made while the window's process reads the documents and
imports the widgets; the client adopts it later (:class:`.render_client.RenderClient`).
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import sys
import threading
import time
from typing import Any

import numpy as np

__all__ = ["draw_frame", "draw_grid", "launch", "scene_design", "serve", "start_method"]

#: Unpickled designs the child keeps (by their pickled bytes).
_DESIGN_MEMO = 8
#: The child's niceness after its first frame (the window's threads keep 0).
NICE = 10
#: How long the window must ask for nothing, after the child's first full frame (or
#: grid), before the child writes its held cache files and makes the gloss ladder
#: (the wheel and the full frame that follow the first preview do not share the
#: process with them).
BACKGROUND_IDLE_S = 0.1


def scene_design(d) -> dict[str, Any]:
    """What the renderer needs of a :class:`~gonio_fit.viewer.design.Design`: the
    arguments of ``Scene.set_design`` (the curve only where it is not the bare
    clamped quadratic: a measured design's residual layer, a stretched model)."""
    own = d.residual is not None or d.stretched is not None
    return {"control_points": d.control_points(), "gloss_gu": float(d.gloss_gu),
            "illuminant": d.illuminant, "observer": d.observer,
            "curve": d.curve if own else None}


def draw_frame(scene, size: tuple[int, int], settings, design: dict,
               standard: dict | None) -> np.ndarray:
    """One display frame of ``design`` (and, with ``settings.split``, ``standard`` on
    the renderer's own left half) at ``size``."""
    if (scene.width, scene.height) != tuple(size):
        scene.resize(*size)
    scene.set_settings(settings)
    scene.set_design(**design)
    if standard is None:
        scene.set_standard(None)
    else:
        std = dict(standard)
        std.pop("curve", None)  # Scene.set_standard takes no curve (yet)
        scene.set_standard(**std)
    return scene.render()


def draw_grid(scene, size: tuple[int, int], settings, designs: list[dict]) -> list[np.ndarray]:
    """Display frames of ``designs`` at ``size``, drawn together (``Scene.render_tiles``;
    ``settings`` without split or preview)."""
    if (scene.width, scene.height) != tuple(size):
        scene.resize(*size)
    scene.set_settings(settings)
    scene.set_standard(None)
    return scene.render_tiles(list(designs))


def start_method() -> str:
    """``fork`` where the parent has no OpenGL context yet (Linux), else ``spawn``."""
    gl = sys.modules.get("gonio_fit.viewer.render.context")
    gl_started = gl is not None and getattr(gl, "_CONTEXT", None) is not None
    if (sys.platform.startswith("linux") and not gl_started
            and "fork" in multiprocessing.get_all_start_methods()):
        return "fork"
    return "spawn"


def _answer(kind: str, args, scenes: dict, memo: dict) -> Any:
    if kind == "wheel":
        from gonio_fit.viewer.design.gamut import wheel_rgb

        return wheel_rgb(*args)
    if kind not in ("frame", "grid"):
        raise ValueError(f"unknown request {kind!r}")
    from gonio_fit.viewer.render.scene import Scene, SceneSettings

    def load(blob):
        if blob is None:
            return None
        if blob not in memo:
            if len(memo) >= _DESIGN_MEMO:
                memo.pop(next(iter(memo)))
            memo[blob] = pickle.loads(blob)
        return memo[blob]

    def scene_for(role, size):
        if role not in scenes:
            scenes[role] = Scene(width=size[0], height=size[1])
        return scenes[role]

    if kind == "grid":
        size, settings_kw, blobs = args
        return draw_grid(scene_for("tile", size), size, SceneSettings(**settings_kw),
                         [load(b) for b in blobs])
    role, size, settings_kw, design_b, standard_b = args
    return draw_frame(scene_for(role, size), size, SceneSettings(**settings_kw), load(design_b),
                      load(standard_b))


def _prepare(scenes: dict, role: str, size: tuple[int, int], settings_kw: dict) -> None:
    """Make the ``role`` scene at ``size`` with ``settings_kw``, its environment and the
    environment's lights: what a first frame needs before it knows its design."""
    from gonio_fit.viewer.render.scene import Scene, SceneSettings

    scene = scenes[role] = Scene(width=size[0], height=size[1])
    scene.set_settings(SceneSettings(**settings_kw))
    scene.environment()
    if scene.settings.env_lights:
        scene.env_light_set()


def launch(prepare: tuple | None = None, method: str | None = None) -> tuple:
    """(process, the window's end of its connection, start method): the render process
    started now, without Qt; with ``prepare`` = (role, size, settings keywords) it makes
    that scene, its environment and lights before its first request (:func:`_prepare`)."""
    method = method or start_method()
    mp = multiprocessing.get_context(method)
    mine, theirs = mp.Pipe(duplex=True)
    args = (theirs, mine) if method == "fork" else (theirs, None)
    proc = mp.Process(target=serve, args=args, kwargs={"prepare": prepare}, daemon=True,
                      name="gonio-render")
    proc.start()
    theirs.close()
    return proc, mine, method


def _lower_priority() -> None:
    """Every thread of this process (llvmpipe's are made with the first context) at
    :data:`NICE`: on Linux a niceness belongs to a thread, not to the process."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        tids = [0]
    for tid in tids:
        try:
            os.setpriority(os.PRIO_PROCESS, tid, NICE)
        except (AttributeError, OSError):  # not on this platform, or not allowed
            pass


def _ladder_in_background(scenes: dict, laddered: set[str]) -> None:
    """Every gloss level of each scene's environment made once, on a thread of this
    process (``Environment.make_ladder``: from the disk cache, else prefiltered), so
    that a later gloss change never waits for a prefilter. Started after a frame (the
    environment is made by then; threads made after :func:`_lower_priority` inherit
    its niceness)."""
    for scene in scenes.values():
        spec = str(scene.settings.env)
        if spec in laddered:
            continue
        laddered.add(spec)
        try:
            env = scene.environment()
        except Exception:  # the frame reported it
            continue
        threading.Thread(target=_make_ladder, args=(env,), name=f"gonio-ladder-{spec}",
                         daemon=True).start()


def _make_ladder(env) -> None:
    try:
        env.make_ladder()
    except Exception:  # a level that fails is made (and reported) by the frame needing it
        pass


def serve(conn, other_end=None, prepare: tuple | None = None) -> None:
    """The child's loop: answer requests until ``None`` or the connection closes
    (``prepare``: as in :func:`launch`, first)."""
    if other_end is not None:
        other_end.close()  # a forked child holds the window's end too: EOF needs it shut
    scenes: dict = {}
    niced = False
    from gonio_fit.viewer.render import environment

    environment.defer_writes(True)  # the first frame does not wait for its cache files
    if prepare is not None:
        try:
            _prepare(scenes, *prepare)
        except Exception:  # the first frame makes (and reports) what failed here
            scenes.clear()
    laddered: set[str] = set()
    memo: dict = {}
    writes_held = True
    ladder_due = False
    settled = False  # a full frame or a grid answered (not only previews)
    try:
        while True:
            if (settled and (writes_held or ladder_due)
                    and not conn.poll(BACKGROUND_IDLE_S)):
                # Idle: what waited for the first frames (the window's full frame and
                # wheel follow its preview at once) starts now, on threads.
                if writes_held:
                    writes_held = False
                    threading.Thread(target=environment.defer_writes, args=(False,),
                                     name="gonio-cache-writes", daemon=True).start()
                if ladder_due:
                    ladder_due = False
                    _ladder_in_background(scenes, laddered)
            try:
                msg = conn.recv()
            except (EOFError, OSError, KeyboardInterrupt):
                return
            if msg is None:
                return
            kind, tag, args = msg
            t0 = time.perf_counter()
            try:
                out, error = _answer(kind, args, scenes, memo), ""
            except Exception as exc:  # reported to the window, which keeps running
                out, error = None, f"{type(exc).__name__}: {exc}"
            try:
                conn.send((tag, out, time.perf_counter() - t0, error))
            except (OSError, BrokenPipeError, KeyboardInterrupt):
                return
            if not niced:
                # After the first answer (the first frame, at full speed): yield the
                # cores to the window whenever both want them. llvmpipe's threads would
                # otherwise take both cores of a small machine and the UI thread would
                # wait for one.
                niced = True
                _lower_priority()
            ladder_due = ladder_due or kind in ("frame", "grid")
            settled = settled or kind == "grid" or (
                kind == "frame" and not args[2].get("preview", False))
    finally:
        if writes_held:
            environment.defer_writes(False)  # closed before it was idle: written now
