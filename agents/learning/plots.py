"""Plots of learning curves: one run's, and small multiples of run families."""

from __future__ import annotations

import json
from pathlib import Path

from tendon_gym.agents.common.axes import plain_log_axis
from tendon_gym.agents.common.io import (
    atomic_savefig,
)
from tendon_gym.agents.learning.curves import read_curve, selection_reference
from tendon_gym.agents.learning.envs import make_eval_env
from tendon_gym.agents.learning.recipes import RunSpec
from tendon_gym.agents.learning.selection import baseline_costs, selection_seeds

import tendon_gym  # noqa: F401  (registers the envs)


def plot_learning_curve(csv_path: Path, png_path: Path, title: str = "") -> None:
    """One run's learning curve: with per-task ratios (a ``selection_mix``) a line per
    task of its cost ratio to the paper's controller on the model-selection episodes, the
    paper's controller the dashed line at 1; else the mean cost with ± 1.96 standard
    errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = read_curve(csv_path)
    if not c:
        return
    yardstick = selection_reference(Path(csv_path).parent)
    x = c["decisions"]
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    tasks = [k[len("ratio_"):] for k in c if k.startswith("ratio_")]
    if tasks:
        for t in tasks:
            ax.plot(x, c[f"ratio_{t}"], "-", lw=1.3, label=t)
        ax.axhline(1.0, color="k", ls="--", lw=1, label=yardstick)
        ax.set_ylabel(f"cost / {yardstick}'s\n(model-selection episodes)")
    else:
        y, s = c["eval_cost_mean"], c["eval_cost_sem"]
        ax.plot(x, y, "o-", label="deterministic evaluation: mean cost")
        ax.fill_between(x, y - 1.96 * s, y + 1.96 * s, alpha=0.2,
                        label="± 1.96 standard errors over the episodes")
        ax.set_ylabel("episode cost (lower is better)")
    ax.set_xlabel("decisions of the network")
    ax.set_yscale("log")
    plain_log_axis(ax.yaxis, *ax.get_ylim())
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, png_path, dpi=110)
    plt.close(fig)


def baseline_selection_cost(run: Path) -> float:
    """Mean cost of the colocated baseline on a run's model-selection episodes (its eval
    env and seeds), the level its learning curve is to be read against."""
    meta = json.loads((Path(run) / "run.json").read_text())
    spec = RunSpec(algo=meta["algo"], env_id=meta["env_id"], env_kwargs=meta["env_kwargs"],
                   config=meta["config"])
    n = int(meta["config"].get("eval_episodes", 32))
    return float(baseline_costs(make_eval_env(spec, n), selection_seeds(n)).mean())


def plot_learning_curves(runs: list[Path], png_path: Path) -> None:
    """Small multiples of run families (``NAME_sK`` folders grouped by NAME): with
    per-task ratios a panel per family and task, each seed a line, the paper's
    controller the dashed line at 1; else a panel per family of the mean cost, with the
    paper's controller's cost on the same model-selection episodes dashed."""
    import re

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    families: dict[str, list[Path]] = {}
    for run in runs:
        m = re.fullmatch(r"(.+)_s\d+", Path(run).name)
        families.setdefault(m.group(1) if m else Path(run).name, []).append(Path(run))
    curves = {r: read_curve(r / "learning_curve.csv") for rs in families.values() for r in rs}
    tasks = list(dict.fromkeys(k[len("ratio_"):] for c in curves.values() for k in c
                               if k.startswith("ratio_")))
    ncol = len(tasks) or 1
    fig, axes = plt.subplots(len(families), ncol, figsize=(3.2 * ncol + 0.8,
                                                            2.4 * len(families) + 0.6),
                             squeeze=False, sharex="row")
    for row, (name, members) in zip(axes, families.items(), strict=True):
        for j, ax in enumerate(row):
            for run in members:
                c = curves[run]
                if not c:
                    continue
                col = f"ratio_{tasks[j]}" if tasks else "eval_cost_mean"
                if col in c:
                    ax.plot(c["decisions"], c[col], "-", lw=1.2, label=run.name)
            if tasks:
                ax.axhline(1.0, ls="--", lw=1, color="k",
                           label=selection_reference(members[0]))
                ax.set_title(f"{name}: {tasks[j]}", fontsize=9)
            else:
                if (members[0] / "run.json").exists():
                    ax.axhline(baseline_selection_cost(members[0]), ls="--", lw=1,
                               color="k", label="the paper's controller")
                ax.set_title(name, fontsize=9)
            ax.set_yscale("log")
            plain_log_axis(ax.yaxis, *ax.get_ylim())
            ax.grid(alpha=0.3, which="both")
        row[0].set_ylabel("cost ratio" if tasks else "mean cost")
        row[0].legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("decisions of the network")
    fig.suptitle("model selection (seeds 10000+) during training", fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, png_path, dpi=100)
    plt.close(fig)
