"""Realism options: disturbances, sensor faults (off by default)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tendon_gym.core.layout import O_FF, O_POT, S_FDIST, S_TJ
from tendon_gym.core.params import SensorParams

from .conftest import assert_vector_matches_singles, hold, make_env


def _run(env, steps, action=None):
    env.reset(seed=0)
    a = np.full(2, hold(env)) if action is None else action
    out = []
    for _ in range(steps):
        obs, *_ = env.step(a)
        out.append((obs.copy(), env.state))
    return out


def test_noise_disturbance_has_its_std_and_bandwidth():
    sigma, bw = 3.0, 5.0
    env = make_env(task="step", disturbance={"kind": "noise", "magnitude": sigma,
                                             "bandwidth": bw})
    f = np.array([s[S_FDIST] for _, s in _run(env, 20000)])
    assert np.std(f) == pytest.approx(sigma, rel=0.15)
    a = math.exp(-2 * math.pi * bw * env.dt)
    assert np.corrcoef(f[:-1], f[1:])[0, 1] == pytest.approx(a, abs=0.01)


def test_impulses_come_at_the_rate_with_the_magnitude_and_push_the_joint():
    env = make_env(task="step", sensors=SensorParams.ideal(),
                   disturbance={"kind": "impulses", "magnitude": 5.0, "rate": 20.0,
                                "duration": 0.01})
    rows = _run(env, 5000)
    f = np.array([s[S_FDIST] for _, s in rows])
    assert set(np.unique(np.abs(f))) <= {0.0, 5.0}
    starts = np.count_nonzero((np.abs(f[1:]) > 0) & (f[:-1] == 0))
    expected = 20.0 * 5000 * env.dt * (1 - 20.0 * 0.01)  # rate × time not inside impulses
    assert starts == pytest.approx(expected, rel=0.25)
    assert np.max(np.abs([s[S_TJ] for _, s in rows])) > 1e-4
    calm = make_env(task="step", sensors=SensorParams.ideal())
    assert np.max(np.abs([s[S_TJ] for _, s in _run(calm, 500)])) < 1e-12


def test_dropouts_hold_readings_at_the_configured_rate():
    env = make_env(task="step", sensors={"pot_bits": 0, "pot_noise": 1e-3,
                                         "dropout_prob": 0.1, "dropout_steps": 1})
    pots = np.array([o[O_POT] for o, _ in _run(env, 5000)])
    repeats = np.mean(pots[1:] == pots[:-1])
    assert repeats == pytest.approx(0.1, abs=0.02)


def test_stuck_sensor_repeats_its_reading():
    env = make_env(task="step", sensors={"dropout_prob": 1.0, "dropout_steps": 10**6})
    obs = np.array([o for o, _ in _run(env, 200, action=np.array([0.5, 0.0]))])
    assert np.all(obs[:, O_POT] == obs[0, O_POT]) and np.all(obs[:, O_FF] == obs[0, O_FF])


def test_bad_realism_config_raises():
    with pytest.raises(ValueError, match="DisturbanceParams.kind"):
        make_env(disturbance="earthquake")
    with pytest.raises(ValueError, match="dropout_prob"):
        make_env(sensors={"dropout_prob": 1.5})


RANGES = {"tendon.stiffness": (0.7, 1.3), "motor.coulomb": (0.5, 1.5),
          "link.inertia": (0.8, 1.25),
          "link.external_force": {"low": -1.0, "high": 1.0, "relative": False}}


def test_randomised_parameters_are_drawn_per_reset_and_reported():
    env = make_env(task="step", randomize=RANGES)
    seen = []
    for k in range(20):
        _, info = env.reset(seed=k)
        v = info["randomized"]
        assert set(v) == set(RANGES)
        assert 0.7 * 3.33e4 <= v["tendon.stiffness"] <= 1.3 * 3.33e4
        assert -1.0 <= v["link.external_force"] <= 1.0
        assert env.episode_config.tendon.stiffness == v["tendon.stiffness"]
        seen.append(v["tendon.stiffness"])
    assert len(set(seen)) == 20
    _, again = env.reset(seed=3)
    assert again["randomized"] == make_env(task="step", randomize=RANGES).reset(seed=3)[1][
        "randomized"]
    assert env.config.tendon.stiffness == 3.33e4  # the nominal plant is untouched


def test_a_randomised_step_time_moves_the_step_of_each_episode():
    from tendon_gym.core.layout import O_REF
    from tendon_gym.vector import TendonArmVectorEnv

    spec = {"task.step_time": {"low": 0.05, "high": 0.5, "relative": False}}
    env = make_env(task="step", randomize=spec)
    dt = env.config.sim.dt
    firsts = []
    for k in range(6):
        _, info = env.reset(seed=k)
        t_step = info["randomized"]["task.step_time"]
        refs = np.array([env.step(np.full(2, hold(env)))[0][O_REF] for _ in range(300)])
        first = int(np.argmax(refs > 0.0)) + 1  # the observation after step k is at t = (k+1) dt
        assert abs(first * dt - t_step) <= dt + 1e-9
        firsts.append(first)
    assert len(set(firsts)) == 6 and env.config.task.step_time == 0.1
    venv = TendonArmVectorEnv(num_envs=3, task="step", randomize=spec)
    _, info = venv.reset(seed=[0, 1, 2])
    assert np.allclose(info["randomized"]["task.step_time"],
                       [make_env(task="step", randomize=spec).reset(seed=s)[1]["randomized"]
                        ["task.step_time"] for s in (0, 1, 2)])


@pytest.mark.parametrize(("spec", "message"), [
    ({"task.kind": (0.9, 1.1)}, "task's kind"),
    ({"task.step_time": {"low": -1.0, "high": 0.1, "relative": False}}, "step_time"),
    ({"tendon.stifness": (0.9, 1.1)}, "stifness"),
    ({"sensors.pot_noise": (0.9, 1.1)}, "section"),
    ({"tendon.stiffness": (1.2, 0.8)}, "min"),
    ({"tendon.stiffness": (float("nan"), 1.0)}, "finite"),
    ({"link.inertia": {"low": -1.0, "high": 1.0, "relative": False}}, "LinkParams.inertia"),
    ({"link.joint_limit": (0.9, 1.1)}, "observation bounds"),
    ({"tendon.stiffness": (1.0, 1e5)}, "substeps"),
])
def test_bad_randomisation_ranges_raise_at_make(spec, message):
    import gymnasium as gym

    with pytest.raises(ValueError, match=message):
        gym.make("TendonArm-v1", randomize=spec)


def test_action_delay_shifts_the_applied_voltages():
    d = 3
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.3, 0.5, size=(40, 2))
    env = make_env(task="step", action_delay=d)
    _, info = env.reset(seed=0)
    assert info["action_delay"] == d
    volts = [env.step(a)[4]["voltage_flexor"] for a in acts]
    vmax = env.config.motor.voltage_max
    assert np.allclose(volts[d:], acts[:-d, 0] * vmax)
    assert np.allclose(volts[:d], hold(env) * vmax)


def test_obs_delay_delays_the_sensor_entries_only():
    d = 2
    acts = np.random.default_rng(1).uniform(-0.2, 0.6, size=(30, 2))
    plain, late = make_env(task="sine"), make_env(task="sine", obs_delay=d)
    o0, _ = plain.reset(seed=5)
    late.reset(seed=5)
    po = [o0] + [plain.step(a)[0] for a in acts]
    lo = [late.step(a)[0] for a in acts]
    for k in range(d, len(acts)):
        assert np.array_equal(lo[k][:8], po[k + 1 - d][:8])
        assert np.array_equal(lo[k][8:], po[k + 1][8:])


def test_vector_env_matches_single_envs_with_randomisation_and_delays(rng):
    import gymnasium as gym

    from tendon_gym.vector import TendonArmVectorEnv

    kw = dict(task="random_steps", randomize=RANGES, action_delay=(0, 3), obs_delay=(0, 2))
    n, horizon = 3, 120
    venv = TendonArmVectorEnv(num_envs=n, max_episode_steps=horizon, **kw)
    singles = [gym.make("TendonArm-v1", max_episode_steps=horizon, **kw) for _ in range(n)]
    vobs, vinfo = venv.reset(seed=21)
    for i, e in enumerate(singles):
        o, info = e.reset(seed=21 + i)
        assert np.array_equal(o, vobs[i])
        assert info["randomized"]["tendon.stiffness"] == vinfo["randomized"][
            "tendon.stiffness"][i]
    assert assert_vector_matches_singles(venv, singles, rng.uniform(-1, 1, (400, n, 2))) > 0


def test_worst_case_corner_stays_finite_for_1e5_steps():
    env = make_env(task="chirp", motor={"damping": 0.0, "coulomb": 0.0, "current_lag": 0.0},
                   tendon={"stiffness": 2 * 3.33e4, "damping": 0.0},
                   link={"damping": 0.0})
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    a = np.ones(2)
    for k in range(100_000):
        if k % 40 == 0:
            a = rng.choice([-1.0, 1.0], 2)
        obs, r, term, _, info = env.step(a)
        if term:
            assert info["termination_reason"] != "non_finite_state"
            env.reset()
    assert np.isfinite(env.state).all() and np.isfinite(obs).all()


def test_fig12_tendon_curve_is_linear_without_and_a_loop_with_path_friction():
    from tendon_gym.agents.evaluation.paper import static_tendon_curve

    from tendon_gym.core.params import TendonParams

    plain = TendonParams()
    d, f = static_tendon_curve(plain, n=50)
    assert np.allclose(f, np.maximum(plain.stiffness * d + plain.damping * 5e-3 * np.sign(
        np.r_[np.ones(50), -np.ones(50)]), 0.0) * (d > 0))
    loop = TendonParams(path_friction=2.0)
    d, f = static_tendon_curve(loop, n=50)
    up, down = f[1:49], f[50:100][::-1][1:49]  # same stretches, loading vs unloading
    assert np.all((up - down)[down > 0] > 3.9)  # ≈ 2 K_fs + 2 B ẟ̇ apart where both pull
