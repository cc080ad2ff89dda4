"""Policies by name or path, shared by ``train.py`` and ``evaluate.py``.

A policy spec is one of ``baseline-colocated``, ``baseline-noncolocated``, ``zero``,
``random``, the model-based ``lqr`` (Kalman estimate from the sensors), ``lqr-true`` and
``mpc`` (privileged: the true state; :mod:`tendon_gym.agents.controllers.lqr`,
:mod:`tendon_gym.agents.controllers.mpc`), the name of a shipped model
(``ppo_residual_s0``: a folder of ``tendon_gym/agents/models``, installed with the
package), or a path to a trained model: its run folder (its ``best_model.zip``, or
``model.zip`` with ``best=False``; a shipped model's ``model.zip`` is its run's best) or
a ``.zip`` inside one. The run folder's ``run.json`` says the algorithm and how the
model acts (residual, filters, features, action repeat); the ``*_vecnormalize.pkl`` next
to the model supplies the observation normalisation.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
from tendon_gym.agents.common.rollout import ConstantPolicy, EpisodeAware, RandomPolicy
from tendon_gym.agents.controllers.baseline import BaselineController, _config_of
from tendon_gym.agents.learning.saved import load_model

NAMED = ("baseline-colocated", "baseline-noncolocated", "baseline-tracking-colocated",
         "baseline-tracking-noncolocated", "zero", "random", "lqr", "lqr-true", "mpc")
#: the paper's controller in either form and sensing: its policy name -> (sensing, form)
BASELINES = {"baseline-colocated": ("colocated", "paper"),
             "baseline-noncolocated": ("noncolocated", "paper"),
             "baseline-tracking-colocated": ("colocated", "tracking"),
             "baseline-tracking-noncolocated": ("noncolocated", "tracking")}
#: the deployable controllers a learned policy is compared with (their names)
CONTROLLERS = (*BASELINES, "lqr")
#: the model-based controllers (the "gap to the best achievable" is measured to them)
MODEL_BASED = ("lqr", "lqr-true", "mpc")


class SB3Policy:
    """An SB3 model plus its observation features
    (``tendon_gym.agents.learning.features``; ``dt``: the control period, s) and frozen
    VecNormalize observation statistics."""

    def __init__(self, model: Any, obs_norm: Any = None, features: str | None = None,
                 dt: float = 0.002) -> None:
        self.model = model
        self.obs_norm = obs_norm
        self.features = features
        self._add_features = None
        if features is not None:  # (validated by the run config)
            from tendon_gym.agents.learning.features import Features

            self._add_features = Features(features, dt)

    def reset(self) -> None:
        if self._add_features is not None:
            self._add_features.state = None

    def normalize(self, obs: np.ndarray, episode_start: Any = None) -> np.ndarray:
        if self._add_features is not None:
            obs = self._add_features(obs, episode_start)
        if self.obs_norm is None:
            return obs
        rms, clip, eps = self.obs_norm
        return np.clip((obs - rms.mean) / np.sqrt(rms.var + eps), -clip, clip).astype(
            np.float32)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = self.normalize(np.asarray(observation, np.float32), episode_start)
        action, _ = self.model.predict(obs, deterministic=deterministic)
        return action, None


def _algo_class(name: str) -> Any:
    import warnings

    from stable_baselines3 import PPO, SAC

    # A saved SAC with n-step returns stores NStepReplayBuffer and its kwargs (n_steps,
    # gamma included); SB3 warns at load that ``n_steps`` is then taken from those kwargs.
    warnings.filterwarnings("ignore", message=r"`n_steps=\d+` is ignored because a custom")
    classes = {"ppo": PPO, "sac": SAC}
    if name not in classes:
        raise ValueError(f"unknown algorithm {name!r}; known: {sorted(classes)}")
    return classes[name]


def find_model(path: Path, best: bool = False) -> tuple[Path, Path]:
    """(model zip, run folder) for a run folder or a zip path."""
    path = Path(path)
    if path.is_dir():
        # with ``best``: a shipped folder (agents.learning.ship) has no best_model.zip, its
        # model.zip is the run's best; without: a run stopped before its end has only
        # its latest checkpoint
        order = (["best_model.zip", "model.zip", "checkpoints/latest.zip"] if best
                 else ["model.zip", "checkpoints/latest.zip"])
        zip_path = next((path / n for n in order if (path / n).exists()), path / order[0])
        run_dir = path
    else:
        zip_path = path
        run_dir = path.parent if (path.parent / "run.json").exists() else path.parent.parent
    if not zip_path.exists():
        raise FileNotFoundError(f"no model at {zip_path}")
    return zip_path, run_dir


def load_obs_norm(run_dir: Path, zip_path: Path) -> Any:
    """(obs_rms, clip_obs, epsilon) from the VecNormalize pickle next to the model."""
    for cand in (zip_path.with_name(zip_path.stem + "_vecnormalize.pkl"),
                 run_dir / "vecnormalize.pkl"):
        if cand.exists():
            with open(cand, "rb") as fh:
                vn = pickle.load(fh)
            return (vn.obs_rms, vn.clip_obs, vn.epsilon) if vn.norm_obs else None
    return None


def load_trained(path: Path, env: Any, best: bool = False) -> Any:
    """A trained model (residual models wrapped with their baseline) as a policy."""
    zip_path, run_dir = find_model(path, best)
    meta = json.loads((run_dir / "run.json").read_text()) if (run_dir / "run.json").exists() \
        else {}
    algo = meta.get("algo")
    if algo is None:  # no metadata: try both
        for name in ("ppo", "sac"):
            try:
                model = load_model(_algo_class(name), zip_path, device="cpu")
                break
            except Exception:  # noqa: BLE001 - a wrong class fails in many ways
                continue
        else:
            raise ValueError(f"{zip_path} is neither a PPO nor a SAC model")
    else:
        model = load_model(_algo_class(algo), zip_path, device="cpu")
    config = meta.get("config") or {}
    check_preview(meta, env, zip_path)
    residual = ((meta["sensing"], meta["residual_scale"], config.get("residual_at") or "voltage")
                if meta.get("residual") else None)
    norm = load_obs_norm(run_dir, zip_path)
    if norm is None and config.get("normalize", False):
        import warnings

        warnings.warn(f"{zip_path}: the run normalised its observations but no "
                      f"{zip_path.stem}_vecnormalize.pkl is next to the model; the policy "
                      "will act on raw observations and do badly", stacklevel=2)
    from tendon_gym.agents.learning.lowpass import filter_settings

    cutoff, offset = filter_settings(config, residual is not None)
    policy = as_policy(model, norm, env, residual, cutoff, offset, config.get("obs_features"),
                       int(config.get("action_repeat") or 1))
    policy.source = zip_path
    return policy


def preview_of(meta: dict[str, Any]) -> dict[str, Any]:
    """The reference preview a run was trained with: its ``task.preview_points`` and
    ``preview_spacing`` ({} without a preview)."""
    task = (meta.get("env_kwargs") or {}).get("task")
    if not isinstance(task, dict) or not task.get("preview_points"):
        return {}
    from tendon_gym.core.params import TaskParams

    return {"preview_points": int(task["preview_points"]),
            "preview_spacing": float(task.get("preview_spacing",
                                              TaskParams().preview_spacing))}


def check_preview(meta: dict[str, Any], env: Any, source: Any) -> None:
    """``ValueError`` naming ``preview_points`` when ``env``'s observation lacks (or has
    another) reference preview than the run was trained with."""
    from tendon_gym.core.layout import N_OBS

    want = preview_of(meta).get("preview_points", 0)
    have = _config_of(env).task.preview_points
    if want != have:
        spacing = preview_of(meta).get("preview_spacing")
        fix = (f"make the env with task={{'preview_points': {want}, 'preview_spacing': "
               f"{spacing}}}" if want else "make the env without task.preview_points")
        raise ValueError(f"{source} was trained with task.preview_points = {want}, but this "
                         f"env's observation has {have} preview points (observation size "
                         f"{N_OBS + have} instead of {N_OBS + want}): {fix}")


def as_policy(model: Any, obs_norm: Any, env: Any,
              residual: tuple[str, float, str] | None = None,
              cutoff_hz: float | None = None, offset: bool = False,
              features: str | None = None, repeat: int = 1) -> Any:
    """An SB3 model with its observation normalisation as a policy; with ``cutoff_hz``
    its output passes the action low-pass (:mod:`tendon_gym.agents.learning.lowpass`), with
    ``offset`` added to the holding command; with
    ``residual`` = (sensing, scale, where) it corrects the base controller
    (:mod:`tendon_gym.agents.learning.residual`);
    ``features`` names the observation features the model was trained with; ``repeat``:
    the model decides every this many control periods (:mod:`tendon_gym.agents.learning.repeat`)."""
    policy: Any = SB3Policy(model, obs_norm, features,
                            _config_of(env).sim.dt * repeat if features else 0.002)
    if repeat > 1:
        from tendon_gym.agents.learning.repeat import RepeatPolicy

        policy = RepeatPolicy(policy, repeat)
    if cutoff_hz is not None:
        from tendon_gym.agents.learning.lowpass import LowPassPolicy, lowpass_alpha

        from tendon_gym.core.layout import holding_action

        cfg = _config_of(env)
        policy = LowPassPolicy(policy, lowpass_alpha(cutoff_hz, cfg.sim.dt),
                               residual is not None, holding_action(cfg) if offset else 0.0)
    if residual is not None:
        from tendon_gym.agents.learning.residual import ResidualPolicy, base_controller

        sensing, scale, at = residual
        policy = ResidualPolicy(policy, base_controller(env, sensing), scale, at)
    return policy


def load_policy(spec: str, env: Any, seed: int = 0, best: bool = True,
                mpc: Any = None) -> Any:
    """A policy with ``predict`` for ``spec``: a name in NAMED, the name of a shipped model
    (:func:`shipped_models`) or a model path; ``best``: a run folder's best model (its
    ``best_model.zip``, the one model selection chose; False: its last, ``model.zip``);
    ``mpc``: the :class:`~tendon_gym.agents.controllers.mpc.MPCSettings` of ``mpc``
    (default settings if None). A policy loaded for an env starts each of that env's
    episodes clean (its filters and integrators reset) whether or not the caller passes
    ``episode_start``.
    The file a trained policy was loaded from is its ``source``."""
    if spec in BASELINES:
        sensing, form = BASELINES[spec]
        return BaselineController(env, sensing=sensing, form=form)
    if spec == "zero":
        return ConstantPolicy(np.zeros(2, dtype=np.float32))
    if spec == "random":
        return RandomPolicy(seed)
    if spec in ("lqr", "lqr-true"):
        from tendon_gym.agents.controllers.lqr import LQRController

        return EpisodeAware(LQRController(env, state="sensors" if spec == "lqr" else "true"),
                            env)
    if spec == "mpc":
        from tendon_gym.agents.controllers.mpc import MPCPolicy

        return EpisodeAware(MPCPolicy(env, mpc), env)
    return EpisodeAware(load_trained(model_path(spec), env, best=best), env)


def shipped_models_dir() -> Path:
    """The folder of the shipped models (``tendon_gym/agents/models``, installed with the
    package)."""
    from importlib import resources

    return Path(str(resources.files("tendon_gym.agents").joinpath("models")))


def shipped_models() -> list[str]:
    """The names of the shipped models (``ppo_residual_s0``, ...)."""
    d = shipped_models_dir()
    return sorted(p.name for p in d.iterdir() if (p / "model.zip").exists()) if d.is_dir() else []


def model_path(spec: str | Path) -> Path:
    """A model's path from a path (a run folder, a shipped folder or a .zip) or the name
    of a shipped model; ``FileNotFoundError`` naming the shipped ones otherwise."""
    path = Path(spec)
    if path.exists():
        return path
    shipped = shipped_models_dir() / str(spec)
    if shipped.is_dir():
        return shipped
    raise FileNotFoundError(f"{spec!r} is neither a file or folder nor a shipped model "
                            f"(shipped: {', '.join(shipped_models()) or 'none'})")
