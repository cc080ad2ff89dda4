"""Scoring several policies on the same tasks, seeds and metrics (``evaluate.py``)."""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from agents.io import atomic_write_json  # noqa: E402
from agents.policies import load_policy  # noqa: E402
from agents.rollout import Episode, run_episode  # noqa: E402
from tendon_gym.env import DEFAULT_HORIZON  # noqa: E402
from tendon_gym.metrics import tension_metrics, tracking_metrics  # noqa: E402

METRICS = ("cost", "rms_error_deg", "max_error_deg", "tension_flexor_mean_N",
           "tension_flexor_std_N", "tension_extensor_mean_N", "tension_extensor_std_N",
           "tension_fluctuation_N", "slack_steps", "tension_min_N", "terminated")


def episode_metrics(ep: Episode) -> dict[str, float]:
    """The comparison metrics of one episode (cost = −return)."""
    m: dict[str, float] = {"cost": -ep.ret}
    m.update(tracking_metrics(ep.theta, ep.reference))
    m.update(tension_metrics(ep.tension_flexor, ep.tension_extensor))
    m["slack_steps"] = float(np.sum(ep.slack))
    m["terminated"] = float(ep.terminated)
    return m


def policy_name(spec: str) -> str:
    p = Path(spec)
    return spec if not p.exists() else (p.name if p.is_dir() else f"{p.parent.name}/{p.stem}")


def compare(policies: list[str], tasks: list[str], episodes: int, seed: int,
            out: Path, best: bool = False, progress: bool = True) -> dict[str, Any]:
    """Run every policy on every task for ``episodes`` seeds; write files to ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {"seed": seed, "episodes": episodes, "tasks": {}}
    bar = _bar(len(policies) * len(tasks) * episodes, progress)
    for task in tasks:
        env = gym.make("TendonArm-v0", task=task, max_episode_steps=DEFAULT_HORIZON[task])
        first: dict[str, Episode] = {}
        per_task: dict[str, Any] = {}
        for spec in policies:
            name = policy_name(spec)
            policy = load_policy(spec, env, seed=seed, best=best)
            rows = []
            for i in range(episodes):
                ep = run_episode(env, policy, seed=seed + i)
                if i == 0:
                    first[name] = ep
                rows.append(episode_metrics(ep))
                bar.update(1)
            per_task[name] = {
                "mean": {k: float(np.mean([r[k] for r in rows])) for k in METRICS},
                "std": {k: float(np.std([r[k] for r in rows])) for k in METRICS},
                "episodes": rows,
            }
        results["tasks"][task] = per_task
        groups = seed_groups(per_task)
        if groups:
            results.setdefault("seed_groups", {})[task] = groups
        plot_task(first, task, out / f"{task}.png")
        env.close()
    bar.close()
    atomic_write_json(out / "results.json", results)
    write_csv(results, out / "results.csv")
    (out / "results.md").write_text(markdown_table(results))
    return results


def seed_groups(per_task: dict[str, Any]) -> dict[str, Any]:
    """Policies named ``<name>_s<k>`` (one run per training seed) pooled: mean ± std over
    seeds of each seed's mean, for groups of two or more seeds."""
    by: dict[str, list[str]] = {}
    for name in per_task:
        m = re.fullmatch(r"(.+)_s(\d+)", name)
        if m:
            by.setdefault(m.group(1), []).append(name)
    out = {}
    for group, names in by.items():
        if len(names) < 2:
            continue
        means = [per_task[n]["mean"] for n in names]
        out[group] = {"seeds": len(names), "members": names,
                      "mean": {k: float(np.mean([m[k] for m in means])) for k in METRICS},
                      "std": {k: float(np.std([m[k] for m in means])) for k in METRICS}}
    return out


def write_csv(results: dict[str, Any], path: Path) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["task", "policy", *[f"{k}_mean" for k in METRICS],
                    *[f"{k}_std" for k in METRICS]])
        for task, per in results["tasks"].items():
            for name, r in per.items():
                w.writerow([task, name, *[r["mean"][k] for k in METRICS],
                            *[r["std"][k] for k in METRICS]])


def _fmt(mean: float, std: float, digits: int) -> str:
    if not math.isfinite(mean):
        return str(mean)
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def markdown_table(results: dict[str, Any]) -> str:
    """One table per task: mean ± std over episodes."""
    cols = [("cost", 1), ("rms_error_deg", 2), ("max_error_deg", 1),
            ("tension_flexor_mean_N", 1), ("tension_fluctuation_N", 3), ("tension_min_N", 1),
            ("slack_steps", 0), ("terminated", 2)]
    lines = []
    for task, per in results["tasks"].items():
        lines += [f"### {task} ({results['episodes']} episodes, seeds {results['seed']}+i)", "",
                  "| policy | " + " | ".join(c for c, _ in cols) + " |",
                  "|---" * (len(cols) + 1) + "|"]
        for name, r in per.items():
            lines.append(f"| {name} | " + " | ".join(
                _fmt(r["mean"][c], r["std"][c], d) for c, d in cols) + " |")
        for group, r in results.get("seed_groups", {}).get(task, {}).items():
            lines.append(f"| **{group}** ({r['seeds']} seeds, ± over seeds) | " + " | ".join(
                _fmt(r["mean"][c], r["std"][c], d) for c, d in cols) + " |")
        lines.append("")
    return "\n".join(lines)


def plot_task(first: dict[str, Episode], task: str, path: Path) -> None:
    """Joint angle vs reference, both tensions, both voltages of each policy's first episode."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    ref_drawn = False
    for name, ep in first.items():
        if not ref_drawn:
            axes[0].plot(ep.t, np.degrees(ep.reference), "k--", lw=1, label="reference")
            ref_drawn = True
        (line,) = axes[0].plot(ep.t, np.degrees(ep.theta), lw=1.2, label=name)
        c = line.get_color()
        axes[1].plot(ep.t, ep.tension_flexor, color=c, lw=1, label=f"{name} flexor")
        axes[1].plot(ep.t, ep.tension_extensor, color=c, lw=1, ls=":")
        axes[2].plot(ep.t, ep.voltage_flexor, color=c, lw=0.8)
        axes[2].plot(ep.t, ep.voltage_extensor, color=c, lw=0.8, ls=":")
    axes[0].set_ylabel("joint angle (deg)")
    axes[1].set_ylabel("tension (N)\n— flexor, ··· extensor")
    axes[2].set_ylabel("voltage (V)\n— flexor, ··· extensor")
    axes[2].set_xlabel("time (s)")
    axes[0].set_title(f"task: {task}")
    axes[0].legend(fontsize=7, loc="best")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _bar(total: int, progress: bool) -> Any:
    if not progress:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return _NoBar()
    return tqdm(total=total, desc="episodes", unit="ep")
