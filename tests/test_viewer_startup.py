"""A fresh install's first frame (issue 13): what it does not wait for."""

from __future__ import annotations

import numpy as np
from gonio_fit.viewer.render import environment


def test_held_cache_writes_land_when_released(tmp_path, monkeypatch):
    monkeypatch.setenv("GONIO_FIT_CACHE", str(tmp_path))
    environment.defer_writes(True)
    try:
        image = environment.booth(64)  # made, not yet written
        assert not list(tmp_path.glob("booth-64-*.exr"))
        level = environment.prefilter(image, 16.0)
        assert not list(tmp_path.glob("prefilter-*.exr"))
    finally:
        environment.defer_writes(False)
    (booth_file,) = tmp_path.glob("booth-64-*.exr")
    assert len(list(tmp_path.glob("prefilter-*.exr"))) == 1
    # what is read back later is what the first frame used
    np.testing.assert_array_equal(environment.booth(64), image)
    np.testing.assert_array_equal(environment.prefilter(image, 16.0), level)
    assert environment._HELD is None
