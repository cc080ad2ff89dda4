"""Pooling of per-seed runs in the comparison tables."""

from __future__ import annotations

import pytest

from agents.compare import METRICS, markdown_table, seed_groups


def _entry(cost: float) -> dict:
    mean = {k: 0.0 for k in METRICS}
    mean["cost"] = cost
    return {"mean": mean, "std": {k: 0.0 for k in METRICS}}


def test_seed_groups_pool_means_over_seeds():
    per = {"ppo_s0": _entry(10.0), "ppo_s1": _entry(20.0), "sac_s0": _entry(5.0),
           "baseline-colocated": _entry(1.0)}
    groups = seed_groups(per)
    assert set(groups) == {"ppo"}  # one seed is not a group
    assert groups["ppo"]["mean"]["cost"] == pytest.approx(15.0)
    assert groups["ppo"]["std"]["cost"] == pytest.approx(5.0)
    table = markdown_table({"episodes": 1, "seed": 0, "tasks": {"step": per},
                            "seed_groups": {"step": groups}})
    assert "**ppo** (2 seeds" in table and "15.0 ± 5.0" in table
