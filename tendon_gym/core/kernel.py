"""The fused, compiled control-step kernel shared by the single and the vector env.

``step_batch`` runs, for each env of a batch: action → voltages → amplifier currents →
``substeps`` RK4 substeps of the plant → reference → sensors → reward → termination.
``reset_rows`` puts chosen envs at rest. The single env calls them on a batch of one,
the vector env on a batch of N: one source of the dynamics.

The batch lives in lane blocks of ``W_LANES`` envs (:mod:`tendon_gym.core.layout`), parameters
and state included, so nothing is gathered or scattered per step. A chunk's step is a
sequence of passes over its envs: the random draws (disturbance, reference, sensor noise,
dropouts: in that order from each env's generator) and the actions, the physics
(:func:`tendon_gym.core.dynamics.advance_lanes`), sensors, reward and termination as
branch-free arithmetic over all envs at once, and the copy of the staged observations
and aux values out to the caller's arrays. The branch-free passes (actions, the fast path
of the normal draws, physics, sensors) compile to SIMD code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from tendon_gym.core.disturbance import disturbance_lanes
from tendon_gym.core.dynamics import advance_lanes
from tendon_gym.core.jit import JIT
from tendon_gym.core.layout import (
    A_COST,
    A_EFFORT,
    A_FE,
    A_FF,
    A_FLUCT,
    A_RATE,
    A_REF,
    A_REWARD,
    A_SLACK,
    A_SLACKTERM,
    A_STEP,
    A_TERM,
    A_THETA,
    A_TRACK,
    A_VE,
    A_VF,
    F_SLACK,
    F_TERMINATED,
    F_TRUNCATED,
    N_AUX,
    N_CHANNELS,
    N_STATE,
    N_WORK,
    P_AHOLD,
    P_F0,
    P_FEXT,
    P_FSAFE,
    P_HORIZON,
    P_IMAX,
    P_JLIM,
    P_KAMP,
    P_LENJ,
    P_MTRAVEL,
    P_SURVIVAL,
    P_TERM_COST,
    P_VMAX,
    S_AE,
    S_AF,
    S_FDIST,
    S_FE,
    S_FF,
    S_HOLD_FE,
    S_HOLD_FF,
    S_IE,
    S_IF,
    S_REF,
    S_SE,
    S_SF,
    S_STEP,
    S_TJ,
    S_TME,
    S_TMF,
    S_WJ,
    S_WME,
    S_WMF,
    TERM_JOINT,
    TERM_MOTOR,
    TERM_NONFINITE,
    TERM_TENSION,
    W_AUX,
    W_CE,
    W_CF,
    W_FE,
    W_FF,
    W_HOLD0,
    W_LANES,
    W_LOAD,
    W_OBS,
    W_STATE,
    W_STRIDE,
)
from tendon_gym.core.reward import reward_terms
from tendon_gym.core.sensors import dropouts_lanes, sense, sensor_noise_lanes
from tendon_gym.core.tasks import reference_lanes

L = W_STRIDE  # row length of a lane block: entry [row * L + e] is lane e's value
S0 = W_STATE  # state row k of a lane block is row S0 + k


@njit(**JIT)
def _clip1(a: float) -> float:
    return -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


@njit(**JIT)
def _current_command(a: float, w: np.ndarray, e: int) -> float:
    """Amplifier current command (A) for a normalised action in [-1, 1]."""
    i = w[P_KAMP * L + e] * w[P_VMAX * L + e] * a
    imax = w[P_IMAX * L + e]
    return -imax if i < -imax else (imax if i > imax else i)


@njit(**JIT)
def _commands(w: np.ndarray, action: np.ndarray, lo: int, m: int) -> None:
    """Lanes 0 … m−1 (envs lo …): clipped actions → current commands, the action-rate
    term Σ Δa² (staged in its aux row), tip-load torque (over J_j) with this period's
    disturbance, step count + 1 (branch-free)."""
    a = action.reshape(-1)[2 * lo:2 * (lo + m)]  # (flat: stride-2 loads vectorise)
    for e in range(m):
        af, ae = _clip1(a[2 * e]), _clip1(a[2 * e + 1])
        df, de = af - w[(S0 + S_AF) * L + e], ae - w[(S0 + S_AE) * L + e]
        w[(W_AUX + A_RATE) * L + e] = df * df + de * de
        w[(S0 + S_AF) * L + e], w[(S0 + S_AE) * L + e] = af, ae
        w[W_CF * L + e] = _current_command(af, w, e)
        w[W_CE * L + e] = _current_command(ae, w, e)
        w[W_LOAD * L + e] = w[P_LENJ * L + e] * (w[P_FEXT * L + e] + w[(S0 + S_FDIST) * L + e])
        w[(S0 + S_STEP) * L + e] += 1.0


@njit(**JIT)
def _termination(w: np.ndarray, e: int, ff: float, fe: float) -> float:
    """Termination code (as a float; 0 = none) of lane ``e`` after its physics."""
    tmf, tme, tj = w[(S0 + S_TMF) * L + e], w[(S0 + S_TME) * L + e], w[(S0 + S_TJ) * L + e]
    zero = (tmf * 0.0 + w[(S0 + S_WMF) * L + e] * 0.0 + tme * 0.0
            + w[(S0 + S_WME) * L + e] * 0.0 + tj * 0.0 + w[(S0 + S_WJ) * L + e] * 0.0)
    travel = w[P_MTRAVEL * L + e]
    fsafe = w[P_FSAFE * L + e]
    code = float(TERM_MOTOR) if (abs(tmf) > travel) | (abs(tme) > travel) else 0.0
    code = float(TERM_JOINT) if abs(tj) > w[P_JLIM * L + e] else code
    code = float(TERM_TENSION) if (ff > fsafe) | (fe > fsafe) else code
    return code if zero == 0.0 else float(TERM_NONFINITE)  # x · 0 is NaN for inf, NaN


@njit(**JIT)
def _finish(w: np.ndarray, e: int) -> None:
    """Lane ``e`` after the physics: sensors, reward, termination; stages its observation
    and aux values (branch-free)."""
    af, ae = w[(S0 + S_AF) * L + e], w[(S0 + S_AE) * L + e]
    ff, fe = w[W_FF * L + e], w[W_FE * L + e]
    ff_prev, fe_prev = w[(S0 + S_FF) * L + e], w[(S0 + S_FE) * L + e]
    w[(S0 + S_FF) * L + e], w[(S0 + S_FE) * L + e] = ff, fe
    sense(w, e, False)
    tj, ref = w[(S0 + S_TJ) * L + e], w[(S0 + S_REF) * L + e]
    rate = w[(W_AUX + A_RATE) * L + e]
    track, fluct, slack, effort, c = reward_terms(
        tj, ref, ff, fe, ff_prev, fe_prev, af, ae, rate, w, e)
    code = _termination(w, e, ff, fe)
    step, horizon, cap = w[(S0 + S_STEP) * L + e], w[P_HORIZON * L + e], w[P_TERM_COST * L + e]
    survival = w[P_SURVIVAL * L + e] != 0.0
    c = c if c < math.inf else cap  # NaN/inf (a non-finite state): the worst step
    c = min(c, cap) if survival else c
    left = horizon - step
    lump = cap * left if (code != 0.0) & (left > 0.0) else 0.0
    cost = c + lump
    reward = cap - c if survival else -cost
    vmax = w[P_VMAX * L + e]
    w[(W_AUX + A_THETA) * L + e], w[(W_AUX + A_REF) * L + e] = tj, ref
    w[(W_AUX + A_FF) * L + e], w[(W_AUX + A_FE) * L + e] = ff, fe
    w[(W_AUX + A_VF) * L + e], w[(W_AUX + A_VE) * L + e] = af * vmax, ae * vmax
    w[(W_AUX + A_SLACK) * L + e] = 1.0 if (ff <= 0.0) | (fe <= 0.0) else 0.0
    w[(W_AUX + A_TRACK) * L + e], w[(W_AUX + A_FLUCT) * L + e] = track, fluct
    w[(W_AUX + A_SLACKTERM) * L + e], w[(W_AUX + A_EFFORT) * L + e] = slack, effort
    w[(W_AUX + A_COST) * L + e] = cost
    w[(W_AUX + A_REWARD) * L + e], w[(W_AUX + A_TERM) * L + e] = reward, code
    w[(W_AUX + A_STEP) * L + e] = step


@njit(**JIT)
def _finish_lanes(w: np.ndarray, m: int) -> None:
    for e in range(m):
        _finish(w, e)


@njit(**JIT)
def _copy_out(w: np.ndarray, lo: int, m: int, obs: np.ndarray, aux: np.ndarray) -> None:
    """Staged observation and aux values of lanes 0 … m−1 → rows lo … lo+m−1 (the first
    ``aux.shape[0]`` aux rows: a caller may take fewer than N_AUX)."""
    for k in range(aux.shape[0]):
        r = (W_AUX + k) * L
        a, st = aux[k, lo:lo + m], w[r:r + m]
        for e in range(m):  # (a loop: numba's slice assignment costs 1.5x as much)
            a[e] = st[e]
    o = obs[lo:lo + m]
    for e in range(m):
        for k in range(obs.shape[1]):  # N_OBS entries and the preview points
            o[e, k] = w[(W_OBS + k) * L + e]


@njit(**JIT)
def _step_chunk(lanes: np.ndarray, c: int, rng: np.ndarray, action: np.ndarray,
                obs: np.ndarray, aux: np.ndarray, reset: np.ndarray, seeds: np.ndarray,
                max_steps: np.ndarray, autoreset: bool, flags: np.ndarray,
                code: np.ndarray) -> int:
    """One control period for the envs of lane block ``c`` (see :func:`step_batch`);
    returns how many of them are done."""
    w = lanes[c]
    lo = c * W_LANES
    m = min(W_LANES, obs.shape[0] - lo)
    # each env's draws in this order: disturbance, reference, sensor noise, dropouts
    disturbance_lanes(w, rng, lo, m)
    _commands(w, action, lo, m)
    reference_lanes(w, rng, lo, m)
    sensor_noise_lanes(w, rng, lo, m)
    dropouts_lanes(w, rng, lo, m)
    advance_lanes(w, m)
    _finish_lanes(w, m)
    for e in range(m):
        if reset[lo + e]:  # stepped for nothing (SIMD), now started afresh
            _reset_lane(w, e, rng, lo + e, seeds[lo + e])
    _copy_out(w, lo, m, obs, aux)
    done = 0
    for e in range(m):
        c_term = w[(W_AUX + A_TERM) * L + e]
        term = c_term != 0.0
        trunc = (w[(W_AUX + A_STEP) * L + e] >= max_steps[lo + e]) & ~term
        flags[F_TERMINATED, lo + e], flags[F_TRUNCATED, lo + e] = term, trunc
        flags[F_SLACK, lo + e] = w[(W_AUX + A_SLACK) * L + e] != 0.0
        code[lo + e] = np.int8(c_term)
        reset[lo + e] = autoreset & (term | trunc)
        done += term | trunc
    return done


def lane_blocks(n: int) -> np.ndarray:
    """Zeroed lane blocks (chunks, N_WORK · W_STRIDE) for a batch of ``n`` envs."""
    return np.zeros(((n + W_LANES - 1) // W_LANES, N_WORK * L))


@njit(**JIT)
def finite_actions(action: np.ndarray) -> bool:
    """Whether every entry of ``action`` (n, 2) is finite."""
    a = action.reshape(-1)
    bad = 0
    for i in range(a.shape[0]):  # x − x is NaN for inf or NaN (an integer sum: SIMD)
        bad += not (a[i] - a[i] == 0.0)
    return bad == 0


@njit(**JIT)
def step_batch(lanes: np.ndarray, rng: np.ndarray, action: np.ndarray, obs: np.ndarray,
               aux: np.ndarray, reset: np.ndarray, seeds: np.ndarray, max_steps: np.ndarray,
               autoreset: bool, flags: np.ndarray, code: np.ndarray) -> int:
    """One control period for every env of the batch (all arrays updated in place);
    returns the number of envs done, or −1 (and changes nothing) if an action is not
    finite.

    ``lanes`` from :func:`lane_blocks`; ``rng`` (n,) uint64; ``action`` (n, 2) normalised
    voltages, clipped to [-1, 1]; ``obs`` (n, N_OBS + preview points) float32;
    ``aux`` (≤ N_AUX, n) float64, a row per quantity (``layout.A_*``): true values, reward
    and termination code, reward terms. ``flags`` (3, n) bool receive terminated,
    truncated (``max_steps[i]`` steps, (n,) float64, reached without terminating) and
    slack (rows
    ``layout.F_*``), ``code`` (n,) int8 the termination code.
    Next-step autoreset: envs with ``reset[i]`` (bool) start a new episode instead, their
    kernel generator seeded with ``seeds[i]`` (uint64, drawn ahead by the caller from the
    env's own generator: ``KernelBatch.enable_autoreset``); with ``autoreset`` the step
    marks the envs it finds done in ``reset`` (else it clears ``reset``).
    """
    if not finite_actions(action):
        return -1
    done = 0
    for c in range(lanes.shape[0]):
        done += _step_chunk(lanes, c, rng, action, obs, aux, reset, seeds, max_steps,
                            autoreset, flags, code)
    return done


@njit(**JIT, parallel=True)
def step_batch_parallel(lanes: np.ndarray, rng: np.ndarray, action: np.ndarray,
                        obs: np.ndarray, aux: np.ndarray, reset: np.ndarray, seeds: np.ndarray,
                        max_steps: np.ndarray, autoreset: bool, flags: np.ndarray,
                        code: np.ndarray) -> int:
    """:func:`step_batch` with the chunks spread over the CPU cores (same results: every
    env's arithmetic is independent and identical)."""
    if not finite_actions(action):
        return -1
    done = 0
    for c in prange(lanes.shape[0]):
        done += _step_chunk(lanes, c, rng, action, obs, aux, reset, seeds, max_steps,
                            autoreset, flags, code)
    return done


@njit(**JIT)
def _reset_lane(w: np.ndarray, e: int, rng: np.ndarray, b: int, seed: np.uint64) -> None:
    """Lane ``e`` (env ``b``, its generator re-seeded with ``seed``) at rest at θ = 0 with
    the pretension held; stages its first observation and aux values. The amplifiers start
    at the holding current (as if the controller had been holding the pretension)."""
    rng[b] = seed
    for k in range(N_STATE):
        w[(S0 + k) * L + e] = 0.0
    f0, a_hold = w[P_F0 * L + e], w[P_AHOLD * L + e]
    i_hold = _current_command(a_hold, w, e)
    w[(S0 + S_IF) * L + e], w[(S0 + S_IE) * L + e] = i_hold, i_hold
    w[(S0 + S_SF) * L + e], w[(S0 + S_SE) * L + e] = f0, f0
    w[(S0 + S_FF) * L + e], w[(S0 + S_FE) * L + e] = f0, f0
    w[(S0 + S_HOLD_FF) * L + e], w[(S0 + S_HOLD_FE) * L + e] = f0, f0
    w[(S0 + S_AF) * L + e], w[(S0 + S_AE) * L + e] = _clip1(a_hold), _clip1(a_hold)
    v = w[e:]  # lane e as lane 0 of a view (same rows)
    reference_lanes(v, rng, b, 1)
    sensor_noise_lanes(v, rng, b, 1)
    ref = w[(S0 + S_REF) * L + e]
    for ch in range(N_CHANNELS):
        w[(W_HOLD0 + ch) * L + e] = 0.0
    sense(w, e, True)
    for k in range(N_AUX):
        w[(W_AUX + k) * L + e] = 0.0
    w[(W_AUX + A_REF) * L + e], w[(W_AUX + A_FF) * L + e], w[(W_AUX + A_FE) * L + e] = (
        ref, f0, f0)


@njit(**JIT)
def reset_rows(lanes: np.ndarray, rng: np.ndarray, seeds: np.ndarray, rows: np.ndarray,
               obs: np.ndarray, aux: np.ndarray, flags: np.ndarray, code: np.ndarray) -> None:
    """Start a new episode in the chosen envs (see :func:`_reset_lane`) and observe them
    (their slack flag and termination code cleared, the done flags left as they are);
    ``seeds`` (len(rows),) uint64 re-seed each env's generator."""
    for j in range(rows.shape[0]):
        b = rows[j]
        c = b // W_LANES
        e = b - c * W_LANES
        w = lanes[c]
        _reset_lane(w, e, rng, b, seeds[j])
        for k in range(obs.shape[1]):
            obs[b, k] = w[(W_OBS + k) * L + e]
        for k in range(aux.shape[0]):
            aux[k, b] = w[(W_AUX + k) * L + e]
        flags[F_SLACK, b] = False
        code[b] = 0
