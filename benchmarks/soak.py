#!/usr/bin/env python
"""Soak test (a script, not a unit test): many steps of random and bang-bang actions on
every task through the native vector env; reports NaNs and out-of-space observations.

    python benchmarks/soak.py --steps 1000000
"""

from __future__ import annotations

import argparse
import sys
import time

import gymnasium as gym
import numpy as np

import tendon_gym  # noqa: F401
from tendon_gym.core.params import TASK_KINDS


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=1_000_000, help="env-steps in total")
    p.add_argument("--envs", type=int, default=64, help="envs per vector env")
    args = p.parse_args()
    rng = np.random.default_rng(0)
    per = args.steps // (len(TASK_KINDS) * 2 * args.envs)
    print("| task | actions | env-steps | NaN obs | out-of-space obs | NaN rewards "
          "| terminations |")
    print("|---|---|---|---|---|---|---|")
    bad = 0
    t0 = time.time()
    for task in TASK_KINDS:
        for kind in ("random", "bang-bang"):
            venv = gym.make_vec("TendonArm-v2", num_envs=args.envs, task=task,
                                vectorization_mode="vector_entry_point")
            space = venv.single_observation_space
            obs, _ = venv.reset(seed=1)
            nan_obs = out = nan_r = terms = 0
            hold = rng.choice([-1.0, 1.0], size=(args.envs, 2))
            for k in range(per):
                if kind == "random":
                    a = rng.uniform(-1, 1, (args.envs, 2))
                else:
                    if k % 50 == 0:
                        hold = rng.choice([-1.0, 1.0], size=(args.envs, 2))
                    a = hold
                obs, r, term, _, _ = venv.step(a)
                nan_obs += int(np.count_nonzero(~np.isfinite(obs).all(axis=1)))
                out += int(np.count_nonzero((obs < space.low).any(axis=1)
                                            | (obs > space.high).any(axis=1)))
                nan_r += int(np.count_nonzero(~np.isfinite(r)))
                terms += int(term.sum())
            bad += nan_obs + out + nan_r
            print(f"| {task} | {kind} | {per * args.envs:,} | {nan_obs} | {out} | {nan_r} "
                  f"| {terms} |")
    print(f"\n{time.time() - t0:.0f} s; problems: {bad}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
