"""The training recipes (agents/configs/*.yaml): what a config may hold, the merge
onto the algorithm's defaults, its validation (a ``ValueError`` naming the key), and
:class:`RunSpec`, everything that defines one run."""

from __future__ import annotations

import copy
import difflib
import inspect
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from tendon_gym.agents.learning import smoothness
from tendon_gym.agents.learning.features import FEATURES
from tendon_gym.agents.learning.lowpass import filter_settings
from tendon_gym.agents.learning.policies import _algo_class
from tendon_gym.agents.learning.repeat import check_repeat
from tendon_gym.agents.learning.residual import BASES, check_residual_at
from tendon_gym.agents.learning.threads import check_update_threads

import tendon_gym  # noqa: F401  (registers the envs)

ALGOS = ("ppo", "sac")


#: the recipes shipped in agents/configs/ (``--config NAME`` finds them by name)
#: the shipped recipes: the names of agents/configs/*.yaml (``--config NAME``)
RECIPES = tuple(sorted(Path(str(p)).stem for p in resources.files("tendon_gym.agents").joinpath(
    "configs").iterdir() if str(p).endswith(".yaml")))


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
                       "every task by the most) or geomean (the geometric mean of the tasks' "
                       "ratios: each task's relative gain counts alike, whatever its ratio)",
    "selection_reference": "with a selection_mix, the controller the ratios are to: "
                           "baseline-colocated (the paper's controller, default), another "
                           "named controller (baseline-tracking-colocated, lqr, ...), or "
                           "strongest: on each task the controller with the policy's "
                           "information that costs least on those episodes",
    "selection_hold_gain": "with a selection_mix, k in (0, 1]: a model whose hold gain "
                           "(held angle / target, the mean over a task's selection "
                           "episodes, on the lowest task with holds) is below k is the "
                           "best model only while no evaluated model reaches k, or null",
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
    "hold_shaping": "{weight: k, after: s[, cap: rad]}: train on r − k min((θ_pot − θ_ref)², "
                    "cap²) (k in 1/rad² a decision) once the reference has been held s seconds "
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
    "update_threads": "torch threads in the gradient steps (collection and evaluation "
                      "keep --threads; agents/learning/threads.py), or null: the same",
    "update_precision": "bf16: PPO's update runs its hidden layers' products in bfloat16 "
                        "(agents/learning/smoothness.py), or null/fp32: float32",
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
    check_update_threads(config.get("update_threads"))
    if config.get("update_precision") not in (None, "fp32", "bf16"):
        raise ValueError("config key 'update_precision' must be null, fp32 or bf16, got "
                         f"{config['update_precision']!r}")
    if config.get("update_precision") == "bf16" and algo != "ppo":
        raise ValueError("config key 'update_precision: bf16' is implemented for ppo only")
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
    if config.get("selection_score") not in (None, "mean", "worst", "geomean"):
        raise ValueError("config key 'selection_score' must be null, mean, worst or geomean")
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
    hold = config.get("hold_shaping")
    if hold is not None:
        if (not isinstance(hold, dict) or not {"weight", "after"} <= set(hold)
                or not set(hold) <= {"weight", "after", "cap"}
                or not _positive(hold["weight"]) or not _positive(hold["after"])
                or not (hold.get("cap") is None or _positive(hold["cap"]))):
            raise ValueError("config key 'hold_shaping' must be null or {weight: k > 0, "
                             f"after: s > 0[, cap: rad > 0]}}, got {hold!r}")
    least = config.get("selection_hold_gain")
    if least is not None:
        if not (_positive(least) and least <= 1):
            raise ValueError("config key 'selection_hold_gain' must be null or in (0, 1], "
                             f"got {least!r}")
        if not config.get("selection_mix"):
            raise ValueError("config key 'selection_hold_gain' needs a selection_mix")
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
                "decisions": self.decisions, "trained_decisions": self.whole_budget(),
                "env_steps": self.whole_budget() * self.repeat,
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
    def chunk(self) -> int:
        """Decisions SB3 collects between two checks of the budget: a rollout (n_steps ×
        n_envs) for PPO, train_freq steps of every env for SAC."""
        hp = self.config.get("hyperparameters", {})
        if self.algo == "ppo":
            return int(hp.get("n_steps", 2048)) * self.n_envs
        freq = hp.get("train_freq", 1)
        return int(freq if isinstance(freq, int) else freq[0]) * self.n_envs

    def whole_budget(self) -> int:
        """The budget as SB3 trains it: ``decisions`` rounded up to whole chunks."""
        return -(-self.decisions // self.chunk) * self.chunk

    @property
    def repeat(self) -> int:
        """Control periods per decision of the network (``action_repeat``)."""
        return int(self.config.get("action_repeat") or 1)
