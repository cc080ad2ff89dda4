#!/usr/bin/env python
"""The sweep that picked the tracking form's acceleration feed-forward J_ff.

The paper's controller in tracking form (``BaselineController(form="tracking")``) keeps
the paper's gains; its one new constant is J_ff, the torque per rad/s² of the
reference's acceleration. This runs the colocated tracking form with each J_ff of a grid
on the model-selection seeds (10000+, never the held-out 1000+) of the moving-reference
tasks and prints each one's cost ratio to the paper's controller; ``BaselineGains``
holds the best.

    python benchmarks/tune_tracking.py                 # 32 episodes per task (~1 min)
    python benchmarks/tune_tracking.py --episodes 8
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from tendon_gym.agents.common.rollout import run_episodes
from tendon_gym.agents.controllers.baseline import BaselineController, BaselineGains
from tendon_gym.agents.evaluation.compare import vector_env
from tendon_gym.agents.learning.selection import EVAL_SEED

GRID = [0.0, 0.0031, 0.005, 0.0055, 0.006, 0.0065, 0.007, 0.008]
TASKS = ("moves", "sine", "chirp")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=32, help="episodes per task")
    args = p.parse_args(argv)
    seeds = [EVAL_SEED + i for i in range(args.episodes)]
    ratios = {j: [] for j in GRID}
    print("| J_ff (kg·m²) | " + " | ".join(TASKS) + " | mean |")
    print("|---|" + "---|" * (len(TASKS) + 1))
    for task in TASKS:
        venv = vector_env(task, args.episodes, vary=False)
        ref = np.mean([e.total_cost for e in run_episodes(venv, BaselineController(venv),
                                                           seeds)])
        for j in GRID:
            gains = dataclasses.replace(BaselineGains(), accel_feedforward=j)
            ctrl = BaselineController(venv, gains=gains, form="tracking")
            ratios[j].append(np.mean([e.total_cost for e in run_episodes(venv, ctrl, seeds)])
                             / ref)
    for j in GRID:
        print(f"| {j:g} | " + " | ".join(f"{r:.4f}" for r in ratios[j])
              + f" | {np.mean(ratios[j]):.4f} |")
    best = min(GRID, key=lambda j: np.mean(ratios[j]))
    print(f"\nbest: J_ff = {best:g} kg·m² (BaselineGains: "
          f"{BaselineGains().accel_feedforward:g})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
