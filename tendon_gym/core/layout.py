"""Index layout of the flat arrays the compiled kernels work on, and the packing of an
:class:`~tendon_gym.core.config.EnvConfig` (its sections) into a parameter row.

The kernels keep every env's parameters (so every env of a batch can have its own plant)
and state in lane blocks of W_LANES envs (below), one uint64 random-number state per env,
and write one float32 observation row and one float64 ``aux`` column per env (true
quantities for ``info``; the aux block is (N_AUX, n) so that each ``info`` array is one
contiguous row). ``pack_params`` gives the parameter row of a config, the ``S_*`` indices
the columns of ``KernelBatch.state``.

This module is longer than the others on purpose: it is the one table of declarations
(parameter rows, sensor channels, state rows, observation and aux entries, lane-block
rows), each a line, with the indices generated beside them; split, a new quantity's rows
would be declared in several places.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from operator import attrgetter

import numpy as np

from tendon_gym.core.params import (
    DISTURBANCE_KINDS,
    MAX_PREVIEW,
    MOVE_PEAKS,
    MOVE_PROFILES,
    SECTIONS,
    TASK_KINDS,
    TERMINATION_FORMS,
    ConfigSections,
)


# ---------------------------------------------------------------- parameter row
@dataclass(frozen=True)
class Row:
    """One packed parameter row, declared once: its name (``P_<name>`` is its index), unit,
    value from the config ``c`` and the episode horizon ``n`` (steps), what it is, and
    whether the physics reads it (``physics``: copied into the lanes
    :func:`tendon_gym.core.dynamics.advance_lanes` works on). Only rows some kernel reads are
    declared; the other constants enter through the derived rows, formed here once per
    plant so a step needs no division or exp for them."""

    name: str
    unit: str
    value: Callable[[ConfigSections, int], float]
    what: str
    physics: bool = False
    #: "section.field" for a row that is that config field unchanged (unit from there)
    field: str = ""


def _copy(name: str, path: str, physics: bool = False) -> Row:
    """The row holding config field ``path`` ("section.field") as it is; its unit is the
    field's own (params.py metadata), not restated here."""
    section, name_ = path.split(".")
    meta = {f.name: f.metadata for f in fields(SECTIONS[section])}[name_]
    get = attrgetter(path)
    return Row(name, meta["unit"], lambda c, n: get(c), "the config field", physics, path)


def _h(c: ConfigSections) -> float:
    """The RK4 substep h = dt / substeps (s)."""
    return c.sim.dt / c.sim.substeps


def _tau_f(c: ConfigSections) -> float:
    """The tension filter's time constant 1 / (2π f_c) (s)."""
    return 1.0 / (2 * math.pi * c.sensors.tension_cutoff)


def _lsb(span: float, bits: int) -> float:
    """Quantisation step of an A/D channel over ``span``; 0 for an exact channel."""
    return 0.0 if bits == 0 else span / (2**bits)


def _pot_lsb(c: ConfigSections) -> float:
    return _lsb(c.sensors.pot_span, c.sensors.pot_bits)


def _f_lsb(c: ConfigSections) -> float:
    return _lsb(2 * c.sensors.tension_range, c.sensors.tension_bits)


def _enc_res(c: ConfigSections) -> float:
    """Encoder resolution at the gear output: 2π / (ppr × 4 quadrature × gear) (rad)."""
    s = c.sensors
    return 0.0 if s.encoder_ppr == 0 else 2 * math.pi / (s.encoder_ppr * 4 * c.motor.gear_ratio)


def rest_tension(c: ConfigSections) -> float:
    """Each tendon's tension at rest at θ = 0: K_t δ0 with the rest stretch
    δ0 = F_0 / K_t (N)."""
    return c.tendon.stiffness * (c.tendon.pretension / c.tendon.stiffness)


def holding_action(c: ConfigSections) -> float:
    """The normalised action whose motor torque r_a F_0 balances the rest tension (-)."""
    m = c.motor
    return c.tendon.drive_radius * rest_tension(c) / m.torque_constant / (
        m.amp_gain * m.voltage_max)


def _recip(x: float) -> float:
    """1 / x, 0 for x = 0 (an exact channel)."""
    return 1.0 / x if x > 0.0 else 0.0


def _per_jm(c: ConfigSections, x: float) -> float:
    return x * (1.0 / c.motor.inertia)


def _per_jj(c: ConfigSections, x: float) -> float:
    return x * (1.0 / c.link.inertia)


def _at_jm(c: ConfigSections) -> float:
    """A_t / J_eq: torque constant over the motor-side inertia (1/(A s²))."""
    return _per_jm(c, c.motor.torque_constant)


PARAMS = (
    _copy("DT", "sim.dt"),
    _copy("NSUB", "sim.substeps", True),
    # motor + amplifier
    _copy("KAMP", "motor.amp_gain"),
    _copy("VMAX", "motor.voltage_max"),
    _copy("IMAX", "motor.current_max"),
    _copy("MTRAVEL", "motor.travel_limit"),
    # tendon
    _copy("KT", "tendon.stiffness", True),
    _copy("BT", "tendon.damping", True),
    _copy("KFS", "tendon.path_friction", True),
    Row("F0", "N", lambda c, n: rest_tension(c), "tension at rest, θ = 0, motors holding"),
    Row("AHOLD", "-", lambda c, n: holding_action(c),
        "normalised action whose motor torque holds the rest tension"),
    _copy("FSAFE", "tendon.safe_tension"),
    _copy("RA", "tendon.drive_radius", True),
    _copy("RJ", "tendon.joint_radius", True),
    # link
    _copy("JLIM", "link.joint_limit"),
    _copy("FEXT", "link.external_force"),
    # sensors
    Row("POT_HALF", "rad", lambda c, n: c.sensors.pot_span / 2, "pot saturation"),
    Row("POT_LSB", "rad", lambda c, n: _pot_lsb(c), "pot A/D step (0: exact)"),
    _copy("POT_NOISE", "sensors.pot_noise"),
    Row("ENC_RES", "rad", lambda c, n: _enc_res(c), "encoder count at the output (0: exact)"),
    _copy("F_RANGE", "sensors.tension_range"),
    Row("F_LSB", "N", lambda c, n: _f_lsb(c), "tension A/D step (0: exact)"),
    _copy("F_NOISE", "sensors.tension_noise"),
    _copy("VLIM", "sensors.velocity_limit"),
    # reward
    _copy("W_TRACK", "reward.w_track"),
    _copy("W_FLUCT", "reward.w_fluct"),
    _copy("W_SLACK", "reward.w_slack"),
    _copy("W_EFFORT", "reward.w_effort"),
    _copy("W_RATE", "reward.w_rate"),
    _copy("TERM_COST", "reward.terminal_step_cost"),
    Row("SURVIVAL", "-", lambda c, n: float(c.reward.termination == "survival"),
        "1 for termination 'survival', 0 for 'lump'"),
    # task
    Row("TASK", "-", lambda c, n: TASK_KINDS.index(c.task.kind), "task kind (TASK_*)"),
    _copy("STEP_SIZE", "task.step_size"),
    _copy("STEP_TIME", "task.step_time"),
    _copy("AMP", "task.amplitude"),
    _copy("FREQ", "task.frequency"),
    _copy("PHASE", "task.phase"),
    _copy("CF0", "task.chirp_f0"),
    _copy("CF1", "task.chirp_f1"),
    _copy("CDUR", "task.chirp_duration"),
    _copy("TRANGE", "task.target_range"),
    _copy("HOLD_MIN", "task.hold_min"),
    _copy("HOLD_MAX", "task.hold_max"),
    _copy("MOVE_TMIN", "task.move_time_min"),
    _copy("MOVE_TMAX", "task.move_time_max"),
    Row("MOVE_PROFILE", "-", lambda c, n: MOVE_PROFILES.index(c.task.move_profile),
        "move profile (PROFILE_*)"),
    Row("MOVE_KV", "s/rad", lambda c, n: MOVE_PEAKS[c.task.move_profile][0]
        / c.task.move_speed_max, "shortest move time per rad of distance (speed limit)"),
    Row("MOVE_KA", "s²/rad", lambda c, n: MOVE_PEAKS[c.task.move_profile][1]
        / c.task.move_accel_max, "shortest move time² per rad of distance (acceleration "
        "limit)"),
    _copy("NPREV", "task.preview_points"),
    Row("PREV_STEPS", "step", lambda c, n: c.task.preview_spacing / c.sim.dt,
        "preview spacing in control periods (a point's time is (step + k · this) · dt, "
        "exactly a later step's time when it is a whole number)"),
    Row("HORIZON", "step", lambda c, n: n, "episode horizon (for the terminal cost)"),
    # disturbance force and sensor faults
    Row("DIST_KIND", "-", lambda c, n: DISTURBANCE_KINDS.index(c.disturbance.kind),
        "disturbance kind (DIST_*)"),
    _copy("DIST_MAG", "disturbance.magnitude"),
    _copy("DIST_RATE", "disturbance.rate"),
    _copy("DIST_DUR", "disturbance.duration"),
    _copy("DIST_BW", "disturbance.bandwidth"),
    _copy("DROP_PROB", "sensors.dropout_prob"),
    _copy("DROP_STEPS", "sensors.dropout_steps"),
    # derived once per plant
    Row("H", "s", lambda c, n: _h(c), "substep h = dt / substeps", True),
    Row("H6", "s", lambda c, n: _h(c) / 6.0, "h / 6", True),
    Row("QLAG", "-", lambda c, n: (math.exp(-0.5 * _h(c) / c.motor.current_lag)
                                   if c.motor.current_lag > 0.0 else 0.0),
        "e^{-h/(2 τ_a)} of the current lag (0: ideal amplifier)", True),
    Row("DECAY", "-", lambda c, n: math.exp(-_h(c) / _tau_f(c)),
        "tension filter decay e^{-h/τ_f}", True),
    Row("INV_VFS", "s/m", lambda c, n: 1.0 / c.tendon.friction_velocity,
        "1 / v_fs of the path-friction law", True),
    Row("INV_DT", "1/s", lambda c, n: 1.0 / c.sim.dt, "1 / dt"),
    Row("POT_INV_LSB", "1/rad", lambda c, n: _recip(_pot_lsb(c)), "1 / pot A/D step (0: exact)"),
    Row("F_INV_LSB", "1/N", lambda c, n: _recip(_f_lsb(c)), "1 / tension A/D step (0: exact)"),
    Row("INV_ENC_RES", "1/rad", lambda c, n: _recip(_enc_res(c)),
        "1 / encoder count (0: exact)"),
    Row("INV_SLACK_BAND", "1/N", lambda c, n: 1.0 / c.reward.slack_band, "1 / slack band"),
    Row("FOH", "-", lambda c, n: _tau_f(c) / _h(c) * -math.expm1(-_h(c) / _tau_f(c)),
        "first-order-hold term of the tension filter τ_f/h (1 − e^{−h/τ_f})", True),
    Row("IVR", "A", lambda c, n: c.motor.bus_voltage * (1.0 / c.motor.resistance),
        "supply headroom V_bus / R", True),
    Row("IKE", "A·s/rad", lambda c, n: c.motor.back_emf * (1.0 / c.motor.resistance),
        "back-EMF current k_e / R", True),
    # the physics' coefficients (dynamics.py): tendon
    Row("KRA", "N/rad", lambda c, n: c.tendon.stiffness * c.tendon.drive_radius, "K_t r_a", True),
    Row("KRJ", "N/rad", lambda c, n: c.tendon.stiffness * c.tendon.joint_radius, "K_t r_j", True),
    _copy("KD0", "tendon.pretension", True),
    Row("BRA", "N·s/rad", lambda c, n: c.tendon.damping * c.tendon.drive_radius, "B_t r_a",
        True),
    Row("BRJ", "N·s/rad", lambda c, n: c.tendon.damping * c.tendon.joint_radius, "B_t r_j",
        True),
    # motor / J_eq
    Row("AJ", "1/(A·s²)", lambda c, n: _at_jm(c), "A_t / J_eq", True),
    Row("BMJ", "1/s", lambda c, n: _per_jm(c, c.motor.damping), "B_m / J_eq", True),
    Row("RAJ", "rad/(N·s²)", lambda c, n: _per_jm(c, c.tendon.drive_radius), "r_a / J_eq", True),
    Row("FMJ", "rad/s²", lambda c, n: _per_jm(c, c.motor.coulomb), "K_fm / J_eq", True),
    Row("HFMJ", "rad/s", lambda c, n: _h(c) * _per_jm(c, c.motor.coulomb), "h K_fm / J_eq",
        True),
    Row("AVR", "rad/s²", lambda c, n: _at_jm(c) * c.motor.bus_voltage * (1.0 / c.motor.resistance),
        "A_t V_bus / (R J_eq)", True),
    Row("AKE", "1/s", lambda c, n: _at_jm(c) * c.motor.back_emf * (1.0 / c.motor.resistance),
        "A_t k_e / (R J_eq)", True),
    # link / J_j
    Row("RJJ", "rad/(N·s²)", lambda c, n: _per_jj(c, c.tendon.joint_radius), "r_j / J_j", True),
    Row("BJJ", "1/s", lambda c, n: _per_jj(c, c.link.damping), "B_j / J_j", True),
    Row("KJJ", "1/s²", lambda c, n: _per_jj(c, c.link.stiffness), "K_j / J_j", True),
    Row("LENJ", "rad/(N·s²)", lambda c, n: _per_jj(c, c.link.length), "ℓ / J_j"),
)
_P_NAMES = tuple(r.name for r in PARAMS)
P = {name: i for i, name in enumerate(_P_NAMES)}
N_PARAMS = len(_P_NAMES)
#: the parameter rows the physics reads (``dynamics.load_lanes`` copies them)
PHYSICS_PARAMS = np.array([i for i, r in enumerate(PARAMS) if r.physics], dtype=np.int64)
#: the optional terms' parameter rows: a term whose row is 0 in every lane of a block is
#: compiled out of that block's loops (its bit of the physics' ``on`` mask is clear:
#: ``dynamics.switches_on``, and a copy of the loops exists per mask). Path friction:
#: ``KFS``. A new optional term adds its row here and runs ``python -m
#: tendon_gym.doc_tables``, which writes the dispatch over the masks.
SWITCHES = ("KFS",)
SWITCH_BIT = {name: 1 << k for k, name in enumerate(SWITCHES)}
SWITCH_ROWS = np.array([P[name] for name in SWITCHES], dtype=np.int64)

P_DT, P_NSUB = P["DT"], P["NSUB"]
P_KAMP, P_VMAX, P_IMAX = P["KAMP"], P["VMAX"], P["IMAX"]
P_MTRAVEL = P["MTRAVEL"]
P_KT, P_BT, P_KFS, P_F0, P_AHOLD = P["KT"], P["BT"], P["KFS"], P["F0"], P["AHOLD"]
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
P_PHASE = P["PHASE"]
P_HOLD_MIN, P_HOLD_MAX, P_HORIZON = P["HOLD_MIN"], P["HOLD_MAX"], P["HORIZON"]
P_MOVE_TMIN, P_MOVE_TMAX, P_MOVE_PROFILE = P["MOVE_TMIN"], P["MOVE_TMAX"], P["MOVE_PROFILE"]
P_MOVE_KV, P_MOVE_KA, P_NPREV = P["MOVE_KV"], P["MOVE_KA"], P["NPREV"]
P_PREV_STEPS = P["PREV_STEPS"]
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
TASK_STEP, TASK_SINE, TASK_RANDOM_STEPS, TASK_CHIRP, TASK_MOVES = 0, 1, 2, 3, 4
assert TASK_KINDS == ("step", "sine", "random_steps", "chirp", "moves")
PROFILE_MINJERK, PROFILE_TRAPEZOID = 0, 1
assert MOVE_PROFILES == ("minjerk", "trapezoid")

# ---------------------------------------------------------------- sensor channels
@dataclass(frozen=True)
class Channel:
    """A sensor channel that can drop out (hold its last reading): its tag (the state row
    ``DROP_<tag>`` counts the steps its dropout has left) and what it is."""

    tag: str
    what: str


CHANNELS = (
    Channel("POT", "joint potentiometer"),
    Channel("ENCF", "flexor motor encoder"),
    Channel("ENCE", "extensor motor encoder"),
    Channel("FF", "flexor tension sensor"),
    Channel("FE", "extensor tension sensor"),
)
N_CHANNELS = len(CHANNELS)
CH = {ch.tag: i for i, ch in enumerate(CHANNELS)}
CH_POT, CH_ENCF, CH_ENCE, CH_FF, CH_FE = (CH[k] for k in ("POT", "ENCF", "ENCE", "FF", "FE"))


# ---------------------------------------------------------------- state row
@dataclass(frozen=True)
class StateRow:
    """One row of an env's state, declared once: name (``S_<name>`` is its index), unit
    and what it is. The first :data:`N_MECH` rows are the integrated mechanics."""

    name: str
    unit: str
    what: str


STATE = (
    # mechanics (integrated by RK4), at the gear output
    StateRow("TMF", "rad", "flexor motor angle"),
    StateRow("WMF", "rad/s", "flexor motor speed"),
    StateRow("TME", "rad", "extensor motor angle"),
    StateRow("WME", "rad/s", "extensor motor speed"),
    StateRow("TJ", "rad", "joint angle"),
    StateRow("WJ", "rad/s", "joint speed"),
    # amplifier and tension filters (solved exactly over each substep)
    StateRow("IF", "A", "flexor winding current"),
    StateRow("IE", "A", "extensor winding current"),
    StateRow("SF", "N", "flexor tension-filter output"),
    StateRow("SE", "N", "extensor tension-filter output"),
    # last sensor readings (for the finite-difference rates)
    StateRow("PREV_POT", "rad", "last pot reading"),
    StateRow("PREV_ENCF", "rad", "last flexor encoder reading"),
    StateRow("PREV_ENCE", "rad", "last extensor encoder reading"),
    StateRow("FF", "N", "flexor true tension at the end of the last step"),
    StateRow("FE", "N", "extensor true tension at the end of the last step"),
    StateRow("AF", "-", "last applied flexor action"),
    StateRow("AE", "-", "last applied extensor action"),
    StateRow("STEP", "step", "step counter"),
    StateRow("REF_TARGET", "rad", "current random-step target"),
    StateRow("REF_NEXT", "s", "time of the next random target"),
    # the moves task: the move under way (then its hold) and the one after, drawn ahead
    StateRow("MOVE_FROM", "rad", "start angle of the current move"),
    StateRow("MOVE_TO", "rad", "target of the current move"),
    StateRow("MOVE_T0", "s", "start time of the current move"),
    StateRow("MOVE_DUR", "s", "duration of the current move"),
    StateRow("MOVE_END", "s", "end of its hold: start time of the next move"),
    StateRow("NEXT_TO", "rad", "target of the next move"),
    StateRow("NEXT_DUR", "s", "duration of the next move"),
    StateRow("NEXT_HOLD", "s", "hold after the next move"),
    StateRow("REF", "rad", "reference θ_ref"),
    StateRow("REF_RATE", "rad/s", "reference rate"),
    StateRow("FDIST", "N", "disturbance force at the tip"),
    StateRow("DIST_LEFT", "s", "time left of an impulse"),
    # sensor faults: steps left of each channel's dropout, the held tension readings
    *(StateRow(f"DROP_{ch.tag}", "step", f"dropout steps left, {ch.what}") for ch in CHANNELS),
    StateRow("HOLD_FF", "N", "held flexor tension reading"),
    StateRow("HOLD_FE", "N", "held extensor tension reading"),
)
_S_NAMES = tuple(r.name for r in STATE)
S = {name: i for i, name in enumerate(_S_NAMES)}
N_STATE = len(_S_NAMES)
N_MECH = S["WJ"] + 1
S_TMF, S_WMF, S_TME, S_WME, S_TJ, S_WJ = (S[k] for k in ("TMF", "WMF", "TME", "WME", "TJ", "WJ"))
S_IF, S_IE, S_SF, S_SE = S["IF"], S["IE"], S["SF"], S["SE"]
S_PREV_POT, S_PREV_ENCF, S_PREV_ENCE = S["PREV_POT"], S["PREV_ENCF"], S["PREV_ENCE"]
S_FF, S_FE, S_AF, S_AE = S["FF"], S["FE"], S["AF"], S["AE"]
S_STEP, S_REF_TARGET, S_REF_NEXT = S["STEP"], S["REF_TARGET"], S["REF_NEXT"]
S_REF, S_REF_RATE = S["REF"], S["REF_RATE"]
S_MOVE_FROM, S_MOVE_TO, S_MOVE_T0, S_MOVE_DUR = (S[k] for k in ("MOVE_FROM", "MOVE_TO",
                                                                 "MOVE_T0", "MOVE_DUR"))
S_MOVE_END, S_NEXT_TO, S_NEXT_DUR, S_NEXT_HOLD = (S[k] for k in ("MOVE_END", "NEXT_TO",
                                                                  "NEXT_DUR", "NEXT_HOLD"))
S_FDIST, S_DIST_LEFT = S["FDIST"], S["DIST_LEFT"]
S_DROP_POT = S["DROP_POT"]  # then the other CHANNELS in order
S_HOLD_FF, S_HOLD_FE = S["HOLD_FF"], S["HOLD_FE"]

# ---------------------------------------------------------------- observation row
@dataclass(frozen=True)
class ObsEntry:
    """One observation entry, declared once: its name, unit, bound (a function of the
    config: the value the sensor saturates inside) and whether a sensor gives it
    (sensor entries come first; the observation delay delays exactly those)."""

    name: str
    unit: str
    bound: Callable[[ConfigSections], float]
    sensor: bool
    what: str


#: the encoder reading saturates at this multiple of the motor travel limit
ENCODER_SPAN = 1.25


def _enc_bound(c: ConfigSections) -> float:
    return ENCODER_SPAN * c.motor.travel_limit


OBS = (
    ObsEntry("joint_angle_pot", "rad", lambda c: c.sensors.pot_span / 2, True,
             "joint angle: potentiometer + N(0, pot_noise), pot_bits A/D over pot_span"),
    ObsEntry("joint_rate_pot", "rad/s", lambda c: c.sensors.velocity_limit, True,
             "backward difference of the pot reading / dt"),
    ObsEntry("motor_angle_flexor", "rad", _enc_bound, True,
             "flexor motor angle at the gear output: encoder, ppr × 4 × gear counts/rev"),
    ObsEntry("motor_angle_extensor", "rad", _enc_bound, True, "extensor motor angle, likewise"),
    ObsEntry("motor_rate_flexor", "rad/s", lambda c: c.sensors.velocity_limit, True,
             "backward difference of the encoder reading / dt"),
    ObsEntry("motor_rate_extensor", "rad/s", lambda c: c.sensors.velocity_limit, True,
             "likewise"),
    ObsEntry("tension_flexor", "N", lambda c: c.sensors.tension_range, True,
             "flexor tension: strain gauge → first-order low-pass at tension_cutoff → "
             "+ N(0, tension_noise) → tension_bits A/D over ±tension_range"),
    ObsEntry("tension_extensor", "N", lambda c: c.sensors.tension_range, True,
             "extensor tension, likewise"),
    ObsEntry("reference", "rad", lambda c: c.link.joint_limit, False, "the task's reference θ_ref"),
    ObsEntry("reference_rate", "rad/s", lambda c: c.sensors.velocity_limit, False,
             "its rate"),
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


def observation_names(cfg: ConfigSections) -> tuple[str, ...]:
    """The names of the observation entries: :data:`OBS`, then the preview points
    ``reference_preview_K`` (θ_ref at t + K · preview_spacing) if the task has them."""
    return OBS_NAMES + tuple(f"reference_preview_{k + 1}"
                             for k in range(cfg.task.preview_points))


def observation_high(cfg: ConfigSections) -> np.ndarray:
    """The upper bounds of the observation entries (float32; the lower ones are −these);
    a preview point's is the reference's."""
    return np.array([o.bound(cfg) for o in OBS] + [cfg.link.joint_limit]
                    * cfg.task.preview_points, dtype=np.float32)


# ---------------------------------------------------------------- aux row (true values)
@dataclass(frozen=True)
class AuxEntry:
    """One true quantity the kernels hand out per step, declared once: name, unit, what
    it is, and where ``info`` carries it as a float (``key``: ``info[key]``, or
    ``reward_terms.K`` for ``info["reward_terms"][K]``; empty: not as a float)."""

    name: str
    unit: str
    what: str
    key: str = ""


AUX = (  # the rows every step hands out (the vector env's) come first
    AuxEntry("joint_angle", "rad", "true joint angle", "joint_angle"),
    AuxEntry("reference", "rad", "reference θ_ref", "reference"),
    AuxEntry("tension_flexor", "N", "true flexor tension", "tension_flexor"),
    AuxEntry("tension_extensor", "N", "true extensor tension", "tension_extensor"),
    AuxEntry("voltage_flexor", "V", "applied flexor command voltage", "voltage_flexor"),
    AuxEntry("voltage_extensor", "V", "applied extensor command voltage", "voltage_extensor"),
    AuxEntry("cost", "-", "the step's cost min(c, C) (+ C × steps left on termination)",
             "cost"),
    AuxEntry("track", "rad²", "cost term (θ − θ_ref)²", "reward_terms.track"),
    AuxEntry("fluct", "N²", "cost term ΔF_f² + ΔF_e²", "reward_terms.fluct"),
    AuxEntry("slack_term", "-", "cost term Σ clip(1 − F / slack_band, 0, 1)²",
             "reward_terms.slack"),
    AuxEntry("effort", "-", "cost term a_f² + a_e²", "reward_terms.effort"),
    AuxEntry("rate", "-", "cost term Δa_f² + Δa_e²", "reward_terms.rate"),
    AuxEntry("reward", "-", "the step's reward (returned by step)"),
    AuxEntry("slack", "-", "1 when a tendon carries zero tension (info['slack'], a bool)"),
    AuxEntry("termination", "-", "termination code TERM_* (info['termination_reason'] / "
             "the vector env's info['termination_code'])"),
    AuxEntry("step", "step", "step counter"),
)
AUX_NAMES = tuple(a.name for a in AUX)
A = {name: i for i, name in enumerate(AUX_NAMES)}
N_AUX = len(AUX_NAMES)
#: the float info rows (values, cost, reward terms) and the reward (the vector env's aux;
#: slack and termination reach it as the kernel's bool / int8 outputs)
N_AUX_STEP = A["reward"] + 1
A_THETA, A_REF, A_FF, A_FE = A["joint_angle"], A["reference"], A["tension_flexor"], A[
    "tension_extensor"]
A_VF, A_VE, A_COST = A["voltage_flexor"], A["voltage_extensor"], A["cost"]
A_TRACK, A_FLUCT, A_SLACKTERM = A["track"], A["fluct"], A["slack_term"]
A_EFFORT, A_RATE, A_REWARD = A["effort"], A["rate"], A["reward"]
A_SLACK, A_TERM, A_STEP = A["slack"], A["termination"], A["step"]
#: ``info`` key -> aux row, shared by the single env (floats) and the vector env (arrays)
INFO_COLUMNS = {a.key: i for i, a in enumerate(AUX) if a.key and "." not in a.key}
#: ``info["reward_terms"]`` key -> aux row: the unweighted terms of the cost (reward.py)
REWARD_TERM_COLUMNS = {a.key.split(".", 1)[1]: i for i, a in enumerate(AUX)
                       if a.key.startswith("reward_terms.")}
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
    *(f"HOLD{i}" for i in range(N_CHANNELS)),  # 1 where a channel repeats its reading
    "ZREJ",  # 1 where a lane pass's ziggurat draw was rejected (rng.normal_lanes)
)
W_ROW = {name: W_STATE + N_STATE + i for i, name in enumerate(_W_NAMES)}
W_OBS = W_STATE + N_STATE + len(_W_NAMES)  # staged observation rows (O_ index)
#: staged rows of the preview points, after the observation's
W_PREVIEW = W_OBS + N_OBS
W_AUX = W_PREVIEW + MAX_PREVIEW  # staged aux rows (A_ index)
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

TERM_NONE, TERM_TENSION, TERM_JOINT, TERM_MOTOR, TERM_NONFINITE = 0, 1, 2, 3, 4
TERMINATION_REASONS = {
    TERM_NONE: None,
    TERM_TENSION: "tension_limit",
    TERM_JOINT: "joint_limit",
    TERM_MOTOR: "motor_travel_limit",
    TERM_NONFINITE: "non_finite_state",
}


def pack_params(cfg: ConfigSections, horizon_steps: int) -> np.ndarray:
    """One float64 parameter row for the kernels (the :data:`PARAMS` declarations)."""
    return np.array([r.value(cfg, horizon_steps) for r in PARAMS], dtype=np.float64)
