"""Holding targets short: what it buys on each task.

Learned policies trained on random steps (holds of 0.3-1 s, the next target uniform in
±60° and unseen) learn to stop short of each target, towards the targets' centre: the
next move is then shorter on average. This script measures what that trick alone is
worth, by feeding the paper's controller ``k`` × the reference (agents/baseline.py,
``ScaledReference``), and prints each policy's ``hold_gain`` (held angle / target,
tendon_gym/metrics.py) for comparison:

    python benchmarks/hedging.py                       # the paper's controller, k = 1 ... 0.8
    python benchmarks/hedging.py --policy models/ppo_s0 --policy models/sac_s0

Same held-out episodes as ``evaluate.py`` (seeds 1000+); cost ratios are to k = 1, and
each ``--policy`` is also paired with the cheapest k on that task (mean-cost ratio with
scipy's paired-bootstrap 95 % CI): below 1 means better than holding short alone.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.baseline import BaselineController, ScaledReference  # noqa: E402
from agents.compare import paired_ratio_text, vector_env  # noqa: E402
from agents.policies import load_policy  # noqa: E402
from agents.rollout import run_episodes  # noqa: E402
from tendon_gym.metrics import hold_metrics  # noqa: E402

TASKS = ("random_steps", "step", "sine")


def costs_and_gain(policy_of, task: str, seeds: list[int]) -> tuple[np.ndarray, float]:
    """Episode costs of ``policy_of(venv)`` on ``task`` and its mean hold gain."""
    venv = vector_env(task, len(seeds))
    eps = run_episodes(venv, policy_of(venv), seeds)
    dt = venv.configs[0].sim.dt
    venv.close()
    gains = [hold_metrics(e.theta, e.reference, dt)["hold_gain"] for e in eps]
    gain = float(np.nanmean(gains)) if np.isfinite(gains).any() else float("nan")
    return np.array([e.total_cost for e in eps]), gain


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--gain", type=float, action="append",
                   help="reference gains k for the paper's controller (repeatable; "
                        "default 1, 0.95, 0.9, 0.85, 0.8)")
    p.add_argument("--policy", action="append", default=[],
                   help="also report these policies (run folders / models, best model)")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=1000)
    args = p.parse_args(argv)
    gains = args.gain or [1.0, 0.95, 0.9, 0.85, 0.8]
    seeds = list(range(args.seed, args.seed + args.episodes))
    rows: list[tuple[str, str, float, float, float, str]] = []
    for task in TASKS:
        ref, _ = costs_and_gain(lambda v: BaselineController(v, sensing="colocated"),
                                task, seeds)
        hedged = {}
        for k in gains:
            c, g = costs_and_gain(
                lambda v, k=k: ScaledReference(BaselineController(v, sensing="colocated"), k),
                task, seeds)
            hedged[k] = c
            rows.append((f"paper's controller, k = {k:g}", task, c.mean(),
                         c.mean() / ref.mean(), g, ""))
        k_best = min(hedged, key=lambda k: hedged[k].mean())
        for spec in args.policy:
            c, g = costs_and_gain(lambda v, s=spec: load_policy(s, v, best=True), task, seeds)
            rows.append((spec, task, c.mean(), c.mean() / ref.mean(), g,
                         paired_ratio_text(c, hedged[k_best]) + f" (k = {k_best:g})"))
    print(f"{args.episodes} episodes per task, seeds {seeds[0]}-{seeds[-1]}\n")
    print("| policy | task | mean cost | ratio to k = 1 | hold gain | ratio to the best k |")
    print("|---|---|---|---|---|---|")
    for name, task, cost, ratio, g, best in rows:
        print(f"| {name} | {task} | {cost:.1f} | {ratio:.3f} | "
              f"{'–' if not np.isfinite(g) else f'{g:.3f}'} | {best} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
