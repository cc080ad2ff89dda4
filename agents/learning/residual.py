"""Residual RL on top of an analytic controller.

The policy learns a correction to a base controller, entering at one of two places
(config key ``residual_at``):

- ``voltage``: the applied action is ``clip(base(obs) + scale · policy(obs), -1, 1)``, a
  correction to the base controller's normalised voltages (``scale``: a fraction of full
  voltage);
- ``tension``: the correction ``scale · safe_tension · policy(obs)`` (N) shifts the
  paper's controller's tension set-points F_f*, F_e*, so that its tension loops carry it
  out. (Its loops treat a voltage correction as a disturbance: their integrators undo a
  held one within about 1/K_I ≈ 0.03 s.)

The base (``sensing``) is the paper's controller with colocated or non-colocated sensing,
or (``voltage`` only) ``lqr``, the LQR with its Kalman filter on the sensors
(:mod:`tendon_gym.agents.controllers.lqr`).
:class:`ResidualVecEnv` does this inside training (SB3 sees only the residual action);
:class:`ResidualPolicy` does the same at evaluation from a trained model.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from tendon_gym.agents.controllers.baseline import BaselineController

#: the base controllers a residual can sit on: the paper's controller by its sensing, in
#: the paper's form or (``tracking-``) the tracking form, or the LQR
BASES = ("colocated", "noncolocated", "tracking-colocated", "tracking-noncolocated", "lqr")
#: where the correction enters (see the module docstring)
RESIDUAL_AT = ("voltage", "tension")


def check_residual_at(at: str, sensing: str) -> str:
    """A valid ``residual_at`` for the base ``sensing``, else ``ValueError``."""
    if at not in RESIDUAL_AT:
        raise ValueError(f"config key 'residual_at' must be one of {RESIDUAL_AT}, got {at!r}")
    if at == "tension" and sensing == "lqr":
        raise ValueError("residual_at: tension needs the paper's controller as the base "
                         "(sensing colocated or noncolocated); the LQR has no tension "
                         "set-points")
    return at


def base_controller(env: Any, sensing: str) -> Any:
    """The base controller of a residual policy: the paper's controller with ``sensing``
    (colocated / noncolocated), or the sensor-based LQR for ``lqr``."""
    if sensing == "lqr":
        from tendon_gym.agents.controllers.lqr import LQRController

        return LQRController(env, state="sensors")
    if sensing.startswith("tracking-"):
        return BaselineController(env, sensing=sensing[len("tracking-"):], form="tracking")
    return BaselineController(env, sensing=sensing)


def combine(base: np.ndarray, residual: np.ndarray, scale: float) -> np.ndarray:
    """The applied action: baseline + scale × residual, clipped to [-1, 1]."""
    return np.clip(base + scale * np.asarray(residual, dtype=np.float32), -1.0, 1.0).astype(
        np.float32)


class Residual:
    """A base controller plus a correction (``at``, ``scale``: see the module docstring),
    with SB3's ``predict`` signature and the correction as an extra argument."""

    def __init__(self, controller: Any, scale: float, at: str = "voltage") -> None:
        self.controller = controller
        self.scale = float(scale)
        self.at = at
        cfg = getattr(controller, "config", None)
        self.newtons = (self.scale * cfg.tendon.safe_tension) if at == "tension" else 0.0

    def reset(self) -> None:
        self.controller.reset()

    def act(self, obs: np.ndarray, correction: np.ndarray, state: Any = None,
            episode_start: Any = None) -> tuple[np.ndarray, Any]:
        """(applied action, the base's state) for the policy's ``correction``."""
        if self.at == "tension":
            corr = np.clip(np.asarray(correction, dtype=np.float64), -1.0, 1.0)
            a, st = self.controller.predict(obs, state=state, episode_start=episode_start,
                                            tension_offset=self.newtons * corr)
            return np.asarray(a, dtype=np.float32), st
        base, st = self.controller.predict(obs, state=state, episode_start=episode_start)
        return combine(base, correction, self.scale), st


class ResidualVecEnv(VecEnvWrapper):
    """Applies the agent's action as a correction to the base controller."""

    def __init__(self, venv: VecEnv, sensing: str = "colocated", scale: float = 0.3,
                 at: str = "voltage") -> None:
        super().__init__(venv)
        self.residual = Residual(base_controller(venv, sensing), scale,
                                 check_residual_at(at, sensing))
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
        applied, self._state = self.residual.act(self._obs, actions, self._state, self._start)
        self._start[:] = False
        self.venv.step_async(applied)

    def step_wait(self) -> Any:
        obs, rew, dones, infos = self.venv.step_wait()
        self._obs = obs
        self._start = dones.copy()
        return obs, rew, dones, infos


class ResidualPolicy:
    """A trained residual model + its base controller, with an SB3-style ``predict``."""

    def __init__(self, model: Any, controller: Any, scale: float, at: str = "voltage") -> None:
        self.model = model
        self.residual = Residual(controller, scale, at)

    def reset(self) -> None:
        self.residual.reset()
        if hasattr(self.model, "reset"):
            self.model.reset()

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        res, _ = self.model.predict(observation, episode_start=episode_start,
                                    deterministic=deterministic)
        return self.residual.act(observation, res, state, episode_start)
