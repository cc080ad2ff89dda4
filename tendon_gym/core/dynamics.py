"""The corrected plant model of the paper, as pure compiled functions.

Equations (the corrections of the paper's eqs (1)-(10) in docs/model.md), per side k ∈ {f, e}:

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

Layout: the physics functions read parameters as ``w[P_* * L + e]``, lane ``e`` of a lane
block (:mod:`tendon_gym.core.layout`: rows of ``W_LANES`` envs, ``L = W_STRIDE`` apart), so that
:func:`advance_lanes` runs every env of a chunk through the same instructions (the
compiler turns its loops over envs into SIMD code: branches are written as selects, tanh
as plain arithmetic (:mod:`tendon_gym.core.simd_math`), and per-plant constants and
coefficient products such as h,
e^{−h/τ}, K_t r_a, A_t / J_eq and r_j / J_j are formed once in the parameter row, so the
equations above appear divided through by their inertias). A single parameter row ``p``
is lane 0 of ``lane_params(p)``.
Every function is one source for the single env, the vector env and the tests: each env's
arithmetic is the same instructions in the same order whether it runs alone or in a SIMD
lane, so the results are bit-identical.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tendon_gym.core.geometry import config_lanes, joint_shape, take_up_angle
from tendon_gym.core.jit import JIT
from tendon_gym.core.lanes import lane_array, lane_params
from tendon_gym.core.layout import (
    N_MECH,
    P_AJ,
    P_AKE,
    P_AVR,
    P_BJJ,
    P_BMJ,
    P_BRA,
    P_BRJ,
    P_BT,
    P_DECAY,
    P_FEXT,
    P_FMJ,
    P_FOH,
    P_H,
    P_H6,
    P_HFMJ,
    P_IKE,
    P_INV_VFS,
    P_IVR,
    P_KD0,
    P_KFS,
    P_KJJ,
    P_KRA,
    P_KRJ,
    P_KT,
    P_LENJ,
    P_NSUB,
    P_QLAG,
    P_RA,
    P_RAJ,
    P_RJ,
    P_RJJ,
    PHYSICS_PARAMS,
    S_IE,
    S_IF,
    S_SE,
    S_SF,
    S_TMF,
    SWITCH_BIT,
    SWITCH_ROWS,
    W_ACE,
    W_ACF,
    W_ADE,
    W_ADF,
    W_CE,
    W_CF,
    W_DE,
    W_DF,
    W_FE,
    W_FF,
    W_IE,
    W_IF,
    W_LANES,
    W_LOAD,
    W_PW,
    W_SE,
    W_SF,
    W_STRIDE,
    W_TJ,
    W_TME,
    W_TMF,
    W_WJ,
    W_WME,
    W_WMF,
)
from tendon_gym.core.simd_math import tanh_

#: the physics may fuse a multiply and an add into one FMA (one rounding instead of two):
#: ≈ 20 % fewer instructions in the SIMD loop, ≈ 13 % faster. An env's arithmetic is the
#: same whether it runs in a SIMD lane or alone (tested), so results stay bit-identical
#: between single and batched envs and from run to run on a machine; a CPU without FMA
#: (or another compiler version) can differ in the last bits.
PHYS_JIT = {**JIT, "fastmath": {"contract"}}
L = W_STRIDE  # row length of a lane block: entry [row * L + e] is lane e's value
_PATH_FRICTION = SWITCH_BIT["KFS"]  # the path-friction term's bit in the ``on`` mask


@njit(**PHYS_JIT)
def _unilateral(s: float, f: float, ddelta: float, w: np.ndarray, e: int, on: int) -> float:
    """The tendon law from its parts: ``s`` = K_t δ (N), ``f`` = K_t δ + B_t δ̇ (N),
    ``ddelta`` = δ̇ (m/s, read only with path friction). ``on``: the switched terms that
    may be on in this batch (:data:`tendon_gym.core.layout.SWITCHES`; a constant mask lets the
    compiler remove an off term's code from the loop over envs)."""
    if on & _PATH_FRICTION:
        f += w[P_KFS * L + e] * tanh_(ddelta * w[P_INV_VFS * L + e])
    f = max(f, 0.0)
    return f if s > 0.0 else 0.0  # K_t > 0: s > 0 exactly when the tendon is stretched


@njit(**PHYS_JIT)
def tension(delta: float, ddelta: float, w: np.ndarray, e: int, on: int) -> float:
    """Unilateral tendon tension (N) from stretch ``delta`` (m) and its rate (m/s)."""
    s = w[P_KT * L + e] * delta
    return _unilateral(s, s + w[P_BT * L + e] * ddelta, ddelta, w, e, on)


@njit(**PHYS_JIT)
def tensions(tmf: float, wmf: float, tme: float, wme: float, tj: float, wj: float,
             w: np.ndarray, e: int, on: int) -> tuple[float, float]:
    """(F_f, F_e) in N for a mechanical state: :func:`tension` of both stretches
    (:mod:`tendon_gym.core.geometry`), with the joint's terms K_t ℓ(θ_j) = K_t r_j S(θ_j) and
    B_t r(θ_j) ω_j = B_t r_j S'(θ_j) ω_j (shared, opposite signs) formed once."""
    s_j, ds_j = joint_shape(tj, w, e)
    pj, vj = w[P_KRJ * L + e] * s_j, w[P_BRJ * L + e] * ds_j * wj
    kra, kd0, bra = w[P_KRA * L + e], w[P_KD0 * L + e], w[P_BRA * L + e]
    sf = kra * tmf + kd0 - pj  # K_t δ_f
    se = kra * tme + kd0 + pj  # K_t δ_e
    ddf, dde = 0.0, 0.0
    if on & _PATH_FRICTION:
        ra, rj = w[P_RA * L + e], w[P_RJ * L + e] * ds_j
        ddf, dde = ra * wmf - rj * wj, ra * wme + rj * wj
    ff = _unilateral(sf, sf + bra * wmf - vj, ddf, w, e, on)
    fe = _unilateral(se, se + bra * wme + vj, dde, w, e, on)
    return ff, fe


@njit(**PHYS_JIT)
def motor_forces(th: float, om: float, w: np.ndarray, e: int, on: int) -> float:
    """The declared forces on a motor beyond the model's own, as an acceleration (rad/s²,
    torque / J_eq) at angle ``th`` (rad) and speed ``om`` (rad/s): where a new force on a
    motor is written (a term of a switched row, :data:`tendon_gym.core.layout.SWITCHES`,
    under ``if on & BIT``). None today."""
    return 0.0


@njit(**PHYS_JIT)
def joint_forces(th: float, om: float, w: np.ndarray, e: int, on: int) -> float:
    """The declared forces on the joint beyond the model's own, as an acceleration
    (rad/s², torque / J_j) at joint angle ``th`` and speed ``om``: where a new force on the
    link is written. None today."""
    return 0.0


@njit(**PHYS_JIT)
def _motor_accel(a_i: float, th: float, om: float, f: float, w: np.ndarray, e: int,
                 on: int) -> float:
    """Motor acceleration (rad/s²) without Coulomb friction: (A_t i − B_m ω − r_a F) / J_eq
    plus :func:`motor_forces`, with ``a_i`` = A_t i / J_eq, the current clipped so that
    R i + k_e ω fits inside the ±V_bus supply (back-EMF headroom)."""
    ake_w = w[P_AKE * L + e] * om
    avr = w[P_AVR * L + e]
    a_i = max(min(a_i, avr - ake_w), -avr - ake_w)
    return (a_i - w[P_BMJ * L + e] * om - w[P_RAJ * L + e] * f
            + motor_forces(th, om, w, e, on))


@njit(**PHYS_JIT)
def _joint_accel(tj: float, wj: float, ff: float, fe: float, load: float, w: np.ndarray,
                 e: int, on: int) -> float:
    """Joint acceleration (rad/s²): (r(θ_j) (F_f − F_e) − B_j ω_j − K_j θ_j) / J_j −
    ``load`` (the tip-load torque / J_j) plus :func:`joint_forces`, the moment arm
    r(θ) = r_j S'(θ) of :mod:`tendon_gym.core.geometry`."""
    ds_j = joint_shape(tj, w, e)[1]
    return (w[P_RJJ * L + e] * ds_j * (ff - fe) - w[P_BJJ * L + e] * wj
            - w[P_KJJ * L + e] * tj - load + joint_forces(tj, wj, w, e, on))


@njit(**PHYS_JIT)
def _stage(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float,
           a_f: float, a_e: float, stuck_f: bool, stuck_e: bool, fric_f: float,
           fric_e: float, load: float, w: np.ndarray, e: int, on: int):
    """Time derivative of the mechanical state with the friction modes fixed: ``a_f, a_e``
    amplifier currents × A_t / J_eq, ``fric_*`` slip friction / J_eq (rad/s²), ``load``
    tip-load torque / J_j. A stuck motor's speed is 0 throughout (its state entry stays
    0, its acceleration is 0)."""
    ff, fe = tensions(x0, x1, x2, x3, x4, x5, w, e, on)
    d1 = _motor_accel(a_f, x0, x1, ff, w, e, on) - fric_f
    d3 = _motor_accel(a_e, x2, x3, fe, w, e, on) - fric_e
    return (x1, 0.0 if stuck_f else d1, x3, 0.0 if stuck_e else d3, x5,
            _joint_accel(x4, x5, ff, fe, load, w, e, on))


@njit(**PHYS_JIT)
def _friction_mode(om: float, acc: float, w: np.ndarray, e: int) -> tuple[bool, float]:
    """Implicit stick/slip decision for one motor at speed ``om`` (rad/s) with its
    acceleration ``acc`` (rad/s², without friction): (stuck, slip friction / J_eq)."""
    z = om + w[P_H * L + e] * acc
    hfm = w[P_HFMJ * L + e]
    stuck = (hfm > 0.0) & (abs(z) <= hfm)
    return stuck, 0.0 if stuck else math.copysign(w[P_FMJ * L + e], z)


@njit(**PHYS_JIT)
def substep(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float,
            ff: float, fe: float, af0: float, afh: float, af1: float, ae0: float,
            aeh: float, ae1: float, load: float, w: np.ndarray, e: int, on: int):
    """One RK4 substep of length h = ``w[P_H * L + e]``.

    ``ff, fe``: tensions at the start state; ``a?0, a?h, a?1``: amplifier currents
    × A_t / J_eq at the start, middle and end of the substep; ``load``: tip-load torque
    / J_j. Returns the new state and tensions.
    """
    h = w[P_H * L + e]
    acc_f = _motor_accel(af0, x0, x1, ff, w, e, on)
    acc_e = _motor_accel(ae0, x2, x3, fe, w, e, on)
    stuck_f, fric_f = _friction_mode(x1, acc_f, w, e)
    stuck_e, fric_e = _friction_mode(x3, acc_e, w, e)
    # a stuck motor's speed is zeroed, so its stretch rate and tension change; a slipping
    # one keeps its speed and tension, so its first-stage acceleration is acc − friction
    x1 = 0.0 if stuck_f else x1
    x3 = 0.0 if stuck_e else x3
    ff_s, fe_s = tensions(x0, x1, x2, x3, x4, x5, w, e, on)
    ff = ff_s if stuck_f else ff
    fe = fe_s if stuck_e else fe
    a0, a1, a2 = x1, 0.0 if stuck_f else acc_f - fric_f, x3
    a3, a4 = 0.0 if stuck_e else acc_e - fric_e, x5
    a5 = _joint_accel(x4, x5, ff, fe, load, w, e, on)
    hh = 0.5 * h
    b0, b1, b2, b3, b4, b5 = _stage(x0 + hh * a0, x1 + hh * a1, x2 + hh * a2, x3 + hh * a3,
                                  x4 + hh * a4, x5 + hh * a5, afh, aeh,
                                  stuck_f, stuck_e, fric_f, fric_e, load, w, e, on)
    c0, c1, c2, c3, c4, c5 = _stage(x0 + hh * b0, x1 + hh * b1, x2 + hh * b2, x3 + hh * b3,
                                  x4 + hh * b4, x5 + hh * b5, afh, aeh,
                                  stuck_f, stuck_e, fric_f, fric_e, load, w, e, on)
    g0, g1, g2, g3, g4, g5 = _stage(x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3,
                                  x4 + h * c4, x5 + h * c5, af1, ae1,
                                  stuck_f, stuck_e, fric_f, fric_e, load, w, e, on)
    s = w[P_H6 * L + e]
    x0 = x0 + s * (a0 + 2.0 * b0 + 2.0 * c0 + g0)
    x1 = x1 + s * (a1 + 2.0 * b1 + 2.0 * c1 + g1)
    x2 = x2 + s * (a2 + 2.0 * b2 + 2.0 * c2 + g2)
    x3 = x3 + s * (a3 + 2.0 * b3 + 2.0 * c3 + g3)
    x4 = x4 + s * (a4 + 2.0 * b4 + 2.0 * c4 + g4)
    x5 = x5 + s * (a5 + 2.0 * b5 + 2.0 * c5 + g5)
    ff, fe = tensions(x0, x1, x2, x3, x4, x5, w, e, on)
    return x0, x1, x2, x3, x4, x5, ff, fe


@njit(**PHYS_JIT)
def advance_lanes(w: np.ndarray, m: int) -> None:
    """Advance lanes (envs) 0 … m−1 of a lane block by one control period.

    ``w`` (N_WORK · W_STRIDE,), see :mod:`tendon_gym.core.layout`: parameter rows, state rows,
    current commands ``W_CF, W_CE`` (A) and the tip-load torque / J_j ``W_LOAD``
    (rad/s²). Updates the mechanics, amplifier currents and the 100 Hz tension filters
    (exact per substep for a tension linear over it) and leaves the true end tensions
    in ``W_FF, W_FE``.
    The lagged current i(t) = i_c + (i_0 − i_c) e^{−t/τ} is exact at every RK4 stage; its
    stage times are multiples of h/2, so q = e^{−h/(2τ)} (a parameter) gives all of them.
    The stored (winding) current at the period's end is limited to what the supply can
    drive at the motor's speed (the delivered current is limited at every stage): a
    motor spun up against the back-EMF starts its next period from that current, not
    from the command it could not reach.
    Envs may differ in ``substeps``: each keeps its state after its own last substep.
    """
    nmin, nmax = 1 << 30, 0
    for e in range(m):
        nsub = int(w[P_NSUB * L + e])
        nmin, nmax = min(nmin, nsub), max(nmax, nsub)
    _advance_switched(w, m, nmin, nmax, switches_on(w, m))


@njit(**PHYS_JIT)
def switches_on(w: np.ndarray, m: int) -> int:
    """The mask of the switched terms (:data:`tendon_gym.core.layout.SWITCHES`) whose row is
    non-zero in some lane 0 … m−1 of the block."""
    on = 0
    for k in range(SWITCH_ROWS.shape[0]):
        row = SWITCH_ROWS[k]
        for e in range(m):
            if w[row * L + e] != 0.0:
                on |= 1 << k
                break
    return on


# <generated: switch-dispatch> (python -m tendon_gym.doc_tables; a test keeps it current)
@njit(**PHYS_JIT)
def _advance_switched(w: np.ndarray, m: int, nmin: int, nmax: int, on: int) -> None:
    """:func:`_advance` with ``on`` (bits of KFS) a constant at each call: a
    copy of the loops per combination of switched terms, each without the code of
    the terms that are off."""
    if on == 0:
        _advance(w, m, nmin, nmax, 0)
    else:
        _advance(w, m, nmin, nmax, 1)
# </generated: switch-dispatch>


@njit(**PHYS_JIT)
def _advance(w: np.ndarray, m: int, nmin: int, nmax: int, on: int) -> None:
    """:func:`advance_lanes` for lanes taking ``nmin`` … ``nmax`` substeps; ``on`` (a
    constant at each call of :func:`_advance_switched`: a run-time mask would leave an
    off term's code in every loop, computed and discarded) says which switched terms may
    be on."""
    for e in range(m):
        lag = w[P_QLAG * L + e] > 0.0  # ideal amplifier: the current is the command at once
        aj = w[P_AJ * L + e]
        df = w[W_IF * L + e] - w[W_CF * L + e] if lag else 0.0
        de = w[W_IE * L + e] - w[W_CE * L + e] if lag else 0.0
        w[W_DF * L + e], w[W_DE * L + e] = df, de
        w[W_ACF * L + e], w[W_ACE * L + e] = aj * w[W_CF * L + e], aj * w[W_CE * L + e]
        w[W_ADF * L + e], w[W_ADE * L + e] = aj * df, aj * de
        w[W_PW * L + e] = 1.0  # q**(2k) at the start of substep k
        w[W_FF * L + e], w[W_FE * L + e] = tensions(
            w[W_TMF * L + e], w[W_WMF * L + e], w[W_TME * L + e], w[W_WME * L + e],
            w[W_TJ * L + e], w[W_WJ * L + e], w, e, on)
    _substeps(w, m, nmin, nmax, on)
    for e in range(m):  # the winding currents, within what the supply allows
        lag = w[P_QLAG * L + e] > 0.0
        ivr, ike = w[P_IVR * L + e], w[P_IKE * L + e]
        i_f = w[W_CF * L + e] + w[W_DF * L + e] * w[W_PW * L + e]
        i_e = w[W_CE * L + e] + w[W_DE * L + e] * w[W_PW * L + e]
        w[W_IF * L + e] = _supply_limited(i_f, w[W_WMF * L + e], ivr, ike) if lag else i_f
        w[W_IE * L + e] = _supply_limited(i_e, w[W_WME * L + e], ivr, ike) if lag else i_e


@njit(**PHYS_JIT)
def _supply_limited(i: float, om: float, ivr: float, ike: float) -> float:
    """A winding current (A) limited to what the supply can drive at motor speed ``om``:
    R i + k_e ω within ±V_bus."""
    return max(min(i, ivr - ike * om), -ivr - ike * om)


@njit(**PHYS_JIT)
def _substeps(w: np.ndarray, m: int, nmin: int, nmax: int, on: int) -> None:
    """The RK4 substeps of :func:`advance_lanes` (``on``: the switched terms) when the lanes
    take ``nmin`` … ``nmax`` of them: runs of four (then one) substeps with the state in
    registers when all lanes take the same number, else one substep at a time with each
    lane stopping after its own number. Each lane does the same arithmetic either way."""
    if nmin == nmax:
        for _ in range(nmax // 4):
            _substep_run(w, m, on, True, 0)
        for _ in range(nmax % 4):
            _substep_run(w, m, on, False, 0)
    else:
        for k in range(nmax):
            _substep_run(w, m, on, False, k)


@njit(inline="always", **PHYS_JIT)  # (a call left in the SIMD loop halves its speed)
def filter_substep(s: float, f0: float, f1: float, decay: float, foh: float) -> float:
    """One substep of a tension filter τ ṡ = F − s whose input F changes linearly from
    ``f0`` to ``f1`` over it (first-order hold; exact for such an input):
    s ← F₁ + (s − F₀) d − (F₁ − F₀) τ/h (1 − d), with ``decay`` d = e^{−h/τ} and
    ``foh`` = τ/h (1 − d)."""
    return f1 + (s - f0) * decay - (f1 - f0) * foh


@njit(**PHYS_JIT)
def _substep_run(w: np.ndarray, m: int, on: int, four: bool, k: int) -> None:
    """Four (``four``, a compile-time constant) or one RK4 substep(s) of every lane: the
    loop over the substeps, unrolled, inside the SIMD loop over the lanes, so a lane's
    state and parameters stay in registers between its substeps (≈ 20 % faster than a
    pass over the lanes per substep). ``k``: index of the (first) substep; a lane that
    takes only k substeps keeps its state (blocks of envs with different counts).

    The tension filters τ ṡ = F − s are solved exactly for a tension changing linearly
    over the substep (first-order hold): s ← F₁ + (s − F₀) d − (F₁ − F₀) τ/h (1 − d),
    d = e^{−h/τ}; a zero-order hold would make the readings, and so any closed loop on
    them, first-order accurate in h."""
    for e in range(m):
        q, decay, load = w[P_QLAG * L + e], w[P_DECAY * L + e], w[W_LOAD * L + e]
        foh = w[P_FOH * L + e]
        acf, ace, adf, ade = w[W_ACF * L + e], w[W_ACE * L + e], w[W_ADF * L + e], w[
            W_ADE * L + e]
        x0, x1, x2, x3 = w[W_TMF * L + e], w[W_WMF * L + e], w[W_TME * L + e], w[W_WME * L + e]
        x4, x5, ff, fe = w[W_TJ * L + e], w[W_WJ * L + e], w[W_FF * L + e], w[W_FE * L + e]
        sf, se, pw = w[W_SF * L + e], w[W_SE * L + e], w[W_PW * L + e]
        for _ in range(4 if four else 1):
            ph = pw * q
            p1 = ph * q
            f0, g0 = ff, fe
            x0, x1, x2, x3, x4, x5, ff, fe = substep(
                x0, x1, x2, x3, x4, x5, ff, fe,
                acf + adf * pw, acf + adf * ph, acf + adf * p1,
                ace + ade * pw, ace + ade * ph, ace + ade * p1, load, w, e, on)
            sf = filter_substep(sf, f0, ff, decay, foh)
            se = filter_substep(se, g0, fe, decay, foh)
            pw = p1
        if k < w[P_NSUB * L + e]:  # (masked stores in the SIMD loop)
            w[W_TMF * L + e], w[W_WMF * L + e] = x0, x1
            w[W_TME * L + e], w[W_WME * L + e] = x2, x3
            w[W_TJ * L + e], w[W_WJ * L + e] = x4, x5
            w[W_FF * L + e], w[W_FE * L + e] = ff, fe
            w[W_SF * L + e], w[W_SE * L + e], w[W_PW * L + e] = sf, se, pw


@njit(**JIT)
def load_lanes(w: np.ndarray, state: np.ndarray, params: np.ndarray, lo: int, m: int) -> None:
    """Copy rows lo … lo+m−1 of ``state`` / ``params`` (one row per env) into lanes
    0 … m−1 of the lane array ``w`` (physics parameters, mechanics, currents, filters);
    for :func:`advance_batch`, whose callers keep a row per env (the kernels keep the
    state in lanes throughout)."""
    for j in range(PHYSICS_PARAMS.shape[0]):
        k = PHYSICS_PARAMS[j]
        for e in range(m):
            w[k * L + e] = params[lo + e, k]
    for e in range(m):
        st = state[lo + e]
        for k in range(N_MECH):
            w[(W_TMF + k) * L + e] = st[S_TMF + k]
        w[W_IF * L + e], w[W_IE * L + e] = st[S_IF], st[S_IE]
        w[W_SF * L + e], w[W_SE * L + e] = st[S_SF], st[S_SE]


@njit(**JIT)
def store_lanes(w: np.ndarray, state: np.ndarray, lo: int, m: int) -> None:
    """Copy the advanced physics variables of lanes 0 … m−1 back into ``state`` rows."""
    for e in range(m):
        st = state[lo + e]
        for k in range(N_MECH):
            st[S_TMF + k] = w[(W_TMF + k) * L + e]
        st[S_IF], st[S_IE] = w[W_IF * L + e], w[W_IE * L + e]
        st[S_SF], st[S_SE] = w[W_SF * L + e], w[W_SE * L + e]


@njit(**JIT)
def advance_batch(state: np.ndarray, i_cmd: np.ndarray, params: np.ndarray) -> None:
    """Advance every row of ``state`` (n, N_STATE) by one control period, in place.

    ``i_cmd`` (n, 2) are the amplifier current commands (A); ``params`` (n, N_PARAMS).
    The tip load is the constant external force (no disturbance).
    """
    w = lane_array()
    n = state.shape[0]
    for lo in range(0, n, W_LANES):
        m = min(W_LANES, n - lo)
        for e in range(m):
            p = params[lo + e]
            w[W_CF * L + e], w[W_CE * L + e] = i_cmd[lo + e, 0], i_cmd[lo + e, 1]
            w[W_LOAD * L + e] = p[P_LENJ] * p[P_FEXT]
        load_lanes(w, state, params, lo, m)
        advance_lanes(w, m)
        store_lanes(w, state, lo, m)


@njit(**JIT)
def mech_derivative(x: np.ndarray, current: np.ndarray, p: np.ndarray) -> np.ndarray:
    """ẋ of the mechanical state x = [θ_mf, ω_mf, θ_me, ω_me, θ_j, ω_j] with the
    actual motor currents ``current`` = [i_f, i_e] (A) and Coulomb friction as sgn(ω)."""
    aj, fmj = p[P_AJ], p[P_FMJ]
    w = lane_params(p)
    d = _stage(x[0], x[1], x[2], x[3], x[4], x[5], aj * current[0], aj * current[1], False,
               False, fmj * np.sign(x[1]), fmj * np.sign(x[3]), p[P_LENJ] * p[P_FEXT],
               w, 0, switches_on(w, 1))
    out = np.empty(N_MECH)
    for k in range(N_MECH):
        out[k] = d[k]
    return out


#: Newton steps of the colocated estimate (exact at once for a round pulley)
ESTIMATE_ITERATIONS = 6


@njit(**PHYS_JIT)
def colocated_estimate(theta_mf: float, theta_me: float, f_f: float, f_e: float,
                       w: np.ndarray, e: int) -> float:
    """Corrected eq (11) on lane ``e`` of ``w``: the joint angle θ̂_j (rad) whose take-up
    is ℓ(θ̂_j) = [r_a (θ_mf − θ_me) − (F_f − F_e) / K_t] / 2 (a round pulley:
    θ̂_j = [r_a (θ_mf − θ_me) − (F_f − F_e) / K_t] / (2 r_j)).

    Exact for a static state with both tendons taut (subtract the two stretch equations
    of :mod:`tendon_gym.core.geometry`; the pretension offsets cancel)."""
    ell = (w[P_RA * L + e] * (theta_mf - theta_me) - (f_f - f_e) / w[P_KT * L + e]) / 2.0
    return take_up_angle(ell, w, e, ESTIMATE_ITERATIONS)


@njit(**PHYS_JIT)
def _colocated_estimates(tmf, tme, ff, fe, w, out) -> None:
    for i in range(out.shape[0]):
        out[i] = colocated_estimate(tmf[i], tme[i], ff[i], fe[i], w, 0)


def colocated_joint_estimate(theta_mf, theta_me, f_f, f_e, cfg):
    """:func:`colocated_estimate` of ``cfg`` on scalars or arrays (broadcast; rad)."""
    args = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64)
                                 for a in (theta_mf, theta_me, f_f, f_e)))
    out = np.empty(args[0].size)
    _colocated_estimates(*(a.ravel() for a in args), config_lanes(cfg), out)
    return out.reshape(args[0].shape)
