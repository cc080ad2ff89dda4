"""Model selection during training: the held-out selection episodes, their costs
against a yardstick controller, and the callback that evaluates, keeps the best model
and takes the checkpoints."""

from __future__ import annotations

import copy
import csv
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from tendon_gym.agents.common.io import (
    atomic_save_pickle,
    atomic_write_json,
    atomic_write_text,
)
from tendon_gym.agents.common.rollout import run_episodes
from tendon_gym.agents.learning.checkpoints import (
    COMMITTED,
    REPLAY_BUFFER,
    RUN_STATE,
    STAGING,
    checkpoint_decisions,
    save_run,
    settle_checkpoint,
)
from tendon_gym.agents.learning.curves import best_key, read_curve_rows
from tendon_gym.agents.learning.envs import make_eval_env
from tendon_gym.agents.learning.policies import as_policy
from tendon_gym.agents.learning.recipes import RunSpec

import tendon_gym  # noqa: F401  (registers the envs)
from tendon_gym.metrics import hold_metrics

#: model selection seeds: EVAL_SEED + i. Training envs use seed + i (i < n_envs, then
#: each env's own generator); the README's held-out evaluation uses 1000 + i.
EVAL_SEED = 10_000


def current_policy(model: Any, venv: VecEnv, spec: RunSpec, env: Any) -> Any:
    """The model as an evaluation policy with a frozen copy of its normalisation."""
    norm = None
    if isinstance(venv, VecNormalize):
        norm = (copy.deepcopy(venv.obs_rms), venv.clip_obs, venv.epsilon)
    residual = ((spec.sensing, spec.residual_scale, spec.config.get("residual_at") or "voltage")
                if spec.residual else None)
    return as_policy(model, norm, env, residual, spec.cutoff_hz, spec.offset,
                     spec.config.get("obs_features"), spec.repeat)


#: eval_score: what the best model is chosen on (lowest): the mean cost, or with a
#: ``selection_mix`` the weighted ratio to the paper's controller (:func:`selection_score`);
#: with a ``selection_mix`` each task's ratio follows in a column ``ratio_<task>``
CURVE_COLUMNS = ["decisions", "env_steps", "wall_s", "eval_cost_mean", "eval_cost_sem",
                 "eval_cost_iqm", "eval_slack_steps", "eval_terminated", "train_return_mean",
                 "eval_score"]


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


def selection_score(cost: np.ndarray, reference: np.ndarray, tasks: list[str],
                    kind: str | None = "mean") -> float:
    """The config's ``selection_score`` of the per-task ratios mean cost / mean reference
    cost: ``mean`` (or None) Σ_task (n_task / n) · ratio, each task counting by its share of
    the episodes, not by the size of its costs; ``worst`` the largest ratio; ``geomean``
    their geometric mean."""
    ratios = task_ratios(cost, reference, tasks)
    if kind == "worst":
        return max(ratios.values())
    if kind == "geomean":
        return float(np.exp(np.mean(np.log(list(ratios.values())))))
    names = np.array(tasks)
    return float(sum(np.mean(names == t) * r for t, r in ratios.items()))


def task_hold_gains(episodes: list[Any], tasks: list[str], dt: float) -> dict[str, float]:
    """Per task with holds: the mean over its episodes of the hold gain (held angle /
    target, :func:`~tendon_gym.metrics.hold_metrics`; ``dt`` the control period, s), as the
    evaluation tables give it; tasks without a held target (the sine) are left out."""
    gains: dict[str, list[float]] = {}
    for ep, task in zip(episodes, tasks, strict=True):
        g = hold_metrics(ep.theta, ep.reference, dt)["hold_gain"]
        if np.isfinite(g):
            gains.setdefault(task, []).append(g)
    return {t: float(np.mean(v)) for t, v in gains.items()}


class EvalCheckpointCallback(BaseCallback):
    """Periodic deterministic evaluation on ``eval_episodes`` held-out seeds (the learning
    curve and the best model, by lowest ``eval_score``: the mean cost, or with a
    ``selection_mix`` the :func:`selection_score` against the ``selection_reference``
    controller run once on the same episodes) and checkpoints by decisions and by wall
    time. Checkpoints are taken at the start of a rollout (after SB3's update, before
    the next collection), where the run's whole state is known (:mod:`.resume`); a stop
    asked for with :meth:`request_stop` comes there too, after a checkpoint. A resumed run
    keeps its best score, so resume with the ``selection_mix`` it started with. With a
    ``selection_hold_gain`` k the curve gets a ``hold_gain`` column (the lowest over the
    selection tasks with holds) and a model below k is best only while none reaches it
    (:func:`best_key`).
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
        self.least_hold = spec.config.get("selection_hold_gain")
        self.best: tuple[bool, float] = (True, np.inf)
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
            self.best = min(best_key(float(r["eval_score"]),
                                     float(r.get("hold_gain") or "nan"), self.least_hold)
                            for r in rows)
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
        from tendon_gym.agents.common.stats import iqm

        eps = run_episodes(self.eval_env, policy, self.seeds)
        cost = np.array([e.total_cost for e in eps])
        ratios = ({} if self.reference is None
                  else task_ratios(cost, self.reference, self.tasks))
        if self.reference is None:
            score = float(cost.mean())
        else:
            score = selection_score(cost, self.reference, self.tasks,
                                    self.spec.config.get("selection_score"))
        holds = task_hold_gains(eps, self.tasks, self.eval_env.configs[0].sim.dt)
        return {"mean": float(cost.mean()), "score": score, "ratios": ratios,
                "hold_gain": min(holds.values()) if holds else float("nan"),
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
        gated = self.least_hold is not None
        if not self.curve_path.exists():
            atomic_write_text(self.curve_path, ",".join(
                CURVE_COLUMNS + [f"ratio_{t}" for t in ratios]
                + (["hold_gain"] if gated else [])) + "\n")
        with open(self.curve_path, "a", newline="") as fh:
            csv.writer(fh).writerow([self.num_timesteps, self.num_timesteps * self.spec.repeat,
                                     round(self.wall_offset + time.time() - self.t0, 2),
                                     r["mean"], r["sem"], r["iqm"], r["slack"],
                                     r["terminated"], train, r["score"], *ratios.values(),
                                     *([r["hold_gain"]] if gated else [])])
        key = best_key(r["score"], r["hold_gain"], self.least_hold)
        improved = key < self.best
        if improved:
            self.best = key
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
    """'120000/3000000 decisions (600000 env steps)', of the budget as it is trained
    (whole rollouts: :meth:`~tendon_gym.agents.learning.recipes.RunSpec.whole_budget`)."""
    total = spec.whole_budget()
    done = min(decisions, total)
    steps = f" ({done * spec.repeat} env steps)" if spec.repeat > 1 else ""
    return f"{done:>{len(str(total))}}/{total} decisions{steps}"


def ratio_text(r: dict[str, Any]) -> str:
    ratios = r["ratios"]
    text = (", ".join(f"{t} {v:.2f}x" for t, v in ratios.items()) if ratios
            else f"mean cost {r['mean']:.1f}")
    return text + (f", hold gain {r['hold_gain']:.3f}" if np.isfinite(r["hold_gain"]) else "")
