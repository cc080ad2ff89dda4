"""Training PPO/SAC (optionally residual on the baseline) on TendonArm envs."""

from __future__ import annotations

import copy
import csv
import json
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

import tendon_gym  # noqa: F401  (registers the envs)
from agents.io import atomic_save_model, atomic_save_pickle, atomic_write_json
from agents.policies import _algo_class, as_policy
from agents.residual import ResidualVecEnv
from agents.rollout import run_episode
from tendon_gym.metrics import tracking_metrics

ALGOS = ("ppo", "sac")
EVAL_SEED = 10_000


def default_config(algo: str) -> dict[str, Any]:
    """The versioned default configuration of ``algo`` (agents/configs/ALGO.yaml)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; choose from {ALGOS}")
    text = resources.files("agents").joinpath("configs", f"{algo}.yaml").read_text()
    return yaml.safe_load(text)


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Recursive dict merge (``over`` wins)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


@dataclass
class RunSpec:
    """Everything that defines one training run."""

    algo: str
    env_id: str = "TendonArm-v0"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    timesteps: int = 100_000
    n_envs: int = 1
    seed: int = 0
    out: Path = Path("runs/run")
    config: dict[str, Any] = field(default_factory=dict)
    residual: bool = False
    residual_scale: float = 0.3
    sensing: str = "colocated"
    vec: str = "auto"
    progress: bool = True

    def meta(self) -> dict[str, Any]:
        return {"algo": self.algo, "env_id": self.env_id, "env_kwargs": self.env_kwargs,
                "timesteps": self.timesteps, "n_envs": self.n_envs, "seed": self.seed,
                "residual": self.residual, "residual_scale": self.residual_scale,
                "sensing": self.sensing, "vec": self.vec, "config": self.config}


def is_tendon_env(env_id: str) -> bool:
    spec = gym.spec(env_id)
    return isinstance(spec.entry_point, str) and spec.entry_point.startswith("tendon_gym.")


def make_train_env(spec: RunSpec) -> VecEnv:
    """Vectorised training env: native batched env where possible, else DummyVecEnv;
    then VecMonitor, the residual wrapper, and VecNormalize as configured."""
    use_native = spec.vec == "native" or (spec.vec == "auto" and is_tendon_env(spec.env_id))
    if use_native:
        from agents.sb3_vec import TendonArmSB3VecEnv

        gspec = gym.spec(spec.env_id)
        kwargs = {**gspec.kwargs, **spec.env_kwargs}
        venv: VecEnv = TendonArmSB3VecEnv(spec.n_envs, max_episode_steps=gspec.max_episode_steps,
                                          **kwargs)
    else:
        venv = make_vec_env(spec.env_id, n_envs=spec.n_envs, env_kwargs=spec.env_kwargs)
    venv.seed(spec.seed)
    venv = VecMonitor(venv)
    if spec.residual:
        venv = ResidualVecEnv(venv, sensing=spec.sensing, scale=spec.residual_scale)
    if spec.config.get("normalize", True):
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0,
                            gamma=spec.config["hyperparameters"].get("gamma", 0.99))
    return venv


def current_policy(model: Any, venv: VecEnv, spec: RunSpec, env: Any) -> Any:
    """The model as an evaluation policy with a frozen copy of its normalisation."""
    norm = None
    if isinstance(venv, VecNormalize):
        norm = (copy.deepcopy(venv.obs_rms), venv.clip_obs, venv.epsilon)
    residual = (spec.sensing, spec.residual_scale) if spec.residual else None
    return as_policy(model, norm, env, residual)


def save_run(model: Any, venv: VecEnv, path: Path) -> None:
    """Model zip and its VecNormalize statistics (``<stem>_vecnormalize.pkl``), atomically."""
    atomic_save_model(model, path)
    if isinstance(venv, VecNormalize):
        # VecNormalize pickles without its wrapped env (its __getstate__ drops it)
        atomic_save_pickle(venv, path.with_name(path.stem + "_vecnormalize.pkl"))


class EvalCheckpointCallback(BaseCallback):
    """Periodic deterministic evaluation (learning curve, best model) and checkpoints."""

    def __init__(self, spec: RunSpec, eval_freq: int, eval_episodes: int,
                 checkpoint_freq: int) -> None:
        super().__init__()
        self.spec = spec
        self.eval_freq = max(int(eval_freq), 1)
        self.eval_episodes = int(eval_episodes)
        self.checkpoint_freq = max(int(checkpoint_freq), 1)
        self.eval_env = gym.make(spec.env_id, **spec.env_kwargs)
        self.curve_path = spec.out / "learning_curve.csv"
        self.best = -np.inf
        self.t0 = time.time()
        self._next_eval = 0
        self._next_ckpt = 0
        self.last_eval_at = -1
        if self.curve_path.exists():  # resuming: carry on the curve and the best score
            with open(self.curve_path) as fh:
                rows = list(csv.DictReader(fh))
            if rows:
                self.best = max(float(r["eval_return_mean"]) for r in rows)
                self.last_eval_at = int(float(rows[-1]["timesteps"]))

    def _on_training_start(self) -> None:
        n = self.num_timesteps
        self._next_eval = (n // self.eval_freq + 1) * self.eval_freq
        self._next_ckpt = (n // self.checkpoint_freq + 1) * self.checkpoint_freq

    def evaluate(self) -> dict[str, float]:
        policy = current_policy(self.model, self.training_env, self.spec, self.eval_env)
        eps = [run_episode(self.eval_env, policy, seed=EVAL_SEED + i)
               for i in range(self.eval_episodes)]
        rets = np.array([e.ret for e in eps])
        rms = np.mean([tracking_metrics(e.theta, e.reference)["rms_error_deg"] for e in eps])
        return {"mean": float(rets.mean()), "std": float(rets.std()), "rms": float(rms)}

    def _on_step(self) -> bool:
        n = self.num_timesteps
        if n >= self._next_eval:
            self._next_eval += self.eval_freq
            self.record_eval()
        if n >= self._next_ckpt:
            self._next_ckpt += self.checkpoint_freq
            self.checkpoint()
        return True

    def record_eval(self) -> float:
        self.last_eval_at = self.num_timesteps
        r = self.evaluate()
        buf = self.model.ep_info_buffer
        train = float(np.mean([e["r"] for e in buf])) if buf else float("nan")
        if not self.curve_path.exists():
            with open(self.curve_path, "w", newline="") as fh:
                csv.writer(fh).writerow(["timesteps", "wall_s", "eval_return_mean",
                                         "eval_return_std", "eval_rms_error_deg",
                                         "train_return_mean"])
        with open(self.curve_path, "a", newline="") as fh:
            csv.writer(fh).writerow([self.num_timesteps, round(time.time() - self.t0, 2),
                                     r["mean"], r["std"], r["rms"], train])
        if r["mean"] > self.best:
            self.best = r["mean"]
            save_run(self.model, self.training_env, self.spec.out / "best_model.zip")
        return r["mean"]

    def checkpoint(self) -> None:
        ckpt = self.spec.out / "checkpoints"
        save_run(self.model, self.training_env, ckpt / "latest.zip")
        atomic_write_json(ckpt / "latest.json", {"timesteps": int(self.num_timesteps)})


def train(spec: RunSpec, resume: bool = False) -> Path:
    """Train (or resume) the run; returns the final model path."""
    spec.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(spec.out / "run.json", spec.meta())
    venv = make_train_env(spec)
    cls = _algo_class(spec.algo)
    ckpt = spec.out / "checkpoints" / "latest.zip"
    done = 0
    if resume:
        if not ckpt.exists():
            raise FileNotFoundError(f"--resume: no checkpoint at {ckpt}")
        norm = ckpt.with_name("latest_vecnormalize.pkl")
        if isinstance(venv, VecNormalize) and norm.exists():
            venv = VecNormalize.load(str(norm), venv.venv)
        model = cls.load(ckpt, env=venv, device="cpu")
        done = int(json.loads((ckpt.with_name("latest.json")).read_text())["timesteps"])
    else:
        model = cls("MlpPolicy", venv, seed=spec.seed, device="cpu", verbose=0,
                    tensorboard_log=str(spec.out / "tb"), **spec.config["hyperparameters"])
    cb = EvalCheckpointCallback(spec, spec.config.get("eval_freq", 50_000),
                                spec.config.get("eval_episodes", 2),
                                spec.config.get("checkpoint_freq", 100_000))
    remaining = max(spec.timesteps - done, 0)
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=cb, progress_bar=spec.progress,
                    reset_num_timesteps=not resume, tb_log_name=spec.algo)
    if remaining == 0:
        cb.init_callback(model)
    cb.num_timesteps = model.num_timesteps
    if cb.last_eval_at != model.num_timesteps:
        cb.record_eval()
    cb.checkpoint()
    final = spec.out / "model.zip"
    save_run(model, venv, final)
    plot_learning_curve(spec.out / "learning_curve.csv", spec.out / "learning_curve.png",
                        title=f"{spec.algo.upper()}{' residual' if spec.residual else ''} on "
                        f"{spec.env_id}")
    venv.close()
    return final


def plot_learning_curve(csv_path: Path, png_path: Path, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return
    x = np.array([float(r["timesteps"]) for r in rows])
    y = np.array([float(r["eval_return_mean"]) for r in rows])
    s = np.array([float(r["eval_return_std"]) for r in rows])
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(x, y, "o-", label="deterministic eval return")
    ax.fill_between(x, y - s, y + s, alpha=0.2)
    ax.set_xlabel("timesteps")
    ax.set_ylabel("return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


def plot_learning_curves(runs: list[Path], png_path: Path, baselines: dict[str, float]
                         | None = None) -> None:
    """Deterministic-evaluation return vs timesteps of several run folders on one plot,
    with optional horizontal lines (e.g. the baselines' returns on the same seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for run in runs:
        with open(Path(run) / "learning_curve.csv") as fh:
            rows = list(csv.DictReader(fh))
        ax.plot([float(r["timesteps"]) for r in rows],
                [float(r["eval_return_mean"]) for r in rows], "-", lw=1.2, label=Path(run).name)
    for name, value in (baselines or {}).items():
        ax.axhline(value, ls="--", lw=1, color="k", alpha=0.6)
        ax.text(ax.get_xlim()[0], value, f" {name}", va="bottom", fontsize=7)
    ax.set_xlabel("timesteps")
    ax.set_ylabel("eval return (2 episodes, seeds 10000+)")
    ax.set_ylim(bottom=max(ax.get_ylim()[0], -12000))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":  # pragma: no cover
    import argparse

    ap = argparse.ArgumentParser(description="Plot the learning curves of run folders.")
    ap.add_argument("out", type=Path, help="PNG to write")
    ap.add_argument("runs", type=Path, nargs="+", help="run folders")
    a = ap.parse_args()
    plot_learning_curves(a.runs, a.out)
