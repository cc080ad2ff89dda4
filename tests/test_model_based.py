"""The model-based baselines: LQR (agents/controllers/lqr.py) and the privileged sampling MPC
(the bound, agents/controllers/mpc.py)."""

from __future__ import annotations

import numpy as np
import pytest
from tendon_gym.agents.common.rollout import run_episode, run_episodes
from tendon_gym.agents.controllers.baseline import BaselineController
from tendon_gym.agents.controllers.lqr import LQRController, LQRSettings, design_model, lqr_gain
from tendon_gym.agents.controllers.mpc import MPCPolicy, MPCSettings

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.layout import S_REF
from tendon_gym.core.params import MotorParams, SimParams
from tendon_gym.env import TendonArmEnv
from tendon_gym.vector import TendonArmVectorEnv


@pytest.mark.parametrize("lag", [5e-4, 0.0])
def test_lqr_gain_stabilises_the_linearisation(lag):
    cfg = EnvConfig(motor=MotorParams(current_lag=lag))
    k, az, bz, value = lqr_gain(cfg)
    open_loop = np.abs(np.linalg.eigvals(az)).max()
    closed = np.abs(np.linalg.eigvals(az - bz @ k)).max()
    assert open_loop >= 1.0 - 1e-9  # the free joint and the motors' common mode
    assert closed < 0.99
    assert np.all(np.linalg.eigvalsh(0.5 * (value + value.T)) > -1e-9)  # a cost-to-go


def _one_step_errors(substeps: int) -> np.ndarray:
    """Worst |model − simulator| per state over 60 one-period predictions, relative to
    the worst change of that state, for a motion with both tendons taut, friction off."""
    cfg = EnvConfig(motor=MotorParams(coulomb=0.0), sim=SimParams(substeps=substeps))
    env = TendonArmEnv(config=cfg)
    env.reset(seed=0)
    ad, bd = design_model(cfg)
    lqr = LQRController(env, state="true")
    rng = np.random.default_rng(0)
    err, change = np.zeros(6), np.zeros(6)
    for _ in range(60):
        x0 = lqr.true_x()
        a = lqr.a_0 + rng.uniform(-0.05, 0.05, 2)
        env.step(a)
        pred = lqr.x_e + (x0 - lqr.x_e) @ ad.T + (a - lqr.a_0) @ bd.T
        err = np.maximum(err, np.abs(pred - lqr.true_x())[:6])
        change = np.maximum(change, np.abs(lqr.true_x() - x0)[:6])
    return err / change


def test_design_model_matches_the_simulator_and_rk4_converges_at_fourth_order():
    """The LQR's zero-order-hold model (exact for the linear plant, through expm) against
    the env's RK4 with the exact current lag: small at the default 4 substeps, and 4x
    the substeps gives ≈ 4⁴ = 256x less error (measured 250x)."""
    e4, e16 = _one_step_errors(4), _one_step_errors(16)
    assert e4.max() < 1e-3
    assert (e4.max() / e16.max()) > 2**3.5


def test_lqr_follows_the_step_without_slack_on_the_sensors():
    venv = TendonArmVectorEnv(num_envs=4, task="step", max_episode_steps=500)
    seeds = [1000, 1001, 1002, 1003]
    lqr = run_episodes(venv, LQRController(venv, state="sensors"), seeds)
    base = run_episodes(venv, BaselineController(venv), seeds)
    assert all(not ep.slack.any() and not ep.terminated for ep in lqr)
    ratio = np.mean([e.total_cost for e in lqr]) / np.mean([e.total_cost for e in base])
    assert ratio <= 1.2
    with pytest.raises(ValueError, match="state"):
        LQRController(venv, state="magic")
    with pytest.raises(ValueError, match="needs the env"):
        LQRController(EnvConfig(), state="true")
    with pytest.raises(ValueError, match="w_bias"):
        LQRSettings(w_bias=-1.0)


def test_mpc_beats_the_baseline_on_a_short_step_with_a_small_budget():
    env = TendonArmEnv(task="step", horizon=200)
    settings = MPCSettings(horizon=25, samples=32, iterations=2, elites=8)
    mpc = run_episode(env, MPCPolicy(env, settings), seed=1000, max_steps=200)
    base = run_episode(env, BaselineController(env), seed=1000, max_steps=200)
    assert not mpc.slack.any()
    assert mpc.total_cost < 0.9 * base.total_cost


def test_mpc_does_not_disturb_the_env_it_plans_for():
    """Planning reads the env's state but never changes it: the MPC's actions replayed
    open loop on a fresh env give the same episode."""
    env = TendonArmEnv(task="step", horizon=60)
    policy = MPCPolicy(env, MPCSettings(horizon=10, samples=8, iterations=1, elites=2))
    obs, _ = env.reset(seed=7)
    acts, costs = [], []
    for _ in range(60):
        a, _ = policy.predict(obs)
        acts.append(a)
        obs, _, _, _, info = env.step(a)
        costs.append(info["cost"])
    replay = TendonArmEnv(task="step", horizon=60)
    replay.reset(seed=7)
    again = [replay.step(a)[4]["cost"] for a in acts]
    assert again == costs


def test_mpc_settings_are_validated():
    with pytest.raises(ValueError, match="preview"):
        MPCSettings(preview="future")
    with pytest.raises(ValueError, match="elites"):
        MPCSettings(samples=8, elites=9)
    with pytest.raises(ValueError, match="horizon"):
        MPCSettings(horizon=0)
    with pytest.raises(ValueError, match="hold_gain"):
        MPCSettings(hold_gain=float("nan"))


def test_a_held_reference_with_a_gain_holds_that_fraction_of_the_target():
    """The MPC's model of a held target (Snapshot.with_held_reference): from the restored
    state on, the reference is gain × the current one and does not move."""
    env = TendonArmVectorEnv(num_envs=1, task="random_steps")
    env.reset(seed=1000)
    for _ in range(50):
        env.step(np.zeros((1, 2), np.float32))
    ref = float(env.get_state().state[0, S_REF])
    assert abs(ref) > 0.01
    for gain, want in ((1.0, ref), (0.5, 0.5 * ref)):
        env.set_state(env.get_state().with_held_reference(gain))
        refs = [env.step(np.zeros((1, 2), np.float32))[4]["reference"][0]
                for _ in range(600)]  # 1.2 s: past any hold of the random targets
        assert np.allclose(refs, want)


def test_a_residual_on_the_lqr_with_zero_correction_is_the_lqr():
    """``sensing: lqr`` puts a residual policy on the sensor-based LQR; its Kalman
    filter predicts through the action actually applied (the observation's last action),
    so a zero correction reproduces the LQR's episode exactly."""
    from tendon_gym.agents.common.rollout import ConstantPolicy
    from tendon_gym.agents.learning.residual import ResidualPolicy, base_controller

    venv = TendonArmVectorEnv(num_envs=2, task="step", max_episode_steps=500)
    assert isinstance(base_controller(venv, "lqr"), LQRController)
    zero = ResidualPolicy(ConstantPolicy(np.zeros(2, np.float32)), base_controller(venv, "lqr"),
                          0.3)
    a = run_episodes(venv, zero, [5, 6])
    b = run_episodes(venv, LQRController(venv), [5, 6])
    assert [e.total_cost for e in a] == [e.total_cost for e in b]


def test_the_docs_quote_the_lqrs_preview_gain_as_measured():
    """The LQR with and without the reference preview on the chirp, on the 30 held-out
    episodes the environment and baselines pages quote (the number of each is there)."""
    from pathlib import Path

    from tendon_gym.agents.common.rollout import run_episodes
    from tendon_gym.agents.evaluation.compare import vector_env
    from tendon_gym.agents.learning.policies import load_policy

    seeds = list(range(1000, 1030))

    def cost(name: str, preview: dict | None = None) -> float:
        venv = vector_env("chirp", 30, preview=preview)
        eps = run_episodes(venv, load_policy(name, venv), seeds)
        assert not any(e.terminated for e in eps)
        return float(np.mean([e.total_cost for e in eps]))

    ref = cost("baseline-colocated")
    plain = cost("lqr") / ref
    ahead = cost("lqr", {"preview_points": 5, "preview_spacing": 0.02}) / ref
    docs = Path(__file__).resolve().parents[1] / "docs"
    assert f"| {plain:.3f} → {ahead:.3f} |" in (docs / "environment.md").read_text()
    assert f"| chirp | {plain:.3f} | {ahead:.3f} |" in (docs / "baselines.md").read_text()


def test_the_bound_foresees_the_reference_and_a_held_preview_does_not():
    """With ``preview="task"`` (the default, the bound) the planner moves the joint
    towards a step before the step comes; with the reference held it waits for it."""
    def before_step(preview: str) -> tuple[float, float]:
        env = TendonArmEnv(task="step", horizon=60)  # the step at 0.1 s = step 50
        policy = MPCPolicy(env, MPCSettings(horizon=25, samples=16, iterations=1, elites=4,
                                            preview=preview))
        obs, _ = env.reset(seed=3)
        for _ in range(48):  # to 4 ms before the step
            obs, _, _, _, info = env.step(policy.predict(obs)[0])
        return info["joint_angle"], info["reference"]

    ahead, ref = before_step("task")
    held, _ = before_step("hold")
    assert ref == 0.0 and abs(held) < 0.2 * abs(ahead)  # (the step goes up)
    assert ahead > np.deg2rad(0.5)
