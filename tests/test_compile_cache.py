"""The compile cache never serves code compiled from other sources.

numba keys a cached function by its own file only: a function that calls (and inlines)
one of another module stays cached when that other module changes. These tests build a
two-module package of compiled functions in a temporary folder and run it in fresh
processes, with its folder keyed by its sources (:func:`tendon_gym.core.jit.key_by_sources`,
as the simulator's own folder is) and, as the control, with numba's default key.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

A = """from numba import njit

from kpkg.b import g


@njit(cache=True)
def f():
    return g() + 0.0
"""
B = """from numba import njit


@njit(cache=True)
def g():
    return {value}
"""
RUN = """import sys, time
from pathlib import Path
sys.path.insert(0, {root!r})
import tendon_gym.core.jit as jit
if {keyed}:
    jit.key_by_sources(Path({pkg!r}))
from kpkg.a import f
go = Path({go!r})
if {wait}:
    (go.parent / "ready").write_text("")
while {wait} and not go.exists():
    time.sleep(0.05)
print(f(), flush=True)
"""


def _package(tmp_path: Path, name: str) -> Path:
    root = tmp_path / name
    pkg = root / "kpkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text(A)
    (pkg / "b.py").write_text(B.format(value=1.0))
    return root


def _script(root: Path, keyed: bool, wait: bool = False) -> list[str]:
    code = RUN.format(root=str(root), pkg=str(root / "kpkg"), keyed=keyed,
                      go=str(root / "go"), wait=wait)
    return [sys.executable, "-c", code]


def _run(root: Path, keyed: bool) -> float:
    out = subprocess.run(_script(root, keyed), capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def _edit(root: Path, value: float) -> None:
    time.sleep(0.01)
    (root / "kpkg" / "b.py").write_text(B.format(value=value))


def test_an_edit_of_an_inlined_module_is_compiled_anew(tmp_path):
    keyed, plain = _package(tmp_path, "keyed"), _package(tmp_path, "plain")
    assert _run(keyed, True) == 1.0 and _run(plain, False) == 1.0
    _edit(keyed, 2.0)
    _edit(plain, 2.0)
    assert _run(keyed, True) == 2.0
    assert _run(plain, False) == 1.0  # numba's own key: the stale code (the control)


def test_a_process_that_compiles_old_sources_after_an_edit_leaves_no_stale_entry(tmp_path):
    """Process A imported the old sources, the edit lands, process B compiles the new
    ones, then A compiles its old ones and writes them last: a process started after
    both still gets the new code."""
    root = _package(tmp_path, "race")
    a = subprocess.Popen(_script(root, True, wait=True), stdout=subprocess.PIPE, text=True)
    while not (root / "ready").exists():  # A has imported the old sources and waits
        assert a.poll() is None
        time.sleep(0.05)
    _edit(root, 2.0)
    assert _run(root, True) == 2.0  # B
    (root / "go").write_text("")
    out, _ = a.communicate(timeout=120)
    assert float(out.split()[-1]) == 1.0  # A ran, and cached, the code it had read
    assert _run(root, True) == 2.0  # C
