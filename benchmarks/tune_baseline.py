#!/usr/bin/env python
"""Grid search that picked the default gains of the paper's controller.

For every gain combination it runs the 25° step in both sensing modes over three noise
seeds and keeps the combinations whose *worst* case has < 8 % overshoot, < 0.4° steady
state error, > 2 N minimum tension and no termination; it prints them sorted by the
worst 2 % settling time. ``BaselineGains`` holds the chosen row.

    python benchmarks/tune_baseline.py            # the grid of the README (~3 min)
    python benchmarks/tune_baseline.py --quick    # a few points
"""

from __future__ import annotations

import argparse
import itertools
import sys

import gymnasium as gym
from tendon_gym.agents.common.rollout import run_episode
from tendon_gym.agents.controllers.baseline import SENSING, BaselineController, BaselineGains

import tendon_gym  # noqa: F401
from tendon_gym.metrics import step_metrics

GRID = {
    "stiffness": [1.8, 2.0, 2.2],
    "velocity": [0.13, 0.15],
    "torque": [0.1, 0.2, 0.3],
    "joint_rate_cutoff": [10.0, 12.0, 15.0],
    "tension_p": [1.0, 1.5],
    "motor_damping": [0.4, 0.5],
}


def worst_case(gains: BaselineGains, seeds: list[int]) -> dict[str, float] | None:
    """Worst metrics over modes and seeds, or None if any run terminated."""
    env = gym.make("TendonArmStep-v2")
    cfg = env.unwrapped.config
    worst = {"overshoot": 0.0, "settle": 0.0, "sse": 0.0, "fmin": float("inf")}
    for sensing in SENSING:
        ctrl = BaselineController(env, sensing=sensing, gains=gains)
        for seed in seeds:
            ep = run_episode(env, ctrl, seed=seed)
            if ep.terminated:
                return None
            m = step_metrics(ep.t, ep.theta, cfg.task.step_time, cfg.task.step_size)
            worst["overshoot"] = max(worst["overshoot"], m["overshoot_pct"])
            worst["settle"] = max(worst["settle"], m["settling_time_s"])
            worst["sse"] = max(worst["sse"], m["steady_state_error_deg"])
            worst["fmin"] = min(worst["fmin"], float(min(ep.tension_flexor.min(),
                                                        ep.tension_extensor.min())))
    return worst


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="only the first two values per gain")
    args = p.parse_args()
    grid = {k: (v[:2] if args.quick else v) for k, v in GRID.items()}
    seeds = [0] if args.quick else [0, 1, 2]
    rows = []
    for values in itertools.product(*grid.values()):
        gains = BaselineGains(**dict(zip(grid, values, strict=True)))
        w = worst_case(gains, seeds)
        if w and w["overshoot"] < 8 and w["sse"] < 0.4 and w["fmin"] > 2:
            rows.append((w["settle"], values, w))
    rows.sort(key=lambda r: r[0])
    print("| " + " | ".join(grid) + " | worst overshoot % | worst settle s | worst sse ° "
          "| min tension N |")
    print("|---" * (len(grid) + 4) + "|")
    for _, values, w in rows[:15]:
        print("| " + " | ".join(f"{v:g}" for v in values)
              + f" | {w['overshoot']:.1f} | {w['settle']:.3f} | {w['sse']:.3f} "
              f"| {w['fmin']:.1f} |")
    print(f"\ndefaults: {BaselineGains()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
