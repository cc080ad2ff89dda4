"""The shipped models (agents/models, installed as tendon_gym/agents/models) load with
the current code and control the plant."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from tendon_gym.agents.policies import load_policy
from tendon_gym.agents.rollout import run_episodes

from tendon_gym.vector import TendonArmVectorEnv

MODELS = sorted(p for p in (Path(__file__).resolve().parents[1] / "agents" / "models").glob("*")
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


@pytest.mark.parametrize("run", MODELS, ids=[p.name for p in MODELS])
def test_shipped_models_beat_the_zero_policy_on_random_steps(run):
    venv = TendonArmVectorEnv(num_envs=4, task="random_steps", max_episode_steps=2000)
    seeds = [2024 + i for i in range(4)]
    trained = run_episodes(venv, load_policy(str(run), venv), seeds)
    zero = run_episodes(venv, load_policy("zero", venv), seeds)
    cost = np.mean([e.total_cost for e in trained])
    assert cost < 0.5 * np.mean([e.total_cost for e in zero])
    assert sum(e.slack.sum() for e in trained) < sum(e.slack.sum() for e in zero)
