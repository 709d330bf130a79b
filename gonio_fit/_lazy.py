"""Names of a package loaded on first use (PEP 562 module ``__getattr__``)."""

from __future__ import annotations

import importlib

__all__ = ["lazy_attribute"]


def lazy_attribute(namespace: dict, table: dict[str, str], name: str):
    """``name`` from the module ``table[name]`` (imported now), kept in ``namespace`` (a
    package's ``globals()``) so the next lookup is a plain one."""
    module = table.get(name)
    if module is None:
        raise AttributeError(f"module {namespace['__name__']!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    namespace[name] = value
    return value
