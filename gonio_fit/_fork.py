"""Work shared with forks of this process (one per core), for batches where numpy and
Python run one core per process.

A child is forked, runs one function, sends its pickled result on a pipe and leaves
through ``os._exit`` (no atexit handlers, no flushing of the parent's buffers); the
parent collects it, or stops it when interrupted. Callers redo a failed child's part
themselves.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import struct
import sys
import threading
from collections.abc import Callable

__all__ = ["collect", "pooled", "hear", "jax_started", "run_parts", "start", "stop", "workers"]


def jax_started() -> bool:
    """Whether JAX has started a backend (and its threads) in this process."""
    bridge = sys.modules.get("jax._src.xla_bridge")
    return bool(getattr(bridge, "_backends", None))


#: Set in a worker of a pool that already has a process per core (pipeline.read_paths):
#: forks of its own would only crowd the cores.
_POOLED = False


def pooled() -> None:
    """A process pool's initializer: this process shares the cores already, so
    :func:`workers` answers 1 in it."""
    global _POOLED
    _POOLED = True


def workers(count: int, per_worker: int) -> int:
    """Processes to share ``count`` items: one per usable core, each with at least
    ``per_worker``; 1 in a pool's worker (:func:`pooled`) and where forking is not
    safe: not Linux, JAX started (a
    fork of a process running XLA's threads can deadlock), or threads running other than
    the kernel's idle pool (its workers, named ``gonio-fit``, hold no lock the child needs
    while no other thread can give them work)."""
    if _POOLED or sys.platform != "linux" or jax_started():
        return 1
    me = threading.current_thread()
    if any(t is not me and not t.name.startswith("gonio-fit") for t in threading.enumerate()):
        return 1
    return max(1, min(len(os.sched_getaffinity(0)), count // per_worker))


def start(fn: Callable, *args, tell: bool = False) -> tuple[int, int]:
    """``fn(*args)`` in a forked child; (pid, the pipe its pickled result comes on).
    ``tell``: ``fn(tell, *args)``, where ``tell(value)`` sends a value ahead of the result
    (:func:`hear` takes it)."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: it leaves through os._exit only (no atexit, no flushing)
        status = 1
        try:
            os.close(read_end)
            for signum in (signal.SIGINT, signal.SIGTERM):
                signal.signal(signum, signal.SIG_DFL)
            if tell:
                args = (lambda value: _send(write_end, value), *args)
            data = pickle.dumps(fn(*args), protocol=pickle.HIGHEST_PROTOCOL)
            with open(write_end, "wb") as pipe:
                pipe.write(data)
            status = 0
        finally:
            os._exit(status)
    os.close(write_end)
    return pid, read_end


_SIZE = struct.Struct("<Q")


def _send(fd: int, value) -> None:
    data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_SIZE.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view):]


def _read(fd: int, size: int) -> bytes | None:
    chunks = []
    while size:
        chunk = os.read(fd, size)
        if not chunk:
            return None
        chunks.append(chunk)
        size -= len(chunk)
    return b"".join(chunks)


def hear(fd: int):
    """The value a child started with ``tell`` sent (None: it sent none and ended)."""
    head = _read(fd, _SIZE.size)
    data = None if head is None else _read(fd, _SIZE.unpack(head)[0])
    return None if data is None else pickle.loads(data)


def collect(pid: int, fd: int):
    """The child's result (None if it failed); the pipe closed and the child reaped."""
    try:
        with open(fd, "rb") as pipe:
            data = pipe.read()
        # Unpickled while the child leaves (the exit of a big one takes a while: 10 ms,
        # measured); what a failed child sent may not unpickle, and is not used.
        try:
            result = pickle.loads(data) if data else None
        except Exception:
            result = None
    except BaseException:
        stop(pid)
        raise
    status = os.waitpid(pid, 0)[1]
    return result if status == 0 else None


def stop(pid: int) -> None:
    with contextlib.suppress(OSError):
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)


def run_parts(fn: Callable, parts: list[tuple], here: Callable | None = None) -> list:
    """``[fn(*p) for p in parts]`` with ``parts[1:]`` each in a forked child, run while
    this process does ``parts[0]`` with ``here`` (default ``fn``), as it does the part
    of any child that failed (killed, out of memory). Interrupted: the children are
    stopped."""
    here = here or fn
    children = []
    try:
        for p in parts[1:]:
            children.append(start(fn, *p))
        out = [here(*parts[0])]
        while children:
            found = collect(*children.pop(0))
            out.append(found if found is not None else here(*parts[len(out)]))
    finally:
        for pid, fd in children:  # interrupted: stop the children not yet collected
            os.close(fd)
            stop(pid)
    return out
