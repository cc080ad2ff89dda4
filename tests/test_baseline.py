"""The paper's controller in closed loop, checked from outside through ``info``."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from tendon_gym.agents import BaselineController, BaselineGains
from tendon_gym.agents.common.rollout import run_episode
from tendon_gym.agents.evaluation.paper import experiment_metrics, run_experiment

from tendon_gym.core.dynamics import colocated_joint_estimate
from tendon_gym.core.layout import O_ENCE, O_ENCF, O_FE, O_FF

MODES = ("colocated", "noncolocated")


@pytest.fixture(scope="module")
def step_runs():
    return {m: run_experiment("step", m, seed=0) for m in MODES}


@pytest.fixture(scope="module")
def sine_runs():
    return {m: run_experiment("sine", m, seed=0) for m in MODES}


@pytest.mark.parametrize("mode", MODES)
def test_25_degree_step_meets_the_specification(step_runs, mode):
    ep, cfg = step_runs[mode]
    assert cfg.task.step_size == pytest.approx(math.radians(25.0))
    m = experiment_metrics("step", ep, cfg)
    assert m["steady_state_error_deg"] < 0.5
    assert m["overshoot_pct"] < 10.0
    assert m["settling_time_s"] < 0.4
    assert np.all(ep.tension_flexor > 0) and np.all(ep.tension_extensor > 0)
    assert not ep.slack.any() and not ep.terminated


def test_colocated_sensing_gives_steadier_tension_than_noncolocated(step_runs):
    """The paper's Fig 9 finding, as the model reproduces it (see README for levels)."""
    std = {m: experiment_metrics("step", *step_runs[m])["tension_std_last_0.4s_N"]
           for m in MODES}
    assert std["colocated"] < 0.5 * std["noncolocated"]


@pytest.mark.parametrize("mode", MODES)
def test_2hz_sine_lags_visibly_without_slack(sine_runs, mode):
    ep, cfg = sine_runs[mode]
    m = experiment_metrics("sine", ep, cfg)
    assert 20.0 < m["phase_lag_ms"] < 200.0
    assert 0.7 < m["amplitude_ratio"] < 1.3
    assert m["slack_steps"] == 0 and m["tension_min_N"] > 0


def test_colocated_estimate_matches_joint_angle_in_steady_state():
    env = gym.make("TendonArmStep-v1")
    ctrl = BaselineController(env, sensing="colocated")
    obs, _ = env.reset(seed=3)
    errs = []
    for k in range(500):
        a, _ = ctrl.predict(obs)
        obs, _, _, _, info = env.step(a)
        if k >= 400:  # settled
            est = colocated_joint_estimate(obs[O_ENCF], obs[O_ENCE], obs[O_FF], obs[O_FE],
                                           env.unwrapped.config)
            errs.append(est - info["joint_angle"])
    # bound: encoder LSB × r_a/(2 r_j) + tension noise/quantisation / (2 r_j K_t)
    assert np.max(np.abs(errs)) < math.radians(0.05)


def test_predict_single_and_batched_agree(rng):
    env = gym.make("TendonArm-v1")
    obs_seq = []
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs_seq.append(obs)
        obs, *_ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    single = BaselineController(env)
    batched = BaselineController(env)
    state = None
    for o in obs_seq:
        a1, _ = single.predict(o)
        ab, state = batched.predict(np.stack([o, o, o]), state=state)
        assert a1.shape == (2,) and ab.shape == (3, 2) and a1.dtype == np.float32
        assert np.array_equal(ab[0], a1) and np.array_equal(ab[2], a1)


def test_episode_start_resets_the_internal_state():
    env = gym.make("TendonArmStep-v1")
    ctrl = BaselineController(env)
    obs, _ = env.reset(seed=0)
    first, _ = ctrl.predict(obs, episode_start=np.array([True]))
    for _ in range(100):
        a, _ = ctrl.predict(obs)
        obs, *_ = env.step(a)
    obs0, _ = env.reset(seed=0)
    again, _ = ctrl.predict(obs0, episode_start=np.array([True]))
    assert np.array_equal(first, again)


def test_sb3_evaluate_policy_scores_it_like_our_rollout():
    venv = make_vec_env("TendonArmStep-v1", n_envs=1, seed=5)
    ctrl = BaselineController(venv)
    mean, _ = evaluate_policy(ctrl, venv, n_eval_episodes=1, deterministic=True)
    ours = run_episode(gym.make("TendonArmStep-v1"), BaselineController(venv), seed=5).ret
    assert mean == pytest.approx(ours, rel=1e-4)


def test_gains_are_validated_and_sensing_checked():
    env = gym.make("TendonArm-v1")
    with pytest.raises(ValueError, match="BaselineGains.stiffness"):
        BaselineGains(stiffness=-1.0)
    with pytest.raises(ValueError, match="sensing"):
        BaselineController(env, sensing="telepathic")


def _law_by_hand(obs: np.ndarray, prev: np.ndarray | None, cfg, g: BaselineGains,
                 sensing: str, form: str, offset: np.ndarray) -> np.ndarray:
    """The module docstring's five steps in float64, for the second of two periods from
    a zero state (``prev``: the first period's observations; None: this is the first)."""
    from tendon_gym.core.layout import (
        O_ENCE_RATE,
        O_ENCF_RATE,
        O_POT,
        O_POT_RATE,
        O_REF,
        O_REF_RATE,
    )

    m, t, dt = cfg.motor, cfg.tendon, cfg.sim.dt
    ra, rj = t.drive_radius, t.joint_radius
    aj = 1 - math.exp(-2 * math.pi * g.joint_rate_cutoff * dt)
    am = 1 - math.exp(-2 * math.pi * g.motor_rate_cutoff * dt)
    w = wmf = wme = i_f = i_e = 0.0
    w_ref_prev = None
    out = None
    for o in ([prev] if prev is not None else []) + [obs]:
        o = o.astype(np.float64)
        if sensing == "colocated":
            theta = (ra * (o[O_ENCF] - o[O_ENCE]) - (o[O_FF] - o[O_FE]) / t.stiffness) / (2 * rj)
            w_meas = ra * (o[O_ENCF_RATE] - o[O_ENCE_RATE]) / (2 * rj)
        else:
            theta, w_meas = o[O_POT], o[O_POT_RATE]
        w += aj * (w_meas - w)
        wmf += am * (o[O_ENCF_RATE] - wmf)
        wme += am * (o[O_ENCE_RATE] - wme)
        t_d = g.stiffness * (o[O_REF] - theta) - g.velocity * w
        if form == "tracking":
            acc = 0.0 if w_ref_prev is None else (o[O_REF_RATE] - w_ref_prev) / dt
            t_d += g.velocity * o[O_REF_RATE] + g.accel_feedforward * acc
            w_ref_prev = o[O_REF_RATE]
        t_c = t_d + g.torque * (t_d - rj * (o[O_FF] - o[O_FE]))
        f_star = np.maximum(g.bias_tension + np.maximum([t_c, -t_c], 0.0) / rj + offset, 0.0)
        lim = g.integral_limit / g.tension_i
        i_f = float(np.clip(i_f + (f_star[0] - o[O_FF]) * dt, -lim, lim))
        i_e = float(np.clip(i_e + (f_star[1] - o[O_FE]) * dt, -lim, lim))
        f_cmd = (f_star + g.tension_p * (f_star - o[[O_FF, O_FE]])
                 + g.tension_i * np.array([i_f, i_e]))
        torque = ra * f_cmd - g.motor_damping * 0.5 * (wmf + wme)
        out = np.clip(torque / (m.torque_constant * m.amp_gain) / m.voltage_max, -1, 1)
    return out


@pytest.mark.parametrize("form", ["paper", "tracking"])
@pytest.mark.parametrize("sensing", MODES)
def test_the_compiled_law_is_the_documented_one(sensing, form, rng):
    """The controller's compiled law against its docstring's equations, written out here,
    on observations of the arm tracking a sine under it (outputs inside the voltage
    bounds), with and without a residual's tension offset."""
    env = gym.make("TendonArmSine-v1")
    cfg = env.unwrapped.config
    obs, _ = env.reset(seed=1)
    drive = BaselineController(env, sensing=sensing, form=form)
    seq = []
    for _ in range(120):
        a, _ = drive.predict(obs)
        obs, *_ = env.step(a + rng.normal(0, 0.02, 2).astype(np.float32))
        seq.append(obs)
    rows = np.stack(seq[-2:])  # two periods of the same row
    for offset in (np.zeros(2), np.array([12.0, -30.0])):
        ctrl = BaselineController(cfg, sensing=sensing, form=form)
        kw = {"tension_offset": offset[None]} if offset.any() else {}
        ctrl.predict(rows[0], **kw)
        got, _ = ctrl.predict(rows[1], **kw)
        want = _law_by_hand(rows[1], rows[0], cfg, ctrl.gains, sensing, form, offset)
        assert np.all(np.abs(want) < 1)  # (a clipped output would hide the law)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
