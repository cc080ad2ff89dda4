"""TendonArm-v2: the moves task, the reference preview, and what holding short is worth."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from tendon_gym.agents.common.rollout import run_episodes
from tendon_gym.agents.controllers.baseline import BaselineController, ScaledReference
from tendon_gym.agents.controllers.lqr import LQRController

from tendon_gym.core.config import EnvConfig, move_limits
from tendon_gym.core.layout import N_OBS, O_REF, O_REF_RATE
from tendon_gym.core.params import MOVE_PEAKS, TaskParams
from tendon_gym.env import DEFAULT_HORIZON
from tendon_gym.vector import TendonArmVectorEnv

from .conftest import hold, make_env

DT = 0.002


def references(task: dict, seed: int, steps: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Observed reference and its rate over ``steps`` steps of holding still."""
    env = make_env(task=task)
    obs, _ = env.reset(seed=seed)
    a = np.full(2, hold(env), dtype=np.float32)
    ref, rate = [obs[O_REF]], [obs[O_REF_RATE]]
    for _ in range(steps):
        obs, *_ = env.step(a)
        ref.append(obs[O_REF])
        rate.append(obs[O_REF_RATE])
    return np.array(ref, dtype=np.float64), np.array(rate, dtype=np.float64)


@pytest.mark.parametrize("profile", ["minjerk", "trapezoid"])
def test_moves_stay_within_the_speed_and_acceleration_limits(profile):
    tk = TaskParams(kind="moves", move_profile=profile)
    for seed in range(4):
        ref, rate = references({"kind": "moves", "move_profile": profile}, seed)
        assert np.max(np.abs(ref)) <= tk.target_range + 1e-6
        assert np.max(np.abs(rate)) <= tk.move_speed_max * (1 + 1e-4)
        accel = np.diff(rate) / DT
        # the trapezoid's acceleration jumps: a step straddling a jump sees part of it
        assert np.max(np.abs(accel)) <= tk.move_accel_max * 1.02
        # the rate is the reference's derivative (central differences, O(dt²))
        central = (ref[2:] - ref[:-2]) / (2 * DT)
        tol = 0.02 if profile == "minjerk" else 0.1
        assert np.max(np.abs(central - rate[1:-1])) < tol
        # the joint is asked to move, then to hold: some steps still, some moving
        still = np.abs(rate) < 1e-9
        assert 0.2 < still.mean() < 0.9


def test_moves_are_as_fast_as_the_limits_allow_for_long_moves():
    """A long move takes the time its speed or acceleration limit sets, not less: its
    peak speed reaches the speed limit when that limit binds."""
    tk = TaskParams(kind="moves")
    c_v, c_a = MOVE_PEAKS["minjerk"]
    reached = 0.0
    for seed in range(6):
        _, rate = references({"kind": "moves"}, seed)
        reached = max(reached, float(np.max(np.abs(rate))))
    # 120° moves need T = c_v D / v_max > T from the acceleration limit: speed-bound
    assert c_v * math.radians(120) / tk.move_speed_max > math.sqrt(
        c_a * math.radians(120) / tk.move_accel_max)
    assert reached > 0.95 * tk.move_speed_max


def test_plant_limits_bound_the_move_limits():
    speed, accel = move_limits(EnvConfig())
    assert speed == pytest.approx(24.0 / 2.25 / (0.020 / 0.015))
    assert 100 < accel < 200
    with pytest.raises(ValueError, match="move_speed_max"):
        EnvConfig(task=TaskParams(kind="moves", move_speed_max=9.0))
    with pytest.raises(ValueError, match="move_accel_max"):
        EnvConfig(task=TaskParams(kind="moves", move_accel_max=500.0))


@pytest.mark.parametrize("bad, match", [
    ({"kind": "random_steps", "preview_points": 3}, "random_steps"),
    ({"kind": "moves", "preview_points": 11}, "preview_points"),
    ({"kind": "moves", "preview_points": 10, "preview_spacing": 0.06}, "move_time_min"),
    ({"kind": "moves", "move_time_min": 0.5, "move_time_max": 0.4}, "move_time_max"),
    ({"kind": "moves", "move_profile": "bang-bang"}, "move_profile"),
    ({"kind": "moves", "move_speed_max": -1.0}, "move_speed_max"),
])
def test_bad_task_fields_raise_naming_the_field(bad, match):
    with pytest.raises(ValueError, match=match):
        make_env(task=bad)


@pytest.mark.parametrize("kind", ["moves", "step", "sine", "chirp"])
def test_preview_points_are_the_reference_ahead(kind):
    task = {"kind": kind, "preview_points": 4, "preview_spacing": 0.01}
    env = make_env(task=task)
    assert env.observation_space.shape == (N_OBS + 4,)
    assert env.observation_names[-1] == "reference_preview_4"
    obs, _ = env.reset(seed=3)
    a = np.full(2, hold(env), dtype=np.float32)
    seen = [obs]
    for _ in range(400):
        seen.append(env.step(a)[0])
    seen = np.array(seen, dtype=np.float64)
    for k in range(1, 5):  # point k at step t is the reference at step t + 5k
        ahead = seen[5 * k:, O_REF]
        np.testing.assert_allclose(seen[:len(ahead), N_OBS + k - 1], ahead, atol=1e-6)


def test_preview_does_not_change_the_rest_of_the_episode():
    plain, prev = make_env(task="moves"), make_env(task={"kind": "moves", "preview_points": 5})
    a = np.array([0.2, 0.1], dtype=np.float32)
    o1, _ = plain.reset(seed=9)
    o2, _ = prev.reset(seed=9)
    for _ in range(300):
        o1, r1, *_ = plain.step(a)
        o2, r2, *_ = prev.step(a)
        assert np.array_equal(o1, o2[:N_OBS]) and r1 == r2


def test_vector_env_with_preview_matches_single_envs_bit_for_bit():
    task = {"kind": "moves", "preview_points": 3}
    venv = TendonArmVectorEnv(num_envs=3, task=task, max_episode_steps=2000)
    obs, _ = venv.reset(seed=[5, 6, 7])
    singles = [make_env(task=task) for _ in range(3)]
    firsts = [e.reset(seed=s)[0] for e, s in zip(singles, [5, 6, 7], strict=True)]
    assert np.array_equal(obs, np.array(firsts))
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = rng.uniform(0.0, 0.3, (3, 2)).astype(np.float32)
        obs, *_ = venv.step(a)
        one = np.array([e.step(a[i])[0] for i, e in enumerate(singles)])
        assert np.array_equal(obs, one)


def test_v2_ids_are_the_new_defaults_and_pass_the_checkers():
    env = gym.make("TendonArm-v2")
    assert env.unwrapped.config.task.kind == "moves"
    assert env.spec.max_episode_steps == DEFAULT_HORIZON["moves"]
    for env_id, kind in [("TendonArmStep-v2", "step"), ("TendonArmSine-v2", "sine"),
                         ("TendonArmChirp-v2", "chirp")]:
        assert gym.make(env_id).unwrapped.config.task.kind == kind
    env = gym.make("TendonArm-v2", task={"kind": "moves", "preview_points": 5})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)


def _costs(task: dict, policy_of, seeds: list[int]) -> np.ndarray:
    venv = TendonArmVectorEnv(num_envs=len(seeds), task=task,
                              max_episode_steps=DEFAULT_HORIZON[task["kind"]])
    return np.array([e.total_cost for e in run_episodes(venv, policy_of(venv), seeds)])


def test_holding_targets_short_does_not_pay_on_the_v2_default_task():
    """The design rule of TendonArm-v2: the paper's controller fed 0.9 × the reference
    costs more than fed the reference (on v1's random steps it cost 0.95x)."""
    seeds = list(range(1000, 1012))
    plain = _costs({"kind": "moves"}, lambda v: BaselineController(v), seeds)
    short = _costs({"kind": "moves"},
                   lambda v: ScaledReference(BaselineController(v), 0.9), seeds)
    assert short.mean() > 1.1 * plain.mean()
    assert np.mean(short > plain) > 0.7


@pytest.mark.parametrize("kind", ["moves", "step"])
def test_the_lqr_uses_the_preview(kind):
    """With the reference 0.1 s ahead the LQR's feedforward starts moves early: it costs
    less than without (the step: the LQR moves before the step comes)."""
    seeds = list(range(1000, 1004))
    plain = _costs({"kind": kind}, lambda v: LQRController(v), seeds)
    ahead = _costs({"kind": kind, "preview_points": 5}, lambda v: LQRController(v), seeds)
    assert ahead.mean() < 0.5 * plain.mean()
