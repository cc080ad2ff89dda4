#!/usr/bin/env python
"""Compare policies against the paper's controller, or reproduce the paper's figures.

    python evaluate.py --policy ppo_residual_s0 --policy baseline-colocated --out runs/eval
    python evaluate.py --policy runs/my_run --policy lqr --task step --episodes 20
    python evaluate.py reproduce-paper --out runs/paper

A policy is the name of a shipped model (ppo_residual_s0, ...), a trained run folder or
model .zip (a run folder's best model, best_model.zip, unless --last), or one of
baseline-colocated, baseline-noncolocated, zero, random, or the model-based lqr (Kalman
state estimate from the sensors), lqr-true and mpc (privileged oracles on the true
state; mpc is a sampling MPC on the batched simulator, run on the first --mpc-episodes
seeds, slow). Every policy runs the same episodes (seeds SEED..SEED+EPISODES-1, held out
from training and model selection by default), batched in one vector env per task. An
--out folder that holds results is refused unless --overwrite (which empties it first).
Ends with one sentence per policy and task: its cost ratio to the paper's controller
and the paired 95 % CI. Writes results.json/.csv
(per policy and task: mean, IQM and 95 % bootstrap CI of the env's cost, the paired cost
ratio to baseline-colocated and to the best model-based controller with their CIs, the
cost per reward term, tracking, tension and action-rate metrics), episodes.csv (every
episode), timing.csv (seconds per episode), results.md (tables), one PNG per task (small
multiples per policy family) and cost_ratios.png. ``reproduce-paper`` writes Figs 7-12 as PNG plus
metrics.json/.csv.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

TASKS = ("moves", "step", "sine", "chirp", "random_steps")
#: the tasks compared by default: TendonArm-v2's default task and the paper's tasks
DEFAULT_TASKS = ["moves", "step", "sine", "chirp"]


def compare_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", action="append", required=True, metavar="P",
                   help="a run folder / .zip, or baseline-colocated, baseline-noncolocated, "
                        "zero, random (repeat the flag for several)")
    p.add_argument("--task", action="append", choices=TASKS, default=None,
                   help="task(s) to run (repeatable; default: moves, step, sine, chirp; "
                        "random_steps is v1's default task)")
    p.add_argument("--episodes", type=int, default=50,
                   help="episodes (seeds) per task and policy (default 50)")
    p.add_argument("--seed", type=int, default=1000,
                   help="first seed; episode i uses seed+i (default 1000: held out from "
                        "training, seeds 0+, and model selection, 10000+)")
    p.add_argument("--out", type=Path, default=Path("runs/eval"),
                   help="output folder (default runs/eval)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the results in an existing --out (default: refuse)")
    p.add_argument("--last", action="store_true",
                   help="score a run folder's last model (model.zip) instead of its best "
                        "(best_model.zip, the one model selection chose; a shipped model "
                        "is its run's best either way)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    g = p.add_argument_group("mpc", "settings of --policy mpc (agents/mpc.py)")
    g.add_argument("--mpc-episodes", type=int, default=10,
                   help="episodes per task for mpc: the first N seeds (default 10)")
    g.add_argument("--mpc-horizon", type=int, default=50, help="steps planned (default 50)")
    g.add_argument("--mpc-knot", type=int, default=5,
                   help="steps between knots of the plan (default 5)")
    g.add_argument("--mpc-samples", type=int, default=128,
                   help="rollouts per iteration (default 128)")
    g.add_argument("--mpc-iterations", type=int, default=3,
                   help="cross-entropy iterations per plan (default 3)")
    g.add_argument("--mpc-elites", type=int, default=16, help="elites refitted (default 16)")
    g.add_argument("--mpc-replan", type=int, default=1,
                   help="control steps between plans (default 1)")
    g.add_argument("--mpc-preview", choices=("auto", "task", "hold"), default="auto",
                   help="auto: what the env previews (without a preview the rollouts hold "
                        "the reference on step, moves and random steps); task: they follow "
                        "the task's schedule; hold: they hold the current reference")
    g.add_argument("--mpc-hold-gain", type=float, default=1.0,
                   help="plan for this fraction of a held target (default 1; 0.9 holds "
                        "random-step targets short, as the learned policies do)")
    return p


def mpc_settings(args: argparse.Namespace) -> object:
    """The MPCSettings of the --mpc-* flags (ValueError naming a bad one)."""
    from tendon_gym.agents.mpc import MPCSettings

    return MPCSettings(horizon=args.mpc_horizon, knot=args.mpc_knot,
                       samples=args.mpc_samples, iterations=args.mpc_iterations,
                       elites=args.mpc_elites, replan=args.mpc_replan,
                       preview=args.mpc_preview, hold_gain=args.mpc_hold_gain)


def paper_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="evaluate.py reproduce-paper",
                                description="Reproduce the paper's Figs 7-12 with the "
                                            "baseline controller in both sensing modes.")
    p.add_argument("--out", type=Path, default=Path("runs/paper"), help="output folder")
    p.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "reproduce-paper":
        args = paper_parser().parse_args(argv[1:])
        from tendon_gym.agents.paper import format_table, reproduce_paper

        results = reproduce_paper(args.out, seed=args.seed)
        print(format_table(results))
        print(f"wrote {args.out}")
        return 0
    parser = compare_parser()
    args = parser.parse_args(argv)
    if args.episodes <= 0:
        parser.error("--episodes must be positive")
    if args.mpc_episodes <= 0:
        parser.error("--mpc-episodes must be positive")
    try:
        mpc = mpc_settings(args)
    except ValueError as e:
        parser.error(str(e))
    from tendon_gym.agents.policies import NAMED, model_path, shipped_models

    for spec in args.policy:
        if spec not in NAMED:
            try:
                model_path(spec)
            except FileNotFoundError:
                parser.error(f"--policy {spec!r}: neither a file or folder, nor a shipped "
                             f"model ({', '.join(shipped_models()) or 'none'}), nor one of "
                             f"{', '.join(NAMED)}")
    if args.out.exists() and any(args.out.iterdir()):
        if not args.overwrite:
            parser.error(f"--out {args.out} already holds results: give another folder, or "
                         "--overwrite to replace them")
    import gymnasium as gym
    from tendon_gym.agents.compare import check_policies, compare, markdown_table, verdicts

    import tendon_gym  # noqa: F401

    best = not args.last
    problem = check_policies(args.policy, gym.make("TendonArmStep-v2"), best=best)
    if problem:
        parser.error(problem)
    if args.out.exists() and args.overwrite:
        import shutil

        shutil.rmtree(args.out)  # no file of the earlier comparison is left beside these
    for spec in args.policy:
        if spec not in NAMED:
            src = getattr(load_source(spec, best), "source", None)
            print(f"{spec}: scoring {src}")
    results = compare(args.policy, args.task or DEFAULT_TASKS,
                      args.episodes, args.seed, args.out, best=best,
                      progress=not args.no_progress, mpc=mpc,
                      mpc_episodes=min(args.mpc_episodes, args.episodes))
    import pandas as pd

    summary = pd.DataFrame(results["summary"])
    print(markdown_table(summary, args.episodes, args.seed))
    print(f"wrote {args.out}\n")
    print("\n".join(verdicts(summary)))
    return 0


def load_source(spec: str, best: bool) -> object:
    """The policy of a model spec on a step env (to say which file it is)."""
    import gymnasium as gym
    from tendon_gym.agents.policies import load_policy

    return load_policy(spec, gym.make("TendonArmStep-v2"), best=best)


if __name__ == "__main__":
    sys.exit(main())
