"""The CAPS-style smoothness term (agents/learning/smoothness.py): its config, its pairs of
consecutive observations, its value, and that it calms a policy's mean action."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from tendon_gym.agents.learning.recipes import RunSpec, default_config, merge, validate_config
from tendon_gym.agents.learning.smoothness import (
    Smoothness,
    SmoothPPO,
    SmoothRolloutBuffer,
    SmoothSAC,
)


@pytest.mark.parametrize(("value", "message"), [
    ({"temporl": 1.0}, "config key 'smoothness'"),
    ({"temporal": -1.0}, "smoothness.temporal"),
    ({"temporal": True}, "smoothness.temporal"),
    ({"spatial": 1.0}, "smoothness.sigma"),
    (3.0, "config key 'smoothness'"),
])
def test_smoothness_config_errors_name_the_field(value, message):
    with pytest.raises(ValueError, match=message):
        validate_config({**default_config("ppo"), "smoothness": value}, "ppo")
    validate_config({**default_config("ppo"), "smoothness": {"temporal": 1.0}}, "ppo")


def test_rollout_minibatches_carry_the_successor_in_the_same_episode():
    n_steps, n_envs = 6, 3
    buf = SmoothRolloutBuffer(n_steps, spaces.Box(-1e3, 1e3, (1,)), spaces.Box(-1, 1, (2,)),
                              n_envs=n_envs)
    starts = np.zeros((n_steps, n_envs))
    starts[0] = 1
    starts[3, 1] = 1  # env 1 restarts at t = 3
    for t in range(n_steps):
        obs = np.array([[100.0 * t + e] for e in range(n_envs)], np.float32)
        buf.add(obs, np.zeros((n_envs, 2)), np.zeros(n_envs), starts[t],
                th.zeros(n_envs), th.zeros(n_envs))
    buf.compute_returns_and_advantage(th.zeros(n_envs), np.zeros(n_envs))
    data = next(buf.get(None))
    o = data.observations[:, 0].numpy()
    nxt = data.next_observations[:, 0].numpy()
    valid = data.next_valid.numpy()
    assert len(o) == n_steps * n_envs
    for oi, ni, vi in zip(o, nxt, valid, strict=True):
        t, e = int(oi) // 100, int(oi) % 100
        expected = t < n_steps - 1 and starts[t + 1, e] == 0
        assert bool(vi) == expected, (t, e)
        if expected:
            assert ni == oi + 100.0
    assert valid.sum() == n_envs * (n_steps - 1) - 1


def test_the_loss_is_the_weighted_mean_action_change():
    obs = th.tensor([[0.0], [1.0], [3.0]])
    nxt = th.tensor([[1.0], [3.0], [9.0]])
    valid = th.tensor([True, True, False])

    def mu(o: th.Tensor) -> th.Tensor:  # both motors 0.1 × o, clamped to ±1 by the loss
        return 0.1 * o.repeat(1, 2)

    loss = Smoothness(temporal=2.0).loss(mu, obs, nxt, valid)
    assert loss.item() == pytest.approx(2.0 * (0.1 + 0.2) / 2)  # the invalid pair is out
    # a saturated output does not move the voltage: 0.9 -> 1.0 counts 0.1, not 0.9
    sat = Smoothness(temporal=1.0).loss(mu, th.tensor([[9.0]]), th.tensor([[18.0]]),
                                        th.tensor([True]))
    assert sat.item() == pytest.approx(0.1)
    const = Smoothness(spatial=1.0, sigma=0.5).loss(lambda o: th.zeros(len(o), 2), obs)
    assert const.item() == 0.0
    lin = Smoothness(spatial=1.0, sigma=0.5).loss(mu, th.zeros(20000, 1))
    assert lin.item() == pytest.approx(0.1 * 0.5 * np.sqrt(2 / np.pi), rel=0.03)  # E|N(0,σ)|


def _mean_action_change(model: SmoothPPO) -> float:
    """Mean |μ(o_{t+1}) − μ(o_t)| (clamped to the bounds) over the consecutive pairs of
    the model's last rollout: the on-policy states the term acts on."""
    data = next(model.rollout_buffer.get(None))
    with th.no_grad():
        a = th.clamp(model._mean_action(data.observations), -1, 1)
        b = th.clamp(model._mean_action(data.next_observations), -1, 1)
    return float((b - a).abs().mean(dim=1)[data.next_valid].mean())


def test_smooth_ppo_calms_the_mean_action_that_plain_ppo_leaves():
    """Three updates from the same jumpy initial policy: with a large temporal weight the
    mean action's step-to-step change falls far below plain PPO's."""
    import gymnasium as gym

    import tendon_gym  # noqa: F401

    changes = {}
    for weight in (0.0, 20.0):
        env = gym.make("TendonArmStep-v1", max_episode_steps=200)
        model = SmoothPPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=4,
                          learning_rate=1e-3, seed=0, device="cpu",
                          smoothness={"temporal": weight})
        with th.no_grad():
            model.policy.action_net.weight.mul_(300.0)  # a jumpy starting point
        model.learn(768)
        changes[weight] = _mean_action_change(model)
        env.close()
    assert changes[0.0] > 0.03  # plain PPO keeps it jumpy
    assert changes[20.0] < 0.3 * changes[0.0], changes


def test_sac_successors_are_the_next_stored_step_of_the_same_env():
    import gymnasium as gym

    import tendon_gym  # noqa: F401

    env = gym.make("TendonArmStep-v1", max_episode_steps=50)
    model = SmoothSAC("MlpPolicy", env, learning_starts=10_000, buffer_size=1000, seed=0,
                      device="cpu", smoothness={"temporal": 1.0})
    model.learn(240)  # four and a bit episodes, no gradient step
    obs, nxt, valid = model._successors(512)
    buf = model.replay_buffer
    stored = {tuple(np.round(o, 5)): i for i, o in enumerate(buf.observations[:buf.pos, 0])}
    v = valid.numpy()
    assert 0 < (~v).sum() < 0.1 * len(v)  # the episode ends and the newest step
    for o, n, ok in zip(obs.numpy(), nxt.numpy(), v, strict=True):
        i = stored[tuple(np.round(o, 5))]
        assert ok == (not buf.dones[i, 0] and i + 1 < buf.pos)
        if ok:  # SB3's own record of the transition's next observation
            np.testing.assert_allclose(n, buf.next_observations[i, 0], rtol=1e-6)
    env.close()


def test_a_smooth_run_trains_resumes_and_loads_as_plain_ppo(tmp_path):
    from stable_baselines3 import PPO
    from tendon_gym.agents.learning.envs import make_train_env
    from tendon_gym.agents.learning.models import build_model
    from tendon_gym.agents.learning.policies import load_policy
    from tendon_gym.agents.learning.training import train

    from tendon_gym.vector import TendonArmVectorEnv

    cfg = merge(default_config("ppo"), {
        "eval_freq": 512, "checkpoint_freq": 512, "eval_episodes": 1, "task_mix": None,
        "task_weights": None, "selection_mix": None, "selection_score": None, "smoothness": None,
        "hyperparameters": {"n_steps": 256, "batch_size": 256, "n_epochs": 1}})
    plain = RunSpec(algo="ppo", env_id="TendonArmStep-v1", decisions=512, n_envs=2,
                    out=tmp_path / "ppo", config=cfg, progress=False)
    train(plain)
    smooth = RunSpec(**{**plain.__dict__, "decisions": 1024,
                        "config": {**cfg, "smoothness": {"temporal": 0.5}}})
    venv = make_train_env(smooth)
    model, done, _ = build_model(smooth, venv, resume=True)  # a plain checkpoint, resumed
    assert isinstance(model, SmoothPPO) and model.smoothness == {"temporal": 0.5}
    assert isinstance(model.rollout_buffer, SmoothRolloutBuffer) and done == 512
    venv.close()
    train(smooth, resume=True)
    assert isinstance(PPO.load(tmp_path / "ppo" / "model.zip", device="cpu"), PPO)
    env = TendonArmVectorEnv(num_envs=2, task="step")
    policy = load_policy(str(tmp_path / "ppo"), env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == (2, 2) and np.isfinite(action).all()
    env.close()


@pytest.mark.parametrize(("change", "message"), [
    ({"update_precision": "fp16"}, "update_precision"),
    ({"update_precision": True}, "update_precision"),
])
def test_update_precision_errors_name_the_field(change, message):
    with pytest.raises(ValueError, match=message):
        validate_config({**default_config("ppo"), **change}, "ppo")
    with pytest.raises(ValueError, match="ppo only"):
        validate_config({**default_config("sac"), "update_precision": "bf16"}, "sac")
    validate_config({**default_config("ppo"), "update_precision": "bf16"}, "ppo")


def test_a_bf16_update_is_float32_to_within_bfloat16_and_repeats_bit_for_bit():
    """``update_precision: bf16``: on one rollout the update's log-probabilities and values
    differ from float32's (so bfloat16 runs) by less than bfloat16's rounding warrants, and
    two runs of one seed end with the same parameters, bit for bit."""
    import gymnasium as gym

    import tendon_gym  # noqa: F401

    def run(precision):
        env = gym.make("TendonArmStep-v1", max_episode_steps=200)
        model = SmoothPPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=2,
                          seed=0, device="cpu", smoothness={"temporal": 0.2},
                          update_precision=precision)
        model.learn(512)  # one rollout and its update
        data = next(model.rollout_buffer.get(None))
        with th.no_grad():
            out = model._evaluate(data.observations, data.actions)
            model.update_precision = None
            ref = model._evaluate(data.observations, data.actions)
        env.close()
        return out, ref, th.cat([p.detach().flatten() for p in model.policy.parameters()])

    (v, lp, _, mu), (v0, lp0, _, mu0), params = run("bf16")
    assert 0 < (lp - lp0).abs().max() < 0.05 and 0 < (mu - mu0).abs().max() < 0.02
    assert (v - v0).abs().max() < 0.05 * (1 + v0.abs().max())
    assert th.equal(params, run("bf16")[2])
    assert not th.equal(params, run(None)[2])
