"""From episodes to a summary: the comparison metrics of an episode, and per policy (and
family of training seeds) and task their means, CIs and ratios to the yardsticks, the
strongest controller with the same information among them."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tendon_gym.agents.common.rollout import TERMS, Episode
from tendon_gym.agents.common.stats import _ci, iqm, paired_ratio, two_level_ratio

from tendon_gym.core.params import RewardParams
from tendon_gym.metrics import hold_metrics, tension_metrics, tracking_metrics

REFERENCE = "baseline-colocated"


#: per-episode metrics, in the order of the CSV columns, with readable headers + units
METRICS = {
    "cost": "cost",
    **{f"cost_{t}": f"cost: {t}" for t in TERMS},
    "cost_terminal": "cost: steps lost to termination",
    "rms_error_deg": "RMS error (°)",
    "max_error_deg": "max error (°)",
    "hold_error_deg": "error at the end of held targets (°)",
    "hold_gain": "held angle / target",
    "tension_flexor_mean_N": "flexor tension mean (N)",
    "tension_flexor_std_N": "flexor tension std (N)",
    "tension_extensor_mean_N": "extensor tension mean (N)",
    "tension_extensor_std_N": "extensor tension std (N)",
    "tension_fluctuation_N": "tension change per step (N)",
    "tension_p95_N": "tension p95 (N)",
    "tension_max_N": "tension max (N)",
    "tension_min_N": "tension min (N)",
    "action_rate": "action rate |Δa| per step",
    "slack_steps": "slack steps",
    "terminated": "terminated (fraction)",
}


_WEIGHTS = {"track": "w_track", "fluct": "w_fluct", "slack": "w_slack",
            "effort": "w_effort", "rate": "w_rate"}


def episode_metrics(ep: Episode, reward: RewardParams, horizon: int,
                    vmax: float, dt: float) -> dict[str, float]:
    """The comparison metrics of one episode. ``cost`` is the env's (summed
    ``info["cost"]``); ``cost_<term>`` its weighted terms before the per-step cap
    (they add up to ``cost`` unless a step reached the cap), ``cost_terminal`` the steps
    a termination left out × ``terminal_step_cost``; ``action_rate`` the mean over steps
    of |a_t − a_{t−1}|, averaged over both motors (a normalised to ±1); ``hold_*`` where
    the joint rests under held targets (:func:`~tendon_gym.metrics.hold_metrics`; NaN on a
    task without holds), ``dt`` the control period (s)."""
    m: dict[str, float] = {"cost": ep.total_cost}
    for t in TERMS:
        m[f"cost_{t}"] = float(getattr(reward, _WEIGHTS[t]) * np.sum(ep.terms[t]))
    left = max(horizon - len(ep.reward), 0) if ep.terminated else 0
    m["cost_terminal"] = float(reward.terminal_step_cost * left)
    m.update(tracking_metrics(ep.theta, ep.reference))
    m.update(hold_metrics(ep.theta, ep.reference, dt))
    m.update(tension_metrics(ep.tension_flexor, ep.tension_extensor))
    both = np.concatenate([ep.tension_flexor, ep.tension_extensor])
    m["tension_p95_N"] = float(np.percentile(both, 95))
    m["tension_max_N"] = float(np.max(both))
    a = np.stack([ep.voltage_flexor, ep.voltage_extensor]) / vmax
    m["action_rate"] = float(np.mean(np.abs(np.diff(a, axis=1)))) if a.shape[1] > 1 else 0.0
    m["slack_steps"] = float(np.sum(ep.slack))
    m["terminated"] = float(ep.terminated)
    return {k: m[k] for k in METRICS}


def policy_name(spec: str) -> str:
    p = Path(spec)
    return spec if not p.exists() else (p.name if p.is_dir() else f"{p.parent.name}/{p.stem}")


def family_of(name: str) -> str:
    """``ppo_s2`` -> ``ppo``; any other name is its own family."""
    m = re.fullmatch(r"(.+)_s\d+", name)
    return m.group(1) if m else name


def _on_shared_seeds(g: pd.DataFrame, ref: pd.DataFrame) -> pd.DataFrame:
    """``g``'s episodes with ``ref``'s cost on the same seed beside them (``cost_ref``)."""
    return g.merge(ref[["seed", "cost"]], on="seed", suffixes=("", "_ref"))


def _paired(g: pd.DataFrame, ref: pd.DataFrame) -> tuple[float, float, float]:
    """Ratio of mean costs of ``g`` to ``ref`` over the seeds both ran, with its 95 % CI:
    paired over episodes for one policy, two-level (:func:`two_level_ratio`) for a family
    of training runs; NaN when they share no seed."""
    both = _on_shared_seeds(g, ref)
    if both.empty:
        return math.nan, math.nan, math.nan
    if both.policy.nunique() < 2:
        return paired_ratio(both.cost.to_numpy(), both.cost_ref.to_numpy())
    seeds = sorted(set.intersection(*(set(m.seed) for _, m in both.groupby("policy"))))
    both = both[both.seed.isin(seeds)].sort_values(["policy", "seed"])
    x = both.pivot(index="policy", columns="seed", values="cost").to_numpy()
    y = both.drop_duplicates("seed").set_index("seed").loc[seeds].cost_ref.to_numpy()
    return two_level_ratio(x, y)


def strongest(tdf: pd.DataFrame, ref: pd.DataFrame) -> str | None:
    """The controller with the policies' own information (:data:`~tendon_gym.agents.
    policies.CONTROLLERS`) of lowest cost ratio to ``ref`` on the seeds each ran, among
    those that complete the task (no episode ends early); None without one."""
    from tendon_gym.agents.learning.policies import CONTROLLERS

    ctrl = tdf[tdf.policy.isin(CONTROLLERS)]
    ok = ctrl.groupby("policy").terminated.max()
    ctrl = ctrl[ctrl.policy.isin(ok[ok == 0].index)]
    if ctrl.empty or ref.empty:
        return None
    sums = _on_shared_seeds(ctrl, ref).groupby("policy")[["cost", "cost_ref"]].sum()
    return str((sums.cost / sums.cost_ref).idxmin())


#: the privileged MPC every policy is also measured against (true model and state)
ORACLE = "mpc"


def summarize(df: pd.DataFrame, reference: str = REFERENCE) -> pd.DataFrame:
    """One row per (task, policy) and per (task, family of ≥ 2 training seeds): the mean
    of every metric, and the cost's IQM and 95 % CI; ratios of mean costs on the shared
    episodes, with 95 % CIs (paired over episodes; for a family two-level, over training
    seeds and episodes): to ``reference`` (``ratio_to_reference``), to the strongest
    controller with the same information on that task (``strongest_controller``,
    ``ratio_to_strongest``), to every deployable controller evaluated
    (``ratio_to_<name>``) and to the privileged MPC (``ratio_to_oracle``); the action rate
    as a multiple of the reference's (``action_rate_ratio``)."""
    from tendon_gym.agents.learning.policies import CONTROLLERS

    out = []
    for task, tdf in df.groupby("task", sort=False):
        ref = tdf[tdf.policy == reference]
        best = strongest(tdf, ref)
        yardsticks = {f"ratio_to_{c}": c for c in CONTROLLERS if (tdf.policy == c).any()}
        if best is not None:
            yardsticks["ratio_to_strongest"] = best
        if (tdf.policy == ORACLE).any():
            yardsticks["ratio_to_oracle"] = ORACLE
        rate_ref = ref.action_rate.mean() if len(ref) else math.nan
        groups = [(name, g, False) for name, g in tdf.groupby("policy", sort=False)]
        groups += [(fam, g, True) for fam, g in tdf.groupby("family", sort=False)
                   if g.policy.nunique() >= 2]
        for name, g, pooled in groups:
            cost = g.cost.to_numpy()
            row: dict[str, Any] = {"task": task, "policy": name, "pooled_seeds":
                                   int(g.policy.nunique()) if pooled else 0,
                                   "episodes": len(g)}
            row.update(g[list(METRICS)].mean().to_dict())
            row["cost_iqm"] = iqm(cost)
            row["cost_ci_low"], row["cost_ci_high"] = _ci(cost, np.mean)
            row["cost_std"] = float(np.std(cost))
            row["action_rate_ratio"] = (row["action_rate"] / rate_ref if rate_ref > 0
                                        else math.nan)
            if len(ref):
                row["ratio_to_reference"], row["ratio_ci_low"], row["ratio_ci_high"] = (
                    _paired(g, ref))
            row["strongest_controller"] = best
            for col, other in yardsticks.items():
                (row[col], row[f"{col}_ci_low"], row[f"{col}_ci_high"]) = _paired(
                    g, tdf[tdf.policy == other])
            out.append(row)
    return pd.DataFrame(out)
