"""Training-only reward shaping. Evaluation and model selection keep the env's own
cost: these change what is learned, never how it is scored.

``rate_shaping: k``: the training reward becomes r − k Σ_motors |a_t − a_{t−1}|, with a
the action actually applied (read from the observation's last-action entries, so after
any residual base and low-pass).

The env's own cost charges w_rate Σ Δa², which is tiny for the small, fast voltage
chatter a learned correction can settle into (|Δa| ≈ 0.01 every step costs 1e-4 a
step); the L1 term charges it in proportion.

``termination_penalty: k``: a step that ends the episode early (``terminated``, not a
time-limit truncation) is rewarded r − k. Under the v1 survival form an episode that
ends forgoes rewards of C − min(c, C), which are ≈ 0 in the far-off, slack states that
lead to a termination (the cost is capped at C there), so in reward terms ending early
costs almost nothing exactly where a policy drifts towards it; k makes the edge a cliff.

``cost_reward: true``: the training reward becomes −min(c, C), the env's survival reward
C − min(c, C) without its constant C. The optimum is the same for episodes that do not
terminate (the constant adds C / (1 − γ) to every state's value), but the critic no
longer carries a value of ≈ C / (1 − γ) whose small differences are all that matters,
and the reward normalisation no longer sees the return climb from 0 to C / (1 − γ) at
every episode start. Ending early would then save the costs left, so it needs a
``termination_penalty``.

``task_weights: {task: w}``: with a ``task_mix``, every reward of an env training on
``task`` is multiplied by w (1 for the tasks not named). A 25° step episode costs about
1/25 of a random-steps one, so in an unweighted mix its cost differences are a small
part of what PPO's advantages see; w weights a task's episodes in the training objective
as ``selection_mix`` weights them in model selection.

``hold_shaping: {weight: k, after: s}``: once the reference has stayed where it is for
``s`` seconds, every decision is rewarded r − k (θ_pot − θ_ref)² (k in 1/rad², θ_pot the
potentiometer's reading in the observation); with ``cap: e_max`` (rad) the charge is
k min(e², e_max²), bounded as the cost reward is, so that ending an episode at the
tension limit cannot save an untrained policy more than the termination penalty.
The env's cost charges the rest error of a
held target as every other error, w_track e² a control period: a joint resting 1° short
of a 25° step costs 0.003 a period, about 2 % of the step episode's cost, too small a part
of PPO's advantages for the correction to learn to close it (it rests 3-5 % short; the
paper's controller and the LQR reach 0.999). The term charges that rest error alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from tendon_gym.core.layout import O_AE, O_AF, O_POT, O_REF

_LAST = [O_AF, O_AE]


class ActionRateShaping(VecEnvWrapper):
    """Subtracts ``k`` × the L1 change of the applied action from every reward."""

    def __init__(self, venv: VecEnv, k: float) -> None:
        super().__init__(venv)
        self.k = float(k)
        self.prev: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.prev = obs[:, _LAST].astype(np.float64)
        return obs

    def step_wait(self) -> Any:
        obs, rew, done, infos = self.venv.step_wait()
        assert self.prev is not None, "reset first"
        applied = obs[:, _LAST].astype(np.float64)
        for i in np.flatnonzero(done):  # this step's action is in the final observation
            applied[i] = infos[i]["terminal_observation"][_LAST]
        penalty = self.k * np.abs(applied - self.prev).sum(axis=1)
        self.prev = obs[:, _LAST].astype(np.float64)  # (a new episode's: its held action)
        return obs, (rew - penalty).astype(np.float32), done, infos


class CostReward(VecEnvWrapper):
    """Subtracts env i's survival constant ``caps[i]`` (its ``terminal_step_cost``) from
    every reward: r − C = −min(c, C)."""

    def __init__(self, venv: VecEnv, caps: np.ndarray) -> None:
        super().__init__(venv)
        self.caps = np.asarray(caps, dtype=np.float32)

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rew, done, infos = self.venv.step_wait()
        return obs, (rew - self.caps).astype(np.float32), done, infos


class TerminationPenalty(VecEnvWrapper):
    """Subtracts ``k`` from the reward of every step that terminates an episode (not one
    truncated by the time limit)."""

    def __init__(self, venv: VecEnv, k: float) -> None:
        super().__init__(venv)
        self.k = float(k)

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rew, done, infos = self.venv.step_wait()
        ended = np.array([bool(d) and not info.get("TimeLimit.truncated", False)
                          for d, info in zip(done, infos, strict=True)])
        return obs, (rew - self.k * ended).astype(np.float32), done, infos


class TaskRewardWeights(VecEnvWrapper):
    """Multiplies env i's every reward by ``weights[i]``."""

    def __init__(self, venv: VecEnv, weights: np.ndarray) -> None:
        super().__init__(venv)
        self.weights = np.asarray(weights, dtype=np.float64)
        if self.weights.shape != (venv.num_envs,):
            raise ValueError(f"task_weights: {self.weights.shape[0]} weights for "
                             f"{venv.num_envs} envs")

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rew, done, infos = self.venv.step_wait()
        return obs, (rew * self.weights).astype(np.float32), done, infos


class HoldShaping(VecEnvWrapper):
    """Subtracts ``k`` min((θ_pot − θ_ref)², cap²) from a decision's reward once the
    reference has been constant for ``after`` decisions (counted from the decision it
    last changed, or the episode's start); ``cap`` in rad (None: no bound)."""

    def __init__(self, venv: VecEnv, k: float, after: int, cap: float | None = None) -> None:
        super().__init__(venv)
        self.k, self.after = float(k), int(after)
        self.cap2 = np.inf if cap is None else float(cap) ** 2
        self.ref: np.ndarray | None = None
        self.held = np.zeros(venv.num_envs, dtype=np.int64)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.ref = obs[:, O_REF].astype(np.float64)
        self.held[:] = 0
        return obs

    def step_wait(self) -> Any:
        obs, rew, done, infos = self.venv.step_wait()
        assert self.ref is not None, "reset first"
        last = obs.astype(np.float64)
        for i in np.flatnonzero(done):  # this step's end is in the final observation
            last[i] = infos[i]["terminal_observation"]
        ref = last[:, O_REF]
        self.held = np.where(ref == self.ref, self.held + 1, 0)
        err = last[:, O_POT] - ref
        penalty = np.where(self.held >= self.after, self.k * np.minimum(err**2, self.cap2), 0.0)
        self.ref = obs[:, O_REF].astype(np.float64)  # (a new episode's: its first)
        self.held[done] = 0
        return obs, (rew - penalty).astype(np.float32), done, infos
