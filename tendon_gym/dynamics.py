"""The corrected plant model of the paper, as pure compiled functions.

Equations (MODEL_NOTES.md corrections of the paper's eqs (1)-(10)), per side k ∈ {f, e}:

    amplifier   τ_a di_k/dt = K V_k − i_k          (τ_a = 0: i_k = K V_k), |i_k| ≤ i_max,
                and R i_k + k_e ω_mk must fit in ±V_bus (back-EMF headroom)
    stretch     δ_f = r_a θ_mf − r_j θ_j + δ0,   δ_e = r_a θ_me + r_j θ_j + δ0
    tension     F_k = 0 if δ_k ≤ 0 else max(0, K_t δ_k + B_t δ̇_k + K_fs tanh(δ̇_k / v_fs))
    motor       J_eq ω̇_mk = A_t i_k − B_eq ω_mk − K_fm sgn(ω_mk) − r_a F_k,   θ̇_mk = ω_mk
    link        J_j ω̇_j = r_j (F_f − F_e) − B_j ω_j − K_j θ_j − ℓ F_ext,       θ̇_j = ω_j

Integration: fixed-step RK4 with ``substeps`` steps of h = dt / substeps per control
period; the amplifier lag is integrated exactly (the command is constant over a period).

Coulomb friction (Karnopp-style stick/slip, decided once per substep with an implicit
rule): let T be the motor's non-friction torque at the substep start and
z = ω + h T / J_eq the speed it would reach without friction. If |z| ≤ h K_fm / J_eq the
friction can stop the motor within the substep, so the motor *sticks*: ω is set to 0 and
held for the substep (static friction balances T). Otherwise it *slips* with friction
K_fm sgn(z), constant over the substep. At rest this reduces exactly to the static
condition |T| ≤ K_fm, whatever h is, and it never chatters: a slipping motor's predicted
speed cannot change sign within a substep.

All functions take a parameter row ``p`` (see :mod:`tendon_gym.layout`) so that each
environment of a batch can have its own plant.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tendon_gym.layout import (
    N_MECH,
    P_AT,
    P_BJ,
    P_BM,
    P_BT,
    P_DELTA0,
    P_DT,
    P_FEXT,
    P_FM,
    P_JJ,
    P_JM,
    P_KE,
    P_KFS,
    P_KJ,
    P_KT,
    P_LEN,
    P_NSUB,
    P_RA,
    P_RJ,
    P_RW,
    P_TAU_F,
    P_TAUA,
    P_VBUS,
    P_VFS,
    S_IE,
    S_IF,
    S_SE,
    S_SF,
    S_TJ,
    S_TME,
    S_TMF,
    S_WJ,
    S_WME,
    S_WMF,
)


@njit(cache=True, inline="always")
def tension(delta: float, ddelta: float, p: np.ndarray) -> float:
    """Unilateral tendon tension (N) from stretch ``delta`` (m) and its rate (m/s)."""
    if delta <= 0.0:
        return 0.0
    f = p[P_KT] * delta + p[P_BT] * ddelta
    if p[P_KFS] > 0.0:
        f += p[P_KFS] * math.tanh(ddelta / p[P_VFS])
    return f if f > 0.0 else 0.0


@njit(cache=True, inline="always")
def tensions(tmf: float, wmf: float, tme: float, wme: float, tj: float, wj: float,
             p: np.ndarray) -> tuple[float, float]:
    """(F_f, F_e) in N for a mechanical state."""
    ra, rj, d0 = p[P_RA], p[P_RJ], p[P_DELTA0]
    ff = tension(ra * tmf - rj * tj + d0, ra * wmf - rj * wj, p)
    fe = tension(ra * tme + rj * tj + d0, ra * wme + rj * wj, p)
    return ff, fe


@njit(cache=True, inline="always")
def headroom_clip(i: float, w: float, v_r: float, ke_r: float) -> float:
    """Clip current so that R i + k_e ω fits inside the ±V_bus supply
    (``v_r`` = V_bus / R, ``ke_r`` = k_e / R)."""
    hi = v_r - ke_r * w
    lo = -v_r - ke_r * w
    if i > hi:
        return hi
    if i < lo:
        return lo
    return i


@njit(cache=True, inline="always")
def _constants(p: np.ndarray, f_dist: float) -> tuple[float, float, float, float, float]:
    """Per-period constants: 1/J_eq, 1/J_j, V_bus/R, k_e/R, and the tip-load torque
    ℓ (F_ext + f_dist) (N·m) with the disturbance force ``f_dist`` (N) of this period."""
    inv_r = 1.0 / p[P_RW]
    return (1.0 / p[P_JM], 1.0 / p[P_JJ], p[P_VBUS] * inv_r, p[P_KE] * inv_r,
            p[P_LEN] * (p[P_FEXT] + f_dist))


@njit(cache=True, inline="always")
def _rhs(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float,
         ff: float, fe: float, i_f: float, i_e: float, stuck_f: bool, stuck_e: bool,
         fric_f: float, fric_e: float, p: np.ndarray, k: tuple):
    """Time derivative of the mechanical state with its tensions ``ff, fe`` (N), amplifier
    currents ``i_f, i_e`` (A, before the headroom clip) and the friction modes fixed."""
    inv_jm, inv_jj, v_r, ke_r, load = k
    at, bm, ra = p[P_AT], p[P_BM], p[P_RA]
    if stuck_f:
        d0 = 0.0
        d1 = 0.0
    else:
        d0 = x1
        d1 = (at * headroom_clip(i_f, x1, v_r, ke_r) - bm * x1 - fric_f - ra * ff) * inv_jm
    if stuck_e:
        d2 = 0.0
        d3 = 0.0
    else:
        d2 = x3
        d3 = (at * headroom_clip(i_e, x3, v_r, ke_r) - bm * x3 - fric_e - ra * fe) * inv_jm
    d5 = (p[P_RJ] * (ff - fe) - p[P_BJ] * x5 - p[P_KJ] * x4 - load) * inv_jj
    return d0, d1, d2, d3, x5, d5


@njit(cache=True, inline="always")
def _stage(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float,
           i_f: float, i_e: float, stuck_f: bool, stuck_e: bool, fric_f: float,
           fric_e: float, p: np.ndarray, k: tuple):
    """:func:`_rhs` at a state whose tensions are not known yet."""
    ff, fe = tensions(x0, x1, x2, x3, x4, x5, p)
    return _rhs(x0, x1, x2, x3, x4, x5, ff, fe, i_f, i_e, stuck_f, stuck_e, fric_f, fric_e,
                p, k)


@njit(cache=True, inline="always")
def _friction_mode(w: float, i: float, f: float, h: float, p: np.ndarray,
                   inv_jm: float) -> tuple[bool, float]:
    """Implicit stick/slip decision for one motor: (stuck, slip friction torque)."""
    fm = p[P_FM]
    if fm <= 0.0:
        return False, 0.0
    z = w + h * (p[P_AT] * i - p[P_BM] * w - p[P_RA] * f) * inv_jm
    if abs(z) <= h * fm * inv_jm:
        return True, 0.0
    return False, fm if z > 0.0 else -fm


@njit(cache=True, inline="always")
def substep(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float,
            ff: float, fe: float, cf0: float, cfh: float, cf1: float, ce0: float,
            ceh: float, ce1: float, h: float, p: np.ndarray, k: tuple):
    """One RK4 substep of length ``h``.

    ``ff, fe``: tensions at the start state; ``c?0, c?h, c?1``: amplifier currents at the
    start, middle and end of the substep. Returns the new state and tensions.
    """
    v_r, ke_r = k[2], k[3]
    stuck_f, fric_f = _friction_mode(x1, headroom_clip(cf0, x1, v_r, ke_r), ff, h, p, k[0])
    stuck_e, fric_e = _friction_mode(x3, headroom_clip(ce0, x3, v_r, ke_r), fe, h, p, k[0])
    if stuck_f or stuck_e:  # a stuck motor's speed is zeroed: its stretch rate changes
        if stuck_f:
            x1 = 0.0
        if stuck_e:
            x3 = 0.0
        ff, fe = tensions(x0, x1, x2, x3, x4, x5, p)
    a0, a1, a2, a3, a4, a5 = _rhs(x0, x1, x2, x3, x4, x5, ff, fe, cf0, ce0,
                                  stuck_f, stuck_e, fric_f, fric_e, p, k)
    hh = 0.5 * h
    b0, b1, b2, b3, b4, b5 = _stage(x0 + hh * a0, x1 + hh * a1, x2 + hh * a2, x3 + hh * a3,
                                  x4 + hh * a4, x5 + hh * a5, cfh, ceh,
                                  stuck_f, stuck_e, fric_f, fric_e, p, k)
    c0, c1, c2, c3, c4, c5 = _stage(x0 + hh * b0, x1 + hh * b1, x2 + hh * b2, x3 + hh * b3,
                                  x4 + hh * b4, x5 + hh * b5, cfh, ceh,
                                  stuck_f, stuck_e, fric_f, fric_e, p, k)
    e0, e1, e2, e3, e4, e5 = _stage(x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3,
                                  x4 + h * c4, x5 + h * c5, cf1, ce1,
                                  stuck_f, stuck_e, fric_f, fric_e, p, k)
    s = h / 6.0
    x0 = x0 + s * (a0 + 2.0 * b0 + 2.0 * c0 + e0)
    x1 = x1 + s * (a1 + 2.0 * b1 + 2.0 * c1 + e1)
    x2 = x2 + s * (a2 + 2.0 * b2 + 2.0 * c2 + e2)
    x3 = x3 + s * (a3 + 2.0 * b3 + 2.0 * c3 + e3)
    x4 = x4 + s * (a4 + 2.0 * b4 + 2.0 * c4 + e4)
    x5 = x5 + s * (a5 + 2.0 * b5 + 2.0 * c5 + e5)
    ff, fe = tensions(x0, x1, x2, x3, x4, x5, p)
    return x0, x1, x2, x3, x4, x5, ff, fe


@njit(cache=True)
def advance(st: np.ndarray, icf: float, ice: float, p: np.ndarray,
            f_dist: float = 0.0) -> tuple[float, float]:
    """Advance one state row by one control period with current commands ``icf, ice`` (A)
    and an extra tip force ``f_dist`` (N, held over the period).

    Updates the mechanics, amplifier currents and the 100 Hz tension filters in place
    (the filter is updated exactly per substep, zero-order hold on the tension).
    The lagged current i(t) = i_c + (i_0 − i_c) e^{−t/τ} is exact at every RK4 stage; its
    stage times are multiples of h/2, so one exp per period gives all of them.
    Returns the true tensions (N) at the end of the period.
    """
    nsub = int(p[P_NSUB])
    h = p[P_DT] / nsub
    k = _constants(p, f_dist)
    x0, x1, x2, x3, x4, x5 = st[S_TMF], st[S_WMF], st[S_TME], st[S_WME], st[S_TJ], st[S_WJ]
    if p[P_TAUA] > 0.0:  # current offsets that decay with the lag, and e^{-h/(2τ)}
        df, de = st[S_IF] - icf, st[S_IE] - ice
        q = math.exp(-0.5 * h / p[P_TAUA])
    else:  # ideal amplifier: the current is the command at once
        df = de = q = 0.0
    pw = 1.0  # q**(2k) at the start of substep k
    ff, fe = tensions(x0, x1, x2, x3, x4, x5, p)
    decay = math.exp(-h / p[P_TAU_F])
    sf, se = st[S_SF], st[S_SE]
    for _ in range(nsub):
        ph, p1 = pw * q, pw * q * q
        x0, x1, x2, x3, x4, x5, ff, fe = substep(
            x0, x1, x2, x3, x4, x5, ff, fe,
            icf + df * pw, icf + df * ph, icf + df * p1,
            ice + de * pw, ice + de * ph, ice + de * p1, h, p, k)
        pw = p1
        sf = ff + (sf - ff) * decay
        se = fe + (se - fe) * decay
    st[S_TMF], st[S_WMF], st[S_TME], st[S_WME], st[S_TJ], st[S_WJ] = x0, x1, x2, x3, x4, x5
    st[S_IF] = icf + df * pw
    st[S_IE] = ice + de * pw
    st[S_SF], st[S_SE] = sf, se
    return ff, fe


@njit(cache=True)
def advance_batch(state: np.ndarray, i_cmd: np.ndarray, params: np.ndarray) -> None:
    """Advance every row of ``state`` (n, N_STATE) by one control period, in place.

    ``i_cmd`` (n, 2) are the amplifier current commands (A); ``params`` (n, N_PARAMS).
    """
    for b in range(state.shape[0]):
        advance(state[b], i_cmd[b, 0], i_cmd[b, 1], params[b])


@njit(cache=True)
def mech_derivative(x: np.ndarray, current: np.ndarray, p: np.ndarray) -> np.ndarray:
    """ẋ of the mechanical state x = [θ_mf, ω_mf, θ_me, ω_me, θ_j, ω_j] with the
    actual motor currents ``current`` = [i_f, i_e] (A) and Coulomb friction as sgn(ω)."""
    fric_f = p[P_FM] * np.sign(x[1])
    fric_e = p[P_FM] * np.sign(x[3])
    d = _stage(x[0], x[1], x[2], x[3], x[4], x[5], current[0], current[1], False, False,
               fric_f, fric_e, p, _constants(p, 0.0))
    out = np.empty(N_MECH)
    for k in range(N_MECH):
        out[k] = d[k]
    return out


def linear_matrices(cfg, include_path_friction: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Linearisation ẋ = A x + B i of the mechanics with both tendons taut, motors
    slipping (Coulomb friction left out, current headroom inactive), input = motor
    currents [i_f, i_e] (A). Independent, hand-derived Jacobian of the equations above.

    With ``include_path_friction`` the smoothed path friction adds K_fs / v_fs to the
    tendon damping (its slope at δ̇ = 0), which sets the stiffest mode for stability checks.
    """
    m, t, l = cfg.motor, cfg.tendon, cfg.link
    k, ra, rj = t.stiffness, t.drive_radius, t.joint_radius
    b = t.damping + (t.path_friction / t.friction_velocity if include_path_friction else 0.0)
    g_f = np.array([k * ra, b * ra, 0.0, 0.0, -k * rj, -b * rj])
    g_e = np.array([0.0, 0.0, k * ra, b * ra, k * rj, b * rj])
    e = np.eye(6)
    a = np.zeros((6, 6))
    a[0] = e[1]
    a[1] = (-m.damping * e[1] - ra * g_f) / m.inertia
    a[2] = e[3]
    a[3] = (-m.damping * e[3] - ra * g_e) / m.inertia
    a[4] = e[5]
    a[5] = (rj * (g_f - g_e) - l.damping * e[5] - l.stiffness * e[4]) / l.inertia
    bmat = np.zeros((6, 2))
    bmat[1, 0] = bmat[3, 1] = m.torque_constant / m.inertia
    return a, bmat


def mechanical_energy(x: np.ndarray, cfg) -> np.ndarray:
    """Kinetic + tendon + joint-spring energy (J) of mechanical states x (..., 6)."""
    m, t, l = cfg.motor, cfg.tendon, cfg.link
    d0 = t.pretension / t.stiffness
    df = t.drive_radius * x[..., 0] - t.joint_radius * x[..., 4] + d0
    de = t.drive_radius * x[..., 2] + t.joint_radius * x[..., 4] + d0
    kin = 0.5 * m.inertia * (x[..., 1] ** 2 + x[..., 3] ** 2) + 0.5 * l.inertia * x[..., 5] ** 2
    pot = 0.5 * t.stiffness * (np.maximum(df, 0.0) ** 2 + np.maximum(de, 0.0) ** 2)
    return kin + pot + 0.5 * l.stiffness * x[..., 4] ** 2


def colocated_joint_estimate(theta_mf, theta_me, f_f, f_e, cfg):
    """Corrected eq (11): θ̂_j = [r_a (θ_mf − θ_me) − (F_f − F_e) / K_t] / (2 r_j)  (rad).

    Exact for a static state with both tendons taut (solve each stretch equation for θ_j
    and average; the pretension offsets cancel). Works on scalars or arrays.
    """
    t = cfg.tendon
    return (t.drive_radius * (theta_mf - theta_me) - (f_f - f_e) / t.stiffness) / (
        2.0 * t.joint_radius
    )


def linearize(cfg, x: np.ndarray | None = None, current: np.ndarray | None = None,
              eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ẋ = f(x, i) about an operating point, by central differences of the
    nonlinear model (Coulomb friction left out: it has no derivative at rest).

    ``x`` (6,) defaults to rest at θ = 0, ``current`` (2,) to the holding currents. Both
    tendons must be taut there (``ValueError`` otherwise). For model-based baselines.
    """
    from tendon_gym.layout import pack_params
    from tendon_gym.params import EnvConfig

    cfg0 = EnvConfig(**{**{f: getattr(cfg, f) for f in cfg.__dataclass_fields__},
                        "motor": cfg.motor.replace(coulomb=0.0)})
    p = pack_params(cfg0, 1)
    t = cfg.tendon
    x = np.zeros(N_MECH) if x is None else np.asarray(x, dtype=np.float64)
    if current is None:
        current = np.full(2, t.drive_radius * t.pretension / cfg.motor.torque_constant)
    current = np.asarray(current, dtype=np.float64)
    d0 = t.pretension / t.stiffness
    if (t.drive_radius * x[0] - t.joint_radius * x[4] + d0 <= 0
            or t.drive_radius * x[2] + t.joint_radius * x[4] + d0 <= 0):
        raise ValueError("linearize: both tendons must be taut at the operating point")
    a = np.empty((N_MECH, N_MECH))
    b = np.empty((N_MECH, 2))
    for k in range(N_MECH):
        dx = np.zeros(N_MECH)
        dx[k] = eps
        a[:, k] = (mech_derivative(x + dx, current, p) - mech_derivative(x - dx, current, p)) / (
            2 * eps)
    for k in range(2):
        di = np.zeros(2)
        di[k] = eps
        b[:, k] = (mech_derivative(x, current + di, p) - mech_derivative(x, current - di, p)) / (
            2 * eps)
    return a, b
