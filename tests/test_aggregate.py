"""rliable's statistics across runs and tasks, and the two-level bootstrap built on it."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.stats import trim_mean
from tendon_gym.agents.common.stats import aggregate, improvement, profiles, two_level_ratio
from tendon_gym.agents.evaluation.summary import METRICS, family_of, summarize

pytestmark = pytest.mark.fast


def _brute_two_level(x: np.ndarray, y: np.ndarray, reps: int, seed: int) -> np.ndarray:
    """The two-level bootstrap written out: runs with replacement, then episodes."""
    rng = np.random.default_rng(seed)
    k, m = x.shape
    out = []
    for _ in range(reps):
        runs = rng.integers(0, k, k)
        eps = rng.integers(0, m, (k, m))
        out.append(x[runs[:, None], eps].sum() / y[eps].sum())
    return np.percentile(out, [2.5, 97.5])


def test_the_two_level_interval_is_the_runs_then_episodes_bootstrap():
    rng = np.random.default_rng(3)
    y = rng.gamma(4.0, 1.0, 40)
    x = y * rng.uniform(0.6, 1.0, (5, 1)) * rng.uniform(0.8, 1.2, (5, 40))
    ratio, lo, hi = two_level_ratio(x, y)
    assert ratio == pytest.approx(x.mean() / y.mean())
    blo, bhi = _brute_two_level(x, y, 4000, 11)
    assert lo == pytest.approx(blo, abs=0.015) and hi == pytest.approx(bhi, abs=0.015)
    assert two_level_ratio(x, y) == (ratio, lo, hi)  # a seed gives the same interval
    assert two_level_ratio(x, y, seed=1) != (ratio, lo, hi)


def test_rliables_aggregates_and_they_leave_numpys_generator_alone():
    rng = np.random.default_rng(0)
    scores = {"a": rng.uniform(0.6, 1.1, (5, 4)), "b": rng.uniform(0.9, 1.3, (3, 4))}
    state = np.random.get_state()[1].copy()  # noqa: NPY002
    agg = aggregate(scores, reps=500)
    assert np.array_equal(np.random.get_state()[1], state)  # noqa: NPY002
    for k, s in scores.items():
        assert agg[k]["iqm"] == pytest.approx(trim_mean(s, 0.25, axis=None))
        assert agg[k]["mean"] == pytest.approx(s.mean())
        assert agg[k]["iqm_low"] < agg[k]["iqm"] < agg[k]["iqm_high"]
        assert agg[k]["mean_low"] < agg[k]["mean"] < agg[k]["mean_high"]
    assert aggregate(scores, reps=500) == agg
    # a run beats the yardstick (ratio 1) on a task with the probability of its cells below 1
    half = np.array([[0.8, 0.8], [1.2, 1.2]])
    assert improvement(half, np.ones((1, 2)), reps=50)[0] == pytest.approx(0.5)
    assert improvement(0.9 * np.ones((3, 2)), np.ones((1, 2)), reps=50)[0] == 1.0
    prof, ci = profiles(scores, np.array([0.8, 1.0]), reps=200)
    for k, s in scores.items():
        assert prof[k] == pytest.approx([(s < 0.8).mean(), (s < 1.0).mean()])
        assert np.all(ci[k][0] <= prof[k]) and np.all(prof[k] <= ci[k][1])


def test_each_runs_score_is_its_cost_over_the_strongest_controllers_on_shared_episodes(
        tmp_path):
    from tendon_gym.agents.evaluation.aggregate import (
        aggregate_markdown,
        aggregate_table,
        plot_profiles,
        run_scores,
    )

    rows = []
    base = np.linspace(10, 100, 12)
    for task, k in (("step", 1.0), ("sine", 2.0)):
        for name, f in (("lqr", 0.5), ("baseline-colocated", 1.0), ("ppo_s0", 0.4),
                        ("ppo_s1", 0.6), ("sac_s0", 0.45)):
            for i, c in enumerate(k * f * base):
                row = {m: 0.0 for m in METRICS}
                row.update(task=task, policy=name, family=family_of(name), seed=i, cost=c)
                rows.append(row)
    df = pd.DataFrame(rows)
    df = df[~((df.policy == "ppo_s1") & (df.seed == 0))]  # a seed ppo_s1 did not run
    scores = run_scores(df, summarize(df))
    assert list(scores) == ["ppo"]  # one seed of sac: no family
    s = scores["ppo"]
    assert list(s.columns) == ["step", "sine"]
    assert s.loc["ppo_s0", "step"] == pytest.approx(0.8)
    assert s.loc["ppo_s1", "sine"] == pytest.approx(1.2)  # on the seeds it ran
    table = aggregate_table(scores, reps=200)
    assert table.loc[0, "mean"] == pytest.approx(1.0) and table.loc[0, "improvement"] == 0.5
    assert "Across tasks (rliable)" in aggregate_markdown(table)
    plot_profiles(scores, tmp_path / "p.png", reps=50)
    assert (tmp_path / "p.png").stat().st_size > 10_000
