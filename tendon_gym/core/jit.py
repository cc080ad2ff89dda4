"""numba set-up: the compiler thresholds the SIMD physics needs, and an on-disk cache
that stays consistent across edits.

Compiler: :func:`tendon_gym.core.dynamics.advance_lanes` vectorises across envs only if LLVM
inlines the whole RK4 substep into its loop over envs and accepts the run-time alias
checks between its rows; LLVM's defaults (inline threshold 225, 8 run-time checks) are
too small for that, so :func:`configure_compiler` raises them for this process. The
options only let LLVM inline and vectorise more (they never change results) and only
affect functions compiled afterwards, ours or the user's.

Cache:
numba invalidates a cached function when *its own* file changes, not when a function it
calls from another module does, so an edit to ``dynamics.py`` could leave a stale fused
kernel in ``kernel.py``'s cache. Before any kernel module is imported, this hashes the
package's sources and drops the package's cache files when the hash changed.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PKG = Path(__file__).resolve().parent
_STAMP = _PKG / "__pycache__" / "numba_sources.sha256"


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


def sources_hash() -> str:
    h = hashlib.sha256()
    for f in sorted(_PKG.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def invalidate_if_sources_changed() -> None:
    """Delete ``__pycache__/*.nbi|*.nbc`` of this package if any source file changed."""
    try:
        digest = sources_hash()
        if _STAMP.exists() and _STAMP.read_text() == digest:
            return
        cache = _STAMP.parent
        cache.mkdir(exist_ok=True)
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            f.unlink(missing_ok=True)
        _STAMP.write_text(digest)
    except OSError:  # read-only install: numba uses its own user cache, sources are fixed
        pass
