"""The plant with every optional term on, against an independent reference integrator,
and the single env against the vector env with the same configuration.

On at once: path friction, an external tip force, each disturbance kind, the current
lag, a randomised plant, the supply limit reached (full-voltage commands at speed) and
slack tendons. The motors' Coulomb friction is off here: its stick/slip switching has no
smooth reference (its tests are the static-friction and breakaway ones in
test_dynamics.py, and its first-order error is measured by benchmarks/accuracy.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tendon_gym.core.layout import S_FDIST, S_IE, S_IF, S_TJ, S_TME, S_TMF, S_WJ, S_WME, S_WMF
from tendon_gym.core.params import SensorParams
from tendon_gym.env import TendonArmEnv
from tendon_gym.vector import TendonArmVectorEnv

from .conftest import assert_vector_matches_singles, reference_rhs

MECH = [S_TMF, S_WMF, S_TME, S_WME, S_TJ, S_WJ]


def all_terms(kind: str) -> dict:
    return dict(task="random_steps", disturbance={"kind": kind, "magnitude": 3.0, "rate": 20.0},
                tendon={"path_friction": 0.5, "friction_velocity": 0.02},
                link={"external_force": 1.0}, motor={"coulomb": 0.0},
                randomize={"tendon.stiffness": (0.7, 1.2), "link.inertia": (0.8, 1.3),
                           "motor.back_emf": (0.9, 1.1)})


def _actions(rng: np.random.Generator, n: int) -> np.ndarray:
    """Piecewise-constant commands: moderate ones, full-voltage bursts (supply limit at
    speed) and releases (slack)."""
    out = []
    while len(out) < n:
        kind = rng.integers(3)
        if kind == 0:
            a = rng.uniform(0.0, 0.4, 2)
        elif kind == 1:
            a = np.array([1.0, -0.2]) if rng.random() < 0.5 else np.array([-0.2, 1.0])
        else:
            a = np.array([-0.6, 0.3]) if rng.random() < 0.5 else np.array([0.3, -0.6])
        out += [a] * int(rng.integers(5, 40))
    return np.array(out[:n])


def _worst_errors(kind: str, substeps: int) -> tuple[float, float, dict[str, int]]:
    """Worst per-period |env − reference| of the angles (rad) and speeds (rad/s) over 400
    periods from the same state each period, and how often each term was active."""
    env = TendonArmEnv(**all_terms(kind), sensors=SensorParams.ideal(),
                       sim={"substeps": substeps})
    env.reset(seed=4)
    worst_angle = worst_speed = 0.0
    seen = {"slack": 0, "supply": 0, "disturbance": 0, "episodes": 1}
    for a in _actions(np.random.default_rng(1), 400):
        cfg = env.episode_config  # (randomised: a new plant each episode)
        m = cfg.motor
        y = np.concatenate([env.state[MECH], env.state[[S_IF, S_IE]]])
        _, _, term, _, info = env.step(a)
        if term:  # (a limit reached: the final state is off the model's range) next episode
            env.reset()
            seen["episodes"] += 1
            continue
        i_cmd = np.clip(m.amp_gain * m.voltage_max * np.clip(a, -1, 1), -m.current_max,
                        m.current_max)
        f_dist = float(env.state[S_FDIST])
        sol = solve_ivp(reference_rhs(cfg, i_cmd, f_dist), (0.0, env.dt), y, method="DOP853",
                        rtol=1e-11, atol=1e-13)
        d = np.abs(env.state[MECH] - sol.y[:6, -1])
        worst_angle = max(worst_angle, float(d[[0, 2, 4]].max()))
        worst_speed = max(worst_speed, float(d[[1, 3, 5]].max()))
        seen["slack"] += info["slack"]
        seen["disturbance"] += f_dist != 0.0
        for k, w in ((S_IF, S_WMF), (S_IE, S_WME)):  # the winding current at its limit
            lim = (m.bus_voltage - m.back_emf * abs(env.state[w])) / m.resistance
            seen["supply"] += abs(env.state[k]) >= lim - 1e-9
    return worst_angle, worst_speed, seen


@pytest.mark.parametrize("kind", ["impulses", "steps", "noise"])
def test_every_term_on_matches_an_independent_reference(kind):
    """Small at the default 4 substeps (measured: angles ≤ 1.2e-5 rad, speeds ≤ 8e-3
    rad/s per period) and shrinking at 16 substeps (measured 2-17x): the difference is
    integration error, not a term the two models disagree on (which would not shrink).
    The worst periods are a tendon going slack or taut: RK4 does not locate the kink of
    the tension law, so there it is only first order (4 → 16 → 64 substeps: 2.3e-3 →
    1.2e-3 → 2.1e-4 rad/s with the noise disturbance), elsewhere fourth."""
    a4, s4, seen = _worst_errors(kind, 4)
    assert all(v > 0 for k, v in seen.items()), seen  # every term was exercised
    assert a4 < 5e-5 and s4 < 0.03, (a4, s4)
    a16, s16, _ = _worst_errors(kind, 16)
    assert a16 < a4 / 1.5 and s16 < s4 / 1.5, (a4, a16, s4, s16)


def test_every_term_on_single_envs_match_the_vector_env_bit_for_bit():
    kw = {**all_terms("noise"), "action_delay": (0, 2), "obs_delay": 1,
          "sensors": {"dropout_prob": 0.02}}
    seeds = [3, 4, 5]
    venv = TendonArmVectorEnv(num_envs=3, max_episode_steps=300, **kw)
    venv.reset(seed=seeds)
    singles = []
    for s in seeds:
        e = TendonArmEnv(**kw)
        e.reset(seed=s)
        singles.append(e)
    acts = np.stack([_actions(np.random.default_rng(i), 700) for i in range(3)], axis=1)
    # the singles have no TimeLimit: truncate them as the vector env does
    from gymnasium.wrappers import TimeLimit

    singles = [TimeLimit(e, 300) for e in singles]
    for e, s in zip(singles, seeds, strict=True):
        e.reset(seed=s)
    assert assert_vector_matches_singles(venv, singles, acts) >= 2
