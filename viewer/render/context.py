"""OpenGL plumbing: the one place that creates moderngl standalone contexts, and the program cache.

- :func:`standalone_context` makes (once per process) a headless OpenGL 3.3+ core
  context: EGL on Linux (works without a display, e.g. Mesa llvmpipe), the
  platform default elsewhere.
- :func:`shader_source` reads ``gonio_fit/shaders/<name>`` with importlib.resources,
  resolves ``#include "file.glsl"`` lines and inserts ``#define`` lines after the
  ``#version`` line.
- :func:`program` compiles and links a (vertex, fragment, defines) combination once
  per context and returns the cached program afterwards.
"""

from __future__ import annotations

import importlib.resources
import re
import sys
from collections.abc import Mapping

import moderngl

__all__ = [
    "program",
    "release_standalone_context",
    "shader_names",
    "shader_source",
    "standalone_context",
]

_CONTEXT: moderngl.Context | None = None
_PROGRAMS: dict[tuple, tuple[moderngl.Context, moderngl.Program]] = {}
_PARKING: dict[int, tuple[moderngl.Context, moderngl.Framebuffer]] = {}
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)


def standalone_context() -> moderngl.Context:
    """The process's headless context (created on first use; EGL on Linux)."""
    global _CONTEXT
    if _CONTEXT is None:
        if sys.platform.startswith("linux"):
            _CONTEXT = moderngl.create_standalone_context(require=330, backend="egl")
        else:
            _CONTEXT = moderngl.create_standalone_context(require=330)
    return _CONTEXT


def release_standalone_context() -> None:
    """Release the process's context and the programs compiled in it."""
    global _CONTEXT
    if _CONTEXT is not None:
        for key in [k for k, (ctx, _) in _PROGRAMS.items() if ctx is _CONTEXT]:
            _PROGRAMS.pop(key)[1].release()
        _CONTEXT.release()
        _CONTEXT = None


def parking_framebuffer(ctx: moderngl.Context) -> moderngl.Framebuffer:
    """A 1x1 framebuffer to bind before releasing the bound one.

    A standalone context has no default framebuffer; moderngl re-binds the current
    framebuffer after creating objects, which fails (GL_INVALID_OPERATION) when that
    framebuffer was deleted.
    """
    cached = _PARKING.get(id(ctx))
    if cached is None or cached[0] is not ctx:
        fbo = ctx.simple_framebuffer((1, 1))
        _PARKING[id(ctx)] = (ctx, fbo)
        return fbo
    return cached[1]


def shader_names() -> list[str]:
    """All .glsl files shipped in gonio_fit.shaders."""
    root = importlib.resources.files("gonio_fit.shaders")
    return sorted(p.name for p in root.iterdir() if p.name.endswith(".glsl"))


def _read(name: str) -> str:
    return importlib.resources.files("gonio_fit.shaders").joinpath(name).read_text("utf-8")


def shader_source(name: str, defines: Mapping[str, object] | None = None) -> str:
    """Shader text with includes resolved and ``#define``s after ``#version``."""

    def expand(text: str, seen: tuple[str, ...]) -> str:
        def include(match: re.Match) -> str:
            inc = match.group(1)
            if inc in seen:
                raise ValueError(f"shader include cycle: {' -> '.join((*seen, inc))}")
            return expand(_read(inc), (*seen, inc))

        return _INCLUDE.sub(include, text)

    text = expand(_read(name), (name,))
    lines = text.splitlines()
    if not lines or not lines[0].startswith("#version"):
        raise ValueError(f"shader {name} must start with a #version line")
    define_lines = [f"#define {k} {v}".rstrip() for k, v in sorted((defines or {}).items())]
    return "\n".join([lines[0], *define_lines, *lines[1:]]) + "\n"


def program(
    ctx: moderngl.Context,
    vertex: str,
    fragment: str,
    defines: Mapping[str, object] | None = None,
) -> moderngl.Program:
    """The linked program for (vertex file, fragment file, defines), cached per context."""
    frozen = tuple(sorted((str(k), str(v)) for k, v in (defines or {}).items()))
    key = (id(ctx), vertex, fragment, frozen)
    cached = _PROGRAMS.get(key)
    if cached is not None and cached[0] is ctx:
        return cached[1]
    d = dict(frozen)
    prog = ctx.program(
        vertex_shader=shader_source(vertex, d), fragment_shader=shader_source(fragment, d)
    )
    _PROGRAMS[key] = (ctx, prog)
    return prog
