"""get_state / set_state: a continuation after a restore is bit-identical to the original."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

from tendon_gym.core.snapshot import Snapshot, restore
from tendon_gym.env import TendonArmEnv
from tendon_gym.vector import TendonArmVectorEnv

pytestmark = pytest.mark.fast  # make check

#: every source of state at once: disturbances, sensor dropouts, path friction, a
#: randomised plant, action and observation delays (random targets from the kernel rng)
EVERYTHING = dict(task="random_steps", disturbance={"kind": "noise"},
                  sensors={"dropout_prob": 0.05},
                  tendon={"path_friction": 0.5, "friction_velocity": 0.02},
                  randomize={"tendon.stiffness": (0.7, 1.2), "link.inertia": (0.8, 1.3)},
                  action_delay=(0, 2), obs_delay=1)


def _roll(env, actions) -> np.ndarray:
    out = []
    for a in actions:
        o, r, term, trunc, info = env.step(a)
        out.append(np.r_[o.astype(np.float64), float(r), info["cost"]])
        if term or trunc:
            break
    return np.array(out)


@pytest.fixture
def snapped():
    """A single env 100 steps into an episode, its snapshot, and the next 300 steps."""
    acts = np.random.default_rng(0).uniform(-0.5, 0.7, (400, 2))
    env = TendonArmEnv(**EVERYTHING)
    env.reset(seed=3)
    for a in acts[:100]:
        env.step(a)
    snap = env.get_state()
    return env, snap, acts[100:], _roll(env, acts[100:])


def test_single_env_round_trip_same_env_fresh_env_and_pickle(snapped):
    env, snap, acts, ref = snapped
    assert len(ref) == len(acts)  # no early end: the whole continuation is compared
    obs = env.set_state(snap)
    np.testing.assert_array_equal(obs, snap.obs[0])
    np.testing.assert_array_equal(_roll(env, acts), ref)
    fresh = TendonArmEnv(**EVERYTHING)  # never reset
    fresh.set_state(pickle.loads(pickle.dumps(snap)))
    np.testing.assert_array_equal(_roll(fresh, acts), ref)
    # the np_random state is part of it: the next reset draws the same episode
    env.set_state(snap)
    fresh.set_state(snap)
    np.testing.assert_array_equal(env.reset()[0], fresh.reset()[0])
    assert env.episode_config == fresh.episode_config


def test_single_snapshot_broadcast_to_vector_rows(snapped):
    _, snap, acts, ref = snapped
    venv = TendonArmVectorEnv(num_envs=5, **EVERYTHING)
    venv.reset(seed=0)
    obs = venv.set_state(snap, env_ids=[1, 3])
    np.testing.assert_array_equal(obs[1], snap.obs[0])
    out = []
    for a in acts:
        o, r, _, _, info = venv.step(np.tile(a, (5, 1)))
        out.append([np.r_[o[k].astype(np.float64), r[k], info["cost"][k]] for k in (1, 3)])
    out = np.array(out)
    np.testing.assert_array_equal(out[:, 0], ref)
    np.testing.assert_array_equal(out[:, 1], ref)


def test_vector_round_trip_through_autoreset_and_rows_into_single_envs():
    venv = TendonArmVectorEnv(num_envs=3, task="step")
    venv.reset(seed=5)
    for _ in range(450):
        venv.step(np.full((3, 2), 0.15))
    snap = venv.get_state()
    acts = np.random.default_rng(1).uniform(-0.3, 0.5, (120, 3, 2))  # crosses step 500
    ref = [venv.step(a) for a in acts]
    assert any(r[3].any() for r in ref)  # truncations + next-step autoresets inside
    for target in (venv, TendonArmVectorEnv(num_envs=3, task="step")):
        target.set_state(pickle.loads(pickle.dumps(snap)))
        for a, r in zip(acts, ref, strict=True):
            got = target.step(a)
            for x, y in zip(got[:4], r[:4], strict=True):
                np.testing.assert_array_equal(x, y)
    single = TendonArmEnv(task="step")
    single.set_state(snap[2])
    for a, r in zip(acts[:40], ref[:40], strict=True):
        o, rew, *_ = single.step(a[2])
        np.testing.assert_array_equal(o, r[0][2])
        assert rew == r[1][2]


def test_restore_on_a_made_env_truncates_at_the_same_step():
    def steps_left(env) -> int:
        n = 0
        while True:
            n += 1
            *_, term, trunc, _ = env.step(np.full(2, 0.15, np.float32))
            if term or trunc:
                return n

    env = gym.make("TendonArmStep-v1")
    env.reset(seed=1)
    for _ in range(300):
        env.step(np.full(2, 0.15, np.float32))
    snap = env.unwrapped.get_state()
    left = steps_left(env)
    fresh = gym.make("TendonArmStep-v1")
    restore(fresh, snap)
    assert left == 200 and steps_left(fresh) == left


def test_bad_snapshots_raise():
    env = TendonArmEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.get_state()
    env.reset(seed=0)
    venv = TendonArmVectorEnv(num_envs=3)
    venv.reset(seed=0)
    vsnap = venv.get_state()
    assert isinstance(vsnap, Snapshot) and len(vsnap) == 3
    with pytest.raises(ValueError, match="one-row"):
        env.set_state(vsnap)
    with pytest.raises(ValueError, match="snapshot rows"):
        venv.set_state(vsnap.take([0, 1]))
    with pytest.raises(ValueError, match="delay"):
        TendonArmEnv(action_delay=2).set_state(vsnap[0])
    with pytest.raises(ValueError, match="env_ids"):
        venv.set_state(vsnap[0], env_ids=[3])
