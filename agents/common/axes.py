"""Axes of the tools' plots that read at a glance: log scales with plain numbers."""

from __future__ import annotations

from typing import Any

import numpy as np


def plain(v: float) -> str:
    """A tick label: 0.95, 1, 20 (never 9.5×10⁻¹)."""
    return f"{v:.3g}"


def plain_log_axis(axis: Any, lo: float, hi: float, most: int = 6) -> None:
    """Ticks on a log ``axis`` (matplotlib's ``ax.xaxis`` / ``ax.yaxis``) spanning
    [``lo``, ``hi``]: at most ``most`` labelled ticks at 1-2-5 steps (or finer ones on a
    short span), as plain numbers; no minor labels."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    lo, hi = float(min(lo, hi)), float(max(lo, hi))
    ticks: list[float] = []
    for steps in ((1.0,), (1.0, 2.0, 5.0), (1.0, 1.5, 2.0, 3.0, 5.0, 7.0),
                  tuple(np.arange(1.0, 10.0, 0.5)), tuple(np.arange(1.0, 10.0, 0.1))):
        cand = [m * 10.0 ** e for e in range(int(np.floor(np.log10(lo))) - 1,
                                             int(np.ceil(np.log10(hi))) + 1)
                for m in steps]
        inside = sorted({round(c, 10) for c in cand if lo <= c <= hi})
        if len(inside) > most:
            break
        ticks = inside
        if len(ticks) >= 3:
            break
    if not ticks:
        ticks = [lo, hi]
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(FuncFormatter(lambda v, _: plain(v)))
    axis.set_minor_formatter(NullFormatter())
