"""Shared fixtures: the single headless GL context (GL errors checked after each test), a
private cache folder, and a small control-point document."""

from __future__ import annotations

import os

import numpy as np
import pytest

# No display on CI or the lab's servers: Qt (pytest-qt, the viewer tests) runs offscreen
# unless the caller chose a platform. Set before pytest-qt makes its QApplication.
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")


@pytest.fixture(scope="session")
def gl_context():
    """The process's one moderngl standalone context (EGL), via viewer/render/context.py."""
    from gonio_fit.viewer.render import context as gl

    ctx = gl.standalone_context()
    ctx.error  # noqa: B018 -- reading clears a stale error flag
    yield ctx


@pytest.fixture(autouse=True)
def _gl_errors_checked(request):
    """After every test that used the GL context: no OpenGL error is pending."""
    yield
    if "gl_context" in request.fixturenames:
        ctx = request.getfixturevalue("gl_context")
        error = ctx.error
        assert error == "GL_NO_ERROR", f"OpenGL error after {request.node.name}: {error}"


@pytest.fixture(scope="session", autouse=True)
def gonio_cache(tmp_path_factory):
    """A private $GONIO_FIT_CACHE for the whole session (restored afterwards): the tests
    never read or write the user's cache, and the kernels compile once per session
    (the gonio processes the tests start inherit it)."""
    import os

    path = tmp_path_factory.mktemp("gonio-cache")
    old = os.environ.get("GONIO_FIT_CACHE")
    os.environ["GONIO_FIT_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("GONIO_FIT_CACHE", None)
    else:
        os.environ["GONIO_FIT_CACHE"] = old


@pytest.fixture(scope="session")
def design_document(tmp_path_factory):
    """A control-point document with two samples fitted to bundled panel curves."""
    import gonio_fit
    from gonio_fit.io import document
    from gonio_fit.testing import samples

    angles = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
    out = []
    for panel, gu in zip(samples.PANELS[:2], (88.0, 60.0), strict=True):
        lab = panel.lab(angles)
        fitted = gonio_fit.fit_one(angles, lab.T)
        out.append(document.sample_from_fit(
            name=panel.name, angles_deg=angles, lab=lab, fit_result=fitted,
            illumination_deg=45.0, gloss_gu=gu,
        ))
    path = tmp_path_factory.mktemp("docs") / "design.json"
    document.save(path, out)
    return path
