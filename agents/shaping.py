"""Training-only reward shaping (config key ``rate_shaping: k``): the training reward
becomes r − k Σ_motors |a_t − a_{t−1}|, with a the action actually applied (read from
the observation's last-action entries, so after any residual base and low-pass).

The env's own cost charges w_rate Σ Δa², which is tiny for the small, fast voltage
chatter a learned correction can settle into (|Δa| ≈ 0.01 every step costs 1e-4 a
step); the L1 term charges it in proportion. Evaluation and model selection keep the
env's own cost: this changes what is learned, never how it is scored.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from tendon_gym.layout import O_AE, O_AF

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
