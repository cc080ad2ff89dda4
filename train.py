#!/usr/bin/env python
"""Train PPO or SAC (optionally residual on the paper's controller) on a TendonArm env.

Examples:
    python train.py --algo ppo --timesteps 200000 --out runs/ppo
    python train.py --algo sac --env-kwargs task=step --out runs/sac_step
    python train.py --algo ppo --residual --out runs/ppo_residual
    python train.py --resume runs/ppo --timesteps 400000

Writes to --out: model.zip (+ model_vecnormalize.pkl), best_model.zip, checkpoints/,
run.json (resolved config and arguments), tb/ (tensorboard), learning_curve.csv/.png.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import yaml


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
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=["ppo", "sac"],
                   help="algorithm (required unless --resume)")
    p.add_argument("--env", default=None, help="Gymnasium id (default TendonArm-v0)")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                   help="env kwargs, e.g. task=step tendon='{stiffness: 5e4}'")
    p.add_argument("--timesteps", type=int, default=None,
                   help="total timesteps (default from the algo's config)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: config)")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/ALGO)")
    p.add_argument("--config", type=Path, default=None,
                   help="YAML file overriding the algo's default config (agents/configs/)")
    p.add_argument("--resume", type=Path, default=None, metavar="DIR",
                   help="continue the run in DIR from its last checkpoint")
    p.add_argument("--residual", action="store_true",
                   help="learn a correction added to the paper's controller's voltages")
    p.add_argument("--residual-scale", type=float, default=0.3,
                   help="scale of the residual action (fraction of full voltage)")
    p.add_argument("--sensing", choices=["colocated", "noncolocated"], default="colocated",
                   help="sensing of the baseline under a residual policy")
    p.add_argument("--vec", choices=["auto", "native", "dummy"], default="auto",
                   help="vector env: the native batched one (auto for TendonArm) or DummyVecEnv")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def resolve(args: argparse.Namespace, parser: argparse.ArgumentParser) -> tuple[Any, bool]:
    """Validate every flag and build the RunSpec before any work starts."""
    import gymnasium as gym

    import tendon_gym  # noqa: F401
    from agents.training import RunSpec, default_config, merge

    resume = args.resume is not None
    prev: dict[str, Any] = {}
    if resume:
        run_json = args.resume / "run.json"
        if not run_json.exists():
            parser.error(f"--resume: {run_json} not found")
        prev = json.loads(run_json.read_text())
    algo = args.algo or prev.get("algo")
    if algo is None:
        parser.error("--algo is required (ppo or sac)")
    if prev and args.algo and args.algo != prev["algo"]:
        parser.error(f"--resume: the run in {args.resume} is {prev['algo']}, not {args.algo}")
    config = prev.get("config") or default_config(algo)
    if args.config is not None:
        if not args.config.exists():
            parser.error(f"--config: {args.config} not found")
        config = merge(config, yaml.safe_load(args.config.read_text()) or {})
    timesteps = args.timesteps if args.timesteps is not None else (
        prev.get("timesteps") or config["timesteps"])
    n_envs = args.n_envs if args.n_envs is not None else (prev.get("n_envs") or config["n_envs"])
    if timesteps <= 0:
        parser.error(f"--timesteps must be positive, got {timesteps}")
    if n_envs <= 0:
        parser.error(f"--n-envs must be positive, got {n_envs}")
    try:
        env_kwargs = {**prev.get("env_kwargs", {}), **parse_kv(args.env_kwargs)}
    except ValueError as e:
        parser.error(str(e))
    env_id = args.env or prev.get("env_id") or "TendonArm-v0"
    try:
        gym.make(env_id, **env_kwargs).close()  # validates the id and every kwarg
    except (ValueError, TypeError, gym.error.Error) as e:
        parser.error(f"bad --env/--env-kwargs: {e}")
    if args.residual_scale <= 0:
        parser.error("--residual-scale must be positive")
    spec = RunSpec(
        algo=algo, env_id=env_id, env_kwargs=env_kwargs, timesteps=int(timesteps),
        n_envs=int(n_envs), seed=args.seed if not prev else prev.get("seed", args.seed),
        out=args.resume or args.out or Path("runs") / algo, config=config,
        residual=args.residual or prev.get("residual", False),
        residual_scale=prev.get("residual_scale", args.residual_scale),
        sensing=prev.get("sensing", args.sensing), vec=args.vec,
        progress=not args.no_progress,
    )
    return spec, resume


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    spec, resume = resolve(args, parser)
    from agents.training import train

    final = train(spec, resume=resume)
    print(f"saved {final}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
