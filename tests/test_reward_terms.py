"""Every term of the cost is what the environment page defines, read off the env's own
true values step by step, and the cost is their weighted sum (capped at the terminal step
cost): a term with a wrong sign, weight or argument fails here."""

from __future__ import annotations

import numpy as np
import pytest

from tendon_gym.core.layout import S_AE, S_AF
from tendon_gym.env import TendonArmEnv

pytestmark = pytest.mark.fast  # make check


def test_each_cost_term_and_the_cost_follow_their_definitions():
    env = TendonArmEnv(task="random_steps", reward={"w_effort": 0.3},
                       disturbance={"kind": "impulses", "magnitude": 3.0, "rate": 20.0})
    r, vmax = env.config.reward, env.config.motor.voltage_max
    weights = {"track": r.w_track, "fluct": r.w_fluct, "slack": r.w_slack,
               "effort": r.w_effort, "rate": r.w_rate}
    _, prev = env.reset(seed=3)
    a_prev = env.state[[S_AF, S_AE]]  # an episode starts with the holding command applied
    rng = np.random.default_rng(0)
    seen = dict.fromkeys(weights, 0.0)
    for k in range(400):
        # moderate commands, releases (slack) and bursts
        a = rng.uniform(-0.6, 1.0, 2) if k % 50 > 40 else rng.uniform(0.0, 0.4, 2)
        _, reward, terminated, _, info = env.step(a.astype(np.float32))
        if terminated:
            break
        t = info["reward_terms"]
        applied = np.array([info["voltage_flexor"], info["voltage_extensor"]]) / vmax
        f = np.array([info["tension_flexor"], info["tension_extensor"]])
        f_prev = np.array([prev["tension_flexor"], prev["tension_extensor"]])
        assert t["track"] == pytest.approx((info["joint_angle"] - info["reference"]) ** 2)
        assert t["fluct"] == pytest.approx(np.sum((f - f_prev) ** 2))
        assert t["slack"] == pytest.approx(np.sum(np.clip(1 - f / r.slack_band, 0, 1) ** 2))
        assert t["effort"] == pytest.approx(np.sum(applied ** 2))
        assert t["rate"] == pytest.approx(np.sum((applied - a_prev) ** 2))
        cost = sum(weights[k] * t[k] for k in weights)
        assert info["cost"] == pytest.approx(min(cost, r.terminal_step_cost))
        assert reward == pytest.approx(r.terminal_step_cost - info["cost"])
        for name in seen:
            seen[name] += t[name]
        prev, a_prev = info, applied
    assert all(v > 0 for v in seen.values()), seen  # every term was at work
