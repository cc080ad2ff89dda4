"""Residual RL on top of an analytic controller.

The applied action is ``clip(base(obs) + scale · policy(obs), -1, 1)``: the policy learns
a correction to the base controller's normalised voltages. The base (``sensing``) is the
paper's controller with colocated or non-colocated sensing, or ``lqr``, the LQR with its
Kalman filter on the sensors (:mod:`agents.lqr`).
:class:`ResidualVecEnv` does this inside training (SB3 sees only the residual action);
:class:`ResidualPolicy` does the same at evaluation from a trained model.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from agents.baseline import BaselineController

#: the base controllers a residual can sit on
BASES = ("colocated", "noncolocated", "lqr")


def base_controller(env: Any, sensing: str) -> Any:
    """The base controller of a residual policy: the paper's controller with ``sensing``
    (colocated / noncolocated), or the sensor-based LQR for ``lqr``."""
    if sensing == "lqr":
        from agents.lqr import LQRController

        return LQRController(env, state="sensors")
    return BaselineController(env, sensing=sensing)


def combine(base: np.ndarray, residual: np.ndarray, scale: float) -> np.ndarray:
    """The applied action: baseline + scale × residual, clipped to [-1, 1]."""
    return np.clip(base + scale * np.asarray(residual, dtype=np.float32), -1.0, 1.0).astype(
        np.float32)


class ResidualVecEnv(VecEnvWrapper):
    """Adds the baseline controller's action to the (scaled) agent action."""

    def __init__(self, venv: VecEnv, sensing: str = "colocated", scale: float = 0.3) -> None:
        super().__init__(venv)
        self.controller = base_controller(venv, sensing)
        self.scale = float(scale)
        self._obs: np.ndarray | None = None
        self._state: np.ndarray | None = None
        self._start = np.ones(venv.num_envs, dtype=bool)

    def reset(self) -> np.ndarray:
        self._obs = self.venv.reset()
        self._state = None
        self._start[:] = True
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        assert self._obs is not None, "reset first"
        base, self._state = self.controller.predict(self._obs, state=self._state,
                                                    episode_start=self._start)
        self._start[:] = False
        self.venv.step_async(combine(base, actions, self.scale))

    def step_wait(self) -> Any:
        obs, rew, dones, infos = self.venv.step_wait()
        self._obs = obs
        self._start = dones.copy()
        return obs, rew, dones, infos


class ResidualPolicy:
    """A trained residual model + the baseline, with an SB3-style ``predict``."""

    def __init__(self, model: Any, controller: Any, scale: float) -> None:
        self.model = model
        self.controller = controller
        self.scale = float(scale)

    def reset(self) -> None:
        self.controller.reset()
        if hasattr(self.model, "reset"):
            self.model.reset()

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        base, cstate = self.controller.predict(observation, state=state,
                                               episode_start=episode_start)
        res, _ = self.model.predict(observation, episode_start=episode_start,
                                    deterministic=deterministic)
        return combine(base, res, self.scale), cstate
