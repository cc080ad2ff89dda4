#!/usr/bin/env python
"""Train PPO or SAC (optionally residual on the paper's controller) on a TendonArm env,
or search its hyperparameters with Optuna.

Examples:
    %(prog)s --config ppo_residual --seed 0 --out runs/ppo_residual_s0
    %(prog)s --algo ppo --decisions 200000 --out runs/ppo
    %(prog)s --algo sac --env-kwargs task=step --out runs/sac_step
    %(prog)s --resume runs/ppo --decisions 400000
    %(prog)s --algo ppo --optimize --n-trials 20 --decisions 300000 --out runs/opt
    %(prog)s --algo ppo --optimize --storage sqlite:///opt.db --study-name ppo

The budget is in decisions of the network: with the recipes' action_repeat of 5 each
decision is held for 5 control periods (10 ms), so 1 decision = 5 env steps of 2 ms; the
log lines give both. A run folder holds model.zip (+ model_vecnormalize.pkl),
best_model.zip, checkpoints/, run.json (resolved config and arguments), tb/
(tensorboard), learning_curve.csv/.png and manifest.json (every file the run wrote).
An existing run folder is never changed except by --resume, or replaced by --overwrite,
which removes only the files its manifest lists and refuses a folder holding anything
else. Ctrl-C / SIGTERM stop after the current update with a checkpoint (a second Ctrl-C
stops at once, from the last one) and exit with 130; --resume continues from it, bit for
bit. Stopped before its first checkpoint, a run removes what it wrote.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import yaml
from tendon_gym.agents.common.commands import command
from tendon_gym.agents.learning.residual import BASES


def parse_kv(items: list[str]) -> dict[str, Any]:
    """``key=value`` pairs; values parsed as YAML (numbers, lists, {dicts}, strings)."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--env-kwargs expects key=value, got {item!r}")
        key, value = item.split("=", 1)
        out[key.strip()] = yaml.safe_load(value)
    return out


def build_parser() -> argparse.ArgumentParser:
    # (argparse formats the description with %: the examples' %(prog)s stays)
    p = argparse.ArgumentParser(description=__doc__.replace("%", "%%").replace(
        "%%(prog)s", "%(prog)s"), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=["ppo", "sac"],
                   help="algorithm (default: the --config's, required otherwise)")
    p.add_argument("--env", default=None, help="Gymnasium id (default TendonArm-v2)")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                   help="env kwargs, e.g. task=step tendon='{stiffness: 5e4}'; merged key by "
                        "key with the config's env_kwargs (a randomize= adds to the "
                        "recipe's ranges)")
    p.add_argument("--decisions", type=int, default=None,
                   help="the budget: decisions of the network, each held action_repeat "
                        "control periods (default from the config; per trial with --optimize)")
    p.add_argument("--timesteps", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: config)")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/ALGO)")
    p.add_argument("--config", action="append", default=[], metavar="FILE|NAME",
                   help="YAML file, or a shipped recipe name (a file NAME.yaml of "
                        "tendon_gym.agents' configs/), overriding the algo's default config; "
                        "repeatable, later files win")
    p.add_argument("--resume", type=Path, default=None, metavar="DIR",
                   help="continue the run in DIR from its last checkpoint")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run in --out: remove the files its manifest lists "
                        "(refused if the folder holds anything else; default: refuse)")
    p.add_argument("--residual", action="store_true", default=None,
                   help="learn a correction to a base controller (--sensing), entering as "
                        "the config's residual_at says: at its tension set-points (the "
                        "shipped recipes) or added to its voltages")
    p.add_argument("--residual-scale", type=float, default=None,
                   help="scale of the residual action: a fraction of the 100 N safe "
                        "tension (residual_at tension) or of full voltage (voltage); "
                        "default 0.3")
    p.add_argument("--sensing", choices=list(BASES), default=None,
                   help="base controller of a residual policy: the paper's controller "
                        "(colocated, the default, or noncolocated sensing), the same in "
                        "tracking form (tracking-colocated, tracking-noncolocated), or the "
                        "LQR (lqr)")
    p.add_argument("--vec", choices=["auto", "native", "dummy"], default="auto",
                   help="vector env: the native batched one (auto for TendonArm) or DummyVecEnv")
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads (default 1: measured fastest on 2 cores, also for "
                        "two runs side by side)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar: a line per evaluation instead (also when the "
                        "output is not a terminal)")
    o = p.add_argument_group("hyperparameter search (Optuna; flag names as rl-zoo3's)")
    o.add_argument("--optimize", "--optimize-hyperparameters", dest="optimize",
                   action="store_true", help="run an Optuna study instead of one training")
    o.add_argument("--n-trials", type=int, default=10, help="trials to run in this call")
    o.add_argument("--n-jobs", type=int, default=1,
                   help="trials run in parallel (threads; with --ray, Ray workers)")
    o.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="run the --n-jobs workers as Ray tasks: on a Ray started here "
                        "(no ADDRESS), the one running here ('auto') or a cluster's "
                        "address; give a --storage every worker reaches")
    o.add_argument("--storage", default=None,
                   help="Optuna storage URL (sqlite:///f.db, postgresql://...); default a "
                        "journal file in --out (no server)")
    o.add_argument("--study-name", default=None,
                   help="study name (default tendon-ALGO); same storage + name resumes it")
    o.add_argument("--sampler", choices=["tpe", "random"], default="tpe", help="Optuna sampler")
    o.add_argument("--pruner", choices=["median", "none"], default="median",
                   help="prune trials on the periodic evaluation")
    return p


def load_config_file(value: str, parser: argparse.ArgumentParser) -> dict[str, Any]:
    from tendon_gym.agents.learning.recipes import RECIPES, config_path

    path = config_path(value) if value in RECIPES else Path(value)
    if not path.exists():
        parser.error(f"--config: {value} is neither a file nor one of {RECIPES}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        parser.error(f"--config: {path} is not valid YAML: {e}")
    if not isinstance(data, dict):
        parser.error(f"--config: {path} must hold a mapping")
    return data


def resolve(args: argparse.Namespace, parser: argparse.ArgumentParser) -> tuple[Any, bool]:
    """Validate every flag and build the RunSpec before any work starts."""
    import gymnasium as gym
    from tendon_gym.agents.learning.checkpoints import checkpoint_decisions
    from tendon_gym.agents.learning.recipes import RunSpec, base_config, merge, validate_config

    import tendon_gym  # noqa: F401

    resume = args.resume is not None
    prev: dict[str, Any] = {}
    if resume:
        run_json = args.resume / "run.json"
        if not run_json.exists():
            parser.error(f"--resume: {run_json} not found")
        if checkpoint_decisions(args.resume) is None:
            parser.error(f"--resume: {args.resume} has no checkpoint to continue from "
                         f"(checkpoints/latest.json); start a new run instead")
        prev = json.loads(run_json.read_text())
    over: dict[str, Any] = {}
    for value in args.config:
        over = merge(over, load_config_file(value, parser))
    algo = args.algo or prev.get("algo") or over.get("algo")
    if algo is None:
        parser.error("--algo is required (ppo or sac), or a --config that names it")
    if prev and args.algo and args.algo != prev["algo"]:
        parser.error(f"--resume: the run in {args.resume} is {prev['algo']}, not {args.algo}")
    if over.get("algo") not in (None, algo):
        parser.error(f"--config is for {over['algo']}, not {algo}")
    # the env kwargs come from this call's files and flags (and a resumed run's), never
    # from the algo's default recipe, so the recorded config says what the envs got
    config = merge(prev.get("config") or base_config(algo), over)
    try:
        validate_config(config, algo)
    except ValueError as e:
        parser.error(f"--config: {e}")
    if args.timesteps is not None:
        parser.error("--timesteps is now --decisions (the same number: decisions of the "
                     "network, each held action_repeat control periods)")
    decisions = args.decisions if args.decisions is not None else (
        prev.get("decisions") or prev.get("timesteps") or config["decisions"])
    n_envs = args.n_envs if args.n_envs is not None else (prev.get("n_envs") or config["n_envs"])
    if decisions <= 0:
        parser.error(f"--decisions must be positive, got {decisions}")
    if n_envs <= 0:
        parser.error(f"--n-envs must be positive, got {n_envs}")
    if args.threads <= 0:
        parser.error(f"--threads must be positive, got {args.threads}")
    try:
        # the run's own (on --resume), then this call's config files, then the flags,
        # merged key by key: a randomize= (or tendon=) given is added to the recipe's
        env_kwargs = merge(merge(prev.get("env_kwargs", {}), over.get("env_kwargs", {})),
                           parse_kv(args.env_kwargs))
    except ValueError as e:
        parser.error(str(e))
    env_id = args.env or prev.get("env_id") or "TendonArm-v2"
    try:
        gym.make(env_id, **env_kwargs).close()  # validates the id and every kwarg
    except (ValueError, TypeError, gym.error.Error) as e:
        parser.error(f"bad --env/--env-kwargs: {e}")

    def pick(flag: Any, key: str, default: Any) -> Any:
        return prev[key] if key in prev else flag if flag is not None else config.get(key, default)

    residual_scale = pick(args.residual_scale, "residual_scale", 0.3)
    if residual_scale <= 0:
        parser.error("--residual-scale must be positive")
    out = args.resume or args.out or Path("runs") / algo
    from tendon_gym.agents.common.outdir import OutputError, check, read_manifest

    try:
        if args.optimize:  # a study goes on in its folder
            check(out, "optimize", resume=read_manifest(out) is not None)
        else:
            check(out, "train.py", overwrite=args.overwrite, resume=resume)
    except OutputError as e:
        parser.error(f"--{'resume' if resume else 'out'}: {e}")
    try:
        spec = RunSpec(
            algo=algo, env_id=env_id, env_kwargs=env_kwargs, decisions=int(decisions),
            n_envs=int(n_envs), seed=args.seed if not prev else prev.get("seed", args.seed),
            out=out, config=config,
            residual=bool(pick(args.residual, "residual", False)),
            residual_scale=float(residual_scale),
            sensing=pick(args.sensing, "sensing", "colocated"), vec=args.vec,
            progress=not args.no_progress and sys.stdout.isatty(), threads=args.threads,
        )
    except ValueError as e:
        parser.error(f"--config: {e}")
    return spec, resume


def main(argv: list[str] | None = None) -> int:
    from tendon_gym.agents.common.io import interrupts

    try:
        with interrupts():
            return _main(argv)
    except KeyboardInterrupt:  # before the run started: nothing was written
        print("\ninterrupted before training started: nothing was written", file=sys.stderr)
        return 130


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.ray is not None and not args.optimize:
        parser.error("--ray runs the workers of --optimize (trainings: python -m "
                     "tendon_gym.agents.scaleout)")
    if args.optimize and args.resume is not None:
        parser.error("--optimize and --resume do not go together (a study resumes by "
                     "--storage and --study-name)")
    if args.optimize and (args.n_trials <= 0 or args.n_jobs <= 0):
        parser.error("--n-trials and --n-jobs must be positive")
    spec, resume = resolve(args, parser)
    if args.optimize:
        from tendon_gym.agents.learning.optimize import optimize

        if args.ray is not None:
            from tendon_gym.agents.learning.optimize import optimize_on_ray

            best = optimize_on_ray(spec, n_trials=args.n_trials, workers=args.n_jobs,
                                   storage=args.storage, study_name=args.study_name,
                                   sampler=args.sampler, pruner=args.pruner,
                                   address=args.ray, progress=spec.progress)
        else:
            best = optimize(spec, n_trials=args.n_trials, n_jobs=args.n_jobs,
                            storage=args.storage, study_name=args.study_name,
                            sampler=args.sampler, pruner=args.pruner)
        print(f"best trial so far: cost {best['cost']:.1f}; its config: {best['path']}")
        return 0
    from tendon_gym.agents.learning.checkpoints import checkpoint_decisions
    from tendon_gym.agents.learning.training import Interrupted, train

    if resume:
        have = checkpoint_decisions(spec.out) or 0
        if have >= spec.decisions:
            print(f"{spec.out} already has {have} decisions (>= --decisions {spec.decisions}): "
                  f"nothing to train; pass a larger --decisions to continue")
            return 0
    warn_budget(spec)
    try:
        final = train(spec, resume=resume, overwrite=args.overwrite)
    except Interrupted as e:
        if e.checkpoint is None:
            print(f"\ninterrupted before the first checkpoint: nothing was kept (the files "
                  f"this run wrote in {spec.out} are removed); start again with the same "
                  "command", file=sys.stderr)
        else:
            print(f"\ninterrupted: the checkpoint at {e.decisions} decisions is kept in "
                  f"{e.checkpoint.parent}; continue with: {command('train')} --resume "
                  f"{spec.out}", file=sys.stderr)
        return 130
    print(f"saved {final}")
    print(verdict(spec.out))
    return 0


def verdict(run: Path) -> str:
    """The run's best model-selection result against the paper's controller on the same
    episodes, and the command that evaluates it on held-out episodes."""
    from tendon_gym.agents.learning.curves import best_index, read_curve
    from tendon_gym.agents.learning.plots import baseline_selection_cost

    c = read_curve(run / "learning_curve.csv")
    if not c:
        return f"no evaluation was recorded in {run}"
    i = best_index(run, c)
    ratios = {k[len("ratio_"):]: float(v[i]) for k, v in c.items() if k.startswith("ratio_")}
    at = f"at {int(c['decisions'][i])} decisions ({c['wall_s'][i] / 60:.1f} min)"
    if ratios:
        from tendon_gym.agents.learning.curves import selection_reference

        worst = max(ratios.values())
        parts = ", ".join(f"{t} {r:.2f}x" for t, r in ratios.items())
        ref = selection_reference(run)
        name = ("the strongest controller with its information on each task"
                if ref == "strongest" else "the paper's controller"
                if ref == "baseline-colocated" else ref)
        head = (f"best model {at}: cost ratio to {name} on the model-selection episodes "
                f"{parts}; " + ("better than it on every task" if worst < 1.0 else
                                "not better than it on every task: train longer or change "
                                "the recipe"))
    else:
        ref = baseline_selection_cost(run)
        cost = float(c["eval_cost_mean"][i])
        head = (f"best model {at}: mean cost {cost:.1f} on the model-selection episodes, the "
                f"paper's controller {ref:.1f} ({cost / ref:.2f}x; "
                + ("better" if cost < ref else "not better") + ")")
    return (f"{head}\nnext, on held-out episodes against the paper's controller in both forms "
            "and sensings and the LQR (evaluate.py adds them):\n"
            f"{command('evaluate')} --policy {run} --out {run.parent / (run.name + '_eval')}")


def warn_budget(spec: Any) -> None:
    """Say when a budget cannot train at all (SAC before learning_starts)."""
    starts = spec.config["hyperparameters"].get("learning_starts")
    if spec.algo == "sac" and starts is not None and spec.decisions <= starts:
        print(f"warning: --decisions {spec.decisions} <= learning_starts {starts}: SAC will "
              f"only collect data, never update the policy", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
