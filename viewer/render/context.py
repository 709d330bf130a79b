"""OpenGL plumbing: the one place that creates moderngl standalone contexts, and the program cache.

- :func:`standalone_context` makes (once per process) a headless OpenGL 3.3+ core
  context: EGL on Linux (works without a display, e.g. Mesa llvmpipe), the
  platform default elsewhere.
- :func:`shader_source` reads ``gonio_fit/shaders/<name>`` with importlib.resources,
  resolves ``#include "file.glsl"`` lines and inserts ``#define`` lines after the
  ``#version`` line.
- :func:`program` compiles and links a (vertex, fragment, defines) combination once
  per context and returns the cached program afterwards.
- :func:`mip_texture` makes a float texture from its whole mip chain, given level by
  level (no ``glGenerateMipmap``: on llvmpipe its first call compiles a blit shader,
  about 0.2 s of a fresh process).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import importlib.resources
import re
import sys
from collections.abc import Mapping, Sequence

import moderngl
import numpy as np

__all__ = [
    "mip_texture",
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


_GL_TEXTURE_2D, _GL_FLOAT = 0x0DE1, 0x1406
_GL_TEXTURE_BASE_LEVEL, _GL_TEXTURE_MAX_LEVEL = 0x813C, 0x813D
_GL_FORMATS = {1: (0x822E, 0x1903), 2: (0x8230, 0x8227), 3: (0x8815, 0x1907),
               4: (0x8814, 0x1908)}  # components -> (R/RG/RGB/RGBA32F, R/RG/RGB/RGBA)
_GL_CALLS: dict[str, object] | None = None


def _gl_calls() -> dict[str, object]:
    """glTexImage2D and glTexParameteri of the current EGL context ({} where there is no
    EGL: then :func:`mip_texture` lets GL allocate the chain)."""
    global _GL_CALLS
    if _GL_CALLS is None:
        _GL_CALLS = {}
        egl = None
        if sys.platform.startswith("linux"):
            try:
                egl = ctypes.CDLL(ctypes.util.find_library("EGL") or "libEGL.so.1")
            except OSError:
                pass
        if egl is not None:
            get = egl.eglGetProcAddress
            get.restype, get.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
            u, i, p = ctypes.c_uint, ctypes.c_int, ctypes.c_void_p
            sigs = {"glTexImage2D": (u, i, i, i, i, i, u, u, p), "glTexParameteri": (u, u, i)}
            calls = {k: get(k.encode()) for k in sigs}
            if all(calls.values()):
                _GL_CALLS = {k: ctypes.CFUNCTYPE(None, *sigs[k])(calls[k]) for k in sigs}
    return _GL_CALLS


def mip_texture(ctx: moderngl.Context, levels: Sequence[np.ndarray]) -> moderngl.Texture:
    """A float32 texture whose mip levels are ``levels`` ((h, w, c) arrays, each level's
    size floor(previous / 2), as a GL mip chain), with trilinear filtering. In the
    process's EGL context the levels are defined one by one (``glTexImage2D``); anywhere
    else, or on a GL error, GL allocates the chain (``build_mipmaps``) and the levels
    are written over it: the same texture either way (tested)."""
    levels = [np.ascontiguousarray(a, dtype=np.float32) for a in levels]
    h0, w0, comp = levels[0].shape
    tex = ctx.texture((w0, h0), comp, levels[0].tobytes(), dtype="f4")
    calls = _gl_calls() if ctx is _CONTEXT else {}
    done = False
    if calls:
        internal, fmt = _GL_FORMATS[comp]
        ctx.error  # noqa: B018 (clears an earlier error, so that ours is seen)
        tex.use(0)  # bound to unit 0: the calls below act on it
        for level, a in enumerate(levels[1:], start=1):
            calls["glTexImage2D"](_GL_TEXTURE_2D, level, internal, a.shape[1], a.shape[0], 0,
                                  fmt, _GL_FLOAT, a.ctypes.data)
        calls["glTexParameteri"](_GL_TEXTURE_2D, _GL_TEXTURE_BASE_LEVEL, 0)
        calls["glTexParameteri"](_GL_TEXTURE_2D, _GL_TEXTURE_MAX_LEVEL, len(levels) - 1)
        done = ctx.error == "GL_NO_ERROR"
    if not done:
        tex.build_mipmaps(0, len(levels) - 1)  # allocates the chain; replaced next
        for level, a in enumerate(levels[1:], start=1):
            tex.write(a.tobytes(), level=level)
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    return tex
