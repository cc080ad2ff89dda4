"""The process's OpenMP thread counts, kept as the caller set them across the kernel's
parallel launches.

numba's OpenMP threading layer sets the thread count of an OpenMP runtime when it starts
and launches (numba's count: every core by default). Which runtime depends on the order
the libraries were loaded in: with torch loaded first it is torch's own ``libgomp`` (torch
loads it into the global scope), so a parallel env step set a learner's torch to every
core, and its inference between env steps and its update then ran on threads that spin
against the env's (measured: ``torch.set_num_threads(1)``, one step of a 256-env vector
env, ``torch.get_num_threads()`` 2). :func:`counts` reads the OpenMP runtimes the process
has loaded and :func:`restore` puts back any that a launch changed: the env changes
nothing of its caller's. After its first :data:`WATCH` launches it reads only the
runtimes a launch has changed, or held numba's count when it launched (so could have
been): one ctypes call before a launch and one or two after, about 1 µs.
"""

from __future__ import annotations

import ctypes
import sys
from typing import Any

#: launches over which every runtime is read before only the changed ones are
WATCH = 16

_GET: list[Any] = []  # omp_get_max_threads of each loaded runtime (libgomp copy)
_SET: list[Any] = []  # omp_set_num_threads of each
_SEEN = -1  # len(sys.modules) when they were listed (a new import may load another)
_CHANGED: set[int] = set()  # runtimes a launch has changed
_WATCHED: list[int] | None = None  # the runtimes read once the watch is over
_LAUNCHES = 0


def _runtimes() -> None:
    """List every ``libgomp`` mapped into this process (again after new imports, and then
    watch every one again)."""
    global _GET, _SET, _SEEN, _WATCHED, _LAUNCHES
    if len(sys.modules) == _SEEN:
        return
    _SEEN = len(sys.modules)
    try:
        with open("/proc/self/maps") as fh:
            paths = sorted({line.split()[-1] for line in fh
                            if "libgomp" in line and "/" in line})
    except OSError:  # not Linux: the runtime of the global scope, if any
        paths = [None]
    get, put = [], []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
            g, s = lib.omp_get_max_threads, lib.omp_set_num_threads
        except (OSError, AttributeError):
            continue
        g.restype, g.argtypes = ctypes.c_int, []
        s.restype, s.argtypes = None, [ctypes.c_int]
        get.append(g)
        put.append(s)
    if len(get) != len(_GET):
        _CHANGED.clear()
    _GET, _SET, _WATCHED, _LAUNCHES = get, put, None, 0


def counts() -> list[tuple[int, int]]:
    """(runtime, ``omp_get_max_threads()``) of the runtimes to keep, read before a launch."""
    _runtimes()
    rows = range(len(_GET)) if _WATCHED is None else _WATCHED
    return [(i, _GET[i]()) for i in rows]


def restore(before: list[tuple[int, int]]) -> None:
    """Set each runtime's count back to what :func:`counts` read ``before`` a launch."""
    global _WATCHED, _LAUNCHES
    for i, n in before:
        if _GET[i]() != n:
            _SET[i](n)
            _CHANGED.add(i)
    if _WATCHED is None:
        import numba

        # a runtime left alone while it already held numba's count tells nothing: watched
        _CHANGED.update(i for i, n in before if n == numba.get_num_threads())
        _LAUNCHES += 1
        if _LAUNCHES >= WATCH:
            _WATCHED = sorted(_CHANGED)
