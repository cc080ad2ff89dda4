"""Statistics of the comparison tables: pooling, CIs and paired ratios."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from agents.compare import METRICS, REFERENCE, family_of, markdown_table, summarize


def _frame(costs: dict[str, list[float]]) -> pd.DataFrame:
    rows = []
    for name, cs in costs.items():
        for i, c in enumerate(cs):
            row = {k: 0.0 for k in METRICS}
            row.update(task="step", policy=name, family=family_of(name), seed=100 + i, cost=c)
            rows.append(row)
    return pd.DataFrame(rows)


def test_families_pool_seeds_and_ratios_pair_episodes():
    rng = np.random.default_rng(0)
    base = rng.uniform(50, 150, 40)  # a wide episode-to-episode spread
    df = _frame({REFERENCE: list(base), "ppo_s0": list(0.9 * base), "ppo_s1": list(0.8 * base),
                 "sac_s0": list(base + 1.0)})
    s = summarize(df).set_index("policy")
    assert set(s.index) == {REFERENCE, "ppo_s0", "ppo_s1", "sac_s0", "ppo"}  # one seed: no row
    assert s.loc["ppo", "pooled_seeds"] == 2 and s.loc["ppo", "episodes"] == 80
    assert s.loc["ppo", "cost"] == pytest.approx(0.85 * base.mean())
    # paired: an exact 0.9x on every episode has a ratio CI that is a point at 0.9, even
    # though the cost's own CI is wide
    assert s.loc["ppo_s0", "ratio_to_reference"] == pytest.approx(0.9)
    assert s.loc["ppo_s0", "ratio_ci_low"] == pytest.approx(0.9)
    assert s.loc["ppo_s0", "ratio_ci_high"] == pytest.approx(0.9)
    assert s.loc["ppo_s0", "cost_ci_high"] - s.loc["ppo_s0", "cost_ci_low"] > 5.0
    lo, hi = s.loc["sac_s0", "ratio_ci_low"], s.loc["sac_s0", "ratio_ci_high"]
    assert lo < s.loc["sac_s0", "ratio_to_reference"] < hi and lo > 1.0  # +1 every episode
    table = markdown_table(summarize(df), 40, 100)
    assert "**ppo** (2 seeds pooled)" in table and "ratio to baseline-colocated" in table


def test_ci_of_the_mean_covers_the_truth_about_95_percent_of_the_time():
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(40):
        df = _frame({REFERENCE: list(rng.normal(10.0, 2.0, 30))})
        s = summarize(df).iloc[0]
        hits += s.cost_ci_low < 10.0 < s.cost_ci_high
    assert 33 <= hits <= 40


def test_targets_table_needs_the_ratio_no_slack_and_a_calm_voltage():
    """A pooled family meets its target only with the ratio at or below it, and (PPO and
    residual PPO) no slack step and at most twice the reference's action rate."""
    from agents.compare import targets_table

    base = np.linspace(50, 150, 20)
    df = _frame({REFERENCE: list(base), "ppo_s0": list(0.9 * base), "ppo_s1": list(0.9 * base),
                 "ppo_residual_s0": list(1.1 * base), "ppo_residual_s1": list(1.1 * base)})
    df["action_rate"] = np.where(df.policy == REFERENCE, 0.01, 0.015)
    row = lambda t, fam: next(ln for ln in t.splitlines() if f"| {fam} (2)" in ln)  # noqa: E731
    t = targets_table(summarize(df))
    assert "**yes**" in row(t, "ppo") and "| no" in row(t, "ppo_residual")  # ratio 1.1 > 1.0
    df.loc[df.policy == "ppo_s0", "action_rate"] = 0.03  # pooled 2.25x the reference's
    assert "**yes**" not in row(targets_table(summarize(df)), "ppo")
    df.loc[df.policy == "ppo_s0", "action_rate"] = 0.015
    df.loc[df.policy == "ppo_s1", "slack_steps"] = 1.0
    assert "**yes**" not in row(targets_table(summarize(df)), "ppo")
