"""The fused, compiled control-step kernel shared by the single and the vector env.

``step_batch`` runs, for each env of a batch: action → voltages → amplifier currents →
``substeps`` RK4 substeps of the plant → reference → sensors → reward → termination.
``reset_rows`` puts chosen rows at rest. The single env calls them on a batch of one,
the vector env on a batch of N: one source of the dynamics.

The batch goes in chunks of ``W_LANES`` envs: per-env work before the physics (actions,
disturbance), the physics of the whole chunk in SIMD lanes
(:func:`tendon_gym.dynamics.advance_lanes`), then per-env sensors, reward and termination.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from tendon_gym._jit_cache import JIT
from tendon_gym.disturbance import update_disturbance
from tendon_gym.dynamics import advance_chunk
from tendon_gym.layout import (
    A_EFFORT,
    A_FE,
    A_FF,
    A_FLUCT,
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
    DIST_NONE,
    N_WORK,
    O_AE,
    O_AF,
    O_REF,
    O_REF_RATE,
    P_AT,
    P_DELTA0,
    P_DIST_KIND,
    P_DT,
    P_FEXT,
    P_FSAFE,
    P_HORIZON,
    P_IMAX,
    P_JLIM,
    P_KAMP,
    P_KT,
    P_LEN,
    P_MTRAVEL,
    P_RA,
    P_TERM_COST,
    P_VLIM,
    P_VMAX,
    S_AE,
    S_AF,
    S_FE,
    S_FF,
    S_HOLD_FE,
    S_HOLD_FF,
    S_IE,
    S_IF,
    S_REF,
    S_REF_NEXT,
    S_REF_RATE,
    S_REF_TARGET,
    S_SE,
    S_SF,
    S_STEP,
    S_TJ,
    S_TME,
    S_TMF,
    TERM_JOINT,
    TERM_MOTOR,
    TERM_NONE,
    TERM_NONFINITE,
    TERM_TENSION,
    W_CE,
    W_CF,
    W_FE,
    W_FF,
    W_LANES,
    W_LOAD,
)
from tendon_gym.reward import reward_terms
from tendon_gym.sensors import read_sensors, saturate
from tendon_gym.tasks import reference


@njit(**JIT, inline="always")
def _clip1(a: float) -> float:
    return -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


@njit(**JIT, inline="always")
def _current_command(a: float, p: np.ndarray) -> float:
    """Amplifier current command (A) for a normalised action in [-1, 1]."""
    i = p[P_KAMP] * p[P_VMAX] * a
    imax = p[P_IMAX]
    return -imax if i < -imax else (imax if i > imax else i)


@njit(**JIT)
def holding_action(p: np.ndarray) -> float:
    """Normalised action whose motor torque balances the pretension at rest."""
    f0 = p[P_KT] * p[P_DELTA0]
    return p[P_RA] * f0 / p[P_AT] / (p[P_KAMP] * p[P_VMAX])


@njit(**JIT)
def _termination(state: np.ndarray, params: np.ndarray, b: int, ff: float, fe: float) -> int:
    st = state[b]
    p = params[b]
    for k in range(S_TJ + 2):
        if not math.isfinite(st[k]):
            return TERM_NONFINITE
    if ff > p[P_FSAFE] or fe > p[P_FSAFE]:
        return TERM_TENSION
    if abs(st[S_TJ]) > p[P_JLIM]:
        return TERM_JOINT
    if abs(st[S_TMF]) > p[P_MTRAVEL] or abs(st[S_TME]) > p[P_MTRAVEL]:
        return TERM_MOTOR
    return TERM_NONE


@njit(**JIT)
def _write_reference_obs(state: np.ndarray, params: np.ndarray, obs: np.ndarray, b: int) -> None:
    st = state[b]
    p = params[b]
    ob = obs[b]
    ob[O_REF] = saturate(st[S_REF], p[P_JLIM])
    ob[O_REF_RATE] = saturate(st[S_REF_RATE], p[P_VLIM])
    ob[O_AF] = st[S_AF]
    ob[O_AE] = st[S_AE]


@njit(**JIT, inline="always")
def _before_physics(b: int, e: int, state: np.ndarray, rng: np.ndarray, action: np.ndarray,
                    params: np.ndarray, w: np.ndarray) -> None:
    """Env ``b`` (lane ``e``): clipped action → current commands, this period's
    disturbance → tip-load torque."""
    st = state[b]
    p = params[b]
    af = _clip1(action[b, 0])
    ae = _clip1(action[b, 1])
    st[S_AF], st[S_AE] = af, ae
    f_dist = update_disturbance(params, state, rng, b) if p[P_DIST_KIND] != DIST_NONE else 0.0
    w[W_CF * W_LANES + e] = _current_command(af, p)
    w[W_CE * W_LANES + e] = _current_command(ae, p)
    w[W_LOAD * W_LANES + e] = p[P_LEN] * (p[P_FEXT] + f_dist)


@njit(**JIT, inline="always")
def _after_physics(b: int, ff: float, fe: float, state: np.ndarray, rng: np.ndarray,
                   params: np.ndarray, obs: np.ndarray, aux: np.ndarray) -> None:
    """Env ``b`` after the physics with end tensions ``ff, fe`` (N): reference, sensors,
    reward, termination."""
    st = state[b]
    p = params[b]
    af, ae = st[S_AF], st[S_AE]
    ff_prev, fe_prev = st[S_FF], st[S_FE]
    st[S_STEP] += 1.0
    t = st[S_STEP] * p[P_DT]
    ref, rate = reference(params, state, rng, b, t)
    st[S_REF], st[S_REF_RATE] = ref, rate
    st[S_FF], st[S_FE] = ff, fe
    read_sensors(state, params, rng, b, obs, False)
    _write_reference_obs(state, params, obs, b)
    track, fluct, slack, effort, reward = reward_terms(
        st[S_TJ], ref, ff, fe, ff_prev, fe_prev, af, ae, p)
    code = _termination(state, params, b, ff, fe)
    if code != TERM_NONE:
        left = p[P_HORIZON] - st[S_STEP]
        if left > 0.0:
            reward -= p[P_TERM_COST] * left
    if not math.isfinite(reward):
        reward = -p[P_TERM_COST] * max(p[P_HORIZON], 1.0)
    aux[A_THETA, b], aux[A_REF, b], aux[A_FF, b], aux[A_FE, b] = st[S_TJ], ref, ff, fe
    aux[A_SLACK, b] = 1.0 if (ff <= 0.0 or fe <= 0.0) else 0.0
    aux[A_TRACK, b], aux[A_FLUCT, b], aux[A_SLACKTERM, b] = track, fluct, slack
    aux[A_EFFORT, b], aux[A_REWARD, b], aux[A_TERM, b] = effort, reward, code
    aux[A_VF, b], aux[A_VE, b] = af * p[P_VMAX], ae * p[P_VMAX]
    aux[A_STEP, b] = st[S_STEP]


@njit(**JIT)
def _step_chunk(lo: int, m: int, state: np.ndarray, rng: np.ndarray, action: np.ndarray,
                params: np.ndarray, obs: np.ndarray, aux: np.ndarray, w: np.ndarray) -> None:
    """One control period for envs lo … lo+m−1, with ``w`` as their lane work array."""
    for e in range(m):
        _before_physics(lo + e, e, state, rng, action, params, w)
    advance_chunk(w, state, params, lo, m)
    for e in range(m):
        ff, fe = w[W_FF * W_LANES + e], w[W_FE * W_LANES + e]
        _after_physics(lo + e, ff, fe, state, rng, params, obs, aux)


#: the most threads a parallel region can have (numba.set_num_threads can only lower it)
MAX_THREADS = numba.config.NUMBA_NUM_THREADS


def work_arrays(n: int) -> np.ndarray:
    """Lane work arrays for a batch of ``n`` envs: one row per thread that can run a
    chunk (reused chunk after chunk, so it stays in cache; every value a step reads is
    written first). Allocated once per batch."""
    rows = 1 if n <= W_LANES else MAX_THREADS
    return np.zeros((rows, N_WORK * W_LANES))


@njit(**JIT)
def step_batch(state: np.ndarray, rng: np.ndarray, action: np.ndarray, params: np.ndarray,
               obs: np.ndarray, aux: np.ndarray, work: np.ndarray) -> None:
    """One control period for every env of the batch (all arrays updated in place).

    ``action`` (n, 2) normalised voltages, clipped to [-1, 1]; ``obs`` (n, N_OBS) float32;
    ``aux`` (N_AUX, n) float64, a row per quantity: true values, reward terms, reward and
    termination code;
    ``work`` from :func:`work_arrays` (row 0 is used).
    """
    n = state.shape[0]
    for c in range((n + W_LANES - 1) // W_LANES):
        lo = c * W_LANES
        _step_chunk(lo, min(W_LANES, n - lo), state, rng, action, params, obs, aux, work[0])


@njit(**JIT, parallel=True)
def step_batch_parallel(state: np.ndarray, rng: np.ndarray, action: np.ndarray,
                        params: np.ndarray, obs: np.ndarray, aux: np.ndarray,
                        work: np.ndarray) -> None:
    """:func:`step_batch` with the chunks spread over the CPU cores (same results: every
    env's arithmetic is independent and identical)."""
    n = state.shape[0]
    if work.shape[0] < MAX_THREADS:  # a work row per thread, or run serially
        step_batch(state, rng, action, params, obs, aux, work)
        return
    for c in prange((n + W_LANES - 1) // W_LANES):
        lo = c * W_LANES
        w = work[numba.get_thread_id()]
        _step_chunk(lo, min(W_LANES, n - lo), state, rng, action, params, obs, aux, w)


@njit(**JIT)
def reset_rows(state: np.ndarray, rng: np.ndarray, params: np.ndarray, seeds: np.ndarray,
               rows: np.ndarray, obs: np.ndarray, aux: np.ndarray) -> None:
    """Put the chosen rows at rest at θ = 0 with the pretension held, and observe them.

    ``seeds`` (len(rows),) uint64 re-seed each row's generator. The amplifiers start at the
    holding current (as if the controller had been holding the pretension before t = 0).
    """
    for j in range(rows.shape[0]):
        b = rows[j]
        st = state[b]
        p = params[b]
        rng[b] = seeds[j]
        st[:] = 0.0
        f0 = p[P_KT] * p[P_DELTA0]
        a_hold = holding_action(p)
        i_hold = _current_command(a_hold, p)
        st[S_IF], st[S_IE] = i_hold, i_hold
        st[S_SF], st[S_SE] = f0, f0
        st[S_FF], st[S_FE] = f0, f0
        st[S_HOLD_FF], st[S_HOLD_FE] = f0, f0
        st[S_AF], st[S_AE] = _clip1(a_hold), _clip1(a_hold)
        st[S_REF_TARGET], st[S_REF_NEXT] = 0.0, 0.0
        ref, rate = reference(params, state, rng, b, 0.0)
        st[S_REF], st[S_REF_RATE] = ref, rate
        read_sensors(state, params, rng, b, obs, True)
        _write_reference_obs(state, params, obs, b)
        aux[:, b] = 0.0
        aux[A_THETA, b], aux[A_REF, b], aux[A_FF, b], aux[A_FE, b] = 0.0, ref, f0, f0

