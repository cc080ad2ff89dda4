"""Shared helpers for the tests."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import tendon_gym  # noqa: F401  (registers the envs)
from tendon_gym.dynamics import lane_params
from tendon_gym.env import TendonArmEnv
from tendon_gym.kernel import holding_action


def make_env(**kwargs) -> TendonArmEnv:
    """An unwrapped env (no TimeLimit) with the given overrides."""
    return TendonArmEnv(**kwargs)


def hold(env: TendonArmEnv) -> float:
    """The normalised action that holds the pretension at rest."""
    return float(holding_action(lane_params(env.unwrapped._batch.params[0]), 0))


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


def assert_vector_matches_singles(venv, singles, actions: np.ndarray) -> int:
    """Step ``venv`` and the single envs (resetting a single env the step after it ends,
    as NEXT_STEP autoreset does) with the same actions; assert bit-identical obs, rewards
    and flags, the same ``info`` values and the same full simulator state (filters and
    all, which the quantised observations may hide). Returns the number of episode ends
    seen."""
    from tendon_gym.batch import INFO_COLUMNS
    from tendon_gym.layout import TERMINATION_REASONS

    codes = {reason: code for code, reason in TERMINATION_REASONS.items()}
    done = np.zeros(len(singles), dtype=bool)
    n_done = 0
    for a in actions:
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(a)
        vstate = venv.state
        for i, e in enumerate(singles):
            if done[i]:
                o, info = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = e.step(a[i])
            assert np.array_equal(o, vobs[i])
            assert r == vrew[i] and te == vterm[i] and tr == vtrunc[i]
            for k in (*INFO_COLUMNS, "slack"):
                assert info[k] == vinfo[k][i], k
            assert codes[info.get("termination_reason")] == vinfo["termination_code"][i]
            assert np.array_equal(e.unwrapped.state, vstate[i])
            done[i] = te or tr
            n_done += int(done[i])
    return n_done


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
