"""Atomic file writes: a temp file in the same folder, then ``os.replace``.

Each file written is recorded in the manifest of the output folder being written
(:func:`tendon_gym.agents.common.outdir.note`), so that a tool can later remove exactly what it
wrote and nothing else.

A stop signal that arrives while a file is being written (train.py's SIGINT/SIGTERM
handler calls :func:`interrupt_now_or_later`) takes effect once the write is done: a
``KeyboardInterrupt`` raised inside ``torch.save``'s zip writer would otherwise surface
as a ``RuntimeError`` from torch and abort the save.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tendon_gym.agents.common.outdir import note

_writing = 0  # atomic writes under way (nested: a model save inside a checkpoint)
_pending_stop = False  # a stop signal came during one


def _compiling() -> bool:
    """Whether numba or llvmlite code is on the stack (a kernel being compiled: a
    ``KeyboardInterrupt`` raised in llvmlite's callbacks is printed and dropped)."""
    f = sys._getframe(1)
    while f is not None:
        name = f.f_code.co_filename
        if f"{os.sep}numba{os.sep}" in name or f"{os.sep}llvmlite{os.sep}" in name:
            return True
        f = f.f_back
    return False


def _retry(signum: int, frame: Any) -> None:
    interrupt_now_or_later()


def interrupt_now_or_later() -> None:
    """For a signal handler: raise ``KeyboardInterrupt`` now, or, if an atomic write is
    under way, when it has finished; if a kernel is being compiled, once it is (checked
    again every 50 ms)."""
    global _pending_stop
    if _writing:
        _pending_stop = True
    elif _compiling() and hasattr(signal, "setitimer"):
        signal.signal(signal.SIGALRM, _retry)
        signal.setitimer(signal.ITIMER_REAL, 0.05)
    else:
        raise KeyboardInterrupt


@contextmanager
def interrupts() -> Iterator[None]:
    """Ctrl-C as ``KeyboardInterrupt``, but never lost in a compile or half through an
    atomic write (:func:`interrupt_now_or_later`), while the block runs (in the main
    thread; elsewhere the block runs as it is)."""
    try:
        old = signal.signal(signal.SIGINT, lambda signum, frame: interrupt_now_or_later())
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _atomic(path: Path, suffix: str, write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` on a temp file next to ``path``, then rename it onto ``path``
    (readers see the old or the new file, never a half-written one)."""
    global _writing, _pending_stop
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=suffix)
    os.close(fd)
    _writing += 1
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
        note(path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        _writing -= 1
    if _pending_stop and not _writing:
        _pending_stop = False
        raise KeyboardInterrupt


def _write_synced(tmp: str, data: bytes) -> None:
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    _atomic(path, ".tmp", lambda tmp: _write_synced(tmp, data))


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, json.dumps(obj, indent=2, default=str).encode())


def atomic_save_model(model: Any, path: Path) -> None:
    """``model.save`` (an SB3 model) to ``path`` atomically."""
    _atomic(path, ".zip", model.save)


def atomic_save_pickle(obj: Any, path: Path) -> None:
    atomic_write_bytes(path, pickle.dumps(obj))


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_savefig(fig: Any, path: Path, **kwargs: Any) -> None:
    """``fig.savefig(path, **kwargs)`` (a matplotlib figure) atomically, in the format of
    the path's suffix."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    _atomic(path, f".{fmt}", lambda tmp: fig.savefig(tmp, format=fmt, **kwargs))
