"""numba set-up: the compiler thresholds the SIMD physics needs, and an on-disk cache
keyed by the sources of the whole simulator.

Compiler: :func:`tendon_gym.core.dynamics.advance_lanes` vectorises across envs only if
LLVM inlines the whole RK4 substep into its loop over envs and accepts the run-time alias
checks between its rows; LLVM's defaults (inline threshold 225, 8 run-time checks) are
too small for that, so :func:`configure_compiler` raises them for this process. The
options only let LLVM inline and vectorise more (they never change results) and only
affect functions compiled afterwards, ours or the user's.

Cache: numba keys a cached function by *its own* file, not by the files of the functions
it calls and inlines, so an edit of ``dynamics.py`` would leave the fused kernel of
``kernel.py`` stale in the cache. Here every compiled function of this folder is keyed
by :data:`SOURCES`, the hash of all of the folder's sources as this process read them:
an entry written by a process that compiled other sources (before an edit, or while one
was being made) is never loaded by a process with these, whatever the order in which
they ran. The locators are numba's own (``NUMBA_CACHE_DIR``, the ``__pycache__`` folder,
the user-wide cache for a read-only install) with that key.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba.core import caching

_PKG = Path(__file__).resolve().parent

#: numba options of every compiled function of the package: cached on disk, and numpy's
#: error model (a division by zero gives inf instead of raising: no exception branch
#: blocks SIMD, and parameters are validated before they reach the kernels)
JIT = {"cache": True, "error_model": "numpy"}

#: LLVM command-line options set before any kernel is compiled (see the module docstring)
LLVM_OPTIONS = ("-inline-threshold=5000", "-runtime-memory-check-threshold=256")


def configure_compiler() -> None:
    """Set :data:`LLVM_OPTIONS` in this process's LLVM (llvmlite)."""
    import llvmlite.binding as llvm

    for opt in LLVM_OPTIONS:
        llvm.set_option("tendon_gym", opt)


def sources_hash(folder: Path = _PKG) -> str:
    """SHA-256 of the names and contents of the ``*.py`` files in ``folder``."""
    h = hashlib.sha256()
    for f in sorted(folder.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


#: folder -> the hash of its sources, for each folder whose compiled functions are keyed
#: by it (this one; :func:`key_by_sources` adds others)
_KEYS: dict[Path, str] = {}


def key_by_sources(folder: Path, *depends: str) -> str:
    """Key the cache of the compiled functions defined in ``folder`` by the hash of its
    sources, read now (before the functions are compiled: at import), and of ``depends``
    (the keys of the folders whose compiled functions they call, e.g. :data:`SOURCES`).
    Returns it."""
    folder = Path(folder).resolve()
    _KEYS[folder] = hashlib.sha256("".join((sources_hash(folder), *depends)).encode()
                                   ).hexdigest() if depends else sources_hash(folder)
    return _KEYS[folder]


class _KeyedBySources:
    """A numba cache locator that serves only the functions of a keyed folder and stamps
    their index with the folder's sources hash (instead of the file's mtime and size)."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if Path(py_file).resolve().parent not in _KEYS:
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self):
        return _KEYS[Path(self._py_file).resolve().parent]


def _keyed(base: type) -> type:
    return type(f"SourcesKeyed{base.__name__}", (_KeyedBySources, base), {})


_LOCATORS = [_keyed(c) for c in (caching.UserProvidedCacheLocator,
                                 caching.InTreeCacheLocator,
                                 caching.UserWideCacheLocator)]
if not any(issubclass(c, _KeyedBySources) for c in caching.CacheImpl._locator_classes):
    caching.CacheImpl._locator_classes[:0] = _LOCATORS

#: the hash of the simulator's sources that its compiled functions are cached under
SOURCES = key_by_sources(_PKG)
