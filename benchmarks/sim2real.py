#!/usr/bin/env python
"""Sim to real, measured: does training on the fitted plant pay on a rig the model does
not fully describe?

1. The rig: the nominal plant with five constants 20-40 % off (those the fit frees by
   default) and a 2 ms sensor delay, which no parameter of the model can represent.
2. The 60 s excitation experiment is run on the rig and logged; ``tendon-gym-fit``'s fit
   of the default five starts from nominal.
3. The shipped residual recipe (``ppo_residual``) is trained on the fitted plant, with the
   fit's randomisation added to the recipe's own (as ``train.py --env-kwargs
   randomize=...`` merges them).
4. On the rig (its constants and its delay), on held-out episodes of every task drawn as
   ``evaluate.py`` draws them: that policy, the shipped models trained on the nominal
   plant, the paper's controller in both forms, and the LQR designed on the fitted plant.

Prints (and writes to OUT/results.md and .json) each policy's mean cost per task as a
ratio to the paper's controller in tracking form on the same rig episodes, and the
fitted-plant policy's ratio to the nominal one trained with the same seed. The training
is a run folder of its own (``OUT/run``): ``--resume`` continues it after an interrupt.

    python benchmarks/sim2real.py --out runs/sim2real [--decisions N] [--episodes 20]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.sysid.problem import get_field, plant_overrides, with_values

#: the rig: true / nominal of the five constants the fit frees by default
RIG = {"tendon.stiffness": 0.75, "link.inertia": 1.3, "motor.coulomb": 1.4,
       "motor.damping": 0.7, "motor.amp_gain": 0.85}
#: the rig's sensor delay (control periods): the readings arrive one period late
DELAY = 1
TASKS = ("moves", "step", "sine", "chirp")
SEED = 0  # the training seed: the shipped nominal-trained model of this seed is the pair


def rig_config() -> EnvConfig:
    nom = EnvConfig()
    names = list(RIG)
    return with_values(nom, names, np.array([get_field(nom, n) * RIG[n] for n in names]))


def excite_and_fit(out: Path, seconds: float) -> Any:
    """The experiment on the rig, its log and the fit (OUT/fit, tendon-gym-fit's files)."""
    from tendon_gym.agents.common.outdir import writing

    from tendon_gym.sysid import fit, read_log
    from tendon_gym.sysid.cli import FIT_DEFAULT
    from tendon_gym.sysid.excite import plan
    from tendon_gym.sysid.report import write_report

    _, log = plan(seconds, seed=0, config=rig_config(), env_kwargs={"obs_delay": DELAY})
    logs = [read_log(log, name="rig", cfg=EnvConfig())]
    result = fit(logs, FIT_DEFAULT, EnvConfig(), progress=print)
    with writing(out / "fit", "tendon-gym-fit", overwrite=True):
        write_report(result, logs, out / "fit", "benchmarks/sim2real.py")
    return result


def train_on(result: Any, out: Path, decisions: int | None, resume: bool) -> Path:
    """The recipe trained on the fitted plant with the fit's randomisation merged in."""
    from tendon_gym.agents.learning.recipes import RunSpec, merge, recipe_config
    from tendon_gym.agents.learning.training import train

    cfg = recipe_config("ppo_residual")
    env_kwargs = merge(cfg.get("env_kwargs", {}),
                       {**plant_overrides(result.config), "randomize": result.randomize})
    spec = RunSpec(algo=cfg["algo"], env_kwargs=env_kwargs,
                   decisions=decisions or cfg["decisions"], n_envs=cfg["n_envs"], seed=SEED,
                   out=out / "run", config={**cfg, "env_kwargs": env_kwargs},
                   residual=True, residual_scale=cfg["residual_scale"],
                   sensing=cfg["sensing"], progress=False)
    train(spec, resume=resume, overwrite=not resume)
    return out / "run"


def on_the_rig(policies: dict[str, Any], episodes: int, fitted: EnvConfig) -> dict:
    """Mean cost of each policy per task on the rig's held-out episodes."""
    import dataclasses

    from tendon_gym.agents.common.rollout import EpisodeAware, run_episodes
    from tendon_gym.agents.controllers.lqr import LQRController
    from tendon_gym.agents.evaluation.compare import VARIED
    from tendon_gym.agents.learning.policies import load_policy

    from tendon_gym.env import DEFAULT_HORIZON
    from tendon_gym.vector import TendonArmVectorEnv

    rig = rig_config()
    seeds = list(range(1000, 1000 + episodes))
    costs: dict[str, dict[str, float]] = {}
    for task in TASKS:
        cfg = dataclasses.replace(rig, task=dataclasses.replace(rig.task, kind=task))
        venv = TendonArmVectorEnv(num_envs=episodes, config=cfg, obs_delay=DELAY,
                                  randomize=VARIED.get(task), horizon=DEFAULT_HORIZON[task],
                                  max_episode_steps=DEFAULT_HORIZON[task])
        for name, spec in policies.items():
            if spec == "lqr-fitted":  # designed on the fitted plant, acting on the rig
                policy = EpisodeAware(LQRController(dataclasses.replace(
                    fitted, task=cfg.task)), venv)
            else:
                policy = load_policy(spec, venv)
            eps = run_episodes(venv, policy, seeds)
            costs.setdefault(name, {})[task] = float(np.mean([e.total_cost for e in eps]))
        venv.close()
    return costs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("runs/sim2real"))
    p.add_argument("--decisions", type=int, default=None,
                   help="the training budget (default the recipe's)")
    p.add_argument("--episodes", type=int, default=20, help="rig episodes per task")
    p.add_argument("--seconds", type=float, default=60.0, help="the excitation's length")
    p.add_argument("--resume", action="store_true", help="continue the training run")
    args = p.parse_args(argv)
    from tendon_gym.agents.learning.training import Interrupted

    try:
        return run_all(args)
    except Interrupted as e:
        print(f"\ninterrupted: {e}; continue with --resume", file=sys.stderr)
        return 130


def run_all(args: argparse.Namespace) -> int:
    """The benchmark's steps into ``args.out`` (see the module docstring)."""
    from tendon_gym.agents.common.io import atomic_write_json, atomic_write_text
    from tendon_gym.agents.common.outdir import writing

    t0 = time.time()
    with writing(args.out, "sim2real", overwrite=not args.resume, resume=args.resume):
        result = excite_and_fit(args.out, args.seconds)
        t1 = time.time()
        run = train_on(result, args.out, args.decisions, args.resume)
        minutes = (time.time() - t1) / 60
        policies = {"trained on the fitted plant": str(run),
                    "shipped, trained on nominal": f"ppo_residual_s{SEED}",
                    **{f"shipped s{s}": f"ppo_residual_s{s}" for s in (1, 2, 3, 4)},
                    "baseline-colocated": "baseline-colocated",
                    "baseline-tracking-colocated": "baseline-tracking-colocated",
                    "lqr (designed on the fit)": "lqr-fitted"}
        costs = on_the_rig(policies, args.episodes, result.config)
        ref = costs["baseline-tracking-colocated"]
        rows = ["| policy | " + " | ".join(TASKS) + " |", "|---|" + "---|" * len(TASKS)]
        for name, c in costs.items():
            rows.append(f"| {name} | " + " | ".join(f"{c[t] / ref[t]:.3f}" for t in TASKS)
                        + " |")
        mine, nominal = costs["trained on the fitted plant"], costs[
            "shipped, trained on nominal"]
        pair = {t: mine[t] / nominal[t] for t in TASKS}
        a = result.adequacy
        text = "\n".join([
            f"Rig: {', '.join(f'{n} ×{f:g}' for n, f in RIG.items())}, a {2 * DELAY} ms "
            "sensor delay. The fit (default five, from nominal): "
            + ", ".join(f"{n} {result.values[n] / get_field(rig_config(), n) - 1:+.1%}"
                        for n in result.names)
            + f" against the rig's; residual {a['ratio']:.2f}x the readings' noise "
            f"({'explained' if a['explained'] else 'not explained'}). Training "
            f"{minutes:.1f} min; the whole benchmark {(time.time() - t0) / 60:.1f} min.",
            "", f"Mean cost on the rig ({args.episodes} held-out episodes per task) / the "
            "paper's controller in tracking form's:", "", *rows, "",
            "Trained on the fitted plant / the shipped model of the same seed trained on "
            "nominal: " + ", ".join(f"{t} {v:.3f}x" for t, v in pair.items())])
        print(text)
        atomic_write_text(args.out / "results.md", text + "\n")
        atomic_write_json(args.out / "results.json", {
            "costs": costs, "fitted_over_nominal": pair, "training_minutes": minutes,
            "fit": result.to_json()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
