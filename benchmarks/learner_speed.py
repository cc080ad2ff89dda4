#!/usr/bin/env python
"""Where a learner's time goes: decisions per second of each part of a recipe's training,
measured in one run.

For each recipe (the training env stack and the SB3 model its config builds, as
``train.py`` builds them, with the recipe's torch threads):

- **env stack**: the training envs alone, random actions through every wrapper (the
  native vector env, the residual's base controller, the low-pass, the action repeat,
  shaping, features, normalisation): decisions/s;
- **inference**: the policy's forward pass on a batch of ``n_envs`` observations, as
  collection calls it: decisions/s;
- **collection**: SB3's ``collect_rollouts`` (both of the above, and its buffers):
  decisions/s;
- **update**: SB3's ``train()`` after a collection: decisions/s of collected data
  (PPO: its epochs over a rollout; SAC: its gradient steps per collected decision, and
  the gradient steps per second);
- **selection**: one model-selection evaluation (``eval_episodes`` episodes of the
  selection tasks on the native vector env) in seconds, and its share of the time at
  the recipe's ``eval_freq``;
- **overall**: decisions/s of collection + update + selection at the recipe's settings.

    python benchmarks/learner_speed.py [--recipe ppo_residual --recipe sac] [--rollouts 4]
    python benchmarks/learner_speed.py --recipe ppo_residual --config fast.yaml

``--config`` files are merged over each recipe, as ``train.py --config NAME --config
FILE`` merges them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def spec_of(recipe: str, out: Path, overlays: tuple[Path, ...] = ()) -> Any:
    import yaml
    from tendon_gym.agents.learning.recipes import RunSpec, merge, recipe_config, validate_config

    cfg = recipe_config(recipe)
    for path in overlays:
        cfg = merge(cfg, yaml.safe_load(Path(path).read_text()) or {})
    validate_config(cfg, cfg["algo"])
    return RunSpec(algo=cfg["algo"], env_kwargs=cfg.get("env_kwargs", {}),
                   decisions=cfg["decisions"], n_envs=cfg["n_envs"], seed=0, out=out,
                   config=cfg, residual=cfg.get("residual", False),
                   residual_scale=cfg.get("residual_scale", 0.3),
                   sensing=cfg.get("sensing", "colocated"), progress=False)


def rate(work: Any, decisions: int, repeat: int = 3) -> float:
    """Decisions/s of ``work()`` (the best of ``repeat`` calls, each ``decisions``)."""
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - t)
    return decisions / best


def measure(recipe: str, rollouts: int, out: Path, overlays: tuple[Path, ...] = ()
            ) -> dict[str, float]:
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from tendon_gym.agents.common.rollout import run_episodes
    from tendon_gym.agents.learning.envs import make_train_env
    from tendon_gym.agents.learning.models import build_model, set_threads
    from tendon_gym.agents.learning.selection import (
        current_policy,
        make_eval_env,
        selection_seeds,
    )

    spec = spec_of(recipe, out, overlays)
    set_threads(spec.threads)
    venv = make_train_env(spec)
    model, _, _ = build_model(spec, venv, resume=False)
    n = spec.n_envs
    res: dict[str, float] = {"n_envs": n}
    # the env stack alone
    venv.reset()
    acts = np.random.default_rng(0).uniform(-1, 1, (64, n, 2)).astype(np.float32)
    res["env_stack"] = rate(lambda: [venv.step(a) for a in acts], 64 * n)
    # inference
    obs = torch.as_tensor(venv.reset(), dtype=torch.float32)

    def infer() -> None:
        with torch.no_grad():
            for _ in range(64):
                model.policy(obs)

    res["inference"] = rate(infer, 64 * n)
    # collection and update, as learn() runs them
    model._setup_learn(10**9, None, True, "bench", False)
    cb = CallbackList([])  # (no evaluation inside: it is timed apart)
    cb.init_callback(model)
    ppo = spec.algo == "ppo"
    chunk = spec.chunk
    t_collect = t_update = 0.0
    steps_done = 0
    for _ in range(rollouts):
        t = time.perf_counter()
        if ppo:
            model.collect_rollouts(model.env, cb, model.rollout_buffer, model.n_steps)
            got = model.n_steps * n
        else:
            r = model.collect_rollouts(model.env, cb, model.train_freq, model.replay_buffer,
                                       learning_starts=0)
            got = r.episode_timesteps if hasattr(r, "episode_timesteps") else chunk
        t_collect += time.perf_counter() - t
        t = time.perf_counter()
        if ppo:
            model.train()
        else:
            model.train(gradient_steps=model.gradient_steps, batch_size=model.batch_size)
        t_update += time.perf_counter() - t
        steps_done += got
    res["collection"] = steps_done / t_collect
    res["update"] = steps_done / t_update
    if not ppo:
        res["gradient_steps_per_s"] = rollouts * model.gradient_steps / t_update
    # one selection evaluation
    episodes = spec.config.get("eval_episodes", 32)
    eval_env = make_eval_env(spec, episodes)
    policy = current_policy(model, venv, spec, eval_env)
    t = time.perf_counter()
    run_episodes(eval_env, policy, selection_seeds(episodes))
    res["selection_s"] = time.perf_counter() - t
    eval_freq = spec.config.get("eval_freq", 50_000)
    per = eval_freq / res["collection"] + eval_freq / res["update"]
    res["selection_share"] = res["selection_s"] / (per + res["selection_s"])
    res["overall"] = eval_freq / (per + res["selection_s"])
    venv.close()
    eval_env.close()
    return res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--recipe", action="append", default=None,
                   help="recipes to measure (default ppo_residual and sac)")
    p.add_argument("--rollouts", type=int, default=4,
                   help="collections and updates timed per recipe (default 4)")
    p.add_argument("--config", action="append", default=[], type=Path, metavar="FILE",
                   help="a config file merged over each recipe (repeatable)")
    args = p.parse_args(argv)
    import tempfile

    rows = ["| recipe | envs | env stack | inference | collection | update | selection "
            "(s, share) | overall (decisions/s) |", "|---|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for recipe in args.recipe or ["ppo_residual", "sac"]:
            r = measure(recipe, args.rollouts, Path(tmp) / recipe, tuple(args.config))
            upd = f"{r['update']:,.0f}" + (f" ({r['gradient_steps_per_s']:,.0f} gradient "
                                            "steps/s)" if "gradient_steps_per_s" in r else "")
            rows.append(f"| {recipe} | {r['n_envs']:.0f} | {r['env_stack']:,.0f} | "
                        f"{r['inference']:,.0f} | {r['collection']:,.0f} | {upd} | "
                        f"{r['selection_s']:.1f} ({r['selection_share']:.0%}) | "
                        f"{r['overall']:,.0f} |")
            print(rows[-1], flush=True)
    print("\n".join(["", *rows]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
