"""Training PPO/SAC (optionally residual on the baseline) on TendonArm envs."""

from __future__ import annotations

import copy
import csv
import difflib
import inspect
import json
import os
import pickle
import signal
import sys
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize
from tendon_gym.agents.learning import smoothness
from tendon_gym.agents.learning.features import FEATURES, FeaturesVecEnv
from tendon_gym.agents.common.io import (
    atomic_save_model,
    atomic_save_pickle,
    atomic_savefig,
    atomic_write_json,
    atomic_write_text,
    interrupt_now_or_later,
)
from tendon_gym.agents.learning.lowpass import LowPassVecEnv, filter_settings
from tendon_gym.agents.learning.policies import _algo_class, as_policy
from tendon_gym.agents.learning.repeat import ActionRepeatVecEnv, check_repeat
from tendon_gym.agents.learning.residual import BASES, ResidualVecEnv, check_residual_at
from tendon_gym.agents.common.rollout import run_episodes
from tendon_gym.agents.learning.shaping import (
    ActionRateShaping,
    CostReward,
    TaskRewardWeights,
    TerminationPenalty,
)

import tendon_gym  # noqa: F401  (registers the envs)
from tendon_gym.core.layout import holding_action

ALGOS = ("ppo", "sac")
#: the recipes shipped in agents/configs/ (``--config NAME`` finds them by name)
#: the shipped recipes: the names of agents/configs/*.yaml (``--config NAME``)
RECIPES = tuple(sorted(Path(str(p)).stem for p in resources.files("tendon_gym.agents").joinpath(
    "configs").iterdir() if str(p).endswith(".yaml")))
#: model selection seeds: EVAL_SEED + i. Training envs use seed + i (i < n_envs, then
#: each env's own generator); the README's held-out evaluation uses 1000 + i.
EVAL_SEED = 10_000
#: keys a config file may have (besides ``hyperparameters``), with what they mean
CONFIG_KEYS = {
    "algo": "ppo or sac",
    "decisions": "the training budget: decisions of the network (each held for "
                 "action_repeat control periods of 2 ms; SB3's timesteps)",
    "n_envs": "parallel envs",
    "normalize": "VecNormalize on observations and rewards",
    "eval_freq": "decisions between evaluations (learning curve, best model)",
    "eval_episodes": "episodes per evaluation (batched in one vector env)",
    "checkpoint_freq": "decisions between checkpoints",
    "checkpoint_minutes": "wall-clock minutes between checkpoints",
    "action_filter": "{cutoff_hz: F}: a first-order low-pass on the policy's output, or null",
    "action_offset": "hold: a direct policy's output is added to the holding command",
    "task_mix": "{task: weight, ...}: the training (and model-selection) envs split "
                "over tasks in these proportions, or null (the env's own task)",
    "selection_mix": "{task: weight, ...}: the model-selection episodes split over these "
                     "tasks instead, and the best model chosen on the episode-weighted "
                     "mean over tasks of its cost / the paper's controller's on the same "
                     "episodes (a 25° step costs 1/25 of a random-steps episode), or null",
    "selection_score": "with a selection_mix, what the best model is chosen on: mean (the "
                       "episode-weighted mean of the tasks' ratios, default) or worst (the "
                       "largest task ratio: the model that beats the paper's controller on "
                       "every task by the most)",
    "selection_reference": "with a selection_mix, the controller the ratios are to: "
                           "baseline-colocated (the paper's controller, default), another "
                           "named controller (baseline-tracking-colocated, lqr, ...), or "
                           "strongest: on each task the controller with the policy's "
                           "information that costs least on those episodes",
    "residual": "learn a correction to the paper's controller",
    "residual_scale": "scale of the residual action: a fraction of full voltage "
                      "(residual_at voltage) or of the tendon's safe tension (tension)",
    "residual_at": "where the residual enters: voltage (added to the base's voltages) or "
                   "tension (added to the paper's controller's tension set-points; "
                   "agents/learning/residual.py)",
    "sensing": "base controller of a residual policy: colocated, noncolocated (the "
               "paper's controller) or lqr",
    "rate_shaping": "k (per unit action): train on r − k Σ|Δa| of the applied action "
                    "(agents/learning/shaping.py; evaluation keeps the env's cost), or null",
    "cost_reward": "true: train on −min(c, C), the survival reward without its constant "
                   "(agents/learning/shaping.py; needs termination_penalty), or null",
    "termination_penalty": "k: train on r − k at a step that terminates the episode "
                           "(agents/learning/shaping.py; evaluation keeps the env's cost), or null",
    "task_weights": "{task: w, ...}: train on w × the reward of the envs of each task of "
                    "the task_mix (1 for tasks not named; agents/learning/shaping.py; evaluation "
                    "keeps the env's cost), or null",
    "smoothness": "{temporal: k_T, spatial: k_S, sigma: s}: CAPS-style penalties on the "
                  "change of the policy's mean action in its loss (agents/learning/smoothness.py), "
                  "or null",
    "obs_features": f"one of {', '.join(FEATURES)}: inputs appended to the policy's "
                    "observation (agents/learning/features.py), or null",
    "env_kwargs": "{key: value, ...}: keyword arguments of the env (gym.make), under "
                  "those of --env-kwargs; e.g. randomize: {task.step_time: {low: 0.0, "
                  "high: 0.5, relative: false}}",
    "action_repeat": "k: the network decides every k control periods, its output held "
                     "in between (agents/learning/repeat.py); 1 or null: every period",
    "hyperparameters": "keyword arguments of the SB3 algorithm",
}


def config_path(name: str) -> Path:
    """The shipped recipe ``name`` (agents/configs/NAME.yaml)."""
    return Path(str(resources.files("tendon_gym.agents").joinpath("configs", f"{name}.yaml")))


def default_config(algo: str) -> dict[str, Any]:
    """The versioned default configuration of ``algo`` (agents/configs/ALGO.yaml)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; choose from {ALGOS}")
    return yaml.safe_load(config_path(algo).read_text())


def base_config(algo: str) -> dict[str, Any]:
    """What a config file is merged onto: the algo's default recipe without its
    ``env_kwargs`` (a run's env kwargs come from its own files and flags only)."""
    return {k: v for k, v in default_config(algo).items() if k != "env_kwargs"}


def recipe_config(name: str) -> dict[str, Any]:
    """The full config of the shipped recipe ``name`` as ``train.py --config NAME`` runs
    it."""
    recipe = yaml.safe_load(config_path(name).read_text())
    return merge(base_config(recipe["algo"]), recipe)


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Recursive dict merge (``over`` wins)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _suggest(key: str, known: list[str]) -> str:
    close = difflib.get_close_matches(key, known, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _positive(v: Any) -> bool:
    """A positive int or float (not a bool)."""
    return not isinstance(v, bool) and isinstance(v, (int, float)) and v > 0


def _nonnegative(v: Any) -> bool:
    """A non-negative int or float (not a bool)."""
    return _positive(v) or (not isinstance(v, bool) and v == 0)


def validate_config(config: dict[str, Any], algo: str) -> None:
    """Raise ``ValueError`` naming the first unknown or ill-typed key of ``config``
    (top-level keys, and hyperparameters against the SB3 class's constructor)."""
    if not isinstance(config, dict):
        raise ValueError("a config must be a mapping of keys to values")
    for key in config:
        if key == "timesteps":
            raise ValueError("config key 'timesteps' is now 'decisions' (the same number: "
                             "decisions of the network, each action_repeat control periods)")
        if key not in CONFIG_KEYS:
            raise ValueError(f"unknown config key {key!r}{_suggest(key, list(CONFIG_KEYS))}; "
                             f"known: {sorted(CONFIG_KEYS)}")
    if not isinstance(config.get("env_kwargs", {}), dict):
        raise ValueError("config key 'env_kwargs' must be a mapping of env keyword arguments")
    hp = config.get("hyperparameters", {})
    if not isinstance(hp, dict):
        raise ValueError("config key 'hyperparameters' must be a mapping")
    params = inspect.signature(_algo_class(algo).__init__).parameters
    known = [k for k in params if k not in ("self", "policy", "env")]
    for key in hp:
        if key not in known:
            raise ValueError(f"unknown {algo.upper()} hyperparameter {key!r}"
                             f"{_suggest(key, known)}")
    for key, v in hp.items():
        if isinstance(v, str) and v.startswith("lin_"):
            try:
                float(v[4:])
            except ValueError:
                raise ValueError(f"hyperparameter {key!r}: {v!r} is not lin_<number>") from None
    for key in ("decisions", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq"):
        v = config.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v <= 0):
            raise ValueError(f"config key {key!r} must be a positive integer, got {v!r}")
    filt = config.get("action_filter")
    if filt is not None:
        if not isinstance(filt, dict) or set(filt) != {"cutoff_hz"}:
            raise ValueError("config key 'action_filter' must be null or {cutoff_hz: F}")
        c = filt["cutoff_hz"]
        if not _positive(c):
            raise ValueError(f"action_filter.cutoff_hz must be a positive number, got {c!r}")

    for key in ("rate_shaping", "termination_penalty"):  # training-only shaping weights
        k = config.get(key)
        if k is not None and not _nonnegative(k):
            raise ValueError(f"config key '{key}' must be null or a number >= 0, got {k!r}")
    _validate_task_weights(config.get("task_weights"), config.get("task_mix"))
    if config.get("cost_reward") not in (None, False, True):
        raise ValueError("config key 'cost_reward' must be null, true or false")
    if config.get("cost_reward") and not config.get("termination_penalty"):
        raise ValueError("config key 'cost_reward: true' needs a termination_penalty (ending "
                         "early would otherwise save the costs left)")
    smoothness.validate(config.get("smoothness"))
    if config.get("action_repeat") is not None:
        check_repeat(config["action_repeat"])
    if config.get("obs_features") not in (None, *FEATURES):
        raise ValueError(f"config key 'obs_features' must be null or one of {FEATURES}")
    if config.get("action_offset") not in (None, "hold"):
        raise ValueError("config key 'action_offset' must be null or hold")
    if config.get("action_offset") == "hold" and not config.get("action_filter"):
        raise ValueError("config key 'action_offset: hold' needs an action_filter")
    for key in ("task_mix", "selection_mix"):
        _validate_mix(key, config.get(key))
    if config.get("selection_score") not in (None, "mean", "worst"):
        raise ValueError("config key 'selection_score' must be null, mean or worst")
    if config.get("selection_score") and not config.get("selection_mix"):
        raise ValueError("config key 'selection_score' needs a selection_mix")
    ref = config.get("selection_reference")
    if ref is not None:
        from tendon_gym.agents.learning.policies import CONTROLLERS

        if ref not in (*CONTROLLERS, "strongest"):
            raise ValueError(f"config key 'selection_reference' must be one of {CONTROLLERS} "
                             f"or strongest, got {ref!r}")
        if not config.get("selection_mix"):
            raise ValueError("config key 'selection_reference' needs a selection_mix")
    if config.get("sensing", "colocated") not in BASES:
        raise ValueError(f"config key 'sensing' must be one of {BASES}")
    if config.get("residual_at") is not None:
        check_residual_at(config["residual_at"], config.get("sensing", "colocated"))
    scale = config.get("residual_scale", 0.3)
    if not _positive(scale):
        raise ValueError(f"config key 'residual_scale' must be positive, got {scale!r}")


def _validate_task_weights(weights: Any, mix: Any) -> None:
    """``ValueError`` unless ``weights`` is null or {task of the task_mix: w > 0}."""
    if weights is None:
        return
    if not isinstance(weights, dict) or not mix:
        raise ValueError("config key 'task_weights' must be null or {task: weight} over "
                         "the tasks of a task_mix")
    for task, w in weights.items():
        if task not in mix:
            raise ValueError(f"task_weights: {task!r} is not in the task_mix {sorted(mix)}")
        if not _positive(w):
            raise ValueError(f"task_weights.{task} must be a positive number, got {w!r}")


def _validate_mix(key: str, mix: Any) -> None:
    """``ValueError`` naming ``key`` unless ``mix`` is null or {known task: weight > 0}."""
    if mix is None:
        return
    from tendon_gym.core.params import TASK_KINDS

    if not isinstance(mix, dict) or not mix:
        raise ValueError(f"config key '{key}' must be null or {{task: weight, ...}}")
    for task, wgt in mix.items():
        if task not in TASK_KINDS:
            raise ValueError(f"{key}: unknown task {task!r}{_suggest(task, list(TASK_KINDS))}")
        if not _positive(wgt):
            raise ValueError(f"{key}: weight of {task} must be positive, got {wgt!r}")


@dataclass
class RunSpec:
    """Everything that defines one training run."""

    algo: str
    env_id: str = "TendonArm-v2"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    decisions: int = 100_000
    n_envs: int = 1
    seed: int = 0
    out: Path = Path("runs/run")
    config: dict[str, Any] = field(default_factory=dict)
    residual: bool = False
    residual_scale: float = 0.3
    sensing: str = "colocated"
    vec: str = "auto"
    progress: bool = True
    threads: int = 1

    def meta(self) -> dict[str, Any]:
        return {"algo": self.algo, "env_id": self.env_id, "env_kwargs": self.env_kwargs,
                "decisions": self.decisions, "env_steps": self.decisions * self.repeat,
                "n_envs": self.n_envs, "seed": self.seed,
                "residual": self.residual, "residual_scale": self.residual_scale,
                "sensing": self.sensing, "vec": self.vec, "threads": self.threads,
                "config": self.config}

    @property
    def offset(self) -> bool:
        return filter_settings(self.config, self.residual)[1]

    @property
    def cutoff_hz(self) -> float | None:
        return filter_settings(self.config, self.residual)[0]

    @property
    def repeat(self) -> int:
        """Control periods per decision of the network (``action_repeat``)."""
        return int(self.config.get("action_repeat") or 1)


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


def current_policy(model: Any, venv: VecEnv, spec: RunSpec, env: Any) -> Any:
    """The model as an evaluation policy with a frozen copy of its normalisation."""
    norm = None
    if isinstance(venv, VecNormalize):
        norm = (copy.deepcopy(venv.obs_rms), venv.clip_obs, venv.epsilon)
    residual = ((spec.sensing, spec.residual_scale, spec.config.get("residual_at") or "voltage")
                if spec.residual else None)
    return as_policy(model, norm, env, residual, spec.cutoff_hz, spec.offset,
                     spec.config.get("obs_features"), spec.repeat)


def save_run(model: Any, venv: VecEnv, path: Path) -> None:
    """Model zip and its VecNormalize statistics (``<stem>_vecnormalize.pkl``), atomically."""
    atomic_save_model(model, path)
    if isinstance(venv, VecNormalize):
        # VecNormalize pickles without its wrapped env (its __getstate__ drops it)
        atomic_save_pickle(venv, path.with_name(path.stem + "_vecnormalize.pkl"))


#: an off-policy run's replay buffer, saved in checkpoints/ beside latest.zip
REPLAY_BUFFER = "latest_replay_buffer.pkl"

#: eval_score: what the best model is chosen on (lowest): the mean cost, or with a
#: ``selection_mix`` the weighted ratio to the paper's controller (:func:`selection_score`);
#: with a ``selection_mix`` each task's ratio follows in a column ``ratio_<task>``
CURVE_COLUMNS = ["decisions", "env_steps", "wall_s", "eval_cost_mean", "eval_cost_sem",
                 "eval_cost_iqm", "eval_slack_steps", "eval_terminated", "train_return_mean",
                 "eval_score"]


def make_eval_env(spec: RunSpec, episodes: int) -> Any:
    """A native vector env of ``episodes`` envs of the training env id and kwargs, split
    over the ``selection_mix`` if there is one, else over the ``task_mix`` as the
    training envs are."""
    from tendon_gym.vector import TendonArmVectorEnv

    return TendonArmVectorEnv(num_envs=episodes,
                              **env_kwargs_for(spec, episodes, spec.config.get("selection_mix")))


def selection_seeds(episodes: int) -> list[int]:
    """The model-selection seeds of ``episodes`` episodes."""
    return [EVAL_SEED + i for i in range(episodes)]


def baseline_costs(venv: Any, seeds: list[int],
                   controller: str = "baseline-colocated") -> np.ndarray:
    """The cost of each episode of ``venv`` on ``seeds`` of a named controller (default
    the paper's controller, colocated)."""
    from tendon_gym.agents.learning.policies import load_policy

    return np.array([e.total_cost for e in run_episodes(venv, load_policy(controller, venv),
                                                        seeds)])


def reference_costs(venv: Any, seeds: list[int], reference: str, tasks: list[str]
                    ) -> tuple[np.ndarray, dict[str, str]]:
    """The costs the selection ratios are to, per episode of ``venv``, and the controller
    they are of on each task: ``reference``'s, or with ``strongest`` on each task the
    lowest-cost deployable controller's on that task's episodes."""
    from tendon_gym.agents.learning.policies import CONTROLLERS

    names = [reference] if reference != "strongest" else list(CONTROLLERS)
    costs = {n: baseline_costs(venv, seeds, n) for n in names}
    kinds = np.array(tasks)
    chosen = {t: min(names, key=lambda n: costs[n][kinds == t].mean()) for t in set(tasks)}
    out = np.array([costs[chosen[t]][i] for i, t in enumerate(tasks)])
    return out, chosen


def task_ratios(cost: np.ndarray, reference: np.ndarray, tasks: list[str]) -> dict[str, float]:
    """Per task: mean cost / mean reference cost over that task's episodes."""
    names = np.array(tasks)
    return {t: float(cost[names == t].mean() / reference[names == t].mean())
            for t in dict.fromkeys(tasks)}


def selection_score(cost: np.ndarray, reference: np.ndarray, tasks: list[str]) -> float:
    """Σ_task (n_task / n) · mean cost / mean reference cost over that task's episodes:
    each task counts by its share of the episodes, not by the size of its costs."""
    names = np.array(tasks)
    return float(sum(np.mean(names == t) * r
                     for t, r in task_ratios(cost, reference, tasks).items()))


class EvalCheckpointCallback(BaseCallback):
    """Periodic deterministic evaluation on ``eval_episodes`` held-out seeds (the learning
    curve and the best model, by lowest ``eval_score``: the mean cost, or with a
    ``selection_mix`` the :func:`selection_score` against the ``selection_reference``
    controller run once on the same episodes) and checkpoints by decisions and by wall
    time. Checkpoints are taken at the start of a rollout (after SB3's update, before
    the next collection), where the run's whole state is known (:mod:`.resume`); a stop
    asked for with :meth:`request_stop` comes there too, after a checkpoint. A resumed run
    keeps its best score, so resume with the ``selection_mix`` it started with.
    ``on_eval(decisions, cost)`` (if given) may raise to stop training (Optuna pruning)."""

    def __init__(self, spec: RunSpec, eval_freq: int, eval_episodes: int,
                 checkpoint_freq: int, checkpoint_minutes: float = 5.0,
                 on_eval: Any = None) -> None:
        super().__init__()
        self.spec = spec
        self.eval_freq = max(int(eval_freq), 1)
        self.eval_episodes = int(eval_episodes)
        self.checkpoint_freq = max(int(checkpoint_freq), 1)
        self.checkpoint_seconds = 60.0 * float(checkpoint_minutes)
        self.on_eval = on_eval
        self.eval_env = make_eval_env(spec, self.eval_episodes)
        self.seeds = selection_seeds(self.eval_episodes)
        self.tasks = [c.task.kind for c in self.eval_env.configs]
        # the reference controller on the same episodes, once, for the ratio score
        self.reference, self.yardsticks = (reference_costs(
            self.eval_env, self.seeds, spec.config.get("selection_reference")
            or "baseline-colocated", self.tasks) if spec.config.get("selection_mix")
            else (None, {}))
        self.curve_path = spec.out / "learning_curve.csv"
        #: print a line per evaluation (when there is no progress bar)
        self.log_lines = not spec.progress
        self.best = np.inf
        self.t0 = time.time()
        self._last_ckpt_time = time.time()
        self._next_eval = 0
        self._next_ckpt = 0
        self._ckpt_due = False
        self._stop = False
        self.last_eval_at = -1
        self.last_checkpoint_at: int | None = None
        self.wall_offset = 0.0
        rows = read_curve_rows(self.curve_path) if self.curve_path.exists() else []
        done = checkpoint_decisions(spec.out)
        if rows and done is not None and float(rows[-1]["decisions"]) > done:
            # evaluations after the checkpoint resumed from come again: drop them
            rows = [r for r in rows if float(r["decisions"]) <= done]
            lines = self.curve_path.read_text().splitlines(keepends=True)
            atomic_write_text(self.curve_path, "".join(lines[:1 + len(rows)]))
        if rows:  # resuming: carry on the curve and the best score
            self.best = min(float(r["eval_score"]) for r in rows)
            self.last_eval_at = int(float(rows[-1]["decisions"]))
            self.wall_offset = float(rows[-1]["wall_s"])

    def _on_training_start(self) -> None:
        n = self.num_timesteps
        self._next_eval = (n // self.eval_freq + 1) * self.eval_freq
        self._next_ckpt = (n // self.checkpoint_freq + 1) * self.checkpoint_freq

    def request_stop(self) -> None:
        """Stop at the next rollout start, after a checkpoint (SIGINT/SIGTERM)."""
        self._stop = True

    def evaluate(self) -> dict[str, float]:
        policy = current_policy(self.model, self.training_env, self.spec, self.eval_env)
        from tendon_gym.agents.evaluation.compare import iqm

        eps = run_episodes(self.eval_env, policy, self.seeds)
        cost = np.array([e.total_cost for e in eps])
        ratios = ({} if self.reference is None
                  else task_ratios(cost, self.reference, self.tasks))
        if self.reference is None:
            score = float(cost.mean())
        elif self.spec.config.get("selection_score") == "worst":
            score = max(ratios.values())
        else:
            score = selection_score(cost, self.reference, self.tasks)
        return {"mean": float(cost.mean()), "score": score, "ratios": ratios,
                "sem": float(cost.std(ddof=1) / np.sqrt(len(cost))) if len(cost) > 1 else 0.0,
                "iqm": iqm(cost), "slack": float(np.mean([e.slack.sum() for e in eps])),
                "terminated": float(np.mean([e.terminated for e in eps]))}

    def _on_rollout_start(self) -> None:
        if self._ckpt_due or self._stop:
            self.checkpoint()
        if self._stop:
            raise KeyboardInterrupt

    def _on_step(self) -> bool:
        n = self.num_timesteps
        if n >= self._next_eval:
            self._next_eval += self.eval_freq
            self.record_eval()
        if n >= self._next_ckpt or time.time() - self._last_ckpt_time > self.checkpoint_seconds:
            self._next_ckpt = (n // self.checkpoint_freq + 1) * self.checkpoint_freq
            self._last_ckpt_time = time.time()
            self._ckpt_due = True  # taken at the next rollout start
        return True

    def record_eval(self) -> float:
        self.last_eval_at = self.num_timesteps
        r = self.evaluate()
        buf = self.model.ep_info_buffer
        train = float(np.mean([e["r"] for e in buf])) if buf else float("nan")
        ratios = r["ratios"]
        if not self.curve_path.exists():
            atomic_write_text(self.curve_path, ",".join(
                CURVE_COLUMNS + [f"ratio_{t}" for t in ratios]) + "\n")
        with open(self.curve_path, "a", newline="") as fh:
            csv.writer(fh).writerow([self.num_timesteps, self.num_timesteps * self.spec.repeat,
                                     round(self.wall_offset + time.time() - self.t0, 2),
                                     r["mean"], r["sem"], r["iqm"], r["slack"],
                                     r["terminated"], train, r["score"], *ratios.values()])
        improved = r["score"] < self.best
        if improved:
            self.best = r["score"]
            save_run(self.model, self.training_env, self.spec.out / "best_model.zip")
        if self.log_lines:  # a line per evaluation (readable in a log file)
            print(f"[{progress_text(self.num_timesteps, self.spec)}, "
                  f"{(self.wall_offset + time.time() - self.t0) / 60:.1f} min] "
                  f"selection: {ratio_text(r)}{' (best so far)' if improved else ''}",
                  flush=True)
        if self.on_eval is not None:
            self.on_eval(self.num_timesteps, r["mean"])
        return r["mean"]

    def checkpoint(self) -> Path:
        """Save the run's whole state to ``checkpoints/`` (model, normalisation, replay
        buffer, generators and env stack: :mod:`tendon_gym.agents.learning.resume`)."""
        from tendon_gym.agents.learning.resume import capture

        ckpt = self.spec.out / "checkpoints"
        stage = ckpt / STAGING  # all files first, then moved in: a killed process leaves
        save_run(self.model, self.training_env, stage / "latest.zip")  # the old or the new
        if getattr(self.model, "replay_buffer", None) is not None:  # SAC: resume needs it
            atomic_save_pickle(self.model.replay_buffer, stage / REPLAY_BUFFER)
        atomic_save_pickle(capture(self.model, self.training_env), stage / RUN_STATE)
        atomic_write_json(stage / "latest.json", {"decisions": int(self.num_timesteps)})
        atomic_write_text(stage / COMMITTED, "")
        settle_checkpoint(self.spec.out)
        self._last_ckpt_time = time.time()
        self._ckpt_due = False
        self.last_checkpoint_at = int(self.num_timesteps)
        return ckpt / "latest.zip"


def progress_text(decisions: int, spec: RunSpec) -> str:
    """'120000/3000000 decisions (600000 env steps)'."""
    total = spec.decisions
    done = min(decisions, total)
    steps = f" ({done * spec.repeat} env steps)" if spec.repeat > 1 else ""
    return f"{done:>{len(str(total))}}/{total} decisions{steps}"


def ratio_text(r: dict[str, Any]) -> str:
    ratios = r["ratios"]
    return (", ".join(f"{t} {v:.2f}x" for t, v in ratios.items()) if ratios
            else f"mean cost {r['mean']:.1f}")


class Interrupted(Exception):
    """Training stopped by SIGINT/SIGTERM. ``checkpoint``: the checkpoint it can resume
    from (None: stopped before the first one; the run folder then holds nothing worth
    keeping and was removed if the run had made it), at ``decisions``."""

    def __init__(self, checkpoint: Path | None, decisions: int) -> None:
        super().__init__(f"interrupted at {decisions} decisions; checkpoint {checkpoint}")
        self.checkpoint = checkpoint
        self.decisions = decisions


def set_threads(n: int) -> None:
    """Torch's intra-op threads (the default, 1, measured fastest here: docs/experiments)."""
    import torch

    torch.set_num_threads(int(n))


#: where a checkpoint's files are written before they replace the last one's; the marker
#: written once they all are
STAGING, COMMITTED = ".staging", "COMMITTED"


def settle_checkpoint(out: Path) -> None:
    """Finish or undo a checkpoint that a killed process left half written: the staged
    files replace the last checkpoint's if all of them were written (the marker is
    there), else they are dropped. The last checkpoint is then whole, old or new."""
    from tendon_gym.agents.common.outdir import settle_staged

    ckpt = Path(out) / "checkpoints"
    settle_staged(out, ckpt / STAGING, ckpt, COMMITTED)


def checkpoint_decisions(out: Path) -> int | None:
    """Decisions of the run's last checkpoint, or None if it has none."""
    settle_checkpoint(out)
    p = Path(out) / "checkpoints" / "latest.json"
    if not p.exists():
        return None
    d = json.loads(p.read_text())
    return int(d.get("decisions", d.get("timesteps", 0)))


def schedules(hp: dict[str, Any]) -> dict[str, Any]:
    """rl-zoo3's notation: a value ``"lin_X"`` is a schedule falling linearly from X at the
    start of training to 0 at the end (SB3 calls it with the remaining progress 1 → 0)."""
    out = dict(hp)
    for k, v in hp.items():
        if isinstance(v, str) and v.startswith("lin_"):
            x = float(v[4:])
            out[k] = lambda progress, x=x: progress * x
    return out


def build_model(spec: RunSpec, venv: VecEnv, resume: bool) -> tuple[Any, int, bool]:
    """A new model, or the run's checkpoint with the run's whole state put back into it
    and ``venv`` (resume); (model, decisions done, whether the resume is exact: False
    for a checkpoint without the env stack's state, from an older version)."""
    cls = _algo_class(spec.algo)
    extra: dict[str, Any] = {}
    if spec.config.get("smoothness"):
        cls = {"ppo": smoothness.SmoothPPO, "sac": smoothness.SmoothSAC}[spec.algo]
        extra["smoothness"] = spec.config["smoothness"]
    ckpt = spec.out / "checkpoints" / "latest.zip"
    if not resume:
        model = cls("MlpPolicy", venv, seed=spec.seed, device="cpu", verbose=0,
                    tensorboard_log=str(spec.out / "tb"), **extra,
                    **schedules(spec.config["hyperparameters"]))
        return model, 0, True
    settle_checkpoint(spec.out)  # a checkpoint half written when a process was killed
    if not ckpt.exists():
        raise FileNotFoundError(f"--resume: no checkpoint at {ckpt}")
    # the config's hyperparameters (a resumed run may change them, e.g. the learning
    # rate of a fine-tune), not the checkpoint's; the network cannot change
    hp = {k: v for k, v in schedules(spec.config["hyperparameters"]).items()
          if k != "policy_kwargs"}
    model = cls.load(ckpt, env=venv, device="cpu", force_reset=False, custom_objects={
        **hp, **(smoothness.load_overrides(spec.algo) if extra else {})})
    if extra:  # the config's weights, also when a plain run is resumed with them
        model.smoothness = dict(extra["smoothness"])
    buffer = ckpt.with_name(REPLAY_BUFFER)
    if hasattr(model, "replay_buffer") and buffer.exists():
        # an off-policy run resumes with the transitions it had collected (without
        # them it would take gradient steps on a nearly empty buffer at once)
        model.load_replay_buffer(buffer)
    state = ckpt.with_name(RUN_STATE)
    exact = state.exists()
    if exact:
        from tendon_gym.agents.learning.resume import restore

        with open(state, "rb") as fh:
            restore(model, venv, pickle.load(fh))
    else:  # an older checkpoint: the normalisation only, the envs start afresh
        norm = ckpt.with_name("latest_vecnormalize.pkl")
        if isinstance(venv, VecNormalize) and norm.exists():
            saved = VecNormalize.load(str(norm), venv.venv)
            vars(venv).update({k: v for k, v in vars(saved).items() if k != "venv"})
        model._last_obs = None  # reset the envs at the start of learn()
    return model, int(checkpoint_decisions(spec.out) or 0), exact


#: the generators' and the env stack's state in checkpoints/ (:mod:`.resume`)
RUN_STATE = "latest_state.pkl"


def run_folder(out: Path) -> Path:
    """``out`` as the user meant it: inside a Ray Tune trial, which runs in a folder of
    Ray's own, a relative path is relative to the working directory the trial started in
    (Ray's ``TUNE_ORIG_WORKING_DIR``), not to the trial's folder."""
    out = Path(out).expanduser()
    start = os.environ.get("TUNE_ORIG_WORKING_DIR")
    if start and not out.is_absolute() and Path.cwd() != Path(start):
        return Path(start) / out
    return out


def train(spec: RunSpec, resume: bool = False, on_eval: Any = None,
          overwrite: bool = False, tool: str = "train.py") -> Path:
    """Train (or resume) the run into ``spec.out``; returns the final model path.

    The folder is claimed as ``tool``'s (:mod:`tendon_gym.agents.common.outdir`: a new or empty
    folder; ``overwrite`` replaces what ``tool`` wrote there before; ``resume`` continues
    the run from its last checkpoint, bit for bit). The first SIGINT/SIGTERM stops at the
    next rollout start after a checkpoint, a second one at once (the last checkpoint
    kept); either raises :class:`Interrupted`. Interrupted before its first checkpoint, a
    run removes what it wrote (and the folder, if it made it)."""
    from tendon_gym.agents.common.outdir import writing

    set_threads(spec.threads)
    spec.out = run_folder(spec.out)
    with writing(spec.out, tool, overwrite=overwrite, resume=resume) as folder:
        cb: EvalCheckpointCallback | None = None
        venv: Any = None
        stops = 0
        old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

        def stop(signum: int, frame: Any) -> None:
            nonlocal stops
            stops += 1
            if stops == 1 and cb is not None and cb.model is not None:
                print("\nstopping after this update, with a checkpoint (press Ctrl-C "
                      "again to stop at once, from the last checkpoint)", file=sys.stderr,
                      flush=True)
                cb.request_stop()
            else:
                interrupt_now_or_later()  # not in the middle of writing a model file

        try:  # both explicitly: a process started in the background of a script inherits
            # SIGINT ignored, and Python then installs no KeyboardInterrupt handler of its own
            for s in old:
                signal.signal(s, stop)
        except ValueError:  # not the main thread (e.g. an Optuna worker): no handlers
            old.clear()
        try:
            atomic_write_json(spec.out / "run.json", spec.meta())
            venv = make_train_env(spec)
            model, done, exact = build_model(spec, venv, resume)
            if resume and not exact:
                print(f"resuming {spec.out} from a checkpoint without the envs' state (an "
                      "older version's): the envs start new episodes and the generators "
                      "restart, so this is not the run it continues, bit for bit",
                      file=sys.stderr)
            cfg = spec.config
            cb = EvalCheckpointCallback(spec, cfg.get("eval_freq", 50_000),
                                        cfg.get("eval_episodes", 32),
                                        cfg.get("checkpoint_freq", 100_000),
                                        cfg.get("checkpoint_minutes", 5.0), on_eval=on_eval)
            if resume:
                cb.last_checkpoint_at = done
            remaining = max(spec.decisions - done, 0)
            if remaining > 0:
                model.learn(total_timesteps=remaining, callback=cb,
                            progress_bar=spec.progress, reset_num_timesteps=not resume,
                            tb_log_name=spec.algo)
        except KeyboardInterrupt:
            kept = cb.last_checkpoint_at if cb is not None else None
            if venv is not None:
                venv.close()
            folder.adopt(spec.out / "tb")
            if kept is None and not resume:
                folder.discard()
                raise Interrupted(None, 0) from None
            raise Interrupted(spec.out / "checkpoints" / "latest.zip", int(kept or 0)) from None
        finally:
            for s, h in old.items():
                signal.signal(s, h)
        if remaining == 0:
            cb.init_callback(model)
        cb.num_timesteps = model.num_timesteps
        if cb.last_eval_at != model.num_timesteps:
            cb.record_eval()
        cb.checkpoint()
        final = spec.out / "model.zip"
        save_run(model, venv, final)
        plot_learning_curve(spec.out / "learning_curve.csv", spec.out / "learning_curve.png",
                            title=f"{spec.algo.upper()}{' residual' if spec.residual else ''} "
                            f"on {spec.env_id}")
        venv.close()
        cb.eval_env.close()
        folder.adopt(spec.out / "tb")
        return final


def selection_reference(run: Path) -> str:
    """The controller a run's selection ratios are to (its ``selection_reference``)."""
    p = Path(run) / "run.json"
    cfg = (json.loads(p.read_text()).get("config") or {}) if p.exists() else {}
    return cfg.get("selection_reference") or "baseline-colocated"


def read_curve_rows(csv_path: Path) -> list[dict[str, str]]:
    """The rows of a learning_curve.csv (the decisions column named so also in curves
    written before it was renamed from timesteps)."""
    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        if "decisions" not in r and "timesteps" in r:
            r["decisions"] = r.pop("timesteps")
        r.setdefault("eval_score", r.get("eval_cost_mean", "nan"))
    return rows


def read_curve(csv_path: Path) -> dict[str, np.ndarray]:
    """A run's learning_curve.csv as columns (CURVE_COLUMNS; empty if it has no rows)."""
    rows = read_curve_rows(csv_path)
    return {k: np.array([float(r[k]) for r in rows]) for k in (rows[0] if rows else {})}


def plot_learning_curve(csv_path: Path, png_path: Path, title: str = "") -> None:
    """One run's learning curve: with per-task ratios (a ``selection_mix``) a line per
    task of its cost ratio to the paper's controller on the model-selection episodes, the
    paper's controller the dashed line at 1; else the mean cost with ± 1.96 standard
    errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = read_curve(csv_path)
    if not c:
        return
    yardstick = selection_reference(Path(csv_path).parent)
    x = c["decisions"]
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    tasks = [k[len("ratio_"):] for k in c if k.startswith("ratio_")]
    if tasks:
        for t in tasks:
            ax.plot(x, c[f"ratio_{t}"], "-", lw=1.3, label=t)
        ax.axhline(1.0, color="k", ls="--", lw=1, label=yardstick)
        ax.set_ylabel(f"cost / {yardstick}'s\n(model-selection episodes)")
    else:
        y, s = c["eval_cost_mean"], c["eval_cost_sem"]
        ax.plot(x, y, "o-", label="deterministic evaluation: mean cost")
        ax.fill_between(x, y - 1.96 * s, y + 1.96 * s, alpha=0.2,
                        label="± 1.96 standard errors over the episodes")
        ax.set_ylabel("episode cost (lower is better)")
    ax.set_xlabel("decisions of the network")
    ax.set_yscale("log")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, png_path, dpi=110)
    plt.close(fig)


def baseline_selection_cost(run: Path) -> float:
    """Mean cost of the colocated baseline on a run's model-selection episodes (its eval
    env and seeds), the level its learning curve is to be read against."""
    meta = json.loads((Path(run) / "run.json").read_text())
    spec = RunSpec(algo=meta["algo"], env_id=meta["env_id"], env_kwargs=meta["env_kwargs"],
                   config=meta["config"])
    n = int(meta["config"].get("eval_episodes", 32))
    return float(baseline_costs(make_eval_env(spec, n), selection_seeds(n)).mean())


def plot_learning_curves(runs: list[Path], png_path: Path) -> None:
    """Small multiples of run families (``NAME_sK`` folders grouped by NAME): with
    per-task ratios a panel per family and task, each seed a line, the paper's
    controller the dashed line at 1; else a panel per family of the mean cost, with the
    paper's controller's cost on the same model-selection episodes dashed."""
    import re

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    families: dict[str, list[Path]] = {}
    for run in runs:
        m = re.fullmatch(r"(.+)_s\d+", Path(run).name)
        families.setdefault(m.group(1) if m else Path(run).name, []).append(Path(run))
    curves = {r: read_curve(r / "learning_curve.csv") for rs in families.values() for r in rs}
    tasks = list(dict.fromkeys(k[len("ratio_"):] for c in curves.values() for k in c
                               if k.startswith("ratio_")))
    ncol = len(tasks) or 1
    fig, axes = plt.subplots(len(families), ncol, figsize=(3.2 * ncol + 0.8,
                                                            2.4 * len(families) + 0.6),
                             squeeze=False, sharex="row")
    for row, (name, members) in zip(axes, families.items(), strict=True):
        for j, ax in enumerate(row):
            for run in members:
                c = curves[run]
                if not c:
                    continue
                col = f"ratio_{tasks[j]}" if tasks else "eval_cost_mean"
                if col in c:
                    ax.plot(c["decisions"], c[col], "-", lw=1.2, label=run.name)
            if tasks:
                ax.axhline(1.0, ls="--", lw=1, color="k",
                           label=selection_reference(members[0]))
                ax.set_title(f"{name}: {tasks[j]}", fontsize=9)
            else:
                if (members[0] / "run.json").exists():
                    ax.axhline(baseline_selection_cost(members[0]), ls="--", lw=1,
                               color="k", label="the paper's controller")
                ax.set_title(name, fontsize=9)
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
        row[0].set_ylabel("cost ratio" if tasks else "mean cost")
        row[0].legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("decisions of the network")
    fig.suptitle("model selection (seeds 10000+) during training", fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, png_path, dpi=100)
    plt.close(fig)
