"""Atomic file writes: a temp file in the same folder, then ``os.replace``.

A stop signal that arrives while a file is being written (train.py's SIGINT/SIGTERM
handler calls :func:`interrupt_now_or_later`) takes effect once the write is done: a
``KeyboardInterrupt`` raised inside ``torch.save``'s zip writer would otherwise surface
as a ``RuntimeError`` from torch and abort the save.
"""

from __future__ import annotations

import json
import os
import pickle
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

_writing = 0  # atomic writes under way (nested: a model save inside a checkpoint)
_pending_stop = False  # a stop signal came during one


def interrupt_now_or_later() -> None:
    """For a signal handler: raise ``KeyboardInterrupt`` now, or, if an atomic write is
    under way, when it has finished."""
    global _pending_stop
    if _writing:
        _pending_stop = True
    else:
        raise KeyboardInterrupt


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
