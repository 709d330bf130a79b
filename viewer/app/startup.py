"""The window's first frame, asked for before the window exists (issue 13, item 5).

No widgets here (only :mod:`.render_client`'s QtCore object): ``gonio view`` starts
the render process before it reads its documents (:func:`launch_renderer`, no Qt:
the child makes the scene, the environment and its lights meanwhile) and asks for
the first frame as soon as the designs are read (:func:`start_renderer`), so the
child imports the renderer, compiles its shaders and draws while this process
imports the widget toolkit and builds the window (seconds on a small machine). The
first frame is a preview (``SceneSettings.preview``: shaded at half size without
multisampling, about half the cost of a full first frame); the window asks for the
full frame itself, and it follows.

The view's state and the settings of a frame are plain functions of the window's
``view`` dictionary, so the early request and the window's own are built the same way.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

__all__ = ["DEFAULT_RENDER_SIZE", "PendingFrame", "initial_view", "launch_renderer",
           "light_dir", "settings_kw", "shape_view", "start_renderer"]

#: The 3-D view's render size until the view reports its own.
DEFAULT_RENDER_SIZE = (420, 420)


def shape_view(shape: str) -> dict[str, float]:
    """The camera a shape is first seen from (:data:`camera.DEFAULT_VIEWS` and
    ``DEFAULT_DISTANCES``: the car from the front three-quarter above, closer)."""
    from gonio_fit.viewer.render.camera import DEFAULT_DISTANCES, DEFAULT_VIEWS
    from gonio_fit.viewer.render.scene import SceneSettings

    yaw, pitch = DEFAULT_VIEWS.get(shape, (SceneSettings.yaw_deg, SceneSettings.pitch_deg))
    return {"yaw_deg": float(yaw), "pitch_deg": float(pitch),
            "distance": float(DEFAULT_DISTANCES.get(shape, SceneSettings.distance))}


def initial_view(shape: str = "sphere") -> dict[str, Any]:
    """What the view shows when the window opens."""
    return {"shape": shape, "env": "booth", **shape_view(shape), "light_az": 30.0,
            "light_el": 40.0, "display": "srgb", "debug_gamut": False, "split": False}


def light_dir(azimuth_deg: float, elevation_deg: float) -> tuple[float, float, float]:
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return (math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az))


def settings_kw(view: dict[str, Any], *, split: bool = False, thumb: bool = False
                ) -> dict[str, Any]:
    """``SceneSettings`` arguments of a frame of ``view`` (``thumb``: a variation tile;
    ``split``: the standard on the left half, where one is set)."""
    v = view
    return dict(
        shape=v["shape"], env=v["env"], light_dir=light_dir(v["light_az"], v["light_el"]),
        yaw_deg=v["yaw_deg"], pitch_deg=v["pitch_deg"], distance=v["distance"],
        display=v["display"], debug_gamut=False if thumb else v["debug_gamut"],
        split=not thumb and bool(v["split"]) and split,
    )


class PendingFrame:
    """The answer to a frame asked for before the window could show it: kept until the
    window takes it (:meth:`take`), or handed straight on once it has."""

    def __init__(self, preview: bool) -> None:
        self.preview = preview
        self.answer: tuple | None = None
        self._show: Callable[..., Any] | None = None

    def __call__(self, img, seconds: float, error: str) -> None:
        if self._show is None:
            self.answer = (img, seconds, error)
        else:
            self._show(img, seconds, error)

    def take(self, show: Callable[..., Any]) -> tuple | None:
        """From now on answers go to ``show``; returns one that came before, if any."""
        self._show = show
        answer, self.answer = self.answer, None
        return answer


def _first_settings(shape: str) -> dict[str, Any]:
    return {**settings_kw(initial_view(shape)), "preview": True}


def launch_renderer(shape: str = "sphere", size: tuple[int, int] = DEFAULT_RENDER_SIZE):
    """The render process started now (no Qt, no design yet), making the first frame's
    scene, environment and lights (:func:`.render_server.launch`); hand it to
    :func:`start_renderer`. ``None`` where it could not start."""
    from gonio_fit.viewer.app import render_server

    try:
        return render_server.launch(prepare=("view", tuple(size), _first_settings(shape)))
    except Exception:  # the window starts its own
        return None


def start_renderer(design, shape: str = "sphere",
                   size: tuple[int, int] = DEFAULT_RENDER_SIZE, launched=None):
    """(render client, pending first frame): the render process started (or ``launched``
    adopted, :func:`launch_renderer`) and asked for the preview of ``design`` as the
    window will first show it."""
    from gonio_fit.viewer.app.render_client import RenderClient
    from gonio_fit.viewer.app.render_server import scene_design

    client = RenderClient(launched=launched)
    pending = PendingFrame(preview=True)
    client.view(RenderClient.frame_args("view", size, _first_settings(shape),
                                        scene_design(design), None), pending)
    return client, pending
