"""A model-based baseline: discrete LQR on the linearised plant, minimising the env's cost.

Design model (:func:`design_model`): the mechanics linearised with both tendons taut
(:func:`tendon_gym.core.linearize.linearize`; Coulomb friction and the supply limit left out),
plus the amplifier's first-order current lag, x = [θ_mf, ω_mf, θ_me, ω_me, θ_j, ω_j,
i_f, i_e], input the normalised command a, discretised with a zero-order hold over one
control period (2 ms). The state is augmented with the last action, so the LQR's
quadratic stage cost can be the env's own per-step cost, linearised:

    10 (θ_j − θ_ref)² + 0.01 Σ ΔF_k² + 1e-3 Σ a_k² + 0.5 Σ Δa_k²      (RewardParams)

(ΔF_k the change of tension k over the step, from the model), plus a *tension bias*
term w_bias Σ (F_k − F_b)² that holds both tendons near F_b: the plant is unilateral
and LQR is not, so the bias keeps the operating point where the linear model holds (the
paper's controller does the same with its rectifier + bias). The gain comes from
``scipy.linalg.solve_discrete_are`` with the cross term. About a reference θ_ref (rate
ω_ref) the target state has θ_j = θ_ref, the motors where both stretches give F_b, the
holding currents. With ``w_integral`` > 0 the state also carries q = ∫(θ − θ_ref) dt
(LQI), integrated while the error is inside ``integral_band``.

Preview: when the env's observation carries the reference ahead
(``TaskParams.preview_points``), the LQR adds the optimal feedforward for that known
future (LQ tracking with preview): the target's motion enters the deviation dynamics as
w_j = x_e + A (x_ref,j − x_e) + B (a_b − a_0) − x_ref,j+1 (0 for a held target), and
u = −K z − Σ_j S⁻¹ Bᵀ (A_clᵀ)^j X w_j over the previewed steps j (S = R + Bᵀ X B,
A_cl = A − B K; the references between preview points interpolated linearly, held
after the last). A guard adds a
common-mode command when a motor's command would fall below ``min_action`` (it changes
no joint torque, only co-contraction). The *tension guard* keeps the unilateral plant
inside its limits, which the linear design does not know: while a tendon's sensed
tension is above ``guard_tension``, its motor's command is capped at the one that holds
that tension statically (r_a F / (A_t K_amp V_max)). Without it the LQR follows the
chirp past 2.7 Hz into the 100 N tension limit and every chirp episode ends there; with
it no episode ends early and the other tasks cost the same (docs/baselines.md).

State (``state="sensors"``, deployable): a steady-state Kalman filter on the same model
from the potentiometer and both encoders (noise and quantisation variances from
SensorParams; process noise sized by the motors' Coulomb friction). ``state="true"``
reads the simulator's true state (privileged: for the gap between estimation and
control).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
from tendon_gym.agents.common.rollout import as_rows
from tendon_gym.agents.controllers.baseline import _config_of

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.geometry import moment_arm, take_up
from tendon_gym.core.layout import (
    N_OBS,
    O_AE,
    O_AF,
    O_ENCE,
    O_ENCF,
    O_FE,
    O_FF,
    O_POT,
    O_REF,
    O_REF_RATE,
    S_IE,
    S_IF,
)
from tendon_gym.core.linearize import linearize
from tendon_gym.core.params import NONNEG, _f, _Validated

STATES = ("sensors", "true")
N_X = 8  # mechanics (6) + amplifier currents (2)
_TJ, _WJ = 4, 5


def _w(default: float, unit: str, why: str) -> Any:
    return _f(default, unit, why, NONNEG)


@dataclass(frozen=True)
class LQRSettings(_Validated):
    """Cost weights beyond the env's own, and the guards; units and reasons."""

    bias_tension: float = _w(20.0, "N", "F_b: the pretension the env starts at")
    w_bias: float = _w(1e-3, "1/N²", "tension-bias weight: holds the co-contraction "
                       "(a 10 N bias error costs 0.1 a step, a 5.7° error as much)")
    w_integral: float = _w(3000.0, "1/(rad²·s²)", "weight of q = ∫(θ − θ_ref) dt (LQI: "
                           "removes steady-state offsets, a residual's included; measured "
                           "best of 0-3e4 on step/sine/random steps); 0 = plain LQR")
    integral_band: float = _w(0.1, "rad", "the integral only runs while |θ − θ_ref| is "
                              "below this (no wind-up in big transients)")
    min_action: float = _w(0.05, "-", "common-mode guard: no motor command below this "
                           "(≈ 6.7 N of tension at rest)")
    process_noise: float = _w(5.0, "rad/s²", "Kalman process noise of the motor "
                              "accelerations: measured against 25 (= Coulomb friction / "
                              "J_eq): the same cost on step and random steps (±0.1 %), "
                              "+1 % on the sine, 16-22 % calmer voltages")
    joint_noise: float = _w(2.0, "rad/s²", "Kalman process noise of the joint acceleration "
                            "(5 before, as above)")
    guard_tension: float = _w(70.0, "N", "tension guard: above this sensed tension the "
                              "motor's command is capped at the one holding it; measured "
                              "best of 60-90 N (chirp, step, sine, moves; 60 N: the step "
                              "costs 2 % more, 80 N: chirp episodes reach the limit); 0 = off")


def design_model(cfg: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) of the 8-state model above, input a (normalised command), ZOH over dt."""
    m = cfg.motor
    a6, b6 = linearize(cfg)
    k_a = m.amp_gain * m.voltage_max  # A per unit of action
    ac = np.zeros((N_X, N_X))
    bc = np.zeros((N_X, 2))
    ac[:6, :6] = a6
    if m.current_lag > 0:
        ac[:6, 6:] = b6
        ac[6:, 6:] = -np.eye(2) / m.current_lag
        bc[6:, :] = np.eye(2) * k_a / m.current_lag
    else:  # ideal amplifier: i = k_a a (the current rows only follow the command)
        bc[:6, :] = b6 * k_a
    big = np.zeros((N_X + 2, N_X + 2))
    big[:N_X, :N_X], big[:N_X, N_X:] = ac, bc
    e = sla.expm(big * cfg.sim.dt)
    ad, bd = e[:N_X, :N_X], e[:N_X, N_X:]
    if m.current_lag == 0:
        ad[6:, :] = 0.0
        bd[6:, :] = np.eye(2) * k_a
    return ad, bd


def _stretch_rows(cfg: EnvConfig) -> np.ndarray:
    """K_t × d(stretch)/dx at θ = 0: tension change per state change (2, N_X), with the
    moment arm of :mod:`tendon_gym.core.geometry`."""
    t = cfg.tendon
    r0 = float(moment_arm(0.0, cfg))
    c = np.zeros((2, N_X))
    c[0, 0], c[0, _TJ] = t.drive_radius, -r0
    c[1, 2], c[1, _TJ] = t.drive_radius, r0
    return t.stiffness * c


def lqr_gain(cfg: EnvConfig, settings: LQRSettings | None = None) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(K, A_z, B_z, X): the gain of u = −K z for z = [x − x_ref, a_prev − a_ref] (and
    q = ∫(θ − θ_ref) dt when ``w_integral`` > 0), the augmented model z⁺ = A_z z + B_z u
    it stabilises, and the cost-to-go z' X z of the linear model under that gain."""
    s = settings or LQRSettings()
    r = cfg.reward
    ad, bd = design_model(cfg)
    n_int = 1 if s.w_integral > 0 else 0
    nz = N_X + 2 + n_int
    az = np.zeros((nz, nz))
    az[:N_X, :N_X] = ad
    if n_int:  # q⁺ = q + dt (θ − θ_ref)
        az[-1, _TJ], az[-1, -1] = cfg.sim.dt, 1.0
    bz = np.vstack([bd, np.eye(2), np.zeros((n_int, 2))])
    dF = _stretch_rows(cfg)
    pad = np.zeros((2, 2 + n_int))
    fz = np.hstack([dF, pad])  # tension deviation (N) per z
    mz = np.hstack([dF @ (ad - np.eye(N_X)), pad])  # ΔF over the step: M z + G u
    g = dF @ bd
    p = np.zeros((2, nz))  # selects a_prev
    p[:, N_X:N_X + 2] = np.eye(2)
    ej = np.zeros((1, nz))
    ej[0, _TJ] = 1.0
    q = (r.w_track * ej.T @ ej + r.w_fluct * mz.T @ mz + r.w_rate * p.T @ p
         + s.w_bias * fz.T @ fz)
    if n_int:
        q[-1, -1] += s.w_integral
    rr = (r.w_effort + r.w_rate) * np.eye(2) + r.w_fluct * g.T @ g
    nn = -r.w_rate * p.T + r.w_fluct * mz.T @ g
    q = 0.5 * (q + q.T) + 1e-9 * np.eye(nz)  # (a hair of weight on every state)
    x = sla.solve_discrete_are(az, bz, q, rr, s=nn)
    k = np.linalg.solve(rr + bz.T @ x @ bz, bz.T @ x @ az + nn.T)
    return k, az, bz, x


def preview_gains(k: np.ndarray, az: np.ndarray, bz: np.ndarray, x: np.ndarray,
                  cfg: EnvConfig, steps: int) -> np.ndarray:
    """F (steps, 2, n_z): the feedforward −Σ_j F_j w_j of a known future disturbance w_j
    of the deviation dynamics, F_j = S⁻¹ Bᵀ (A_clᵀ)^j X (see the module docstring)."""
    r = cfg.reward
    ad, bd = design_model(cfg)
    g = _stretch_rows(cfg) @ bd
    rr = (r.w_effort + r.w_rate) * np.eye(2) + r.w_fluct * g.T @ g
    s_inv_bt = np.linalg.solve(rr + bz.T @ x @ bz, bz.T)
    a_cl_t = (az - bz @ k).T
    out = np.empty((steps, 2, az.shape[0]))
    m = x.copy()
    for j in range(steps):
        out[j] = s_inv_bt @ m
        m = a_cl_t @ m
    return out


def kalman_gain(cfg: EnvConfig, settings: LQRSettings | None = None) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """(L, C): steady-state Kalman gain of the design model for y = C x = [θ_j (pot),
    θ_mf, θ_me (encoders)]; x̂ ← x̂ + L (y − C x̂) after each prediction."""
    s = settings or LQRSettings()
    sn = cfg.sensors
    ad, _ = design_model(cfg)
    c = np.zeros((3, N_X))
    c[0, _TJ], c[1, 0], c[2, 2] = 1.0, 1.0, 1.0
    pot_lsb = sn.pot_span / 2**sn.pot_bits if sn.pot_bits else 0.0
    enc = 2 * math.pi / (4 * sn.encoder_ppr * cfg.motor.gear_ratio) if sn.encoder_ppr else 0.0
    rv = np.diag([sn.pot_noise**2 + pot_lsb**2 / 12 + 1e-12, enc**2 / 12 + 1e-14,
                  enc**2 / 12 + 1e-14])
    dt = cfg.sim.dt
    gw = np.zeros((N_X, 3))  # accelerations → state over a step (velocity and angle)
    for col, (pos, vel) in enumerate(((0, 1), (2, 3), (_TJ, _WJ))):
        gw[pos, col], gw[vel, col] = 0.5 * dt**2, dt
    qw = gw @ np.diag([s.process_noise**2, s.process_noise**2, s.joint_noise**2]) @ gw.T
    qw += 1e-12 * np.eye(N_X)
    pp = sla.solve_discrete_are(ad.T, c.T, qw, rv)
    gain = pp @ c.T @ np.linalg.inv(c @ pp @ c.T + rv)
    return gain, c


def true_state(state: np.ndarray) -> np.ndarray:
    """The design model's state (n, N_X) from simulator state rows (privileged)."""
    st = np.atleast_2d(state)
    return np.concatenate([st[:, :6], st[:, [S_IF, S_IE]]], axis=1)


class LQRController:
    """The LQR baseline as a policy with SB3's ``predict`` (single obs or a batch).

    ``state="sensors"`` filters the observations (Kalman); ``state="true"`` reads the
    env's true plant state each step, so it must be given the env it acts on.
    """

    def __init__(self, env: Any, state: str = "sensors",
                 settings: LQRSettings | None = None) -> None:
        if state not in STATES:
            raise ValueError(f"state must be one of {STATES}, got {state!r}")
        cfg = env if isinstance(env, EnvConfig) else _config_of(env)
        self.config = cfg
        self.state = state
        self.env = None if isinstance(env, EnvConfig) else getattr(env, "unwrapped", env)
        if state == "true" and self.env is None:
            raise ValueError("state='true' needs the env, not only its config")
        self.settings = settings or LQRSettings()
        self.k, _, _, self.value = lqr_gain(cfg, self.settings)
        self.ad, self.bd = design_model(cfg)
        self.kf, self.c = kalman_gain(cfg, self.settings)
        m, t = cfg.motor, cfg.tendon
        self.k_a = m.amp_gain * m.voltage_max
        s = self.settings
        self.i_b = t.drive_radius * s.bias_tension / m.torque_constant  # holding current (A)
        self.a_b = self.i_b / self.k_a
        # motor angle where the stretch gives F_b at θ = 0: r_a θ_m + δ0 = F_b / K_t
        self.th_b = (s.bias_tension - t.pretension) / (t.stiffness * t.drive_radius)
        self.ra = t.drive_radius
        i_0 = t.drive_radius * t.pretension / m.torque_constant
        self.a_0 = i_0 / self.k_a
        #: the normalised command that holds 1 N of tension statically
        self.a_per_newton = t.drive_radius / m.torque_constant / self.k_a
        self.x_e = np.zeros(N_X)
        self.x_e[6:] = i_0
        self.dt = cfg.sim.dt
        tk = cfg.task
        #: control periods between preview points, and the points (0: no preview)
        self.spacing = max(1, round(tk.preview_spacing / self.dt))
        self.points = tk.preview_points
        if self.points:
            _, az, bz, _ = lqr_gain(cfg, self.settings)
            self.ff = preview_gains(self.k, az, bz, self.value, cfg,
                                    self.points * self.spacing)[:, :, :N_X]
        self._xhat: np.ndarray | None = None
        self._q: np.ndarray | None = None  # ∫(θ − θ_ref) dt per row (rad·s), with LQI

    def reset(self) -> None:
        self._xhat = None
        self._q = None

    def target(self, ref: np.ndarray, ref_rate: np.ndarray) -> np.ndarray:
        """Target states (n, N_X) for references θ_ref, ω_ref (rad, rad/s)."""
        # the motors wind in the joint's take-up ℓ(θ_ref), at its rate r(θ_ref) ω_ref
        ell = take_up(ref, self.config) / self.ra
        rate = moment_arm(ref, self.config) * ref_rate / self.ra
        x = np.zeros((len(ref), N_X))
        x[:, 0], x[:, 1] = self.th_b + ell, rate
        x[:, 2], x[:, 3] = self.th_b - ell, -rate
        x[:, _TJ], x[:, _WJ] = ref, ref_rate
        x[:, 6:] = self.i_b
        return x

    def true_x(self) -> np.ndarray:
        """The env's true state in the design model's coordinates: (N_X,) for a single
        env, (n, N_X) for a vector env (privileged)."""
        st = np.asarray(self.env.state)
        x = true_state(st)
        return x[0] if st.ndim == 1 else x

    def deviation(self, obs: np.ndarray, x: np.ndarray) -> np.ndarray:
        """z = [x − x_ref, a_prev − a_ref (, q)] for observations and states (n, n_z)."""
        parts = [x - self.target(obs[:, O_REF], obs[:, O_REF_RATE]),
                 obs[:, [O_AF, O_AE]] - self.a_b]
        if self.settings.w_integral > 0:
            q = self._q if self._q is not None and len(self._q) == len(x) else np.zeros(len(x))
            parts.append(q[:, None])
        return np.concatenate(parts, axis=1)

    def feedforward(self, obs: np.ndarray) -> np.ndarray:
        """The preview's feedforward (n, 2): 0 without preview points in ``obs``."""
        if not self.points or obs.shape[1] < N_OBS + self.points:
            return np.zeros((obs.shape[0], 2))
        sp, n_steps = self.spacing, self.points * self.spacing
        known = np.concatenate([obs[:, [O_REF]], obs[:, N_OBS:N_OBS + self.points]],
                               axis=1).astype(np.float64)  # at steps 0, sp, 2 sp, …
        j = np.arange(n_steps + 2)
        pos = np.minimum(j / sp, self.points)
        lo = np.minimum(pos.astype(int), self.points - 1)
        frac = pos - lo
        ref = known[:, lo] * (1 - frac) + known[:, lo + 1] * frac  # (n, steps + 2)
        rate = np.diff(ref, axis=1) / self.dt
        rate[:, 0] = obs[:, O_REF_RATE]
        rate[:, -1] = 0.0  # held after the last point
        xr = self.target(ref[:, :-1].reshape(-1), rate.reshape(-1)).reshape(
            ref.shape[0], n_steps + 1, N_X)
        # w_j = A x_ref,j − x_ref,j+1 + the model's affine term (x_e − A x_e + B (a_b − a_0))
        c = self.x_e - self.ad @ self.x_e + self.bd @ np.full(2, self.a_b - self.a_0)
        w = xr[:, :-1] @ self.ad.T + c - xr[:, 1:]
        return -np.einsum("jcs,njs->nc", self.ff, w)

    def cost_to_go(self, obs: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The linear model's cost-to-go z' X z under the gain (n,)."""
        z = self.deviation(obs, x)
        return np.einsum("ni,ij,nj->n", z, self.value, z)

    def _estimate(self, obs: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Kalman estimate (n, N_X) after this observation: the last estimate predicted
        through the action actually applied (the observation's last action: whatever
        added to or clipped this controller's output), then corrected by the readings."""
        n = obs.shape[0]
        y = obs[:, [O_POT, O_ENCF, O_ENCE]].astype(np.float64)
        applied = obs[:, [O_AF, O_AE]]
        if self._xhat is None or self._xhat.shape[0] != n:
            self._xhat = np.zeros((n, N_X))
            start = np.ones(n, dtype=bool)
        # the model is linear about the rest equilibrium x_e, a_0 holding the pretension
        xh = self.x_e + (self._xhat - self.x_e) @ self.ad.T + (applied - self.a_0) @ self.bd.T
        if start.any():  # at rest, holding: the reset state
            x0 = np.zeros((int(start.sum()), N_X))
            x0[:, 0], x0[:, 2], x0[:, _TJ] = y[start, 1], y[start, 2], y[start, 0]
            x0[:, 6:] = applied[start] * self.k_a
            xh[start] = x0
        xh = xh + (y - xh @ self.c.T) @ self.kf.T
        self._xhat = xh
        return xh

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        obs2, single = as_rows(observation)
        n = obs2.shape[0]
        start = (np.zeros(n, dtype=bool) if episode_start is None
                 else np.asarray(episode_start, dtype=bool).reshape(n))
        x = (np.atleast_2d(self.true_x()) if self.state == "true"
             else self._estimate(obs2, start))
        s = self.settings
        if s.w_integral > 0 and (self._q is None or len(self._q) != n):
            self._q = np.zeros(n)
        if self._q is not None:
            self._q[start] = 0.0
        a = self.a_b - self.deviation(obs2, x) @ self.k.T + self.feedforward(obs2)
        if self._q is not None:  # integrate inside the band only (no wind-up)
            err = x[:, _TJ] - obs2[:, O_REF]
            self._q += np.where(np.abs(err) < s.integral_band, self.dt * err, 0.0)
        short = np.maximum(s.min_action - a.min(axis=1), 0.0)
        a = a + short[:, None]
        if s.guard_tension > 0:  # the tension guard (module docstring)
            high = obs2[:, [O_FF, O_FE]] > s.guard_tension
            a = np.where(high, np.minimum(a, self.a_per_newton * s.guard_tension), a)
        a = np.clip(a, -1.0, 1.0)
        out = a.astype(np.float32)
        return (out[0] if single else out), None
