"""Progress of long work: a tqdm bar on a terminal, a line per update otherwise."""

from __future__ import annotations

import time
from typing import Any


class _NoBar:
    def update(self, n: int, what: str = "") -> None:
        pass

    def close(self) -> None:
        pass


class _Lines:
    """Progress as a line per finished run (for output that is not a terminal)."""

    def __init__(self, total: int) -> None:
        self.total, self.done, self.t0 = total, 0, time.perf_counter()

    def update(self, n: int, what: str = "") -> None:
        self.done = min(self.done + n, self.total)
        print(f"[{self.done:>{len(str(self.total))}}/{self.total} policy x task, "
              f"{time.perf_counter() - self.t0:.0f} s] {what}", flush=True)

    def close(self) -> None:
        pass


def _bar(total: int, progress: bool) -> Any:
    """A tqdm bar on a terminal, a line per update otherwise; nothing without progress."""
    if not progress:
        return _NoBar()
    import sys

    if not sys.stderr.isatty():
        return _Lines(total)
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return _Lines(total)
    return _Tqdm(tqdm(total=total, desc="policy x task", unit="run"))


class _Tqdm:
    """A tqdm bar with the update signature of the others."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar

    def update(self, n: int, what: str = "") -> None:
        self.bar.set_postfix_str(what, refresh=False)
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()
