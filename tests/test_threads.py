"""Torch's threads in a learner: the env's parallel kernel leaves them as the caller set
them (tendon_gym/core/openmp.py), and a run's gradient steps take ``update_threads``
(agents/learning/threads.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tendon_gym.agents.learning.recipes import default_config, validate_config


def test_a_parallel_env_step_leaves_torchs_threads_as_the_caller_set_them():
    from tendon_gym.vector import TendonArmVectorEnv

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        env = TendonArmVectorEnv(num_envs=256, num_threads=2)  # the parallel kernel
        env.reset(seed=0)
        for _ in range(5):
            env.step(np.zeros((256, 2), dtype=np.float32))
            assert torch.get_num_threads() == 1
        env.close()
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize("value", [0, -1, 1.5, True, "2"])
def test_update_threads_is_validated(value):
    with pytest.raises(ValueError, match="config key 'update_threads'"):
        validate_config({**default_config("ppo"), "update_threads": value}, "ppo")
    validate_config({**default_config("ppo"), "update_threads": 2}, "ppo")


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_the_gradient_steps_run_on_the_update_threads_and_collection_on_the_runs(
        algo, tmp_path):
    from tendon_gym.agents.learning.envs import make_train_env
    from tendon_gym.agents.learning.models import build_model
    from tendon_gym.agents.learning.recipes import RunSpec, base_config, merge

    cfg = merge(base_config(algo), {"update_threads": 2, "hyperparameters": (
        {"n_steps": 8, "batch_size": 16, "n_epochs": 1} if algo == "ppo" else
        {"learning_starts": 0, "batch_size": 16, "train_freq": 1, "gradient_steps": 2})})
    spec = RunSpec(algo=algo, decisions=64, n_envs=4, out=tmp_path / "run", config=cfg,
                   residual=cfg.get("residual", False), progress=False)
    venv = make_train_env(spec)
    model, _, _ = build_model(spec, venv, resume=False)
    seen: dict[str, set[int]] = {"update": set(), "collect": set()}
    optimizers = ([model.policy.optimizer] if algo == "ppo" else
                  [model.actor.optimizer, model.critic.optimizer])
    for opt in optimizers:
        step = opt.step

        def counted(*a, step=step, **k):
            seen["update"].add(torch.get_num_threads())
            return step(*a, **k)

        opt.step = counted
    name = "forward" if algo == "ppo" else "_predict"  # what collection calls
    forward = getattr(model.policy, name)

    def watched(*a, **k):
        seen["collect"].add(torch.get_num_threads())
        return forward(*a, **k)

    setattr(model.policy, name, watched)
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model.learn(64)
    finally:
        torch.set_num_threads(before)
    venv.close()
    assert seen["update"] == {2}
    assert seen["collect"] == {1}
