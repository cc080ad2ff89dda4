"""Statistics of costs: the interquartile mean, BCa bootstrap CIs (scipy), ratios of mean
costs with paired (scipy) and two-level (training seeds, then episodes; rliable) bootstrap
CIs, and rliable's aggregates over runs and tasks: IQM and mean with stratified-bootstrap
CIs, the probability of improvement and performance profiles."""

from __future__ import annotations

import contextlib
import functools
import math
import warnings
from collections.abc import Iterator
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
    """Interquartile mean: the mean of the middle 50 % (scipy's trim_mean at 25 %, as
    rliable's ``aggregate_iqm``)."""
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
    CI that resamples what varies between reruns in two levels: the training runs with
    replacement, then within each drawn run its episodes with replacement, each paired
    with the controller's cost on the same episode (:func:`two_level_bootstrap`: rliable's
    stratified bootstrap with the runs as strata). ``x``: (runs, episodes) costs, ``y``:
    (episodes,) the controller's."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    k, m = x.shape
    ratio = float(x.mean() / y.mean())
    if k < 2 or m < 2:
        return ratio, ratio, ratio
    bs = two_level_bootstrap()(x, np.broadcast_to(y, x.shape).copy(),
                               seed=np.random.default_rng(seed))
    with _quiet():
        lo, hi = bs.conf_int(lambda a, b: np.array([a.sum() / b.sum()]), reps=resamples,
                             method="percentile", size=0.95)[:, 0]
    return ratio, float(lo), float(hi)


@functools.cache
def two_level_bootstrap() -> type:
    """rliable's ``StratifiedBootstrap`` of a (runs, episodes, ...) array with the training
    runs as its strata: each replicate draws the runs with replacement, then each drawn
    run's episodes with replacement (the same draw for every array given, so that a
    controller's cost beside each episode stays paired), from the bootstrap's own
    generator (``seed=``). Built at first use: rliable and arch load in about 1.3 s."""
    from rliable.library import StratifiedBootstrap

    class TwoLevelBootstrap(StratifiedBootstrap):  # type: ignore[misc]
        _name = "Two-level stratified bootstrap"

        def update_indices(self) -> tuple[np.ndarray, ...]:
            k, m = self._args_shape[:2]
            runs = self.generator.integers(0, k, size=(k, 1))
            return runs, self.generator.integers(0, m, size=(k, m))

    return TwoLevelBootstrap


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """arch's warnings off (rliable passes it a deprecated argument)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


@contextlib.contextmanager
def _global_seed(seed: int) -> Iterator[None]:
    """NumPy's global generator seeded inside, as it was after: rliable 1.2 draws its
    runs from it (``np.random.choice``), whatever generator it is given."""
    state = np.random.get_state()  # noqa: NPY002  (rliable's generator)
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def _lower_is_better(scores: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: -np.asarray(v, dtype=float) for k, v in scores.items()}


def aggregate(scores: dict[str, np.ndarray], reps: int = 2000, seed: int = 0
              ) -> dict[str, dict[str, float]]:
    """Per method, the IQM and the mean of its (runs, tasks) scores (cost ratios: lower is
    better) with rliable's stratified-bootstrap 95 % CIs over runs (percentile, ``reps``
    replicates): ``{name: {iqm, iqm_low, iqm_high, mean, mean_low, mean_high}}``."""
    from rliable import library, metrics

    def both(s: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(s), metrics.aggregate_mean(s)])

    with _quiet(), _global_seed(seed):
        point, ci = library.get_interval_estimates(
            {k: np.asarray(v, dtype=float) for k, v in scores.items()}, both, reps=reps)
    return {k: {"iqm": float(point[k][0]), "iqm_low": float(ci[k][0, 0]),
                "iqm_high": float(ci[k][1, 0]), "mean": float(point[k][1]),
                "mean_low": float(ci[k][0, 1]), "mean_high": float(ci[k][1, 1])}
            for k in scores}


def improvement(x: np.ndarray, y: np.ndarray, reps: int = 2000, seed: int = 0
                ) -> tuple[float, float, float]:
    """rliable's probability of improvement of ``x`` over ``y`` ((runs, tasks) cost
    ratios, lower is better): the chance that a run of ``x`` costs less than a run of
    ``y`` on a task, averaged over the tasks, with its stratified-bootstrap 95 % CI."""
    from rliable import library, metrics

    nx, ny = _lower_is_better({"x": x, "y": y}).values()
    with _quiet(), _global_seed(seed):
        point, ci = library.get_interval_estimates(
            {"p": [nx, ny]}, metrics.probability_of_improvement, reps=reps)
    lo, hi = np.ravel(ci["p"])
    return float(point["p"]), float(lo), float(hi)


def profiles(scores: dict[str, np.ndarray], taus: np.ndarray, reps: int = 2000,
             seed: int = 0) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """rliable's performance profiles of (runs, tasks) cost ratios: for each threshold τ
    of ``taus``, the fraction of runs × tasks whose ratio is below τ, and its 95 % CI
    ((2, len(taus)): lower, upper) from the stratified bootstrap."""
    from rliable import library

    with _quiet(), _global_seed(seed):
        prof, ci = library.create_performance_profile(
            _lower_is_better(scores), -np.asarray(taus, dtype=float), reps=reps)
    return {k: np.asarray(v) for k, v in prof.items()}, {k: np.asarray(v) for k, v in ci.items()}
