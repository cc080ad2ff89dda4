"""The fused, compiled control-step kernel shared by the single and the vector env.

``step_batch`` runs, for each env of a batch: action → voltages → amplifier currents →
``substeps`` RK4 substeps of the plant → reference → sensors → reward → termination.
``reset_rows`` puts chosen rows at rest. The single env calls them on a batch of one,
the vector env on a batch of N: one source of the dynamics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from tendon_gym.disturbance import update_disturbance
from tendon_gym.dynamics import advance
from tendon_gym.layout import (
    A_EFFORT,
    A_FE,
    A_FF,
    A_FLUCT,
    A_REF,
    A_REWARD,
    A_SLACK,
    A_SLACKTERM,
    A_TERM,
    A_THETA,
    A_TRACK,
    A_VE,
    A_VF,
    O_AE,
    O_AF,
    O_REF,
    O_REF_RATE,
    P_AT,
    P_DELTA0,
    P_DT,
    P_FSAFE,
    P_HORIZON,
    P_IMAX,
    P_JLIM,
    P_KAMP,
    P_KT,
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
)
from tendon_gym.reward import reward_terms
from tendon_gym.sensors import read_sensors, saturate
from tendon_gym.tasks import reference


@njit(cache=True, inline="always")
def _clip1(a: float) -> float:
    return -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


@njit(cache=True, inline="always")
def _current_command(a: float, p: np.ndarray) -> float:
    """Amplifier current command (A) for a normalised action in [-1, 1]."""
    i = p[P_KAMP] * p[P_VMAX] * a
    imax = p[P_IMAX]
    return -imax if i < -imax else (imax if i > imax else i)


@njit(cache=True)
def holding_action(p: np.ndarray) -> float:
    """Normalised action whose motor torque balances the pretension at rest."""
    f0 = p[P_KT] * p[P_DELTA0]
    return p[P_RA] * f0 / p[P_AT] / (p[P_KAMP] * p[P_VMAX])


@njit(cache=True)
def _termination(st: np.ndarray, ff: float, fe: float, p: np.ndarray) -> int:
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


@njit(cache=True)
def _write_reference_obs(st: np.ndarray, p: np.ndarray, ob: np.ndarray) -> None:
    ob[O_REF] = saturate(st[S_REF], p[P_JLIM])
    ob[O_REF_RATE] = saturate(st[S_REF_RATE], p[P_VLIM])
    ob[O_AF] = st[S_AF]
    ob[O_AE] = st[S_AE]


@njit(cache=True, inline="always")
def step_one(b: int, state: np.ndarray, rng: np.ndarray, action: np.ndarray,
             params: np.ndarray, obs: np.ndarray, aux: np.ndarray) -> None:
    """One control period for env ``b`` of the batch (its rows updated in place)."""
    st = state[b]
    p = params[b]
    af = _clip1(action[b, 0])
    ae = _clip1(action[b, 1])
    ff_prev, fe_prev = st[S_FF], st[S_FE]
    f_dist = update_disturbance(p, st, rng, b)
    ff, fe = advance(st, _current_command(af, p), _current_command(ae, p), p, f_dist)
    st[S_STEP] += 1.0
    t = st[S_STEP] * p[P_DT]
    ref, rate = reference(p, st, rng, b, t)
    st[S_REF], st[S_REF_RATE] = ref, rate
    st[S_AF], st[S_AE] = af, ae
    st[S_FF], st[S_FE] = ff, fe
    ob = obs[b]
    read_sensors(st, p, rng, b, ob, False)
    _write_reference_obs(st, p, ob)
    track, fluct, slack, effort, reward = reward_terms(
        st[S_TJ], ref, ff, fe, ff_prev, fe_prev, af, ae, p)
    code = _termination(st, ff, fe, p)
    if code != TERM_NONE:
        left = p[P_HORIZON] - st[S_STEP]
        if left > 0.0:
            reward -= p[P_TERM_COST] * left
    if not math.isfinite(reward):
        reward = -p[P_TERM_COST] * max(p[P_HORIZON], 1.0)
    ax = aux[b]
    ax[A_THETA], ax[A_REF], ax[A_FF], ax[A_FE] = st[S_TJ], ref, ff, fe
    ax[A_SLACK] = 1.0 if (ff <= 0.0 or fe <= 0.0) else 0.0
    ax[A_TRACK], ax[A_FLUCT], ax[A_SLACKTERM], ax[A_EFFORT] = track, fluct, slack, effort
    ax[A_REWARD], ax[A_TERM] = reward, code
    ax[A_VF], ax[A_VE] = af * p[P_VMAX], ae * p[P_VMAX]


@njit(cache=True)
def step_batch(state: np.ndarray, rng: np.ndarray, action: np.ndarray, params: np.ndarray,
               obs: np.ndarray, aux: np.ndarray) -> None:
    """One control period for every env of the batch (all arrays updated in place).

    ``action`` (n, 2) normalised voltages, clipped to [-1, 1]; ``obs`` (n, N_OBS) float32;
    ``aux`` (n, N_AUX) float64 true quantities, reward terms, reward and termination code.
    """
    for b in range(state.shape[0]):
        step_one(b, state, rng, action, params, obs, aux)


@njit(cache=True, parallel=True)
def step_batch_parallel(state: np.ndarray, rng: np.ndarray, action: np.ndarray,
                        params: np.ndarray, obs: np.ndarray, aux: np.ndarray) -> None:
    """:func:`step_batch` with the envs spread over the CPU cores (same results: every
    env's arithmetic is independent and identical)."""
    for b in prange(state.shape[0]):
        step_one(b, state, rng, action, params, obs, aux)


@njit(cache=True)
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
        ref, rate = reference(p, st, rng, b, 0.0)
        st[S_REF], st[S_REF_RATE] = ref, rate
        ob = obs[b]
        read_sensors(st, p, rng, b, ob, True)
        _write_reference_obs(st, p, ob)
        ax = aux[b]
        ax[:] = 0.0
        ax[A_THETA], ax[A_REF], ax[A_FF], ax[A_FE] = 0.0, ref, f0, f0

