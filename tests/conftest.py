"""Shared helpers for the tests."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import tendon_gym  # noqa: F401  (registers the envs)
from tendon_gym.core.layout import P_AHOLD
from tendon_gym.env import TendonArmEnv


def make_env(**kwargs) -> TendonArmEnv:
    """An unwrapped env (no TimeLimit) with the given overrides."""
    return TendonArmEnv(**kwargs)


def hold(env: TendonArmEnv) -> float:
    """The normalised action that holds the pretension at rest (as the env packed it)."""
    return float(env.unwrapped._batch.params[0, P_AHOLD])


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


def reference_rhs(cfg, i_cmd: np.ndarray, f_dist: float = 0.0):
    """The corrected equations (docs/model.md) written out again for scipy, every term
    but Coulomb friction: unilateral tendons with damping and path friction, the lagged
    winding current (the command itself for an ideal amplifier) delivered within the
    supply's headroom, the tip load F_ext + ``f_dist``; the joint pulley's take-up and
    moment arm from the geometry's declaration (tendon_gym.core.geometry). ``i_cmd`` (2,)
    current commands (A). State: [θ_mf, ω_mf, θ_me, ω_me, θ_j, ω_j, i_f, i_e]."""
    from tendon_gym.core.geometry import moment_arm, take_up

    m, t, lk = cfg.motor, cfg.tendon, cfg.link
    d0 = t.pretension / t.stiffness
    tau = m.current_lag

    def tension(d, dd):
        if d <= 0:
            return 0.0
        return max(0.0, t.stiffness * d + t.damping * dd
                   + t.path_friction * math.tanh(dd / t.friction_velocity))

    def delivered(i, w):
        return min(max(i, (-m.bus_voltage - m.back_emf * w) / m.resistance),
                   (m.bus_voltage - m.back_emf * w) / m.resistance)

    def rhs(_t, y):
        tmf, wmf, tme, wme, tj, wj, i_f, i_e = y
        if tau == 0.0:
            i_f, i_e = i_cmd
        ell, arm = float(take_up(tj, cfg)), float(moment_arm(tj, cfg))
        ff = tension(t.drive_radius * tmf - ell + d0, t.drive_radius * wmf - arm * wj)
        fe = tension(t.drive_radius * tme + ell + d0, t.drive_radius * wme + arm * wj)
        dwmf = (m.torque_constant * delivered(i_f, wmf) - m.damping * wmf
                - t.drive_radius * ff) / m.inertia
        dwme = (m.torque_constant * delivered(i_e, wme) - m.damping * wme
                - t.drive_radius * fe) / m.inertia
        dwj = (arm * (ff - fe) - lk.damping * wj - lk.stiffness * tj
               - lk.length * (lk.external_force + f_dist)) / lk.inertia
        if tau == 0.0:
            return [wmf, dwmf, wme, dwme, wj, dwj, 0.0, 0.0]
        return [wmf, dwmf, wme, dwme, wj, dwj, (i_cmd[0] - i_f) / tau, (i_cmd[1] - i_e) / tau]

    return rhs


def assert_vector_matches_singles(venv, singles, actions: np.ndarray) -> int:
    """Step ``venv`` and the single envs (resetting a single env the step after it ends,
    as NEXT_STEP autoreset does) with the same actions; assert bit-identical obs, rewards
    and flags, the same ``info`` values and the same full simulator state (filters and
    all, which the quantised observations may hide). Returns the number of episode ends
    seen."""
    from tendon_gym.core.layout import INFO_COLUMNS, TERMINATION_REASONS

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
