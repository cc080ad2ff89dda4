"""The paper's analytic controller (Figs 4 and 5, section 3.2) as an SB3-style agent.

Per control period (500 Hz), from the observation only:

1. Joint angle θ: the potentiometer (``"noncolocated"``, Fig 4) or the corrected eq (11)
   estimate from the motor encoders and tension sensors (``"colocated"``, Fig 5),
   θ̂ = [r_a (θ_mf − θ_me) − (F_f − F_e)/K_t] / (2 r_j).
   Joint speed: the pot's backward difference, or r_a (ω_mf − ω_me) / (2 r_j) from the
   encoders, each through a first-order low-pass.
2. Stiffness + velocity feedback: T_d = K_stiff (θ_ref − θ) − K_v ω (the paper's form,
   ``form="paper"``). The *tracking form* (``form="tracking"``) keeps the structure and the
   gains and closes the velocity loop on the tracking error, with the reference's
   acceleration as a torque feed-forward:
   T_d = K_stiff (θ_ref − θ) + K_v (θ̇_ref − ω) + J_ff θ̈_ref, θ̇_ref read from the
   observation and θ̈_ref its backward difference.
3. Joint-torque feedback from the tension difference T̂ = r_j (F_f − F_e):
   T_c = T_d + K_T (T_d − T̂).
4. Rectifier + bias (a tendon cannot push): F_f* = F_b + max(T_c, 0)/r_j,
   F_e* = F_b + max(−T_c, 0)/r_j.
5. Per-tendon tension loops around the motor, reducer and tendon (they compensate the
   reducer's friction and the tendon's nonlinearity): motor torque
   τ_k = r_a [F_k* + K_F (F_k* − F_k) + K_I ∫(F_k* − F_k) dt] − D (ω_mf + ω_me)/2, the
   last term damping the common (tendon-stretching) mode of the motors only; then
   current i_k = τ_k / A_t, voltage V_k = i_k / K_amp, action = V_k / V_max.

Gains (:class:`BaselineGains`): the structure's scales come from the linearised plant
(motor-tendon mode 6.9 Hz, link-alone inertia J_j = 3.1e-3 kg·m²): a position loop of
ω_n ≈ 25 rad/s (4 Hz) sits below a tension loop of ≈ 10 Hz. The values were then picked
by ``benchmarks/tune_baseline.py``, a grid search on the nominal plant over three noise
seeds, for the fastest worst-case 2 % settling of the 25° step with < 8 % overshoot and
> 2 N minimum tension in *both* sensing modes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from tendon_gym.agents.common.rollout import EpisodeWatch, as_rows
from tendon_gym.agents.controllers.law import N_STATE, constants, control_rows

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.dynamics import colocated_joint_estimate
from tendon_gym.core.geometry import config_lanes
from tendon_gym.core.layout import O_ENCE, O_ENCF, O_FE, O_FF, O_POT, O_REF, O_REF_RATE
from tendon_gym.core.params import NONNEG, _f, _Validated

SENSING = ("colocated", "noncolocated")
#: the velocity loop on the joint speed (the paper's) or on the tracking error (+ feed-forward)
FORMS = ("paper", "tracking")


def _g(default: float, unit: str, why: str) -> Any:
    return _f(default, unit, why, NONNEG)


@dataclass(frozen=True)
class BaselineGains(_Validated):
    """Gains of the paper's controller, with units; defaults in this one place."""

    stiffness: float = _g(2.0, "N·m/rad", "K_stiff: ω_n = √(K/J_j) ≈ 25 rad/s on the bare link")
    velocity: float = _g(0.15, "N·m·s/rad", "K_v: ζ ≈ 0.95 on the bare link")
    torque: float = _g(0.1, "-", "K_T: joint-torque feedback; > 0.3 destabilises non-colocated")
    bias_tension: float = _g(10.0, "N", "F_b: keeps both tendons taut")
    tension_p: float = _g(1.0, "-", "K_F: tension loop ≈ 10 Hz (6.9 Hz mode × √2)")
    tension_i: float = _g(30.0, "1/s", "K_I: removes the reducer's Coulomb friction in ≈ 0.1 s")
    integral_limit: float = _g(15.0, "N", "anti-windup bound of K_I ∫ e dt")
    motor_damping: float = _g(0.5, "N·m·s/rad", "D: damps the motor-tendon (common) mode")
    joint_rate_cutoff: float = _g(10.0, "Hz", "low-pass of the joint-speed estimate")
    motor_rate_cutoff: float = _g(100.0, "Hz", "low-pass of the encoder rates")
    accel_feedforward: float = _g(
        5.5e-3, "kg·m²", "J_ff, tracking form only: torque per rad/s² of the reference's "
        "acceleration; measured best of 3.1e-3 (J_j) to 8e-3 on the model-selection seeds "
        "of moves, sine and chirp (benchmarks/tune_tracking.py): ≈ 1.8 J_j, the tension "
        "loops deliver only part of a fast torque demand")


#: per-row controller state (:mod:`tendon_gym.agents.controllers.law`)
N_CTRL_STATE = N_STATE


class BaselineController:
    """The paper's controller with the interface of an SB3 model's ``predict``.

    ``BaselineController(env, sensing="colocated", form="paper")`` reads the plant constants
    it needs from ``env`` (any wrapper of a TendonArm env, a TendonArm vector env, or an
    :class:`~tendon_gym.core.config.EnvConfig`). ``predict`` accepts one observation (12,) or a
    batch (n, 12). The internal state (filters, integrators) is returned as ``state`` and
    used again when passed back (as SB3's ``evaluate_policy`` does); when ``state`` is
    None the controller keeps it itself. ``episode_start`` (bool per row) resets rows; a
    controller made with its env also resets the rows that env has just reset.
    ``form="tracking"``: the velocity loop on the tracking error plus the reference's
    acceleration feed-forward (see the module docstring).
    """

    def __init__(self, env: Any, sensing: str = "colocated",
                 gains: BaselineGains | None = None, form: str = "paper") -> None:
        if sensing not in SENSING:
            raise ValueError(f"sensing must be one of {SENSING}, got {sensing!r}")
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        self.sensing = sensing
        self.form = form
        self.gains = gains or BaselineGains()
        cfg = env if isinstance(env, EnvConfig) else _config_of(env)
        self.config = cfg
        m, g, dt = cfg.motor, self.gains, cfg.sim.dt
        self.dt = dt  # s, the control period (read by the excitation plan)
        self._constants = constants({
            **vars(g), "dt": dt, "drive_radius": cfg.tendon.drive_radius,
            "volts_per_unit": 1.0 / (m.torque_constant * m.amp_gain * m.voltage_max),
            "a_joint": 1.0 - math.exp(-2 * math.pi * g.joint_rate_cutoff * dt),
            "a_motor": 1.0 - math.exp(-2 * math.pi * g.motor_rate_cutoff * dt)})
        self._lanes = config_lanes(cfg)
        self._state: np.ndarray | None = None
        self._watch = EpisodeWatch(env)

    # ------------------------------------------------------------------ SB3 interface
    def predict(self, observation: np.ndarray, state: np.ndarray | None = None,
                episode_start: np.ndarray | None = None, deterministic: bool = True,
                tension_offset: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """SB3's ``predict``; ``tension_offset`` (n, 2) N, added to the tension set-points
        F_f*, F_e* (a residual policy's correction, carried out by the tension loops)."""
        obs2, single = as_rows(observation)
        n = obs2.shape[0]
        episode_start = self._watch.merge(episode_start, n)
        if state is None:
            state = self._state
        if state is None or state.shape != (n, N_CTRL_STATE):
            state = np.zeros((n, N_CTRL_STATE))
            episode_start = None
        else:
            state = np.array(state, dtype=np.float64, copy=True)
        if episode_start is not None:
            state[np.asarray(episode_start, dtype=bool).reshape(n)] = 0.0
        action, state = self.control(obs2, state, tension_offset)
        self._state = state
        return (action[0] if single else action), state

    def reset(self) -> None:
        """Forget the internal state (call at an episode start when not passing state)."""
        self._state = None

    # ------------------------------------------------------------------ the law
    def joint_angle(self, obs: np.ndarray) -> np.ndarray:
        """The controller's joint-angle measurement (rad) for observations (n, 12): the
        pot, or the corrected eq (11) from the encoders and tension sensors."""
        if self.sensing == "noncolocated":
            return obs[:, O_POT]
        return colocated_joint_estimate(obs[:, O_ENCF], obs[:, O_ENCE], obs[:, O_FF],
                                        obs[:, O_FE], self.config)

    def control(self, obs: np.ndarray, state: np.ndarray,
                tension_offset: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pure control law (compiled: :mod:`tendon_gym.agents.controllers.law`): (actions
        (n, 2) float32, new state) from obs and state; ``tension_offset`` (n, 2) N shifts
        the set-points F* (kept ≥ 0)."""
        obs = np.ascontiguousarray(obs, dtype=np.float64).reshape(-1, obs.shape[-1])
        n = obs.shape[0]
        st = np.array(state, dtype=np.float64, copy=True).reshape(n, N_CTRL_STATE)
        off = (np.zeros((n, 2)) if tension_offset is None else
               np.ascontiguousarray(tension_offset, dtype=np.float64).reshape(n, 2))
        out = np.empty((n, 2))
        control_rows(obs, st, off, self._constants, self._lanes,
                     self.sensing == "noncolocated", self.form == "tracking", out)
        return out.astype(np.float32), st


def _config_of(env: Any) -> EnvConfig:
    """The EnvConfig of a (wrapped) single or vector TendonArm env."""
    u = getattr(env, "unwrapped", env)
    if hasattr(u, "config"):
        return u.config
    if hasattr(u, "configs"):
        return u.configs[0]
    if hasattr(env, "get_attr"):  # an SB3 VecEnv
        return env.get_attr("config")[0]
    raise ValueError("BaselineController needs a TendonArm env (or its EnvConfig)")


class ScaledReference:
    """A policy fed ``gain`` × the reference (angle and rate) instead of the reference:
    with ``gain`` < 1 it holds every target short, towards 0. A yardstick for learned
    policies that learn to do so on random steps, where the next target is equally likely
    anywhere in ±60° (benchmarks/hedging.py); not a controller anyone should ship."""

    def __init__(self, policy: Any, gain: float) -> None:
        if not math.isfinite(gain):
            raise ValueError(f"gain must be finite, got {gain}")
        self.policy, self.gain = policy, float(gain)

    def reset(self) -> None:
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = np.array(observation, dtype=np.float32, copy=True)
        obs[..., O_REF] *= self.gain
        obs[..., O_REF_RATE] *= self.gain
        return self.policy.predict(obs, state=state, episode_start=episode_start,
                                   deterministic=deterministic)
