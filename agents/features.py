"""Observation features a learned policy may add to the sensor readings
(config key ``obs_features``): ``error`` appends the tracking error seen by the sensors,
θ_ref − θ_pot (rad) and its rate θ̇_ref − θ̇_pot (rad/s), so the network need not learn
to subtract two differently normalised inputs. The features are a fixed function of the
observation: the training wrapper and the evaluation policy apply the same function,
before the observation normalisation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from tendon_gym.layout import O_POT, O_POT_RATE, O_REF, O_REF_RATE

#: the feature sets a config may name
FEATURES = ("error",)


def error_features(obs: np.ndarray) -> np.ndarray:
    """``obs`` (…, 12) with θ_ref − θ_pot and θ̇_ref − θ̇_pot appended: (…, 14) float32."""
    obs = np.asarray(obs, dtype=np.float32)
    extra = np.stack([obs[..., O_REF] - obs[..., O_POT],
                      obs[..., O_REF_RATE] - obs[..., O_POT_RATE]], axis=-1)
    return np.concatenate([obs, extra], axis=-1)


def feature_space(space: spaces.Box) -> spaces.Box:
    """The observation space with the error features (bounds: the sums of the bounds)."""
    hi = space.high.astype(np.float32)
    extra = np.array([hi[O_REF] + hi[O_POT], hi[O_REF_RATE] + hi[O_POT_RATE]], np.float32)
    high = np.concatenate([hi, extra])
    return spaces.Box(-high, high, dtype=np.float32)


class ErrorFeaturesVecEnv(VecEnvWrapper):
    """Appends :func:`error_features` to every observation of a VecEnv."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv, observation_space=feature_space(venv.observation_space))

    def reset(self) -> np.ndarray:
        return error_features(self.venv.reset())

    def step_wait(self) -> Any:
        obs, rew, done, infos = self.venv.step_wait()
        for info in infos:  # SB3 keeps the final observation of a finished episode here
            if "terminal_observation" in info:
                info["terminal_observation"] = error_features(info["terminal_observation"])
        return error_features(obs), rew, done, infos
