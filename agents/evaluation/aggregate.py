"""Across tasks, with rliable (Agarwal et al., "Deep reinforcement learning at the edge of
the statistical precipice", NeurIPS 2021): each training run's score on each task is its
mean cost over the strongest same-information controller's on the same episodes (lower
is better; 1 = that controller). Per family of training seeds: the IQM and the mean of
those scores over runs × tasks with stratified-bootstrap 95 % CIs over the runs, the
probability of improvement over the strongest controller (the chance that a run costs
less than it on a task, averaged over the tasks) and the performance profile (the
fraction of runs × tasks below each ratio τ)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tendon_gym.agents.common.stats import aggregate, improvement, profiles
from tendon_gym.agents.evaluation.tables import _fmt_ci

#: bootstrap replicates of the aggregates (rliable's profiles use 2000 by default) and of
#: the probability of improvement (each replicate runs a Mann-Whitney U test per task:
#: 2000 take 10 s)
REPS, IMPROVEMENT_REPS = 2000, 500
#: the ratios τ at which the performance profiles are drawn
TAUS = np.linspace(0.4, 1.4, 51)


def run_scores(df: pd.DataFrame, summary: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Per family of ≥ 2 training seeds, a (runs × tasks) table of each run's cost ratio
    to the task's strongest same-information controller on the episodes both ran (the
    tasks where the summary names one)."""
    strongest = (summary.dropna(subset=["strongest_controller"])
                 .drop_duplicates("task").set_index("task").strongest_controller)
    out: dict[str, pd.DataFrame] = {}
    for fam, g in df.groupby("family", sort=False):
        if g.policy.nunique() < 2:
            continue
        cols = {}
        for task, ctrl in strongest.items():
            t = g[g.task == task]
            ref = df[(df.task == task) & (df.policy == ctrl)][["seed", "cost"]]
            both = t.merge(ref, on="seed", suffixes=("", "_ref"))
            if both.empty:
                continue
            sums = both.groupby("policy")[["cost", "cost_ref"]].sum()
            cols[task] = sums.cost / sums.cost_ref
        if cols:
            out[str(fam)] = pd.DataFrame(cols).dropna()
    return out


def aggregate_table(scores: dict[str, pd.DataFrame], reps: int = REPS) -> pd.DataFrame:
    """One row per family: its runs and tasks, the IQM and mean of its scores and the
    probability of improvement over the strongest controller, each with its 95 % CI."""
    if not scores:
        return pd.DataFrame()
    mats = {k: v.to_numpy() for k, v in scores.items()}
    agg = aggregate(mats, reps=reps)
    rows = []
    for fam, s in scores.items():
        p, lo, hi = improvement(mats[fam], np.ones((1, s.shape[1])),
                                reps=min(reps, IMPROVEMENT_REPS))
        rows.append({"family": fam, "runs": s.shape[0], "tasks": " ".join(s.columns),
                     **agg[fam], "improvement": p, "improvement_low": lo,
                     "improvement_high": hi})
    return pd.DataFrame(rows)


def aggregate_markdown(table: pd.DataFrame) -> str:
    """The aggregate table as the results page shows it ("" without families)."""
    if table.empty:
        return ""
    from importlib.metadata import version

    def cell(r: Any, k: str) -> str:
        return _fmt_ci(r[k], r[f"{k}_low"], r[f"{k}_high"], 3)

    rows = [{"family": r.family, "runs": int(r.runs), "tasks": r.tasks,
             "IQM of the ratios [95 % CI]": cell(r, "iqm"),
             "mean of the ratios [95 % CI]": cell(r, "mean"),
             "P(a run beats the strongest controller) [95 % CI]": cell(r, "improvement")}
            for _, r in table.iterrows()]
    return "\n".join([
        "#### Across tasks (rliable)", "",
        pd.DataFrame(rows).to_markdown(index=False), "",
        "A run's score on a task is its mean cost over the strongest same-information "
        "controller's on the same episodes (lower is better). IQM and mean over runs × "
        "tasks, and the probability of improvement (the chance that a run costs less "
        "than that controller on a task, averaged over the tasks), each with rliable's "
        f"stratified-bootstrap 95 % CI over the runs ({REPS} replicates, "
        f"{IMPROVEMENT_REPS} for the probability; rliable "
        f"{version('rliable')}). "
        "The performance profile is `performance_profile.png`.", ""])


def plot_profiles(scores: dict[str, pd.DataFrame], path: Path, reps: int = REPS) -> None:
    """The families' performance profiles with their 95 % CI bands, the strongest
    controller's ratio (1) dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from tendon_gym.agents.common.io import atomic_savefig

    prof, ci = profiles({k: v.to_numpy() for k, v in scores.items()}, TAUS, reps=reps)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for fam, s in scores.items():
        (line,) = ax.plot(TAUS, prof[fam], lw=1.6,
                          label=f"{fam} ({s.shape[0]} runs × {s.shape[1]} tasks)")
        ax.fill_between(TAUS, ci[fam][0], ci[fam][1], color=line.get_color(), alpha=0.2)
    ax.axvline(1.0, color="k", ls="--", lw=1, label="the strongest controller")
    ax.set_xlabel("τ: cost ratio to the strongest same-information controller")
    ax.set_ylabel("fraction of runs × tasks below τ")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("Performance profiles (rliable, 95 % stratified-bootstrap bands)",
                 fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
