"""Property-based tests: over plant variations and action sequences the simulation stays
physical (finite state, tensions ≥ 0) and the API stays inside its spaces."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tendon_gym.core.layout import N_MECH

from .conftest import make_env

pytestmark = pytest.mark.fast  # make check

scale = st.floats(0.5, 2.0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    inertia=scale, coulomb=scale, stiffness=scale, damping=scale, pretension=scale,
    link_inertia=scale, force=st.floats(-4.0, 4.0), seed=st.integers(0, 2**31 - 1),
    kind=st.sampled_from(["uniform", "bang_bang", "extreme"]),
    task=st.sampled_from(["step", "sine", "random_steps", "chirp"]),
)
def test_randomised_plants_stay_physical(inertia, coulomb, stiffness, damping, pretension,
                                         link_inertia, force, seed, kind, task):
    env = make_env(
        task=task,
        motor={"inertia": 4e-3 * inertia, "coulomb": 0.1 * coulomb},
        tendon={"stiffness": 3.33e4 * stiffness, "damping": 40.0 * damping,
                "pretension": 20.0 * pretension},
        link={"inertia": 3.1e-3 * link_inertia, "external_force": force},
    )
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    for k in range(300):
        if kind == "uniform":
            a = rng.uniform(-1, 1, 2)
        elif kind == "bang_bang":
            a = np.sign(rng.uniform(-1, 1, 2)) if k % 25 == 0 or k == 0 else a
        else:
            a = rng.choice([-3.0, 3.0], 2)
        obs, r, term, _, info = env.step(a)
        assert env.observation_space.contains(obs)
        assert np.isfinite(r)
        assert info["tension_flexor"] >= 0.0 and info["tension_extensor"] >= 0.0
        if term:
            assert info["termination_reason"] != "non_finite_state"
            obs, _ = env.reset()
        assert np.isfinite(env.state[:N_MECH]).all()


factor = st.tuples(st.floats(0.5, 1.0), st.floats(1.0, 2.0))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(stiff=factor, damp=factor, inertia=factor, coulomb=factor, link=factor,
       force=st.floats(0.0, 4.0), delay=st.integers(0, 3), seed=st.integers(0, 2**31 - 1))
def test_randomisation_ranges_keep_the_env_inside_its_spaces(stiff, damp, inertia, coulomb,
                                                             link, force, delay, seed):
    env = make_env(
        task="random_steps", action_delay=(0, delay), obs_delay=(0, delay),
        randomize={"tendon.stiffness": stiff, "tendon.damping": damp,
                   "motor.inertia": inertia, "motor.coulomb": coulomb,
                   "link.inertia": link,
                   "link.external_force": {"low": -force, "high": force,
                                           "relative": False}})
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(200):
        obs, r, term, _, info = env.step(rng.uniform(-1, 1, 2))
        assert env.observation_space.contains(obs) and np.isfinite(r)
        assert min(info["tension_flexor"], info["tension_extensor"]) >= 0.0
        if term:
            assert info["termination_reason"] != "non_finite_state"
            env.reset()
