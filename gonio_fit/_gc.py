"""Python's cyclic garbage collector held off while a batch builds many small objects.

Reading, packing and writing 10,000 samples allocate a few million lists, dicts and
dataclasses that all stay alive; each full collection then walks them, and every
object JAX and numpy created at import, again and again (and runs JAX's collection
callback). These phases create no reference cycles of their own, so the collector is
paused for them and restored (and run as it would be) afterwards. A one-shot command
(``gonio fit``) pauses it for the whole job, except for a long computation of its own
(:func:`gc_resumed`).
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator

__all__ = ["gc_paused", "gc_resumed"]


@contextlib.contextmanager
def _collector(enabled: bool) -> Iterator[None]:
    was_enabled = gc.isenabled()
    (gc.enable if enabled else gc.disable)()
    try:
        yield
    finally:
        (gc.enable if was_enabled else gc.disable)()


def gc_paused() -> contextlib.AbstractContextManager[None]:
    """The collector off inside the block (or the decorated call: `@gc_paused()`)."""
    return _collector(False)


def gc_resumed() -> contextlib.AbstractContextManager[None]:
    """The collector on inside the block (within a paused one), as it was afterwards."""
    return _collector(True)
