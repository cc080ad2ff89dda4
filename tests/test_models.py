"""The shipped models (agents/models, installed as tendon_gym/agents/models) load by name
with the current code and still beat their yardstick: the residual ones the paper's
controller in tracking form, the ones from scratch the paper's controller (SAC from
scratch, short of it, the random policy)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from tendon_gym.agents.common.rollout import run_episodes
from tendon_gym.agents.evaluation.summary import family_of
from tendon_gym.agents.learning.policies import load_policy, shipped_models

MODELS = shipped_models()


def test_every_shipped_family_has_three_seeds():
    families = {family_of(m) for m in MODELS}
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


def _residual(name: str) -> bool:
    from tendon_gym.agents.evaluation.compare import residual_families

    return bool(residual_families([name], best=True))


def test_the_shipped_families_are_residual_and_from_scratch():
    kinds = {family_of(m): _residual(m) for m in MODELS}
    assert True in kinds.values() and False in kinds.values()


#: families from scratch that do not reach the paper's controller (docs/results.md says by
#: how much), held to the random policy instead, which ends its episodes at the tension limit
SHORT_OF_THE_PAPERS = {"sac": "random"}


def _yardstick(name: str) -> str:
    if _residual(name):
        return "baseline-tracking-colocated"
    return SHORT_OF_THE_PAPERS.get(family_of(name), "baseline-colocated")


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("task", ["moves", "step"])
def test_shipped_models_beat_their_yardstick_on_a_few_episodes(name, task):
    """Every shipped model on a few held-out episodes against its yardstick: a residual
    model against the paper's controller in tracking form (on the step the paper's form,
    the rate being 0), one from scratch against the paper's controller (or, for a family
    short of it, the random policy): cheaper, no slack, no termination."""
    from tendon_gym.agents.evaluation.compare import vector_env

    seeds = [2024 + i for i in range(3)]
    venv = vector_env(task, 3)
    trained = run_episodes(venv, load_policy(name, venv), seeds)
    base = run_episodes(venv, load_policy(_yardstick(name), venv), seeds)
    assert np.mean([e.total_cost for e in trained]) < np.mean([e.total_cost for e in base])
    assert not any(e.terminated or e.slack.any() for e in trained)


def test_classes_pickled_by_earlier_versions_load_from_their_new_modules():
    """A checkpoint of an earlier version names the classes at the modules they had then
    (protocol 0: the module and the name as text, as any protocol stores them)."""
    import importlib

    from tendon_gym.agents.learning import saved
    from tendon_gym.agents.learning.lowpass import LowPassVecEnv

    from tendon_gym.core.config import EnvConfig

    assert saved.loads(b"ctendon_gym.agents.lowpass\nLowPassVecEnv\n.") is LowPassVecEnv
    assert saved.loads(b"ctendon_gym.params\nEnvConfig\n.") is EnvConfig
    for old, new in saved.MOVED.items():
        importlib.import_module(new)  # every mapping leads to a module that exists
        assert old != new
