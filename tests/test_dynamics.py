"""The plant against independent references: scipy, equilibria, energy, linearisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.dynamics import advance_batch, colocated_joint_estimate, mech_derivative
from tendon_gym.core.energy import mechanical_energy
from tendon_gym.core.layout import (
    N_STATE,
    S_IE,
    S_IF,
    S_TJ,
    S_TME,
    S_TMF,
    S_WJ,
    S_WME,
    S_WMF,
    pack_params,
)
from tendon_gym.core.linearize import linear_matrices
from tendon_gym.core.params import SensorParams, TendonParams

from .conftest import hold, make_env, reference_rhs

pytestmark = pytest.mark.fast  # make check

MECH = [S_TMF, S_WMF, S_TME, S_WME, S_TJ, S_WJ]


# With the ideal amplifier the RK4 error is far below 1e-9; the 0.5 ms current lag is a
# forcing as fast as the 0.5 ms substep, which RK4 resolves to ~1e-5 rad/s per period.
@pytest.mark.parametrize(("lag", "tol"), [(0.0, 1e-9), (5e-4, 3e-5)])
def test_matches_solve_ivp_without_friction_or_slack(lag, tol):
    env = make_env(task="step", motor={"coulomb": 0.0, "current_lag": lag},
                   sensors=SensorParams.ideal())
    cfg = env.config
    env.reset(seed=0)
    y = np.concatenate([env.state[MECH], env.state[[S_IF, S_IE]]])
    h = hold(env)
    worst = 0.0
    for k in range(300):
        a = np.array([h + 0.1 + 0.1 * math.sin(2 * math.pi * 3 * k * env.dt),
                      h + 0.1 - 0.1 * math.sin(2 * math.pi * 3 * k * env.dt)])
        _, _, term, _, info = env.step(a)
        assert not term
        assert min(info["tension_flexor"], info["tension_extensor"]) > 1.0  # stays taut
        i_cmd = cfg.motor.amp_gain * cfg.motor.voltage_max * a
        sol = solve_ivp(reference_rhs(cfg, i_cmd), (0.0, env.dt), y, method="DOP853",
                        rtol=1e-11, atol=1e-13)
        y = sol.y[:, -1]
        worst = max(worst, float(np.max(np.abs(env.state[MECH] - y[:6]))))
        y[:6] = env.state[MECH]  # compare one period at a time, from the same state
    assert worst < tol, worst


def test_rest_at_zero_with_equal_tensions_under_holding_torque():
    env = make_env(task="step", sensors=SensorParams.ideal())
    env.reset(seed=0)
    a = np.full(2, hold(env))
    for _ in range(1000):
        _, _, _, _, info = env.step(a)
    assert abs(info["joint_angle"]) < 1e-12
    assert info["tension_flexor"] == pytest.approx(env.config.tendon.pretension, abs=1e-9)
    assert info["tension_flexor"] == pytest.approx(info["tension_extensor"], abs=1e-9)


@pytest.mark.parametrize("substeps", [2, 4, 8])
def test_motor_sticks_exactly_below_coulomb_and_slips_above(substeps):
    env = make_env(task="step", sim={"substeps": substeps}, sensors=SensorParams.ideal())
    m, t = env.config.motor, env.config.tendon
    per_action = m.amp_gain * m.voltage_max * m.torque_constant  # N·m per unit action
    hold_a = hold(env)
    below = hold_a + 0.9 * m.coulomb / per_action  # net torque 0.9 K_fm: must stick
    env.reset(seed=0)
    for _ in range(200):
        env.step(np.array([below, hold_a]))
    s = env.state
    assert s[S_TMF] == 0.0 and s[S_WMF] == 0.0 and s[S_TJ] == 0.0
    above = hold_a + 1.5 * m.coulomb / per_action
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.array([above, hold_a]))
    assert env.state[S_TMF] > 1e-4
    assert t.pretension > 0


def test_sliding_motor_comes_to_rest_without_chattering():
    env = make_env(task="step", sensors=SensorParams.ideal())
    env.reset(seed=0)
    h = hold(env)
    for _ in range(40):  # set the motors and joint moving
        env.step(np.array([h + 0.2, h - 0.05]))
    speeds = []
    for _ in range(1500):  # back to holding: friction must bring everything to rest
        env.step(np.array([h, h]))
        speeds.append(env.state[S_WMF])
    speeds = np.array(speeds)
    first_zero = int(np.argmax(speeds == 0.0))
    assert speeds[first_zero] == 0.0, "motor never stuck"
    tail = speeds[first_zero:]
    # once stuck, any later motion is the slow joint transient re-loading it, never a
    # sign-flipping chatter at the substep rate
    assert np.count_nonzero(np.diff(np.sign(tail)) != 0) <= 4
    assert np.all(speeds[-200:] == 0.0)


def test_slack_tendon_carries_exactly_zero_tension():
    env = make_env(task="step", sensors=SensorParams.ideal())
    env.reset(seed=0)
    h = hold(env)
    saw_slack = False
    for _ in range(200):
        _, _, term, _, info = env.step(np.array([h + 0.05, -0.3]))
        if info["slack"]:
            saw_slack = True
            assert info["tension_extensor"] == 0.0
            assert info["tension_flexor"] >= 0.0
        if term:
            break
    assert saw_slack


def _holding_current(cfg: EnvConfig) -> float:
    return cfg.tendon.drive_radius * cfg.tendon.pretension / cfg.motor.torque_constant


def _free_run(cfg: EnvConfig, x0: np.ndarray, steps: int, current: float = 0.0) -> np.ndarray:
    """Mechanical states of ``steps`` periods from ``x0`` with constant motor currents."""
    p = pack_params(cfg, 1000)[None, :]
    st = np.zeros((1, N_STATE))
    st[0, MECH] = x0
    st[0, [S_IF, S_IE]] = current
    icmd = np.full((1, 2), current)
    xs = [st[0, MECH].copy()]
    for _ in range(steps):
        advance_batch(st, icmd, p)
        xs.append(st[0, MECH].copy())
    return np.array(xs)


@pytest.mark.parametrize("kick", [0.5, 30.0])  # small: taut; large: tendons go slack
def test_energy_never_increases_without_input(kick):
    cfg = EnvConfig()
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, kick])
    xs = _free_run(cfg, x0, 1500)
    e = mechanical_energy(xs, cfg)
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] < e[0]


def test_energy_conserved_without_dissipation():
    cfg = EnvConfig.from_overrides(
        motor={"damping": 0.0, "coulomb": 0.0, "current_lag": 0.0},
        tendon={"damping": 0.0}, link={"damping": 0.0})
    x0 = np.array([1e-4, 0.0, -5e-5, 0.0, 0.0, 0.05])  # small enough to stay taut
    i0 = _holding_current(cfg)
    xs = _free_run(cfg, x0, 1000, i0)
    # the constant holding torques act as a potential −A_t i (θ_mf + θ_me)
    e = mechanical_energy(xs, cfg) - cfg.motor.torque_constant * i0 * (xs[:, 0] + xs[:, 2])
    kinetic = 0.5 * cfg.link.inertia * xs[:, 5] ** 2
    assert np.ptp(kinetic) > 0.5 * kinetic.max()  # energy really sloshes between elements
    assert np.max(np.abs(e - e[0])) < 1e-6 * kinetic.max()


def test_linearisation_matches_finite_differences_of_the_model():
    cfg = EnvConfig.from_overrides(motor={"coulomb": 0.0})
    p = pack_params(cfg, 1000)
    a, b = linear_matrices(cfg)
    x0 = np.zeros(6)
    i0 = np.full(2, _holding_current(cfg))
    f0 = mech_derivative(x0, i0, p)
    assert np.allclose(f0, 0.0, atol=1e-12)
    eps = 1e-7
    for k in range(6):
        dx = np.zeros(6)
        dx[k] = eps
        col = (mech_derivative(x0 + dx, i0, p) - mech_derivative(x0 - dx, i0, p)) / (2 * eps)
        assert np.allclose(col, a[:, k], rtol=1e-6, atol=1e-6 * np.abs(a).max())
    for k in range(2):
        di = np.zeros(2)
        di[k] = 1e-4
        col = (mech_derivative(x0, i0 + di, p) - mech_derivative(x0, i0 - di, p)) / 2e-4
        assert np.allclose(col, b[:, k], rtol=1e-6, atol=1e-9)


def test_small_signal_resonances_match_the_linearised_model():
    cfg = EnvConfig.from_overrides(motor={"coulomb": 0.0, "current_lag": 0.0})
    a, _ = linear_matrices(cfg)
    lam, vec = np.linalg.eig(a)
    osc = [k for k in range(6) if lam[k].imag > 0]
    assert len(osc) == 2
    dt = cfg.sim.dt
    for k in osc:
        x0 = 1e-5 * np.real(vec[:, k]) / np.max(np.abs(vec[:, k]))
        xs = _free_run(cfg, x0, 500, _holding_current(cfg))
        # project on the mode's dominant coordinate and count zero crossings
        j = int(np.argmax(np.abs(vec[:, k])))
        sig = xs[:, j]
        crossings = np.flatnonzero(np.diff(np.sign(sig)) != 0)
        period = 2 * np.mean(np.diff(crossings)) * dt
        f_sim = 1.0 / period
        f_lin = lam[k].imag / (2 * math.pi)
        assert f_sim == pytest.approx(f_lin, rel=0.01)


def test_corrected_eq11_estimate_equals_joint_angle_at_rest():
    # a joint spring gives a unique rest angle for unequal motor torques
    env = make_env(task="step", link={"stiffness": 1.0}, sensors=SensorParams.ideal())
    env.reset(seed=0)
    h = hold(env)
    for _ in range(2500):
        _, _, _, _, info = env.step(np.array([h + 0.12, h - 0.03]))
    s = env.state
    assert abs(s[S_WJ]) < 1e-9 and abs(s[S_TJ]) > 0.01
    est = colocated_joint_estimate(s[S_TMF], s[S_TME], info["tension_flexor"],
                                   info["tension_extensor"], env.config)
    assert est == pytest.approx(s[S_TJ], abs=1e-9)
    # the paper's printed eq (11), ½ K_t (θ_f − θ_e), is off by orders of magnitude
    printed = 0.5 * env.config.tendon.stiffness * (s[S_TMF] - s[S_TME])
    assert abs(printed - s[S_TJ]) > 10 * abs(s[S_TJ])


def test_current_lag_follows_its_exponential():
    env = make_env(task="step", sensors=SensorParams.ideal())
    env.reset(seed=0)
    m = env.config.motor
    i0 = env.state[S_IF]
    env.step(np.array([0.5, hold(env)]))
    icmd = m.amp_gain * m.voltage_max * 0.5
    expect = icmd + (i0 - icmd) * math.exp(-env.dt / m.current_lag)
    assert env.state[S_IF] == pytest.approx(expect, rel=1e-12)


def test_linearize_at_an_operating_point_matches_the_analytic_jacobian():
    from tendon_gym.core.linearize import linearize

    cfg = EnvConfig()
    x = np.array([0.2, 0.1, -0.1, -0.1, 0.12, 0.1])  # moving, both tendons still taut
    a_num, b_num = linearize(cfg, x, np.array([0.3, 0.2]))
    a_lin, b_lin = linear_matrices(cfg)  # the tendon law is linear while taut
    assert np.allclose(a_num, a_lin, rtol=1e-5, atol=1e-5 * np.abs(a_lin).max())
    assert np.allclose(b_num, b_lin, rtol=1e-6)
    with pytest.raises(ValueError, match="taut"):
        linearize(cfg, np.array([0.0, 0.0, -0.5, 0.0, 0.0, 0.0]))


def test_the_stability_guard_differentiates_the_plant_itself():
    """check_stability bounds the eigenvalues of linearize (the right-hand side's own
    Jacobian), which at rest with path friction equals the hand-derived oracle with the
    friction's slope K_fs / v_fs added to the tendon damping; and it rejects a plant
    whose path friction alone makes the RK4 substep unstable."""
    from tendon_gym.core.linearize import linearize

    cfg = EnvConfig(tendon=TendonParams(path_friction=0.5, friction_velocity=0.02))
    a_num, _ = linearize(cfg)
    a_lin, _ = linear_matrices(cfg, include_path_friction=True)
    assert np.allclose(a_num, a_lin, rtol=1e-5, atol=1e-6 * np.abs(a_lin).max())
    with pytest.raises(ValueError, match="substeps"):
        EnvConfig(tendon=TendonParams(path_friction=5.0, friction_velocity=1e-5))


def test_every_parameter_the_lane_physics_reads_is_copied_into_the_lanes():
    """advance_lanes sees only the parameter rows load_lanes copies (PHYSICS_PARAMS): a
    parameter read in dynamics.py but missing there would silently read stale zeros."""
    import re
    from pathlib import Path

    import tendon_gym.core.dynamics as dyn
    from tendon_gym.core import layout

    src = Path(dyn.__file__).read_text()
    read = {layout.P[m] for m in re.findall(r"w\[P_([A-Z0-9_]+) \* L \+ e\]", src)}
    assert read, "pattern no longer matches the lane reads"
    assert read <= set(layout.PHYSICS_PARAMS.tolist())


def test_step_metrics_match_python_control_step_info():
    """Our step metrics are python-control's ``step_info`` (kept in numpy so that the
    package does not depend on python-control; this test keeps them equal)."""
    control = pytest.importorskip("control")
    import gymnasium as gym
    from tendon_gym.agents.common.rollout import run_episode
    from tendon_gym.agents.controllers.baseline import BaselineController

    from tendon_gym.metrics import step_metrics

    env = gym.make("TendonArmStep-v1")
    task = env.unwrapped.config.task
    for sensing in ("colocated", "noncolocated"):
        ep = run_episode(env, BaselineController(env, sensing=sensing), seed=0)
        ours = step_metrics(ep.t, ep.theta, task.step_time, task.step_size)
        after = ep.t >= task.step_time
        ref = control.step_info(ep.theta[after], T=ep.t[after] - task.step_time,
                                yfinal=task.step_size, SettlingTimeThreshold=0.02,
                                RiseTimeLimits=(0.1, 0.9))
        assert ours["rise_time_s"] == pytest.approx(ref["RiseTime"], abs=1e-12)
        assert ours["settling_time_s"] == pytest.approx(ref["SettlingTime"], abs=1e-12)
        assert ours["overshoot_pct"] == pytest.approx(ref["Overshoot"], rel=1e-9)


def test_winding_current_never_exceeds_the_supply_headroom():
    """With the current lag, the stored (winding) current is limited to what the supply
    can drive at the motor's speed, (±V_bus − k_e ω) / R, at every step: a motor spun
    up against the back-EMF holds only that current, so a reversal starts from it (the
    lag state used to keep following the command, 1.19 A where 0.17 A was available)."""
    env = make_env(task="step", sensors=SensorParams.ideal())
    m = env.config.motor
    env.reset(seed=0)
    bound_hit = False
    for _ in range(150):  # flexor full reverse: its tendon goes slack, the motor spins up
        env.step(np.array([-1.0, hold(env)]))
        s = env.state
        w, i = s[S_WMF], s[S_IF]
        lo = (-m.bus_voltage - m.back_emf * w) / m.resistance
        assert i >= lo - 1e-12
        bound_hit |= i > -m.current_max + 0.05  # well inside the command: limited
    assert bound_hit and s[S_WMF] < -8.0
    env.step(np.array([1.0, hold(env)]))  # reversal: from the limited current, up
    assert env.state[S_IF] > lo


def test_power_balance_of_the_right_hand_side():
    """The plant's one right-hand side (mech_derivative, what the RK4 stages evaluate)
    changes the stored energy exactly by the input power minus every dissipation:
    dE/dt = ∇E · f(x) = Σ A_t i_k ω_k − B_m Σ ω_k² − B_j ω_j² − Σ F_k^diss δ̇_k
    − ℓ F_ext ω_j, with F^diss = B_t δ̇ + K_fs tanh(δ̇ / v_fs) (taut tendons), at random
    states with every smooth term on (Coulomb friction, which has no derivative, off)."""
    from dataclasses import replace

    cfg = EnvConfig()
    cfg = replace(cfg, motor=cfg.motor.replace(coulomb=0.0),
                  tendon=cfg.tendon.replace(path_friction=0.5, friction_velocity=0.02),
                  link=cfg.link.replace(external_force=1.0, stiffness=0.5))
    m, t, lk = cfg.motor, cfg.tendon, cfg.link
    p = pack_params(cfg, 1)
    rng = np.random.default_rng(0)
    d0 = t.pretension / t.stiffness
    for _ in range(50):
        x = rng.uniform(-1, 1, 6) * np.array([1e-3, 2.0, 1e-3, 2.0, 1e-3, 2.0])
        cur = rng.uniform(0.0, 0.4, 2)
        f = mech_derivative(x, cur, p)
        grad = np.empty(6)
        for k in range(6):
            dx = np.zeros(6)
            dx[k] = 1e-7
            grad[k] = (mechanical_energy(x + dx, cfg) - mechanical_energy(x - dx, cfg)) / 2e-7
        dd_f = t.drive_radius * x[1] - t.joint_radius * x[5]
        dd_e = t.drive_radius * x[3] + t.joint_radius * x[5]
        assert t.drive_radius * x[0] - t.joint_radius * x[4] + d0 > 0  # taut
        diss = sum(t.damping * d * d + t.path_friction * math.tanh(d / t.friction_velocity) * d
                   for d in (dd_f, dd_e))
        expect = (m.torque_constant * (cur[0] * x[1] + cur[1] * x[3])
                  - m.damping * (x[1] ** 2 + x[3] ** 2) - lk.damping * x[5] ** 2 - diss
                  - lk.length * lk.external_force * x[5])
        assert grad @ f == pytest.approx(expect, rel=1e-5, abs=1e-6)


def test_the_tension_filter_is_exact_for_a_tension_that_changes_linearly():
    """τ ṡ = F − s with F = a + b t has s(h) = a + b (h − τ) + (s0 − a + b τ) e^{−h/τ};
    the kernel's filter substep (first-order hold) gives it to rounding."""
    import math

    from tendon_gym.core.dynamics import filter_substep

    rng = np.random.default_rng(0)
    for _ in range(200):
        tau, h = rng.uniform(1e-4, 1e-2), rng.uniform(1e-5, 1e-3)
        a, b, s0 = rng.uniform(-50, 50), rng.uniform(-1e4, 1e4), rng.uniform(-50, 50)
        d = math.exp(-h / tau)
        got = filter_substep(s0, a, a + b * h, d, tau / h * -math.expm1(-h / tau))
        want = a + b * (h - tau) + (s0 - a + b * tau) * d
        assert got == pytest.approx(want, rel=1e-9, abs=1e-9 * (abs(a) + abs(b) * tau + 1))
