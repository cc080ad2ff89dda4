#!/usr/bin/env python
"""Compare policies against the paper's controller, or reproduce the paper's figures.

    %(prog)s --policy ppo_residual_s0 --policy baseline-tracking-colocated --out runs/eval
    %(prog)s --policy runs/my_run --policy lqr --task step --episodes 20 --out runs/e2
    %(prog)s reproduce-paper --out runs/paper

A policy is the name of a shipped model, a trained run folder or model .zip (a run
folder's best model, best_model.zip, unless --last), or a named controller (listed under
--policy). Every policy runs the same episodes (seeds SEED..SEED+EPISODES-1, held out
from training and model selection by default), batched in one vector env per task. Every
controller with the policies' information is added to those given (the paper's
controller in both forms and sensings and the LQR; --only-given: the paper's controller
only, the yardstick of every ratio). Ends with one sentence per policy and task: its
cost ratio to the paper's controller and to the strongest controller with the same
information on that task, with 95 % CIs. Writes results.json/.csv (per policy and task:
mean, IQM and 95 % bootstrap CI of the env's cost, the paired cost ratios with their
CIs, the cost per reward term, tracking, tension and action-rate metrics), episodes.csv
(every episode), timing.csv (seconds per episode), results.md (tables with a legend),
one PNG per task, cost_ratios.png and the trained policies' learning curves, and
manifest.json (the files it wrote). An --out folder that holds anything is refused;
--overwrite replaces an earlier comparison there, removing only the files its manifest
lists. ``reproduce-paper`` writes Figs 7-12 as PNG
plus metrics.json/.csv.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

TASKS = ("moves", "step", "sine", "chirp", "random_steps")
#: the tasks compared by default: TendonArm-v2's default task and the paper's tasks
DEFAULT_TASKS = ["moves", "step", "sine", "chirp"]


def compare_parser() -> argparse.ArgumentParser:
    # (argparse formats the description with %: the examples' %(prog)s stays)
    p = argparse.ArgumentParser(description=__doc__.replace("%", "%%").replace(
        "%%(prog)s", "%(prog)s"), formatter_class=argparse.RawDescriptionHelpFormatter)
    from tendon_gym.agents.learning.policies import CONTROLLERS, NAMED, shipped_models

    p.add_argument("--policy", action="append", required=True, metavar="P",
                   help="a run folder or .zip, a shipped model ("
                        + (", ".join(shipped_models()) or "none installed") + "), or one of "
                        + ", ".join(NAMED) + " (repeat the flag for several)")
    p.add_argument("--task", action="append", choices=TASKS, default=None,
                   help="task(s) to run (repeatable; default: moves, step, sine, chirp; "
                        "random_steps is v1's default task)")
    p.add_argument("--episodes", type=int, default=50,
                   help="episodes (seeds) per task and policy (default 50)")
    p.add_argument("--seconds", type=float, default=None,
                   help="every task's episodes this long (default each task's own: moves "
                        "4 s, step 1 s, sine 2 s, chirp 5 s)")
    p.add_argument("--seed", type=int, default=1000,
                   help="first seed; episode i uses seed+i (default 1000: held out from "
                        "training, seeds 0+, and model selection, 10000+)")
    p.add_argument("--out", type=Path, default=Path("runs/eval"),
                   help="output folder (default runs/eval)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier comparison in --out: remove the files its "
                        "manifest lists (refused if the folder holds anything else)")
    p.add_argument("--last", action="store_true",
                   help="score a run folder's last model (model.zip) instead of its best "
                        "(best_model.zip, the one model selection chose; a shipped model "
                        "is its run's best either way)")
    p.add_argument("--only-given", action="store_true",
                   help="compare only the policies given, and the paper's controller (the "
                        "yardstick every ratio is to); by default every controller with the "
                        "policies' information is added (" + ", ".join(CONTROLLERS) + "), "
                        "so that the strongest of them is the strongest there is")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="run every policy x task as a Ray task: on a Ray started here (no "
                        "ADDRESS), the one running here ('auto') or a cluster's address "
                        "(the results are the same)")
    g = p.add_argument_group("mpc", "settings of --policy mpc (tendon_gym.agents.controllers.mpc)")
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
    g.add_argument("--mpc-replan", type=int, default=5,
                   help="control steps between plans (default 5: 10 ms)")
    g.add_argument("--mpc-preview", choices=("auto", "task", "hold"), default="task",
                   help="task (default, the bound): the rollouts follow the task's schedule "
                        "ahead; auto: what the env previews (without a preview they hold "
                        "the reference on step, moves and random steps); hold: they hold "
                        "the current reference")
    g.add_argument("--mpc-hold-gain", type=float, default=1.0,
                   help="plan for this fraction of a held target (default 1; 0.9 holds "
                        "random-step targets short, as the learned policies do)")
    return p


def mpc_settings(args: argparse.Namespace) -> object:
    """The MPCSettings of the --mpc-* flags (ValueError naming a bad one)."""
    from tendon_gym.agents.controllers.mpc import MPCSettings

    return MPCSettings(horizon=args.mpc_horizon, knot=args.mpc_knot,
                       samples=args.mpc_samples, iterations=args.mpc_iterations,
                       elites=args.mpc_elites, replan=args.mpc_replan,
                       preview=args.mpc_preview, hold_gain=args.mpc_hold_gain)


def paper_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"{Path(sys.argv[0]).name} reproduce-paper",
                                description="Reproduce the paper's Figs 7-12 with the "
                                            "baseline controller in both sensing modes.")
    p.add_argument("--out", type=Path, default=Path("runs/paper"),
                   help="output folder: new or empty (default runs/paper)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the figures written there before (only the files its "
                        "manifest lists)")
    p.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    return p


def main(argv: list[str] | None = None) -> int:
    from tendon_gym.agents.common.io import interrupts

    try:
        with interrupts():
            return _main(sys.argv[1:] if argv is None else argv)
    except KeyboardInterrupt:  # results are written only at the end
        print("\ninterrupted: nothing was written (--out is as it was)", file=sys.stderr)
        return 130


def _main(argv: list[str]) -> int:
    from tendon_gym.agents.common.outdir import OutputError, check, writing

    if argv and argv[0] == "reproduce-paper":
        pp = paper_parser()
        args = pp.parse_args(argv[1:])
        try:
            check(args.out, "reproduce-paper", overwrite=args.overwrite)
        except OutputError as e:
            pp.error(f"--out: {e}")
        from tendon_gym.agents.evaluation.paper import format_table, reproduce_paper

        with writing(args.out, "reproduce-paper", overwrite=args.overwrite):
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
    steps = None
    if args.seconds is not None:
        if not args.seconds > 0:
            parser.error("--seconds must be positive")
        steps = max(1, round(args.seconds / 0.002))
    try:
        mpc = mpc_settings(args)
    except ValueError as e:
        parser.error(str(e))
    from tendon_gym.agents.learning.policies import NAMED, model_path, shipped_models

    for spec in args.policy:
        if spec not in NAMED:
            try:
                model_path(spec)
            except FileNotFoundError:
                parser.error(f"--policy {spec!r}: neither a file or folder, nor a shipped "
                             f"model ({', '.join(shipped_models()) or 'none'}), nor one of "
                             f"{', '.join(NAMED)}")
    try:
        check(args.out, "evaluate.py", overwrite=args.overwrite)
    except OutputError as e:
        parser.error(f"--out: {e}")
    added = yardsticks(args.policy, args.only_given)
    if added:
        print(f"added the yardsticks {', '.join(added)} "
              + ("(every ratio is to the paper's controller)" if args.only_given else
                 "(every controller with the policies' information: the strongest of them "
                 "on each task is the strongest there is; --only-given leaves them out)"))
        args.policy = [*args.policy, *added]
    import gymnasium as gym
    from tendon_gym.agents.evaluation.compare import check_policies, compare
    from tendon_gym.agents.evaluation.tables import markdown_table, verdicts

    import tendon_gym  # noqa: F401

    best = not args.last
    problem = check_policies(args.policy, gym.make("TendonArmStep-v2"), best=best)
    if problem:
        parser.error(problem)
    for spec in args.policy:
        if spec not in NAMED:
            src = getattr(load_source(spec, best), "source", None)
            print(f"{spec}: scoring {src}")
    mapper = None
    if args.ray is not None:
        from tendon_gym.agents.common.cluster import ray_mapper

        mapper = ray_mapper(args.ray, progress=not args.no_progress)
        # the workers' working directory need not be this one: run folders by full path
        args.policy = [str(Path(s).resolve()) if Path(s).exists() else s
                       for s in args.policy]
    results = compare(args.policy, args.task or DEFAULT_TASKS,
                      args.episodes, args.seed, args.out, best=best,
                      progress=not args.no_progress, mpc=mpc,
                      mpc_episodes=min(args.mpc_episodes, args.episodes),
                      overwrite=args.overwrite, steps=steps, mapper=mapper)
    import pandas as pd

    summary = pd.DataFrame(results["summary"])
    print(markdown_table(summary, args.episodes, args.seed))
    print(f"wrote {args.out}\n")
    print("\n".join(verdicts(summary)))
    return 0


def yardsticks(policies: list[str], only_given: bool) -> list[str]:
    """The controllers to add to ``policies``: the paper's controller (the reference of
    every ratio) always, and with ``only_given`` False every controller with the
    policies' information (:data:`~tendon_gym.agents.learning.policies.CONTROLLERS`)."""
    from tendon_gym.agents.evaluation.summary import REFERENCE
    from tendon_gym.agents.learning.policies import CONTROLLERS

    wanted = [REFERENCE] if only_given else [REFERENCE, *CONTROLLERS]
    return [c for c in dict.fromkeys(wanted) if c not in policies]


def load_source(spec: str, best: bool) -> object:
    """The policy of a model spec on a step env (to say which file it is)."""
    import gymnasium as gym
    from tendon_gym.agents.learning.policies import load_policy

    return load_policy(spec, gym.make("TendonArmStep-v2"), best=best)


if __name__ == "__main__":
    sys.exit(main())
