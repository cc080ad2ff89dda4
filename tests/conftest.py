"""Shared helpers for the tests."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import tendon_gym  # noqa: F401  (registers the envs)
from tendon_gym.env import TendonArmEnv
from tendon_gym.kernel import holding_action


def make_env(**kwargs) -> TendonArmEnv:
    """An unwrapped env (no TimeLimit) with the given overrides."""
    return TendonArmEnv(**kwargs)


def hold(env: TendonArmEnv) -> float:
    """The normalised action that holds the pretension at rest."""
    return float(holding_action(env._params[0]))


def rollout(env: gym.Env, actions: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Observations and rewards of stepping ``actions`` from ``reset(seed)``."""
    obs = [env.reset(seed=seed)[0]]
    rews = []
    for a in actions:
        o, r, term, trunc, _ = env.step(a)
        obs.append(o)
        rews.append(r)
        if term or trunc:
            obs.append(env.reset()[0])
    return np.array(obs), np.array(rews)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
