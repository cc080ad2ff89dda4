"""Observation features a learned policy may add to the sensor readings
(config key ``obs_features``):

- ``error`` appends the tracking error seen by the sensors, θ_ref − θ_pot (rad), and its
  rate θ̇_ref − θ̇_pot (rad/s), so the network need not learn to subtract two differently
  normalised inputs;
- ``error_integral`` appends those two and a leaky integral of the sensed error,
  I_t = e^(−dt/τ) I_{t−1} + e_t dt (rad·s, τ = :data:`INTEGRAL_TAU`; 0 before an
  episode's first step), the integral state a PI or LQI controller uses to remove a
  steady-state offset (a constant error e settles at I = τ e).

The features are a function of the observations of the episode so far: the training
wrapper and the evaluation policy apply the same :class:`Features`, before the
observation normalisation. (Features that hid the absolute angles or fed the
reference's acceleration were tried and removed: the research log, §15-§19.)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from tendon_gym.core.layout import O_POT, O_POT_RATE, O_REF, O_REF_RATE

#: the feature sets a config may name, and whether each appends the error's integral
KINDS: dict[str, bool] = {"error": False, "error_integral": True}
FEATURES = tuple(KINDS)
#: time constant of the error integral's leak (s): long against a transient (≈ 0.2 s),
#: short against an episode (1-10 s), so an old error does not wind it up for long
INTEGRAL_TAU = 1.0


def error_features(obs: np.ndarray) -> np.ndarray:
    """``obs`` (…, 12) with θ_ref − θ_pot and θ̇_ref − θ̇_pot appended: (…, 14) float32."""
    obs = np.asarray(obs, dtype=np.float32)
    extra = np.stack([obs[..., O_REF] - obs[..., O_POT],
                      obs[..., O_REF_RATE] - obs[..., O_POT_RATE]], axis=-1)
    return np.concatenate([obs, extra], axis=-1)


def feature_space(space: spaces.Box, kind: str, dt: float) -> spaces.Box:
    """The observation space with the features ``kind`` (bounds: the sums of the bounds;
    the integral's: τ × the error's; ``dt`` the time between observations, s)."""
    hi = space.high.astype(np.float32)
    err = np.array([hi[O_REF] + hi[O_POT], hi[O_REF_RATE] + hi[O_POT_RATE]], np.float32)
    high = np.concatenate([hi, err])
    if KINDS[kind]:
        high = np.append(high, np.float32(INTEGRAL_TAU * err[0]))
    return spaces.Box(-high, high, dtype=np.float32)


class Features:
    """The features ``kind`` of a batch of envs, with each env's error integral (set to 0
    at an episode start). ``dt``: the time between observations (s)."""

    def __init__(self, kind: str, dt: float) -> None:
        if kind not in FEATURES:
            raise ValueError(f"obs_features must be one of {FEATURES}, got {kind!r}")
        self.kind = kind
        self.integral = KINDS[kind]
        self.dt = float(dt)
        self.decay = math.exp(-self.dt / INTEGRAL_TAU)
        self.state: np.ndarray | None = None

    def _step(self, obs: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The error integral after ``obs`` and the filter state, from ``state``."""
        err = (obs[..., O_REF] - obs[..., O_POT]).astype(np.float64)
        integral = self.decay * state + self.dt * err
        return integral.astype(np.float32), integral

    def __call__(self, obs: np.ndarray, start: Any = None) -> np.ndarray:
        """Features of the step's observations ``obs`` (n, 12) or (12,); ``start``: which
        envs begin an episode with this observation (all, the first time)."""
        obs = np.asarray(obs, dtype=np.float32)
        base = error_features(obs)
        if not self.integral:
            return base
        rows = np.atleast_2d(obs)
        if self.state is None or self.state.shape[0] != rows.shape[0]:
            self.state = np.zeros(rows.shape[0])
        elif start is not None:  # a new array: the VecEnv wrapper keeps the old one
            self.state = np.where(np.asarray(start, dtype=bool).reshape(rows.shape[0]),
                                  0.0, self.state)
        feature, self.state = self._step(rows, self.state)
        out = np.concatenate([np.atleast_2d(base), feature[:, None]], axis=-1)
        return out[0] if obs.ndim == 1 else out

    def continued(self, obs: np.ndarray, state: float) -> np.ndarray:
        """Features of one env's final observation ``obs`` (12,), continuing from the
        filter state ``state`` that env had before the step."""
        base = error_features(obs)
        if not self.integral:
            return base
        return np.append(base, self._step(obs, np.float64(state))[0])


class FeaturesVecEnv(VecEnvWrapper):
    """Appends the :class:`Features` ``kind`` to every observation of a VecEnv (the final
    observation of a finished episode included)."""

    def __init__(self, venv: VecEnv, kind: str = "error", dt: float | None = None) -> None:
        """``dt``: the time between the observations it sees (s; default the env's control
        period, longer under an action repeat)."""
        dt = venv.get_attr("config")[0].sim.dt if dt is None else float(dt)
        super().__init__(venv, observation_space=feature_space(venv.observation_space, kind,
                                                               dt))
        self.features = Features(kind, dt)

    def reset(self) -> np.ndarray:
        self.features.state = None
        return self.features(self.venv.reset())

    def step_wait(self) -> Any:
        obs, rew, done, infos = self.venv.step_wait()
        before = self.features.state  # (None for a stateless kind; rebound, not mutated)
        out = self.features(obs, start=done)  # a finished env's obs begins its next episode
        for i, info in enumerate(infos):  # SB3 keeps the final observation here
            if "terminal_observation" in info:
                info["terminal_observation"] = self.features.continued(
                    info["terminal_observation"], 0.0 if before is None else before[i])
        return out, rew, done, infos
