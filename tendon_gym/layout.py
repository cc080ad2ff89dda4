"""Index layout of the flat arrays the compiled kernels work on, and the packing of an
:class:`~tendon_gym.params.EnvConfig` into a parameter row.

The kernels keep every env's parameters (so every env of a batch can have its own plant)
and state in lane blocks of W_LANES envs (below), one uint64 random-number state per env,
and write one float32 observation row and one float64 ``aux`` column per env (true
quantities for ``info``; the aux block is (N_AUX, n) so that each ``info`` array is one
contiguous row). ``pack_params`` gives the parameter row of a config, the ``S_*`` indices
the columns of ``KernelBatch.state``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tendon_gym.params import DISTURBANCE_KINDS, TASK_KINDS, TERMINATION_FORMS, EnvConfig

# ---------------------------------------------------------------- parameter row
_P_NAMES = (
    "DT", "NSUB",
    # (only the rows some kernel reads: the other constants enter through the derived rows
    # below, formed here once per plant)
    # motor + amplifier
    "AT", "KAMP", "VMAX", "IMAX", "MTRAVEL",
    # tendon
    "KT", "BT", "KFS", "DELTA0", "FSAFE", "RA", "RJ",
    # link
    "JLIM", "FEXT",
    # sensors
    "POT_HALF", "POT_LSB", "POT_NOISE", "ENC_RES", "F_RANGE", "F_LSB", "F_NOISE", "VLIM",
    # reward
    "W_TRACK", "W_FLUCT", "W_SLACK", "W_EFFORT", "W_RATE", "TERM_COST",
    "SURVIVAL",  # 1 for RewardParams.termination == "survival", 0 for "lump"
    # task
    "TASK", "STEP_SIZE", "STEP_TIME", "AMP", "FREQ", "CF0", "CF1", "CDUR", "TRANGE",
    "HOLD_MIN", "HOLD_MAX",
    # episode horizon in control steps (for the terminal cost)
    "HORIZON",
    # disturbance force and sensor faults
    "DIST_KIND", "DIST_MAG", "DIST_RATE", "DIST_DUR", "DIST_BW", "DROP_PROB", "DROP_STEPS",
    # derived once per plant, so a step needs no division or exp for them: substep h (s),
    # h/6, e^{-h/(2 tau_a)} (0 for an ideal amplifier), filter decay e^{-h/tau_f},
    # 1/v_fs (s/m); 1/dt (1/s) and the reciprocal A/D steps of the sensors (0 for an
    # exact channel)
    "H", "H6", "QLAG", "DECAY", "INV_VFS", "INV_DT", "POT_INV_LSB", "F_INV_LSB", "INV_ENC_RES",
    "INV_SLACK_BAND",  # 1 / slack_band (1/N)
    "FOH",  # first-order-hold term of the tension filter τ/h (1 − e^{−h/τ}) (-)
    "IVR", "IKE",  # supply headroom of the winding current: V_bus / R (A), k_e / R (A·s/rad)
    # the physics' coefficients, products formed once per plant (dynamics.py):
    # tendon K_t r_a, K_t r_j (N/rad), K_t δ0 (N), B_t r_a, B_t r_j (N s/rad);
    # motor / J_eq: A_t (1/(A s²)), B_m (1/s), r_a (rad/(N s²)), K_fm (rad/s²), h K_fm (rad/s),
    # A_t V_bus/R (rad/s²), A_t k_e/R (1/s); link / J_j: r_j (rad/(N s²)), B_j (1/s),
    # K_j (1/s²), ℓ (rad/(N s²))
    "KRA", "KRJ", "KD0", "BRA", "BRJ",
    "AJ", "BMJ", "RAJ", "FMJ", "HFMJ", "AVR", "AKE", "RJJ", "BJJ", "KJJ", "LENJ",
)
P = {name: i for i, name in enumerate(_P_NAMES)}
N_PARAMS = len(_P_NAMES)

P_DT, P_NSUB = P["DT"], P["NSUB"]
P_AT, P_KAMP, P_VMAX, P_IMAX = P["AT"], P["KAMP"], P["VMAX"], P["IMAX"]
P_MTRAVEL = P["MTRAVEL"]
P_KT, P_BT, P_KFS, P_DELTA0 = P["KT"], P["BT"], P["KFS"], P["DELTA0"]
P_FSAFE, P_RA, P_RJ = P["FSAFE"], P["RA"], P["RJ"]
P_JLIM, P_FEXT = P["JLIM"], P["FEXT"]
P_POT_HALF, P_POT_LSB, P_POT_NOISE = P["POT_HALF"], P["POT_LSB"], P["POT_NOISE"]
P_ENC_RES, P_F_RANGE, P_F_LSB = P["ENC_RES"], P["F_RANGE"], P["F_LSB"]
P_F_NOISE, P_VLIM = P["F_NOISE"], P["VLIM"]
P_W_TRACK, P_W_FLUCT, P_W_SLACK = P["W_TRACK"], P["W_FLUCT"], P["W_SLACK"]
P_W_EFFORT, P_TERM_COST = P["W_EFFORT"], P["TERM_COST"]
P_W_RATE, P_SURVIVAL = P["W_RATE"], P["SURVIVAL"]
P_TASK, P_STEP_SIZE, P_STEP_TIME, P_AMP = P["TASK"], P["STEP_SIZE"], P["STEP_TIME"], P["AMP"]
P_FREQ, P_CF0, P_CF1, P_CDUR, P_TRANGE = P["FREQ"], P["CF0"], P["CF1"], P["CDUR"], P["TRANGE"]
P_HOLD_MIN, P_HOLD_MAX, P_HORIZON = P["HOLD_MIN"], P["HOLD_MAX"], P["HORIZON"]
P_DIST_KIND, P_DIST_MAG, P_DIST_RATE = P["DIST_KIND"], P["DIST_MAG"], P["DIST_RATE"]
P_DIST_DUR, P_DIST_BW, P_DROP_PROB, P_DROP_STEPS = (
    P["DIST_DUR"], P["DIST_BW"], P["DROP_PROB"], P["DROP_STEPS"]
)
P_H, P_H6, P_QLAG, P_DECAY, P_INV_VFS = P["H"], P["H6"], P["QLAG"], P["DECAY"], P["INV_VFS"]
P_KRA, P_KRJ, P_KD0, P_BRA, P_BRJ = P["KRA"], P["KRJ"], P["KD0"], P["BRA"], P["BRJ"]
P_AJ, P_BMJ, P_RAJ, P_FMJ, P_HFMJ = P["AJ"], P["BMJ"], P["RAJ"], P["FMJ"], P["HFMJ"]
P_AVR, P_AKE, P_RJJ, P_BJJ, P_KJJ, P_LENJ = (
    P["AVR"], P["AKE"], P["RJJ"], P["BJJ"], P["KJJ"], P["LENJ"]
)
P_INV_DT, P_POT_INV_LSB, P_F_INV_LSB, P_INV_ENC_RES = (
    P["INV_DT"], P["POT_INV_LSB"], P["F_INV_LSB"], P["INV_ENC_RES"]
)
P_INV_SLACK_BAND = P["INV_SLACK_BAND"]
P_IVR, P_IKE, P_FOH = P["IVR"], P["IKE"], P["FOH"]
DIST_NONE, DIST_IMPULSES, DIST_STEPS, DIST_NOISE = 0, 1, 2, 3
assert DISTURBANCE_KINDS == ("none", "impulses", "steps", "noise")

assert TERMINATION_FORMS == ("survival", "lump")
TASK_STEP, TASK_SINE, TASK_RANDOM_STEPS, TASK_CHIRP = 0, 1, 2, 3
assert TASK_KINDS == ("step", "sine", "random_steps", "chirp")

# ---------------------------------------------------------------- state row
_S_NAMES = (
    # mechanics (integrated): motor angles/speeds at the gear output, joint angle/speed
    "TMF", "WMF", "TME", "WME", "TJ", "WJ",
    # amplifier currents (A) and tension-filter outputs (N)
    "IF", "IE", "SF", "SE",
    # last sensor readings (for finite-difference rates)
    "PREV_POT", "PREV_ENCF", "PREV_ENCE",
    # true tensions at the end of the last step (N), last action
    "FF", "FE", "AF", "AE",
    # step counter, random-step reference state, current reference and its rate
    "STEP", "REF_TARGET", "REF_NEXT", "REF", "REF_RATE",
    # disturbance force (N) and the time left of an impulse (s)
    "FDIST", "DIST_LEFT",
    # sensor faults: steps left of a dropout per channel, held tension readings
    "DROP_POT", "DROP_ENCF", "DROP_ENCE", "DROP_FF", "DROP_FE", "HOLD_FF", "HOLD_FE",
)
S = {name: i for i, name in enumerate(_S_NAMES)}
N_STATE = len(_S_NAMES)
S_TMF, S_WMF, S_TME, S_WME, S_TJ, S_WJ = (S[k] for k in ("TMF", "WMF", "TME", "WME", "TJ", "WJ"))
S_IF, S_IE, S_SF, S_SE = S["IF"], S["IE"], S["SF"], S["SE"]
S_PREV_POT, S_PREV_ENCF, S_PREV_ENCE = S["PREV_POT"], S["PREV_ENCF"], S["PREV_ENCE"]
S_FF, S_FE, S_AF, S_AE = S["FF"], S["FE"], S["AF"], S["AE"]
S_STEP, S_REF_TARGET, S_REF_NEXT = S["STEP"], S["REF_TARGET"], S["REF_NEXT"]
S_REF, S_REF_RATE = S["REF"], S["REF_RATE"]
S_FDIST, S_DIST_LEFT = S["FDIST"], S["DIST_LEFT"]
S_DROP_POT = S["DROP_POT"]  # then ENCF, ENCE, FF, FE in order
S_HOLD_FF, S_HOLD_FE = S["HOLD_FF"], S["HOLD_FE"]
N_MECH = 6

# ---------------------------------------------------------------- observation row
@dataclass(frozen=True)
class ObsEntry:
    """One observation entry, declared once: its name, unit, bound (a function of the
    EnvConfig: the value the sensor saturates inside) and whether a sensor gives it
    (sensor entries come first; the observation delay delays exactly those)."""

    name: str
    unit: str
    bound: Callable[[EnvConfig], float]
    sensor: bool
    what: str


def _enc_bound(c: EnvConfig) -> float:
    from tendon_gym.sensors import ENCODER_SPAN  # (sensors imports this module)

    return ENCODER_SPAN * c.motor.travel_limit


OBS = (
    ObsEntry("joint_angle_pot", "rad", lambda c: c.sensors.pot_span / 2, True,
             "joint angle, potentiometer"),
    ObsEntry("joint_rate_pot", "rad/s", lambda c: c.sensors.velocity_limit, True,
             "its backward-difference rate"),
    ObsEntry("motor_angle_flexor", "rad", _enc_bound, True, "flexor motor angle, encoder"),
    ObsEntry("motor_angle_extensor", "rad", _enc_bound, True, "extensor motor angle, encoder"),
    ObsEntry("motor_rate_flexor", "rad/s", lambda c: c.sensors.velocity_limit, True,
             "its backward-difference rate"),
    ObsEntry("motor_rate_extensor", "rad/s", lambda c: c.sensors.velocity_limit, True,
             "its backward-difference rate"),
    ObsEntry("tension_flexor", "N", lambda c: c.sensors.tension_range, True,
             "flexor tension, 100 Hz filtered"),
    ObsEntry("tension_extensor", "N", lambda c: c.sensors.tension_range, True,
             "extensor tension, 100 Hz filtered"),
    ObsEntry("reference", "rad", lambda c: c.link.joint_limit, False, "reference θ_ref"),
    ObsEntry("reference_rate", "rad/s", lambda c: c.sensors.velocity_limit, False,
             "reference rate"),
    ObsEntry("last_action_flexor", "-", lambda c: 1.0, False, "last applied action"),
    ObsEntry("last_action_extensor", "-", lambda c: 1.0, False, "last applied action"),
)
OBS_NAMES = tuple(o.name for o in OBS)
O = {name: i for i, name in enumerate(OBS_NAMES)}
N_OBS = len(OBS_NAMES)
#: the observation entries that come from the sensors (the first ones)
N_SENSOR_OBS = sum(o.sensor for o in OBS)
assert all(o.sensor for o in OBS[:N_SENSOR_OBS])
O_POT, O_POT_RATE = O["joint_angle_pot"], O["joint_rate_pot"]
O_ENCF, O_ENCE = O["motor_angle_flexor"], O["motor_angle_extensor"]
O_ENCF_RATE, O_ENCE_RATE = O["motor_rate_flexor"], O["motor_rate_extensor"]
O_FF, O_FE, O_REF, O_REF_RATE = (O["tension_flexor"], O["tension_extensor"], O["reference"],
                                 O["reference_rate"])
O_AF, O_AE = O["last_action_flexor"], O["last_action_extensor"]


def observation_high(cfg: EnvConfig) -> np.ndarray:
    """The upper bounds of the observation entries (float32; the lower ones are −these)."""
    return np.array([o.bound(cfg) for o in OBS], dtype=np.float32)


# ---------------------------------------------------------------- aux row (true values)
AUX_NAMES = (  # the rows every step hands out (the vector env's) come first
    "joint_angle", "reference", "tension_flexor", "tension_extensor", "voltage_flexor",
    "voltage_extensor", "cost", "track", "fluct", "slack_term", "effort", "rate", "reward",
    "slack", "termination", "step",
)
A = {name: i for i, name in enumerate(AUX_NAMES)}
N_AUX = len(AUX_NAMES)
#: the float info rows (values, cost, reward terms) and the reward (the vector env's aux;
#: slack and termination reach it as the kernel's bool / int8 outputs)
N_AUX_STEP = A["reward"] + 1
(A_THETA, A_REF, A_FF, A_FE, A_VF, A_VE, A_COST, A_TRACK, A_FLUCT, A_SLACKTERM, A_EFFORT,
 A_RATE, A_REWARD, A_SLACK, A_TERM, A_STEP) = range(N_AUX)
F_TERMINATED, F_TRUNCATED, F_SLACK = range(3)  # rows of the kernel's bool flags output

# ---------------------------------------------------------------- lane blocks
# The kernels keep a batch in chunks of W_LANES envs, each chunk one flat float64 block of
# N_WORK rows of W_STRIDE floats, the first W_LANES of them used ("lanes"): entry
# [row * W_STRIDE + e] is env e's value of ``row``.
# Rows 0 … N_PARAMS−1 are the parameter rows (P_ index), then the state rows
# (W_STATE + S_ index), then per-step scratch: the physics' true end tensions, commands,
# tip load and current-lag terms, this step's sensor noise and dropout flags, and the
# observation and aux values staged before they are copied out. Rows of a compile-time
# length let the compiler prove the rows apart and run the envs of a chunk through each
# arithmetic instruction together (SIMD); the state never leaves this layout.
W_LANES = 64
#: row length: 64 lanes + 8 unused. A pass over a chunk reads and writes 50-70 rows at
#: once; rows 512 B apart would all fall into 8 of the L1 cache's 64 sets (conflict
#: misses), rows 576 B apart spread over all of them: measured 40 % faster on a 45-read/
#: 30-write loop, ≈ 20 % on the whole step
W_STRIDE = 72
W_STATE = N_PARAMS
_W_NAMES = (
    "FF", "FE",  # true tensions at the end of the physics (N)
    "CF", "CE",  # current commands (A)
    "LOAD",  # tip-load torque over the link inertia ℓ (F_ext + f_dist) / J_j (rad/s²)
    "DF", "DE", "PW",  # lag offsets i_0 − i_c (A) and q^(2k) of the current-lag solution
    "ACF", "ACE", "ADF", "ADE",  # commands and lag offsets × A_t / J_eq (rad/s² per …)
    "NPOT", "NFF", "NFE",  # this step's sensor noise (rad, N, N; 0 for an exact channel)
    "HOLD0", "HOLD1", "HOLD2", "HOLD3", "HOLD4",  # 1 where a channel repeats its reading
    "ZREJ",  # 1 where a lane pass's ziggurat draw was rejected (rng.normal_lanes)
)
W_ROW = {name: W_STATE + N_STATE + i for i, name in enumerate(_W_NAMES)}
W_OBS = W_STATE + N_STATE + len(_W_NAMES)  # staged observation rows (O_ index)
W_AUX = W_OBS + N_OBS  # staged aux rows (A_ index)
N_WORK = W_AUX + N_AUX
W_TMF, W_WMF, W_TME, W_WME, W_TJ, W_WJ = (W_STATE + k for k in (S_TMF, S_WMF, S_TME, S_WME,
                                                               S_TJ, S_WJ))
W_IF, W_IE, W_SF, W_SE = W_STATE + S_IF, W_STATE + S_IE, W_STATE + S_SF, W_STATE + S_SE
W_FF, W_FE, W_CF, W_CE, W_LOAD = W_ROW["FF"], W_ROW["FE"], W_ROW["CF"], W_ROW["CE"], W_ROW[
    "LOAD"]
W_DF, W_DE, W_PW = W_ROW["DF"], W_ROW["DE"], W_ROW["PW"]
W_ACF, W_ACE, W_ADF, W_ADE = W_ROW["ACF"], W_ROW["ACE"], W_ROW["ADF"], W_ROW["ADE"]
W_NPOT, W_NFF, W_NFE, W_HOLD0 = W_ROW["NPOT"], W_ROW["NFF"], W_ROW["NFE"], W_ROW["HOLD0"]
W_ZIG = W_ROW["ZREJ"]
N_CHANNELS = 5  # sensor channels that can drop out: pot, encoder f/e, tension f/e
#: the parameter rows the physics reads (``dynamics.load_lanes`` copies them)
PHYSICS_PARAMS = np.array([
    P[k] for k in ("NSUB", "H", "H6", "QLAG", "DECAY", "RA", "RJ", "KT", "BT", "KFS",
                   "INV_VFS", "KRA", "KRJ", "KD0", "BRA", "BRJ", "AJ", "BMJ", "RAJ", "FMJ",
                   "HFMJ", "AVR", "AKE", "RJJ", "BJJ", "KJJ", "IVR", "IKE", "FOH")
], dtype=np.int64)

TERM_NONE, TERM_TENSION, TERM_JOINT, TERM_MOTOR, TERM_NONFINITE = 0, 1, 2, 3, 4
TERMINATION_REASONS = {
    TERM_NONE: None,
    TERM_TENSION: "tension_limit",
    TERM_JOINT: "joint_limit",
    TERM_MOTOR: "motor_travel_limit",
    TERM_NONFINITE: "non_finite_state",
}


def _lsb(span: float, bits: int) -> float:
    """Quantisation step of an A/D channel over ``span``; 0 for an exact channel."""
    return 0.0 if bits == 0 else span / (2**bits)


def pack_params(cfg: EnvConfig, horizon_steps: int) -> np.ndarray:
    """One float64 parameter row for the kernels (see ``_P_NAMES``)."""
    m, t, l, s, sim, r, k = cfg.motor, cfg.tendon, cfg.link, cfg.sensors, cfg.sim, cfg.reward, (
        cfg.task
    )
    p = np.zeros(N_PARAMS, dtype=np.float64)
    p[P_DT], p[P_NSUB] = sim.dt, sim.substeps
    p[P_AT], p[P_KAMP], p[P_VMAX], p[P_IMAX] = (
        m.torque_constant, m.amp_gain, m.voltage_max, m.current_max
    )
    p[P_MTRAVEL] = m.travel_limit
    p[P_KT], p[P_BT], p[P_KFS] = t.stiffness, t.damping, t.path_friction
    p[P_DELTA0], p[P_FSAFE] = t.pretension / t.stiffness, t.safe_tension
    p[P_RA], p[P_RJ] = t.drive_radius, t.joint_radius
    p[P_JLIM], p[P_FEXT] = l.joint_limit, l.external_force
    p[P_POT_HALF] = s.pot_span / 2
    p[P_POT_LSB] = _lsb(s.pot_span, s.pot_bits)
    p[P_POT_NOISE] = s.pot_noise
    counts_per_rev = s.encoder_ppr * 4 * m.gear_ratio
    p[P_ENC_RES] = 0.0 if s.encoder_ppr == 0 else 2 * math.pi / counts_per_rev
    tau_f = 1.0 / (2 * math.pi * s.tension_cutoff)  # tension filter time constant (s)
    p[P_F_RANGE] = s.tension_range
    p[P_F_LSB] = _lsb(2 * s.tension_range, s.tension_bits)
    p[P_F_NOISE], p[P_VLIM] = s.tension_noise, s.velocity_limit
    p[P_W_TRACK], p[P_W_FLUCT], p[P_W_SLACK] = r.w_track, r.w_fluct, r.w_slack
    p[P_W_EFFORT], p[P_TERM_COST] = r.w_effort, r.terminal_step_cost
    p[P_W_RATE], p[P_SURVIVAL] = r.w_rate, float(r.termination == "survival")
    p[P_TASK] = TASK_KINDS.index(k.kind)
    p[P_STEP_SIZE], p[P_STEP_TIME], p[P_AMP], p[P_FREQ] = (
        k.step_size, k.step_time, k.amplitude, k.frequency
    )
    p[P_CF0], p[P_CF1], p[P_CDUR], p[P_TRANGE] = (
        k.chirp_f0, k.chirp_f1, k.chirp_duration, k.target_range
    )
    p[P_HOLD_MIN], p[P_HOLD_MAX] = k.hold_min, k.hold_max
    p[P_HORIZON] = horizon_steps
    d = cfg.disturbance
    p[P_DIST_KIND] = DISTURBANCE_KINDS.index(d.kind)
    p[P_DIST_MAG], p[P_DIST_RATE], p[P_DIST_DUR], p[P_DIST_BW] = (
        d.magnitude, d.rate, d.duration, d.bandwidth
    )
    p[P_DROP_PROB], p[P_DROP_STEPS] = s.dropout_prob, s.dropout_steps
    h = sim.dt / sim.substeps
    p[P_H], p[P_H6] = h, h / 6.0
    p[P_QLAG] = math.exp(-0.5 * h / m.current_lag) if m.current_lag > 0.0 else 0.0
    p[P_DECAY] = math.exp(-h / tau_f)
    p[P_FOH] = tau_f / h * -math.expm1(-h / tau_f)
    p[P_INV_VFS] = 1.0 / t.friction_velocity
    p[P_KRA], p[P_KRJ], p[P_KD0] = t.stiffness * t.drive_radius, t.stiffness * t.joint_radius, (
        t.pretension)
    p[P_BRA], p[P_BRJ] = t.damping * t.drive_radius, t.damping * t.joint_radius
    inv_jm, inv_jj, inv_r = 1.0 / m.inertia, 1.0 / l.inertia, 1.0 / m.resistance
    p[P_AJ], p[P_BMJ], p[P_RAJ] = m.torque_constant * inv_jm, m.damping * inv_jm, (
        t.drive_radius * inv_jm)
    p[P_FMJ] = m.coulomb * inv_jm
    p[P_HFMJ] = h * p[P_FMJ]
    p[P_AVR], p[P_AKE] = p[P_AJ] * m.bus_voltage * inv_r, p[P_AJ] * m.back_emf * inv_r
    p[P_RJJ], p[P_BJJ], p[P_KJJ] = t.joint_radius * inv_jj, l.damping * inv_jj, (
        l.stiffness * inv_jj)
    p[P_LENJ] = l.length * inv_jj
    p[P_INV_DT] = 1.0 / sim.dt
    p[P_INV_SLACK_BAND] = 1.0 / r.slack_band
    p[P_IVR], p[P_IKE] = m.bus_voltage * inv_r, m.back_emf * inv_r
    for k, ki in ((P_POT_LSB, P_POT_INV_LSB), (P_F_LSB, P_F_INV_LSB), (P_ENC_RES, P_INV_ENC_RES)):
        p[ki] = 1.0 / p[k] if p[k] > 0.0 else 0.0
    return p
