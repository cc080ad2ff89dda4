"""The Gymnasium API: checkers, determinism, spaces, bad input, info, termination."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from tendon_gym.core.params import TASK_KINDS, SensorParams
from tendon_gym.env import DEFAULT_HORIZON

from .conftest import hold, make_env, rollout

INFO_KEYS = {"joint_angle", "reference", "tension_flexor", "tension_extensor", "slack",
             "reward_terms", "cost"}


@pytest.mark.parametrize("task", TASK_KINDS)
def test_gymnasium_and_sb3_checkers_pass(task):
    env = gym.make("TendonArm-v1", task=task, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=False)
        sb3_check_env(env.unwrapped, warn=True)


@pytest.mark.parametrize("env_id", ["TendonArm-v1", "TendonArmStep-v1", "TendonArmSine-v1",
                                    "TendonArmChirp-v1"])
def test_registered_variants_make_and_truncate(env_id):
    env = gym.make(env_id)
    task = env.unwrapped.config.task.kind
    env.reset(seed=1)
    a = np.full(2, hold(env.unwrapped), dtype=np.float32)
    steps = 0
    while True:
        _, _, term, trunc, _ = env.step(a)
        steps += 1
        if term or trunc:
            break
    assert trunc and not term
    assert steps == DEFAULT_HORIZON[task]


def test_make_with_module_prefix_works_without_import():
    code = ("import gymnasium as gym; e = gym.make('tendon_gym:TendonArm-v1'); "
            "o, _ = e.reset(seed=0); print(o.shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "(12,)"


def test_same_seed_gives_bit_identical_trajectories(rng):
    actions = rng.uniform(-0.6, 0.8, size=(1500, 2))
    env = gym.make("TendonArm-v1", max_episode_steps=400)
    o1, r1 = rollout(env, actions, seed=7)
    o2, r2 = rollout(gym.make("TendonArm-v1", max_episode_steps=400), actions, seed=7)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    o3, _ = rollout(env, actions, seed=8)
    assert not np.array_equal(o1, o3)


@pytest.mark.parametrize("kind", ["random", "extreme", "bang_bang"])
def test_observations_stay_finite_and_inside_the_space(kind, rng):
    env = gym.make("TendonArm-v1", task="chirp")
    n = 4000
    if kind == "random":
        actions = rng.uniform(-1, 1, size=(n, 2))
    elif kind == "extreme":
        actions = rng.choice([-5.0, -1.0, 1.0, 5.0], size=(n, 2))
    else:
        actions = np.repeat(rng.choice([-1.0, 1.0], size=(n // 50, 2)), 50, axis=0)
    obs, rews = rollout(env, actions.astype(np.float32), seed=3)
    assert np.isfinite(obs).all() and np.isfinite(rews).all()
    assert all(env.observation_space.contains(o) for o in obs)


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [-np.inf, 1.0]])
def test_non_finite_actions_raise_and_leave_state_alone(bad):
    env = make_env()
    env.reset(seed=0)
    before = env.state
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array(bad))
    assert np.array_equal(env.state, before)


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((1, 2)), np.zeros(1), 0.5])
def test_wrongly_shaped_actions_raise(bad):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(bad)


def test_out_of_range_actions_behave_exactly_like_clipped(rng):
    raw = rng.uniform(-3, 3, size=(600, 2))
    o1, r1 = rollout(make_env(task="sine"), raw, seed=4)
    o2, r2 = rollout(make_env(task="sine"), np.clip(raw, -1, 1), seed=4)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)


def _weighted(w, t):
    return (w.w_track * t["track"] + w.w_fluct * t["fluct"] + w.w_slack * t["slack"]
            + w.w_effort * t["effort"] + w.w_rate * t["rate"])


def test_info_and_reward_types():
    env = make_env()
    obs, info = env.reset(seed=0)
    assert INFO_KEYS <= set(info)
    prev = obs[10:12].astype(np.float64)
    a = np.array([0.2, 0.1], dtype=np.float32)
    _, r, _, _, info = env.step(a)
    assert type(r) is float
    assert INFO_KEYS <= set(info)
    assert set(info["reward_terms"]) == {"track", "fluct", "slack", "effort", "rate"}
    assert isinstance(info["slack"], bool)
    w = env.config.reward
    t = info["reward_terms"]
    c = _weighted(w, t)
    assert 0.0 < c < w.terminal_step_cost
    # v1 survival form: r = C − c, and the comparison cost is c
    assert r == pytest.approx(w.terminal_step_cost - c, rel=1e-12)
    assert info["cost"] == pytest.approx(c, rel=1e-12)
    assert t["track"] == pytest.approx((info["joint_angle"] - info["reference"]) ** 2)
    # the action-rate term is the change from the held action at reset
    assert t["rate"] == pytest.approx(float(np.sum((a.astype(np.float64) - prev) ** 2)))


def test_reward_is_bounded_and_a_step_cost_is_capped():
    env = make_env(task="step", reward={"w_track": 1e4})  # every step's c above the cap
    env.reset(seed=0)
    cap = env.config.reward.terminal_step_cost
    rewards = []
    for _ in range(100):
        _, r, term, _, info = env.step(np.array([0.1, 0.1]))
        rewards.append(r)
        assert 0.0 <= r <= cap
        if info["reward_terms"]["track"] > 0.0:
            assert r == 0.0 and info["cost"] == cap  # capped at C
        if term:
            break


def test_v0_lump_form_is_available():
    from tendon_gym.core.params import RewardParams

    env = make_env(reward=RewardParams.v0())
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.array([0.2, 0.1]))
    assert r == pytest.approx(-info["cost"], rel=1e-12) and r < 0.0
    assert env.config.reward.w_rate == 0.0
    with pytest.raises(gym.error.DeprecatedEnv):
        gym.make("TendonArm-v0")


@pytest.mark.parametrize("form", ["survival", "lump"])
def test_pulling_hard_on_both_tendons_terminates_at_the_tension_limit(form):
    env = make_env(task="step", reward={"termination": form})
    env.reset(seed=0)
    cap = env.config.reward.terminal_step_cost
    total_cost, ret = 0.0, 0.0
    for k in range(500):  # noqa: B007 (k is used after the loop)
        _, r, term, _, info = env.step(np.array([1.0, 1.0]))
        total_cost += info["cost"]
        ret += r
        if term:
            break
    assert term and info["termination_reason"] == "tension_limit"
    assert max(info["tension_flexor"], info["tension_extensor"]) > env.config.tendon.safe_tension
    # the cost charges every step of the horizon the termination left out
    left = env.horizon - (k + 1)
    c_last = min(_weighted(env.config.reward, info["reward_terms"]), cap)
    assert info["cost"] == pytest.approx(c_last + cap * left, rel=1e-9)
    if form == "survival":  # no spike: the last reward is an ordinary step's
        assert 0.0 <= r <= cap
        # the episode's cost is C·horizon − return: each step not lived costs C
        assert total_cost == pytest.approx(cap * env.horizon - ret, rel=1e-9)
    else:
        assert r == pytest.approx(-info["cost"], rel=1e-12)
        assert r < -cap * left + 1e-9


def test_unbalanced_drive_terminates_at_the_joint_limit():
    env = make_env(task="step")
    env.reset(seed=0)
    for _ in range(2000):
        _, _, term, _, info = env.step(np.array([0.6, -0.2]))
        if term:
            break
    assert term and info["termination_reason"] == "joint_limit"


def test_slack_flag_in_info():
    env = make_env(task="step")
    env.reset(seed=0)
    flags = [env.step(np.array([hold(env), -0.5]))[4]["slack"] for _ in range(100)]
    assert flags[0] is False and any(flags)


def test_kwargs_override_the_plant_and_bad_ones_raise():
    env = gym.make("TendonArm-v1", tendon={"stiffness": 5e4}, sensors=SensorParams.ideal())
    assert env.unwrapped.config.tendon.stiffness == 5e4
    assert env.unwrapped.config.sensors.pot_noise == 0.0
    with pytest.raises(ValueError, match="TendonParams.stiffness"):
        gym.make("TendonArm-v1", tendon={"stiffness": -1.0})
    with pytest.raises(ValueError, match="LinkParams.inertia"):
        gym.make("TendonArm-v1", link={"inertia": float("nan")})
    with pytest.raises(ValueError, match="stifness"):
        gym.make("TendonArm-v1", tendon={"stifness": 1.0})
    with pytest.raises(TypeError, match="bogus"):  # Python's convention for a keyword
        gym.make("TendonArm-v1", bogus=1)
    with pytest.raises(ValueError, match="kind"):
        gym.make("TendonArm-v1", task="walk")


def test_task_parameters_through_make():
    env = make_env(task={"kind": "sine", "amplitude": 0.3, "frequency": 1.0},
                   sensors=SensorParams.ideal())
    env.reset(seed=0)
    refs = [env.step(np.zeros(2))[4]["reference"] for _ in range(500)]
    assert max(refs) == pytest.approx(0.3, abs=1e-4)


def test_rgb_array_render():
    env = gym.make("TendonArm-v1", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0  # something was drawn
    env.close()


def test_pickle_and_deepcopy_continue_identically(rng):
    env = make_env()
    env.reset(seed=5)
    for _ in range(50):
        env.step(rng.uniform(-1, 1, 2))
    actions = rng.uniform(-1, 1, size=(100, 2))
    clones = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    ref = [env.step(a)[0] for a in actions]
    for c in clones:
        assert np.array_equal(np.array([c.step(a)[0] for a in actions]), np.array(ref))


def test_non_finite_state_terminates_with_a_flag_and_finite_obs():
    from tendon_gym.core.layout import S_WJ

    env = make_env()
    env.reset(seed=0)
    env._batch.set_state(0, S_WJ, np.nan)  # what a blown-up integration would leave
    obs, r, term, _, info = env.step(np.zeros(2))
    assert term and info["termination_reason"] == "non_finite_state"
    assert np.isfinite(obs).all() and env.observation_space.contains(obs)
    assert np.isfinite(r)


@pytest.mark.parametrize("env_id", ["TendonArm-v1", "TendonArmStep-v1", "TendonArmSine-v1",
                                    "TendonArmChirp-v1"])
def test_config_works_on_every_id_with_a_stated_precedence(env_id):
    from tendon_gym.core.config import EnvConfig
    from tendon_gym.core.params import TaskParams, TendonParams

    cfg = EnvConfig(task=TaskParams(kind="sine"), tendon=TendonParams(stiffness=4e4))
    env = gym.make(env_id, config=cfg)
    assert env.unwrapped.config == cfg  # config replaces the id's default task
    env = gym.make(env_id, config=cfg, task="step", tendon={"damping": 30.0})
    c = env.unwrapped.config
    assert c.task.kind == "step"  # a section argument overrides config's section ...
    assert c.tendon.damping == 30.0 and c.tendon.stiffness == 4e4  # ... field by field
    assert gym.make(env_id).unwrapped.config.task.kind == gym.spec(env_id).kwargs[
        "default_task"]


def test_render_fps_is_the_control_rate_so_videos_play_in_real_time():
    assert gym.make("TendonArm-v1").metadata["render_fps"] == 500
    env = gym.make("TendonArm-v1", sim={"dt": 0.001, "substeps": 2})
    assert env.metadata["render_fps"] == 1000


def test_frames_show_the_time_and_a_tension_colour_scale():
    env = gym.make("TendonArmStep-v1", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(100):
        env.step(np.array([0.2, 0.2], dtype=np.float32))
    later = env.render()
    h, w, _ = first.shape
    clock = (slice(0, h // 6), slice(0, w // 3))  # the "t = … s" text, top left
    assert not np.array_equal(first[clock], later[clock])
    bar = later[h // 4: 3 * h // 4, int(0.8 * w): int(0.84 * w)]  # the colour bar
    assert bar.std(axis=0).mean() > 20  # a gradient of colours, not blank background


def test_a_blitted_frame_is_the_picture_a_full_redraw_gives():
    env = gym.make("TendonArm-v2", render_mode="rgb_array")
    env.reset(seed=0)
    u = env.unwrapped
    for _ in range(3):
        env.step(np.array([0.4, -0.2], dtype=np.float32))
        frame = env.render()
        full = u._renderer.draw(u._batch.state[0], u._aux[:, 0], full=True)
        assert frame.shape == (400, 400, 3) and np.array_equal(frame, full)
    assert frame.std() > 10  # a drawing, not a blank
