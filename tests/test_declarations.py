"""Every declared parameter under the same checks, at values nobody wrote a test for.

Each numeric field of the plant, sensor and task sections is drawn from its validated
range (a factor 1/2-2 on a positive default, [0, 2 × default] or a unit range around a
zero default), so a new field in ``tendon_gym.core.params`` is checked as soon as it is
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

from tendon_gym.core import energy, geometry
from tendon_gym.core.config import EnvConfig
from tendon_gym.core.dynamics import mech_derivative, switches_on, tensions
from tendon_gym.core.energy import mechanical_energy
from tendon_gym.core.lanes import lane_params
from tendon_gym.core.layout import N_MECH, S_TMF, S_WJ, S_WME, S_WMF, pack_params
from tendon_gym.core.params import ANY, INT_NONNEG, INT_POS, NONNEG, POS, SECTIONS
from tendon_gym.env import TendonArmEnv
from tendon_gym.vector import TendonArmVectorEnv

pytestmark = pytest.mark.fast  # make check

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
def configs(draw, guarded: bool = True) -> EnvConfig:
    """An EnvConfig with every drawn field at a value of its range (invalid
    combinations, which construction rejects naming the field, are discarded). With
    ``guarded=False`` the stability guard is not asked: a plant it would reject is drawn
    too (for checks of the right-hand side that do not integrate it)."""
    from unittest import mock

    from tendon_gym.core import config as params

    sections = {}
    for name in DRAWN:
        fields = [f for s, f in FIELDS if s == name]
        us = draw(st.lists(st.floats(0.0, 1.0), min_size=len(fields), max_size=len(fields)))
        sections[name] = {f.name: _value(f, u) for f, u in zip(fields, us, strict=True)}
    sections["task"]["kind"] = "moves"
    try:
        if guarded:
            return EnvConfig.from_overrides(**sections)
        with mock.patch.object(params, "check_stability", lambda cfg: None):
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
    from tendon_gym.core.dynamics import colocated_joint_estimate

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


#: the speed rows of a mechanical state (motors, joint)
SPEEDS = [S_WMF - S_TMF, S_WME - S_TMF, S_WJ - S_TMF]


def _states(cfg: EnvConfig, rng: np.random.Generator, n: int) -> tuple[np.ndarray,
                                                                         np.ndarray]:
    """``n`` taut states of the declaration (:func:`geometry.static_states`) with the
    joint in 90 % of its range, tensions of 5-40 N, speeds of 0.05-3 rad/s, and currents
    of 0-0.3 A."""
    theta = rng.uniform(-0.9, 0.9, n) * cfg.link.joint_limit
    xs = geometry.static_states(theta, rng.uniform(5, 40, n), rng.uniform(5, 40, n), cfg)
    xs[:, SPEEDS] = rng.uniform(0.05, 3.0, (n, len(SPEEDS)))
    return xs, rng.uniform(0.0, 0.3, (n, 2))


def _balance(cfg: EnvConfig, rng: np.random.Generator) -> None:
    """dE/dt of the declared stored energy along the right-hand side = the declared
    supplied power − every declared dissipation, at random taut states (Coulomb
    friction, without a derivative, off), and every declared dissipation ≥ 0: the
    elements come from :mod:`tendon_gym.core.energy`, not from this test."""
    cfg = dataclasses.replace(cfg, motor=cfg.motor.replace(coulomb=0.0))
    m = cfg.motor
    p = pack_params(cfg, 1)
    checked = 0
    states = []
    xs, currents = _states(cfg, rng, 12)
    for x, cur in zip(xs, currents, strict=True):
        # every speed both ways: a force whose power depends on a speed's sign (a friction
        # law that adds energy one way, a sgn(ω) factor) shows on one side
        for signs in ((1, 1, 1), (-1, -1, -1), (1, -1, 1), (-1, 1, -1)):
            y = x.copy()
            y[SPEEDS] *= signs
            states.append((y, cur))
    for x, cur in states:
        headroom = m.bus_voltage - m.resistance * cur - m.back_emf * np.abs(x[SPEEDS[:2]])
        if (headroom <= 0).any() or min(geometry.stretches(x, cfg)) <= 0:
            continue  # the supply limit or a slack tendon: not the smooth balance
        f = mech_derivative(x, cur, p)
        if min(_pull(x, p)) <= 0:
            continue  # a tendon released faster than it can follow: its tension clamps
        h = 1e-7
        grad = np.array([(mechanical_energy(x + h * e, cfg) - mechanical_energy(x - h * e, cfg))
                         / (2 * h) for e in np.eye(N_MECH)])
        lost = energy.dissipation(x, cfg)
        assert all(v >= 0 for v in lost.values()), lost  # every element is passive
        diss = sum(lost.values())
        expect = sum(energy.supplied_power(x, cur, cfg).values()) - diss
        # the size of the terms that cancel (finite differences round off in each)
        scale = float(np.abs(grad * f).sum()) + abs(diss) + 1e-3
        assert grad @ f == pytest.approx(expect, abs=2e-5 * scale)
        checked += 1
    assert checked >= 8


def _pull(x: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Each tendon's tension (N) at ``x`` by the kernel's own law (0 where it clamps)."""
    w = lane_params(p)
    return tensions(*(float(v) for v in x[:6]), w, 0, switches_on(w, 1))


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(guarded=False), seed=st.integers(0, 2**16))
def test_the_right_hand_side_balances_power_for_every_parameter_drawn(cfg, seed):
    """The power balance, for every drawn plant, the stability guard's verdict aside (a
    force whose slope the guard rejects everywhere, such as one with a sgn(ω), must
    still show here)."""
    from unittest import mock

    from tendon_gym.core import config as params

    with mock.patch.object(params, "check_stability", lambda cfg: None):
        _balance(cfg, np.random.default_rng(seed))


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
    from tendon_gym.core.snapshot import Snapshot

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


def test_the_stability_guard_looks_over_the_operating_range():
    """The guard linearises at the joint limits and at the safe tension, not only at rest,
    with the motors over every angle they reach with both tendons taut and moving either
    way, and names the point of the stiffest mode when it rejects a plant."""
    from tendon_gym.core.config import guard_points

    cfg = EnvConfig()
    xs, currents = guard_points(cfg)
    lim = cfg.link.joint_limit
    assert xs[:, 4].min() == pytest.approx(-lim) and xs[:, 4].max() == pytest.approx(lim)
    tension = currents * cfg.motor.torque_constant / cfg.tendon.drive_radius
    assert tension.max() == pytest.approx(cfg.tendon.safe_tension)
    assert tension.min() == pytest.approx(0.02 * cfg.tendon.safe_tension)
    for col in (0, 2):  # the motor angles: no gap wider than 0.15 rad in what they reach
        assert np.diff(np.sort(xs[:, col])).max() < 0.15
    for col in (1, 3, 5):  # speeds of both signs
        assert xs[:, col].min() < 0 < xs[:, col].max()
    assert min(np.min(geometry.stretches(xs, cfg), axis=1)) > 0  # every point taut
    with pytest.raises(ValueError, match="joint at .* rad and the tendons at"):
        EnvConfig.from_overrides(tendon={"stiffness": 3e8})


def _random_taut_states(cfg: EnvConfig, rng: np.random.Generator, n: int
                        ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` states drawn uniformly over the declared operating range with both tendons
    taut (the joint anywhere in its range, tensions in 2-100 % of the safe one, speeds up
    to the guard's either way), and the currents that hold those tensions."""
    m, t, lk = cfg.motor, cfg.tendon, cfg.link
    theta = rng.uniform(-1, 1, n) * lk.joint_limit
    tf, te = (rng.uniform(0.02, 1.0, n) * t.safe_tension for _ in range(2))
    w_m = 0.5 * min(m.bus_voltage / m.back_emf if m.back_emf > 0 else math.inf,
                    cfg.sensors.velocity_limit)
    w_j = 0.2 * w_m * t.drive_radius / float(geometry.moment_arm(0.0, cfg))
    xs = geometry.static_states(theta, tf, te, cfg)
    xs[:, SPEEDS] = rng.uniform(-1, 1, (n, 3)) * np.array([w_m, w_m, w_j])
    return xs, np.stack([tf, te], axis=1) * (t.drive_radius / m.torque_constant)


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(), seed=st.integers(0, 2**16))
def test_every_plant_the_guard_accepts_is_stable_anywhere_in_its_range(cfg, seed):
    """Whatever the guard's own points, a plant it lets through (every drawn config here
    was constructed, so accepted) has |λ| h inside RK4's stability region at states drawn
    at random over the declared range: a stiffness the guard's points miss fails this."""
    from tendon_gym.core.layout import P_FMJ, P_HFMJ
    from tendon_gym.core.linearize import jacobians

    xs, currents = _random_taut_states(cfg, np.random.default_rng(seed), 200)
    p = pack_params(cfg, 1)
    p[P_FMJ] = p[P_HFMJ] = 0.0
    lam = np.abs(np.linalg.eigvals(jacobians(p, xs, currents, 1e-7))).max(axis=1)
    assert lam.max() * cfg.sim.dt / cfg.sim.substeps < 2.78


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(), seed=st.integers(0, 2**16))
def test_the_integrator_integrates_the_one_right_hand_side(cfg, seed):
    """One control period of the kernel's RK4 from a state with both motors slipping
    (their friction's sign fixed) equals RK4 over ``mech_derivative`` with the same
    substeps: a force written where the integrator sees it but the right-hand side (so
    the linearisation, the guard and the LQR) does not, or the other way, fails this."""
    from tendon_gym.core.dynamics import advance_batch
    from tendon_gym.core.layout import N_STATE, S_IE, S_IF, S_TMF

    cfg = dataclasses.replace(cfg, motor=cfg.motor.replace(current_lag=0.0))
    rng = np.random.default_rng(seed)
    xs, currents = _random_taut_states(cfg, rng, 8)
    p = pack_params(cfg, 100)
    h = cfg.sim.dt / cfg.sim.substeps
    checked = 0
    for x0, cur in zip(xs, currents, strict=True):
        x0[[1, 3]] = np.sign(x0[[1, 3]] + 1e-12) * (2.0 + np.abs(x0[[1, 3]]))  # slipping
        m = cfg.motor
        if (m.bus_voltage - m.resistance * np.abs(cur) - m.back_emf * np.abs(x0[[1, 3]])
                <= 0.5).any():
            continue  # the supply limit engaged: a clip, not the smooth right-hand side
        st_ = np.zeros((1, N_STATE))
        st_[0, S_TMF:S_TMF + N_MECH] = x0
        st_[0, [S_IF, S_IE]] = cur
        advance_batch(st_, cur[None, :].copy(), p[None, :])
        x = x0.copy()
        for _ in range(cfg.sim.substeps):
            k1 = mech_derivative(x, cur, p)
            k2 = mech_derivative(x + 0.5 * h * k1, cur, p)
            k3 = mech_derivative(x + 0.5 * h * k2, cur, p)
            k4 = mech_derivative(x + h * k3, cur, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if np.sign(x[1]) != np.sign(x0[1]) or np.sign(x[3]) != np.sign(x0[3]):
            continue  # a motor stopped within the period: friction switched
        got = st_[0, S_TMF:S_TMF + N_MECH]
        scale = np.abs(x - x0) + 1e-9
        np.testing.assert_allclose(got - x0, x - x0, rtol=1e-6, atol=1e-6 * scale.max())
        checked += 1
    assume(checked > 0)


# ---------------------------------------------------------------- every declared state row
#: every optional term and option on: the switched path friction, a disturbance, sensor
#: dropouts, the current lag, an external force, moves with a preview
EVERY_TERM = dict(tendon={"path_friction": 0.5, "friction_velocity": 0.02},
                  disturbance={"kind": "impulses", "magnitude": 3.0, "rate": 20.0},
                  sensors={"dropout_prob": 0.05, "dropout_steps": 3},
                  link={"external_force": 1.0},
                  task={"kind": "moves", "preview_points": 2, "preview_spacing": 0.1})


def _run(env: TendonArmEnv, rng: np.random.Generator, steps: int) -> list[np.ndarray]:
    out = []
    for _ in range(steps):
        env.step(rng.uniform(-0.2, 0.6, 2).astype(np.float32))
        out.append(env.state)
    return out


def _scrambled(env: TendonArmEnv, rng: np.random.Generator) -> None:
    """Every declared state row of ``env`` set to a value no episode would have."""
    from tendon_gym.core.layout import N_STATE

    env._batch.set_state(0, list(range(N_STATE)), rng.uniform(-3.0, 3.0, N_STATE))


def test_a_reset_sets_every_declared_state_row():
    """A reset leaves nothing of the episode before: from any state, every row of the
    declaration (:data:`tendon_gym.core.layout.STATE`) is what a fresh env's reset with
    the same seed gives, and so is the episode after it."""
    rng = np.random.default_rng(3)
    fresh, used = TendonArmEnv(**EVERY_TERM), TendonArmEnv(**EVERY_TERM)
    used.reset(seed=1)
    _run(used, rng, 50)
    _scrambled(used, rng)
    o1, _ = fresh.reset(seed=9)
    o2, _ = used.reset(seed=9)
    assert np.array_equal(o1, o2)
    assert np.array_equal(fresh.state, used.state)
    assert all(np.array_equal(a, b) for a, b in zip(_run(fresh, np.random.default_rng(5), 80),
                                                    _run(used, np.random.default_rng(5), 80),
                                                    strict=True))


def test_a_snapshot_restores_every_declared_state_row():
    """``set_state`` puts back every row of the declaration, with every term on: an env
    scrambled and then restored continues exactly as the env the snapshot came from."""
    rng = np.random.default_rng(4)
    a, b = TendonArmEnv(**EVERY_TERM), TendonArmEnv(**EVERY_TERM)
    a.reset(seed=2)
    b.reset(seed=7)
    _run(a, rng, 60)
    snap = a.get_state()
    _scrambled(b, rng)
    b.set_state(snap)
    assert np.array_equal(a.state, b.state)
    assert all(np.array_equal(x, y) for x, y in zip(_run(a, np.random.default_rng(6), 80),
                                                    _run(b, np.random.default_rng(6), 80),
                                                    strict=True))


def test_an_episode_starts_at_rest_in_the_declared_model():
    """The reset state is an equilibrium of the one right-hand side (every mechanical row
    of ``mech_derivative`` is 0 with the holding currents), and the tension rows and the
    filters start at the tensions the kernel's law gives there: a mechanical state whose
    start value the reset misses moves at once and fails this."""
    from tendon_gym.core.layout import N_MECH, S_FE, S_FF, S_IE, S_IF, S_SE, S_SF

    for kw in ({}, EVERY_TERM):
        env = TendonArmEnv(**{**kw, "link": {"external_force": 0.0}})
        env.reset(seed=0)
        s = env.state
        p = env._batch.params[0]
        x = s[S_TMF:S_TMF + N_MECH]
        np.testing.assert_allclose(mech_derivative(x, s[[S_IF, S_IE]], p), 0.0, atol=1e-9)
        f = _pull(x, p)
        np.testing.assert_allclose(s[[S_FF, S_FE]], f, rtol=1e-12)
        np.testing.assert_allclose(s[[S_SF, S_SE]], f, rtol=1e-12)


def test_the_guard_points_are_static_states_of_the_declared_model():
    """The stability guard's points (:func:`tendon_gym.core.config.guard_points`) are full
    mechanical states whose tendons carry what the currents hold: with their speeds set to
    0, every motor's acceleration vanishes (the kernel's tension equals the one asked
    for). A mechanical state left out of :func:`~tendon_gym.core.geometry.static_states`
    fails this."""
    from tendon_gym.core.config import guard_points

    for kw in ({}, {"tendon": {"path_friction": 0.5}}):
        cfg = EnvConfig.from_overrides(**kw)
        xs, currents = guard_points(cfg)
        assert xs.shape == (len(currents), N_MECH)
        p = pack_params(cfg, 1)
        for x, cur in zip(xs, currents, strict=True):
            x = x.copy()
            x[SPEEDS] = 0.0
            d = mech_derivative(x, cur, p)
            # (Coulomb friction holds a motor at rest: without it, exactly balanced)
            assert abs(d[S_WMF - S_TMF]) < 1e-6 and abs(d[S_WME - S_TMF]) < 1e-6
