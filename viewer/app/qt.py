"""PySide6 and pyqtgraph for the window, imported without two costs it never uses
(issue 13, item 5: the window process decides the first frame).

- PySide6 reads the whole source of every module imported after it
  (``shibokensupport.feature._mod_uses_pyside``: ``inspect.getsource`` to look for
  the word "PySide6", for its ``__feature__`` switches). The same question is
  answered here from the module's file, read once as bytes; anything else (no file,
  not a ``.py``, unreadable) goes to PySide6's own check.
- pyqtgraph copies every name of ``PySide6.QtCore``, ``QtGui`` and ``QtWidgets``
  into its own modules (``pyqtgraph.Qt._copy_attrs``), which makes PySide6 create
  every Qt class and enum it would otherwise create on first use (0.25-0.3 s of the
  window's start). Here pyqtgraph's modules take the names already made and look
  the rest up on first use.

Both reach into the libraries' internals and turn themselves off when those are not
there: a missing hook leaves the import as it was. Import ``QtCore`` from here before
anything else of Qt, and ``pg`` (pyqtgraph), ``QtGui`` and ``QtWidgets`` when needed.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from types import ModuleType
from typing import TYPE_CHECKING

from PySide6 import QtCore

if TYPE_CHECKING:
    import pyqtgraph as pg
    from PySide6 import QtGui, QtWidgets

__all__ = ["QtCore", "QtGui", "QtWidgets", "pg"]


def _fast_feature_check() -> None:
    feature = sys.modules.get("shibokensupport.feature")
    original = getattr(feature, "_mod_uses_pyside", None)
    if not callable(original) or getattr(original, "reads_file", False):
        return

    def _mod_uses_pyside(module) -> bool:
        path = getattr(module, "__file__", None)
        if isinstance(path, str) and path.endswith(".py"):
            try:
                with open(path, "rb") as fh:
                    return b"PySide6" in fh.read()
            except OSError:
                pass
        return original(module)

    _mod_uses_pyside.reads_file = True
    feature._mod_uses_pyside = _mod_uses_pyside


_fast_feature_check()


class _LazyNames(importlib.abc.MetaPathFinder):
    """Gives pyqtgraph's ``pyqtgraph.Qt.QtCore`` (and QtGui, QtWidgets) a module
    ``__getattr__`` that takes a Qt name from PySide6 on first use."""

    def __init__(self, sources: dict[str, ModuleType]) -> None:
        self.sources = sources

    def find_spec(self, name, path, target=None):
        source = self.sources.get(name)
        if source is None:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None:
            return spec
        run = spec.loader.exec_module

        def exec_module(module: ModuleType) -> None:
            def __getattr__(attr: str):  # noqa: N807 (PEP 562)
                if attr.startswith("__"):
                    raise AttributeError(attr)
                value = getattr(source, attr)
                setattr(module, attr, value)
                return value

            module.__getattr__ = __getattr__
            run(module)

        spec.loader.exec_module = exec_module
        return spec


def _import_pyqtgraph() -> ModuleType:
    if "pyqtgraph" in sys.modules:
        return sys.modules["pyqtgraph"]
    from PySide6 import QtGui, QtWidgets

    sources = {f"pyqtgraph.Qt.{m.__name__.rsplit('.', 1)[1]}": m
               for m in (QtCore, QtGui, QtWidgets)}
    finder = _LazyNames(sources)
    # While pyqtgraph.Qt copies names, each PySide6 module lists only those it has made.
    dirs = {m: m.__dict__.get("__dir__") for m in sources.values()}
    sys.meta_path.insert(0, finder)
    try:
        for m in dirs:
            m.__dir__ = lambda m=m: list(m.__dict__)
        import pyqtgraph
    finally:
        sys.meta_path.remove(finder)
        for m, d in dirs.items():
            if d is None:
                m.__dict__.pop("__dir__", None)
            else:
                m.__dir__ = d
    return pyqtgraph


def __getattr__(name: str):
    if name == "pg":
        value = _import_pyqtgraph()
    elif name in ("QtGui", "QtWidgets"):
        value = getattr(__import__(f"PySide6.{name}"), name)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value
