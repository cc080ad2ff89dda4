"""The process's OpenMP thread counts, kept as the caller set them across the kernel's
parallel launches.

numba's OpenMP threading layer sets the thread count of an OpenMP runtime when it starts
and launches (numba's count: every core by default). Which runtime depends on the order
the libraries were loaded in: with torch loaded first it is torch's own ``libgomp`` (torch
loads it into the global scope), so a parallel env step set a learner's torch to every
core, and its inference between env steps and its update then ran on threads that spin
against the env's (measured: ``torch.set_num_threads(1)``, one step of a 256-env vector
env, ``torch.get_num_threads()`` 2). :func:`counts` reads every OpenMP runtime the
process has loaded and :func:`restore` puts back any that a launch changed: the env
changes nothing of its caller's.
"""

from __future__ import annotations

import ctypes
import sys
from typing import Any

_LIBS: list[Any] = []  # the loaded OpenMP runtimes (libgomp copies)
_SEEN = -1  # len(sys.modules) when they were listed (a new import may load another)


def _runtimes() -> list[Any]:
    """Every ``libgomp`` mapped into this process (listed again after new imports)."""
    global _LIBS, _SEEN
    if len(sys.modules) != _SEEN:
        _SEEN = len(sys.modules)
        try:
            with open("/proc/self/maps") as fh:
                paths = sorted({line.split()[-1] for line in fh
                                if "libgomp" in line and "/" in line})
        except OSError:  # not Linux: the runtime of the global scope, if any
            paths = [None]
        libs = []
        for path in paths:
            try:
                lib = ctypes.CDLL(path)
                lib.omp_get_max_threads  # noqa: B018
                libs.append(lib)
            except (OSError, AttributeError):
                pass
        _LIBS = libs
    return _LIBS


def counts() -> list[int]:
    """``omp_get_max_threads()`` of each loaded OpenMP runtime (read before a launch)."""
    return [int(lib.omp_get_max_threads()) for lib in _runtimes()]


def restore(before: list[int]) -> None:
    """Set each runtime's count back to its :func:`counts` read ``before`` a launch."""
    for lib, n in zip(_LIBS, before, strict=False):
        if lib.omp_get_max_threads() != n:
            lib.omp_set_num_threads(n)
