"""The shipped models in models/ load with the current code and control the plant."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from agents.policies import load_policy
from agents.rollout import run_episode

MODELS = sorted(p for p in (Path(__file__).resolve().parents[1] / "models").glob("*")
                if (p / "model.zip").exists())


@pytest.mark.parametrize("run", MODELS, ids=[p.name for p in MODELS])
def test_shipped_model_loads_and_acts_inside_the_action_space(run):
    env = gym.make("TendonArmStep-v1")
    policy = load_policy(str(run), env)
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        a, _ = policy.predict(obs, deterministic=True)
        assert env.action_space.contains(np.asarray(a, dtype=np.float32))
        obs, *_ = env.step(a)


@pytest.mark.parametrize("run", [p for p in MODELS if p.name.startswith("ppo")],
                         ids=[p.name for p in MODELS if p.name.startswith("ppo")])
def test_shipped_ppo_models_beat_the_zero_policy_on_random_steps(run):
    env = gym.make("TendonArm-v1")
    trained = run_episode(env, load_policy(str(run), env), seed=2024)
    zero = run_episode(env, load_policy("zero", env), seed=2024)
    assert trained.ret > zero.ret and trained.slack.sum() < zero.slack.sum()
