"""Statistics of costs: the interquartile mean, BCa bootstrap CIs, and ratios of mean
costs with paired and two-level (training seeds, then episodes) bootstrap CIs."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np


def _ci(x: np.ndarray, stat: Any, paired_with: np.ndarray | None = None,
        seed: int = 0) -> tuple[float, float]:
    """95 % BCa bootstrap CI of ``stat`` (paired with a second sample if given)."""
    from scipy.stats import bootstrap

    data = (x,) if paired_with is None else (x, paired_with)
    if len(x) < 2 or np.ptp(x) == 0 and (paired_with is None or np.ptp(paired_with) == 0):
        v = float(stat(*data))
        return v, v
    with warnings.catch_warnings():  # BCa of a (near-)degenerate sample: handled below
        warnings.simplefilter("ignore")
        res = bootstrap(data, stat, paired=paired_with is not None, vectorized=False,
                        n_resamples=2000, confidence_level=0.95, method="BCa",
                        rng=np.random.default_rng(seed))
    lo, hi = res.confidence_interval
    if not (math.isfinite(lo) and math.isfinite(hi)):  # degenerate BCa: percentile
        res = bootstrap(data, stat, paired=paired_with is not None, vectorized=False,
                        n_resamples=2000, method="percentile", rng=np.random.default_rng(seed))
        lo, hi = res.confidence_interval
    return float(lo), float(hi)


def iqm(x: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % (scipy's trim_mean at 25 %)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(x, dtype=float), 0.25))


def _ratio(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.mean(x) / np.mean(y))


def paired_ratio(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """mean(x) / mean(y) of paired episodes, with its 95 % paired-bootstrap CI."""
    return (_ratio(x, y), *_ci(x, _ratio, y))


def two_level_ratio(x: np.ndarray, y: np.ndarray, resamples: int = 4000,
                    seed: int = 0) -> tuple[float, float, float]:
    """The ratio of mean costs of a family of training runs to a controller's, with a 95 %
    CI that resamples what varies between reruns in two levels (the stratified bootstrap
    of rliable): the training runs with replacement, then within each drawn run its
    episodes with replacement, each paired with the controller's cost on the same
    episode. ``x``: (runs, episodes) costs, ``y``: (episodes,) the controller's."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    k, m = x.shape
    ratio = float(x.mean() / y.mean())
    if k < 2 or m < 2:
        return ratio, ratio, ratio
    rng = np.random.default_rng(seed)
    runs = rng.integers(0, k, size=(resamples, k))
    eps = rng.integers(0, m, size=(resamples, k, m))
    r = x[runs[..., None], eps].sum(axis=(1, 2)) / y[eps].sum(axis=(1, 2))
    lo, hi = np.percentile(r, [2.5, 97.5])
    return ratio, float(lo), float(hi)
