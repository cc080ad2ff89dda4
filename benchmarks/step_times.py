"""The 25° step at other times than the benchmark's 0.1 s.

The registered step task (``TendonArmStep-v2``) always steps at t = 0.1 s. The
observation has no clock, but every episode starts with the same transient, so a policy
can learn when the step comes, and model selection on the step can pick the checkpoint
that happens to time it (docs/experiments.md §15, §19). This script moves the step
(``task={"kind": "step", "step_time": t}``) and prints each policy's cost ratio to the
paper's controller (colocated) on the same episodes, with scipy's paired-bootstrap 95 %
CI (the one evaluate.py reports):

    python benchmarks/step_times.py --policy ppo_residual_s0 --policy ppo_s0

A policy that tracks the step is about as good at every time; one that timed the
benchmark is cheap at 0.1 s only. Seeds 3000+ (disjoint from evaluate.py's 1000+ and
model selection's 10000+).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tendon_gym.agents.common.rollout import run_episodes  # noqa: E402
from tendon_gym.agents.evaluation.compare import vector_env
from tendon_gym.agents.evaluation.summary import REFERENCE  # noqa: E402
from tendon_gym.agents.evaluation.tables import paired_ratio_text
from tendon_gym.agents.learning.policies import load_policy  # noqa: E402


def step_costs(spec: str, step_time: float, seeds: list[int]) -> np.ndarray:
    """Episode costs of policy ``spec`` (best model of a run) on the step at ``step_time``
    s, one episode per seed."""
    venv = vector_env("step", len(seeds), step_time=step_time)
    eps = run_episodes(venv, load_policy(spec, venv, best=True), seeds)
    venv.close()
    return np.array([e.total_cost for e in eps])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", action="append", required=True,
                   help="policies (names as in evaluate.py, run folders or models; "
                        "repeatable)")
    p.add_argument("--time", type=float, action="append",
                   help="step times, s (repeatable; default 0.05, 0.1, 0.3, 0.6; the "
                        "episode is 1 s)")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=3000)
    args = p.parse_args(argv)
    times = args.time or [0.05, 0.1, 0.3, 0.6]
    if args.episodes < 2:
        p.error("--episodes must be at least 2 (a paired CI)")
    seeds = list(range(args.seed, args.seed + args.episodes))
    print(f"{args.episodes} episodes per step time, seeds {seeds[0]}-{seeds[-1]}; cost "
          f"ratio to {REFERENCE} [paired 95 % CI]\n")
    print("| policy | " + " | ".join(f"step at {t:g} s" for t in times) + " |")
    print("|---|" + "---|" * len(times))
    ref = {t: step_costs(REFERENCE, t, seeds) for t in times}
    for spec in args.policy:
        cells = [paired_ratio_text(step_costs(spec, t, seeds), ref[t]) for t in times]
        print(f"| {spec} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
