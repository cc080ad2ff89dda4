"""Long holds: does the joint stay at a held target however long it is held?

The paper's 25° step (``TendonArmStep-v2``, the step at 0.1 s) run for ``--seconds``
instead of its 1 s episode, for the shipped models and the paper's controller. Prints,
per policy, the held angle / target averaged over the last 50 ms before each of
``--at`` seconds (1 = at the target), the largest drift between the first and the last of
those times (degrees), and whether any episode went slack or terminated.

    python benchmarks/long_hold.py                     # every shipped model, 10 s holds
    python benchmarks/long_hold.py --policy ppo_s0 --seconds 30 --at 1 10 30
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tendon_gym.agents.common.rollout import run_episodes  # noqa: E402
from tendon_gym.agents.controllers.baseline import BaselineController  # noqa: E402
from tendon_gym.agents.learning.policies import load_policy, shipped_models  # noqa: E402

from tendon_gym.vector import TendonArmVectorEnv  # noqa: E402


def held_ratios(theta: np.ndarray, target: float, times: list[float], dt: float,
                window: float = 0.05) -> list[float]:
    """θ averaged over the ``window`` s before each of ``times``, over ``target``."""
    n = max(int(round(window / dt)), 1)
    return [float(np.mean(theta[int(round(t / dt)) - n:int(round(t / dt))]) / target)
            for t in times]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", action="append", default=None,
                   help="a shipped model's name or a run folder (repeatable; default: every "
                        "shipped model); the paper's controller is always run")
    p.add_argument("--seconds", type=float, default=10.0, help="episode length (default 10)")
    p.add_argument("--at", type=float, nargs="+", default=[1.0, 3.0, 10.0],
                   help="times at which the held angle is read (default 1 3 10)")
    p.add_argument("--episodes", type=int, default=5, help="episodes (seeds 1000+)")
    args = p.parse_args(argv)
    if max(args.at) > args.seconds or min(args.at) <= 0.2:
        p.error("--at: times must lie in (0.2, --seconds]")
    if args.episodes <= 0:
        p.error("--episodes must be positive")
    venv = TendonArmVectorEnv(num_envs=args.episodes, task="step",
                              max_episode_steps=int(round(args.seconds / 0.002)))
    dt = float(venv.configs[0].sim.dt)
    target = float(venv.configs[0].task.step_size)
    seeds = [1000 + i for i in range(args.episodes)]
    names = args.policy or shipped_models()
    policies = {"baseline-colocated": BaselineController(venv)}
    policies.update({n: load_policy(n, venv) for n in names})
    head = " | ".join(f"held/target at {t:g} s" for t in args.at)
    print(f"25° step held {args.seconds:g} s, {args.episodes} episodes (mean over them)\n")
    print(f"| policy | {head} | drift {args.at[0]:g}→{args.at[-1]:g} s (°) | slack or "
          "terminated |")
    print("|---|" + "---|" * (len(args.at) + 2))
    for name, pol in policies.items():
        eps = run_episodes(venv, pol, seeds)
        ratios = np.array([held_ratios(e.theta, target, args.at, dt) for e in eps])
        drift = np.degrees(np.abs(ratios[:, -1] - ratios[:, 0]) * target).max()
        bad = sum(bool(e.terminated or e.slack.any()) for e in eps)
        cells = " | ".join(f"{v:.3f}" for v in ratios.mean(axis=0))
        print(f"| {name} | {cells} | {drift:.2f} | {bad} of {len(eps)} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
