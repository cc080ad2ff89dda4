"""The shipped models (agents/models, installed as tendon_gym/agents/models) load by name
with the current code and still beat the paper's controller."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from tendon_gym.agents.baseline import BaselineController
from tendon_gym.agents.policies import load_policy, shipped_models
from tendon_gym.agents.rollout import run_episodes

from tendon_gym.env import DEFAULT_HORIZON
from tendon_gym.vector import TendonArmVectorEnv

MODELS = shipped_models()


def test_every_shipped_family_has_three_seeds():
    families = {m.rsplit("_s", 1)[0] for m in MODELS}
    assert families and all(f"{f}_s{k}" in MODELS for f in families for k in range(3))


@pytest.mark.parametrize("name", MODELS)
def test_shipped_model_loads_by_name_and_acts_inside_the_action_space(name):
    env = gym.make("TendonArmStep-v2")
    policy = load_policy(name, env)
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        a, _ = policy.predict(obs, deterministic=True)
        assert env.action_space.contains(np.asarray(a, dtype=np.float32))
        obs, *_ = env.step(a)


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("task", ["moves", "step"])
def test_shipped_models_beat_the_papers_controller(name, task):
    seeds = [2024 + i for i in range(3)]
    venv = TendonArmVectorEnv(num_envs=3, task=task, max_episode_steps=DEFAULT_HORIZON[task])
    trained = run_episodes(venv, load_policy(name, venv), seeds)
    base = run_episodes(venv, BaselineController(venv), seeds)
    assert np.mean([e.total_cost for e in trained]) < np.mean([e.total_cost for e in base])
    assert not any(e.terminated or e.slack.any() for e in trained)
