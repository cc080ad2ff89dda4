"""Sensor models: resolution, filtering, noise, ideal sensors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tendon_gym.core.layout import (
    O_ENCF,
    O_FF,
    O_POT,
    S_SF,
    S_TJ,
    S_TMF,
)
from tendon_gym.core.params import SensorParams

from .conftest import hold, make_env

pytestmark = pytest.mark.fast  # make check


def test_encoder_resolution_is_100000_counts_per_output_turn():
    env = make_env(task="step", sensors={"pot_noise": 0.0, "tension_noise": 0.0})
    env.reset(seed=0)
    res = 2 * math.pi / (500 * 4 * 50)
    seen = []
    for _ in range(100):
        obs, *_ = env.step(np.array([hold(env) + 0.1, hold(env)]))
        seen.append(obs[O_ENCF])
        true = env.state[S_TMF]
        assert true - res - 1e-7 <= obs[O_ENCF] <= true + 1e-7  # floor of the count
    counts = np.array(seen, dtype=np.float64) / res
    assert np.allclose(counts, np.round(counts), atol=1e-2)
    assert np.ptp(counts) > 10


def test_ideal_sensors_read_the_true_values():
    env = make_env(task="step", sensors=SensorParams.ideal())
    env.reset(seed=0)
    for _ in range(50):
        obs, *_ = env.step(np.array([0.3, 0.1]))
    s = env.state
    assert obs[O_POT] == pytest.approx(s[S_TJ], abs=1e-6)
    assert obs[O_ENCF] == pytest.approx(s[S_TMF], abs=1e-6)
    assert obs[O_FF] == pytest.approx(s[S_SF], rel=1e-6)


def test_tension_filter_is_a_100hz_first_order_lag():
    env = make_env(task="step", sensors=SensorParams.ideal())
    env.reset(seed=0)
    env._batch.set_state(0, S_SF, 0.0)  # filter output 0 while the true tension holds at 20 N
    obs, _, _, _, info = env.step(np.full(2, hold(env)))
    tau = 1 / (2 * math.pi * 100.0)
    expect = info["tension_flexor"] * (1 - math.exp(-env.dt / tau))
    assert obs[O_FF] == pytest.approx(expect, rel=1e-4)


def test_potentiometer_noise_has_the_configured_level():
    sigma = 2e-3
    env = make_env(task="step", sensors={"pot_noise": sigma, "pot_bits": 0})
    env.reset(seed=0)
    a = np.full(2, hold(env))
    pots = np.array([env.step(a)[0][O_POT] for _ in range(4000)])
    assert abs(env.state[S_TJ]) < 1e-12
    assert np.std(pots) == pytest.approx(sigma, rel=0.08)
    assert abs(np.mean(pots)) < 4 * sigma / math.sqrt(len(pots))


def test_potentiometer_quantisation_step():
    env = make_env(task="step", sensors={"pot_noise": 0.0})
    env.reset(seed=0)
    lsb = env.config.sensors.pot_span / 4096
    pots = [env.step(np.array([0.4, 0.05]))[0][O_POT] for _ in range(150)]
    k = np.array(pots, dtype=np.float64) / lsb
    assert np.allclose(k, np.round(k), atol=1e-3) and np.ptp(k) > 5
