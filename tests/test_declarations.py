"""Every declared parameter under the same checks, at values nobody wrote a test for.

Each numeric field of the plant, sensor and task sections is drawn from its validated
range (a factor 1/2-2 on a positive default, [0, 2 × default] or a unit range around a
zero default), so a new field in ``tendon_gym.params`` is checked as soon as it is
declared: the right-hand side balances power against the stored energy of the geometry's
declaration, the single env equals rows of the second and third lane blocks of a vector
env bit for bit, states stay finite wherever the stability guard lets a plant through.
Also: the moment arm is the take-up's derivative, parameters reach the kernels only
through an ``EnvConfig``, and the stability guard looks over the whole operating range.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tendon_gym import geometry
from tendon_gym.dynamics import mech_derivative, mechanical_energy
from tendon_gym.env import TendonArmEnv
from tendon_gym.layout import N_MECH, pack_params
from tendon_gym.params import (
    ANY,
    INT_NONNEG,
    INT_POS,
    NONNEG,
    POS,
    SECTIONS,
    EnvConfig,
)
from tendon_gym.vector import TendonArmVectorEnv

#: the sections whose numeric fields are drawn (sim sets the integrator; reward weighs)
DRAWN = ("motor", "tendon", "link", "sensors", "task")
#: fields whose change reshapes the env rather than the plant (the observation's length)
FIXED = {("task", "preview_points")}


def numeric_fields() -> list[tuple[str, dataclasses.Field]]:
    out = []
    for name in DRAWN:
        for f in dataclasses.fields(SECTIONS[name]):
            if f.metadata.get("check") in (POS, NONNEG, ANY, INT_POS, INT_NONNEG) and (
                    name, f.name) not in FIXED:
                out.append((name, f))
    return out


FIELDS = numeric_fields()


def _value(f: dataclasses.Field, u: float) -> float | int:
    """A value of field ``f`` at unit coordinate ``u`` of its validated range."""
    d, check = f.default, f.metadata["check"]
    if check in (INT_POS, INT_NONNEG):
        lo = 1 if check == INT_POS else 0
        return int(round(lo + u * max(2 * d, lo + 1) - u * lo))
    if check == POS:
        return d * 2.0 ** (2 * u - 1)  # d/2 … 2d
    if d == 0:
        return u if check == NONNEG else 2 * u - 1
    return 2 * d * u if check == NONNEG else d * (2 * u)  # 0 … 2d (any sign: 0 … 2d)


@st.composite
def configs(draw) -> EnvConfig:
    """An EnvConfig with every drawn field at a value of its range (invalid
    combinations, which construction rejects naming the field, are discarded)."""
    sections = {}
    for name in DRAWN:
        fields = [f for s, f in FIELDS if s == name]
        us = draw(st.lists(st.floats(0.0, 1.0), min_size=len(fields), max_size=len(fields)))
        sections[name] = {f.name: _value(f, u) for f, u in zip(fields, us, strict=True)}
    sections["task"]["kind"] = "moves"
    try:
        return EnvConfig.from_overrides(**sections)
    except ValueError:
        assume(False)


def test_every_numeric_field_is_drawn():
    names = {f"{s}.{f.name}" for s, f in FIELDS}
    assert {"tendon.joint_radius", "motor.back_emf", "link.stiffness", "sensors.pot_bits",
            "task.move_speed_max"} <= names
    assert len(names) > 50


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(cfg=configs())
def test_the_moment_arm_is_the_take_ups_derivative_and_eq_11_inverts_it(cfg):
    from tendon_gym.dynamics import colocated_joint_estimate

    theta = np.linspace(-cfg.link.joint_limit, cfg.link.joint_limit, 41)
    eps = 1e-6
    slope = (geometry.take_up(theta + eps, cfg) - geometry.take_up(theta - eps, cfg)) / (2 * eps)
    np.testing.assert_allclose(geometry.moment_arm(theta, cfg), slope, rtol=1e-6,
                               atol=1e-9 * cfg.tendon.joint_radius)
    assert geometry.take_up(0.0, cfg) == 0.0
    # eq (11) gives the joint angle of a static state with both tendons taut
    theta = theta[np.abs(theta) < 0.9 * cfg.link.joint_limit]
    f_f, f_e = 15.0, 25.0
    tmf, tme = geometry.motor_angles_for(theta, f_f, f_e, cfg)
    np.testing.assert_allclose(colocated_joint_estimate(tmf, tme, f_f, f_e, cfg), theta,
                               atol=1e-9)


def _balance(cfg: EnvConfig, rng: np.random.Generator) -> None:
    """dE/dt of the declared energy along the right-hand side = input power − every
    dissipation, at random taut states (Coulomb friction, without a derivative, off)."""
    cfg = dataclasses.replace(cfg, motor=cfg.motor.replace(coulomb=0.0))
    m, t, lk = cfg.motor, cfg.tendon, cfg.link
    p = pack_params(cfg, 1)
    checked = 0
    for _ in range(20):
        theta = rng.uniform(-0.9, 0.9) * lk.joint_limit
        tf, te = geometry.motor_angles_for(theta, rng.uniform(5, 40), rng.uniform(5, 40), cfg)
        x = np.array([float(tf), rng.uniform(-0.5, 0.5), float(te), rng.uniform(-0.5, 0.5),
                      theta, rng.uniform(-1, 1)])
        cur = rng.uniform(0.0, 0.3, 2)
        headroom = m.bus_voltage - m.resistance * cur - m.back_emf * np.abs(x[[1, 3]])
        if (headroom <= 0).any() or min(geometry.stretches(x, cfg)) <= 0:
            continue  # the supply limit or a slack tendon: not the smooth balance
        f = mech_derivative(x, cur, p)
        h = 1e-7
        grad = np.array([(mechanical_energy(x + h * e, cfg) - mechanical_energy(x - h * e, cfg))
                         / (2 * h) for e in np.eye(N_MECH)])
        # stretch rates from the declaration, along the motion
        rate = [(a - b) / (2 * h) for a, b in zip(geometry.stretches(x + h * f, cfg),
                                                   geometry.stretches(x - h * f, cfg),
                                                   strict=True)]
        diss = sum(t.damping * d * d + t.path_friction * math.tanh(d / t.friction_velocity) * d
                   for d in rate)
        expect = (m.torque_constant * (cur[0] * x[1] + cur[1] * x[3])
                  - m.damping * (x[1] ** 2 + x[3] ** 2) - lk.damping * x[5] ** 2 - diss
                  - lk.length * lk.external_force * x[5])
        # the size of the terms that cancel (finite differences round off in each)
        scale = float(np.abs(grad * f).sum()) + abs(diss) + 1e-3
        assert grad @ f == pytest.approx(expect, abs=2e-5 * scale)
        checked += 1
    assert checked >= 5


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(), seed=st.integers(0, 2**16))
def test_every_parameter_drawn_keeps_the_physics_true(cfg, seed):
    rng = np.random.default_rng(seed)
    _balance(cfg, rng)
    # the single env and rows of the second and third lane blocks of a vector env
    n, rows = 150, (70, 140)
    venv = TendonArmVectorEnv(num_envs=n, config=cfg, max_episode_steps=10**6, num_threads=1)
    obs, _ = venv.reset(seed=seed)
    singles = {r: TendonArmEnv(config=cfg) for r in rows}
    firsts = {r: e.reset(seed=seed + r)[0] for r, e in singles.items()}
    for r in rows:
        assert np.array_equal(obs[r], firsts[r])
    alive = dict.fromkeys(rows, True)  # until the row's episode ends (then it autoresets)
    for _ in range(60):
        a = rng.uniform(-0.2, 0.6, (n, 2)).astype(np.float32)
        obs, rew, term, trunc, _ = venv.step(a)
        state = venv._batch.state
        assert np.isfinite(obs).all()
        for r, env in singles.items():
            if alive[r]:
                o, rr, t_single, *_ = env.step(a[r])
                assert np.array_equal(o, obs[r]) and rr == rew[r] and t_single == term[r]
                assert np.array_equal(env.state, state[r])
                alive[r] = not (term[r] or trunc[r])
        assert np.isfinite(state[~(term | trunc)]).all()


def test_parameters_reach_the_kernels_only_through_an_env_config():
    """At construction, at randomised resets, on restoring snapshots (a planner's held
    reference included) and with set_config, every env's parameter row is its episode
    config's packed row."""
    from tendon_gym.snapshot import Snapshot

    def consistent(batch) -> bool:
        return all(np.array_equal(batch.params[i], pack_params(c, batch.horizons[i]))
                   for i, c in enumerate(batch.episode_configs))

    mixed = [EnvConfig(), EnvConfig.from_overrides(tendon={"stiffness": 4e4}, task="step")]
    venv = TendonArmVectorEnv(num_envs=2, configs=mixed, randomize={
        "tendon.damping": (0.5, 2.0)})
    venv.reset(seed=0)
    assert consistent(venv._batch)
    for _ in range(600):  # through the step episode's end and its randomised reset
        venv.step(np.full((2, 2), 0.15, dtype=np.float32))
    assert consistent(venv._batch)
    snap = venv.get_state()
    assert isinstance(snap, Snapshot)
    other = TendonArmVectorEnv(num_envs=2)
    other.set_state(snap.with_held_reference(0.9))
    assert consistent(other._batch)
    other._batch.set_config(1, EnvConfig.from_overrides(link={"damping": 0.02}))
    other._batch.episode_configs[1] = EnvConfig.from_overrides(link={"damping": 0.02})
    assert consistent(other._batch)
    bad = dataclasses.replace(snap, params=snap.params + 1.0)
    with pytest.raises(ValueError, match="episode config"):
        other.set_state(bad)


def test_the_stability_guard_looks_over_the_operating_range(monkeypatch):
    """The guard linearises at the joint limits and at the safe tension, not only at rest,
    and names the point of the stiffest mode when it rejects a plant."""
    import tendon_gym.dynamics as dynamics
    from tendon_gym import params

    points = []
    real = dynamics.linearize

    def spy(cfg, x=None, current=None, eps=1e-7):
        points.append((float(x[4]), tuple(geometry.stretches(x, cfg))))
        return real(cfg, x, current, eps)

    monkeypatch.setattr(dynamics, "linearize", spy)
    params._stiffest.cache_clear()
    cfg = EnvConfig.from_overrides(link={"damping": 0.0011})  # a plant not yet cached
    lim = cfg.link.joint_limit
    thetas = sorted({round(p[0], 9) for p in points})
    assert thetas[0] == pytest.approx(-lim) and thetas[-1] == pytest.approx(lim)
    tensions = {round(cfg.tendon.stiffness * p[1][0]) for p in points}
    assert {round(cfg.tendon.safe_tension), round(0.02 * cfg.tendon.safe_tension)} <= tensions
    with pytest.raises(ValueError, match="joint at .* rad and both tendons at"):
        EnvConfig.from_overrides(tendon={"stiffness": 3e8})
