"""Holding targets short: what it buys on each task.

A controller can lower its cost on a task by stopping short of each target, towards the
targets' centre, if the task charges more for the moves than for the error left at the
targets. On v1's random steps (an unseen target uniform in ±60° every 0.3-1 s, reached
by an instantaneous jump no controller can follow) that paid, and learned policies
trained there came to rest at 0.8-0.93 of each target. TendonArm-v2's default task,
``moves`` (smooth moves a controller can follow), is designed so that it does not pay.
This script measures it, by feeding the paper's controller ``k`` × the reference
(agents/controllers/baseline.py, ``ScaledReference``) and by letting the MPC (references
held, planning every step) plan for, and track, ``k`` × the reference
(agents/controllers/mpc.py, ``hold_gain``), and prints each policy's ``hold_gain``
(held angle / target, tendon_gym/metrics.py) for comparison:

    python benchmarks/hedging.py                        # the paper's controller, k = 1 … 0.8
    python benchmarks/hedging.py --mpc-episodes 10      # and the MPC, k = 1 and 0.9
    python benchmarks/hedging.py --policy ppo_residual_s0

Same held-out episodes as ``evaluate.py`` (seeds 1000+); cost ratios are to k = 1 with
scipy's paired-bootstrap 95 % CI. Each ``--policy`` is also paired with the cheapest k on
that task: below 1 means better than holding short alone. The last lines state the
design rule of the v2 default task: holding short costs at least 1.0x (the CI's lower
end), for the paper's controller and for the MPC (held references).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tendon_gym.agents.common.rollout import run_episodes  # noqa: E402
from tendon_gym.agents.common.stats import paired_ratio  # noqa: E402
from tendon_gym.agents.controllers.baseline import BaselineController, ScaledReference  # noqa: E402
from tendon_gym.agents.controllers.mpc import MPCPolicy, MPCSettings  # noqa: E402
from tendon_gym.agents.evaluation.compare import vector_env
from tendon_gym.agents.evaluation.tables import paired_ratio_text
from tendon_gym.agents.learning.policies import load_policy  # noqa: E402

from tendon_gym.metrics import hold_metrics  # noqa: E402

TASKS = ("moves", "random_steps", "step", "sine")
#: the task the design rule is about: TendonArm-v2's default
DEFAULT_TASK = "moves"


def costs_and_gain(policy_of, task: str, seeds: list[int],
                   one_at_a_time: bool = False) -> tuple[np.ndarray, float]:
    """Episode costs of ``policy_of(venv)`` on ``task`` and its mean hold gain (an env per
    episode with ``one_at_a_time``, as the MPC plans one env at a time)."""
    groups = [[s] for s in seeds] if one_at_a_time else [seeds]
    eps = []
    for group in groups:
        venv = vector_env(task, len(group))
        eps += run_episodes(venv, policy_of(venv), group)
        venv.close()
    dt = 0.002
    gains = [hold_metrics(e.theta, e.reference, dt)["hold_gain"] for e in eps]
    gain = float(np.nanmean(gains)) if np.isfinite(gains).any() else float("nan")
    return np.array([e.total_cost for e in eps]), gain


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--gain", type=float, action="append",
                   help="reference gains k for the paper's controller (repeatable; "
                        "default 1, 0.95, 0.9, 0.85, 0.8)")
    p.add_argument("--task", action="append", choices=TASKS,
                   help=f"tasks (repeatable; default {', '.join(TASKS)})")
    p.add_argument("--policy", action="append", default=[],
                   help="also report these policies (shipped names, run folders; best model)")
    p.add_argument("--episodes", type=int, default=50, help="episodes per task (default 50)")
    p.add_argument("--seed", type=int, default=1000, help="first seed (default 1000)")
    p.add_argument("--mpc-episodes", type=int, default=0,
                   help="also run the MPC (held references) with k = 1 and k = 0.9 on the first N "
                        f"seeds of {DEFAULT_TASK} (slow: ~30 s an episode; default 0)")
    args = p.parse_args(argv)
    gains = args.gain or [1.0, 0.95, 0.9, 0.85, 0.8]
    seeds = list(range(args.seed, args.seed + args.episodes))
    rows: list[tuple[str, str, float, str, float, str]] = []
    verdicts: list[str] = []
    for task in args.task or TASKS:
        ref, _ = costs_and_gain(lambda v: BaselineController(v, sensing="colocated"),
                                task, seeds)
        hedged = {}
        for k in gains:
            c, g = costs_and_gain(
                lambda v, k=k: ScaledReference(BaselineController(v, sensing="colocated"), k),
                task, seeds)
            hedged[k] = c
            rows.append((f"paper's controller, k = {k:g}", task, c.mean(),
                         paired_ratio_text(c, ref), g, ""))
            if task == DEFAULT_TASK and k == 0.9:
                low = paired_ratio(c, ref)[1]
                verdicts.append(f"paper's controller at k = 0.9 on {task}: "
                                f"{paired_ratio_text(c, ref)}x the plain controller "
                                f"({'holding short does not pay' if low >= 1.0 else 'PAYS'})")
        k_best = min(hedged, key=lambda k: hedged[k].mean())
        for spec in args.policy:
            c, g = costs_and_gain(lambda v, s=spec: load_policy(s, v, best=True), task, seeds)
            rows.append((spec, task, c.mean(), paired_ratio_text(c, ref), g,
                         paired_ratio_text(c, hedged[k_best]) + f" (k = {k_best:g})"))
        if args.mpc_episodes and task == DEFAULT_TASK:
            few = seeds[:args.mpc_episodes]
            mpc = {}
            for k in (1.0, 0.9):
                mpc[k], g = costs_and_gain(
                    lambda v, k=k: MPCPolicy(v, MPCSettings(hold_gain=k, preview="auto",
                                                            replan=1)), task, few, True)
                rows.append((f"MPC (held references), k = {k:g} ({len(few)} episodes)", task,
                             mpc[k].mean(), paired_ratio_text(mpc[k], ref[:len(few)]), g, ""))
            low = paired_ratio(mpc[0.9], mpc[1.0])[1]
            verdict = "holding short does not pay" if low >= 1.0 else "PAYS"
            verdicts.append(f"MPC (held references) at k = 0.9 on {task}: "
                            f"{paired_ratio_text(mpc[0.9], mpc[1.0])}x the plain MPC ({verdict})")
    print(f"{args.episodes} episodes per task, seeds {seeds[0]}-{seeds[-1]}\n")
    print("| policy | task | mean cost | ratio to the paper's controller (k = 1) | hold gain "
          "| ratio to the best k |")
    print("|---|---|---|---|---|---|")
    for name, task, cost, ratio, g, best in rows:
        print(f"| {name} | {task} | {cost:.1f} | {ratio} | "
              f"{'–' if not np.isfinite(g) else f'{g:.3f}'} | {best} |")
    if verdicts:
        print()
        print("\n".join(verdicts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
