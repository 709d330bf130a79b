"""Image files: OpenEXR / Radiance HDR / PNG through OpenImageIO, written atomically.

The one image reader and writer of the project (environment maps, the prefilter
cache, ``gonio render`` output, the viewer's EXR export). OpenImageIO is imported
inside the functions so that importing this module stays light.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gonio_fit.io.atomic import atomic_path

__all__ = ["load_image", "save_image"]


def load_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image (.hdr, .exr, .png, ...) as (H, W, 3) float32 with OpenImageIO."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(os.fspath(path))
    if buf.has_error:
        raise ValueError(f"{path}: cannot read image: {buf.geterror()}")
    pixels = buf.get_pixels(oiio.FLOAT)
    if buf.has_error or pixels is None or pixels.size == 0:
        raise ValueError(f"{path}: cannot read image: {buf.geterror()}")
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    if pixels.shape[-1] == 1:
        pixels = np.repeat(pixels, 3, axis=-1)
    return np.ascontiguousarray(pixels[..., :3])


def save_image(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write (H, W, 3) float32 (EXR: half float) or uint8 (PNG) atomically with OpenImageIO."""
    import OpenImageIO as oiio

    image = np.ascontiguousarray(image)
    h, w, c = image.shape
    path = Path(path)
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise ValueError(f"{path}: no image writer for this file type")
        if image.dtype == np.uint8:
            spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
        else:
            spec = oiio.ImageSpec(w, h, c, oiio.FLOAT)
            image = image.astype(np.float32)
        ok = out.open(str(tmp), spec) and out.write_image(image)
        out.close()
        if not ok:
            raise OSError(f"{path}: cannot write image: {out.geterror()}")
