"""The envs a run trains and selects its model on: the native vector env (split over a
``task_mix``) under the residual, low-pass, action-repeat, shaping, features and
normalisation wrappers its recipe asks for."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize
from tendon_gym.agents.learning.features import FeaturesVecEnv
from tendon_gym.agents.learning.lowpass import LowPassVecEnv
from tendon_gym.agents.learning.recipes import RunSpec
from tendon_gym.agents.learning.repeat import ActionRepeatVecEnv
from tendon_gym.agents.learning.residual import ResidualVecEnv
from tendon_gym.agents.learning.shaping import (
    ActionRateShaping,
    CostReward,
    HoldShaping,
    TaskRewardWeights,
    TerminationPenalty,
)

import tendon_gym  # noqa: F401  (registers the envs)
from tendon_gym.core.layout import holding_action


def is_tendon_env(env_id: str) -> bool:
    spec = gym.spec(env_id)
    return isinstance(spec.entry_point, str) and spec.entry_point.startswith("tendon_gym.")


def split(weights: dict[str, float], n: int) -> list[str]:
    """``n`` task names in the proportions of ``weights`` (largest remainder), in order."""
    total = sum(weights.values())
    exact = {k: n * w / total for k, w in weights.items()}
    counts = {k: int(v) for k, v in exact.items()}
    for k in sorted(exact, key=lambda k: counts[k] - exact[k])[: n - sum(counts.values())]:
        counts[k] += 1
    return [k for k in weights for _ in range(counts[k])]


def env_kwargs_for(spec: RunSpec, n: int, mix: dict[str, float] | None = None
                   ) -> dict[str, Any]:
    """The native vector env's kwargs for ``n`` envs of the run: ``max_episode_steps``
    and, when there is a ``mix`` (by default the config's ``task_mix``), per-env configs
    split over it, each env with its own task's episode length (a 25° step 1 s, a chirp
    5 s, ...)."""
    import dataclasses

    from tendon_gym.env import DEFAULT_HORIZON, TendonArmEnv

    gspec = gym.spec(spec.env_id)
    kwargs = {**gspec.kwargs, **spec.env_kwargs, "max_episode_steps": gspec.max_episode_steps}
    mix = mix or spec.config.get("task_mix")
    if mix:
        base = TendonArmEnv(**{k: v for k, v in kwargs.items()
                               if k != "max_episode_steps"}).config
        tasks = split(mix, n)
        kwargs["configs"] = [dataclasses.replace(base, task=dataclasses.replace(
            base.task, kind=task)) for task in tasks]
        kwargs["max_episode_steps"] = [DEFAULT_HORIZON[t] for t in tasks]
    return kwargs


def make_train_env(spec: RunSpec) -> VecEnv:
    """Vectorised training env: native batched env where possible, else DummyVecEnv;
    then VecMonitor, the residual wrapper, the action low-pass, the action-rate shaping,
    the observation features and VecNormalize as configured."""
    use_native = spec.vec == "native" or (spec.vec == "auto" and is_tendon_env(spec.env_id))
    if use_native:
        from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv

        venv: VecEnv = TendonArmSB3VecEnv(spec.n_envs, step_info=False,
                                          **env_kwargs_for(spec, spec.n_envs))
    else:
        venv = make_vec_env(spec.env_id, n_envs=spec.n_envs, env_kwargs=spec.env_kwargs)
    venv.seed(spec.seed)
    venv = VecMonitor(venv)
    if spec.config.get("cost_reward"):
        cfgs = venv.get_attr("config")
        venv = CostReward(venv, np.array([c.reward.terminal_step_cost
                                          if c.reward.termination == "survival" else 0.0
                                          for c in cfgs]))
    if spec.residual:
        venv = ResidualVecEnv(venv, sensing=spec.sensing, scale=spec.residual_scale,
                              at=spec.config.get("residual_at") or "voltage")
    if spec.cutoff_hz is not None:
        cfg = venv.get_attr("config")[0]
        offset = holding_action(cfg) if spec.offset else 0.0
        venv = LowPassVecEnv(venv, spec.cutoff_hz, cfg.sim.dt, spec.residual, offset)
    if spec.repeat > 1:
        venv = ActionRepeatVecEnv(venv, spec.repeat)
    if spec.config.get("rate_shaping"):
        venv = ActionRateShaping(venv, spec.config["rate_shaping"])
    if spec.config.get("termination_penalty"):
        venv = TerminationPenalty(venv, spec.config["termination_penalty"])
    if spec.config.get("hold_shaping"):
        hold = spec.config["hold_shaping"]
        period = venv.get_attr("config")[0].sim.dt * spec.repeat
        venv = HoldShaping(venv, hold["weight"], max(int(round(hold["after"] / period)), 1),
                           hold.get("cap"))
    if spec.config.get("task_weights"):
        w = spec.config["task_weights"]
        venv = TaskRewardWeights(venv, np.array(
            [w.get(t, 1.0) for t in split(spec.config["task_mix"], spec.n_envs)]))
    if spec.config.get("obs_features"):
        venv = FeaturesVecEnv(venv, spec.config["obs_features"],
                              venv.get_attr("config")[0].sim.dt * spec.repeat)
    if spec.config.get("normalize", True):
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0,
                            gamma=spec.config["hyperparameters"].get("gamma", 0.99))
    return venv


def make_eval_env(spec: RunSpec, episodes: int) -> Any:
    """A native vector env of ``episodes`` envs of the training env id and kwargs, split
    over the ``selection_mix`` if there is one, else over the ``task_mix`` as the
    training envs are."""
    from tendon_gym.vector import TendonArmVectorEnv

    return TendonArmVectorEnv(num_envs=episodes,
                              **env_kwargs_for(spec, episodes, spec.config.get("selection_mix")))
