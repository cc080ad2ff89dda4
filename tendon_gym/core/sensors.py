"""Sensor models: joint potentiometer, motor encoders, strain-gauge tension sensors.

- Potentiometer: θ_j + N(0, σ_pot), quantised by a ``pot_bits`` A/D over ``pot_span``,
  saturating at ±span/2.
- Encoders: on the motor shaft, 500 pulses/rev × 4 (quadrature) × 50 (gear) = 100 000
  counts per output revolution (6.28e-5 rad at the output); the count is the floor of
  θ_m / resolution; the reading saturates at ±1.25 × the motor travel limit.
- Tension: first-order 100 Hz low-pass of the true tension (updated exactly per substep
  in :func:`tendon_gym.core.dynamics.advance_lanes`), + N(0, σ_F), quantised by a ``tension_bits``
  A/D over ±``tension_range``, saturating there.
- Rates: backward differences of consecutive readings / dt, clipped to ±velocity_limit,
  as the controller itself would compute them.
- Faults (off by default): each channel misses a sample with probability
  ``dropout_prob`` per step and then repeats its last reading for ``dropout_steps``
  samples (a large value models a stuck sensor); rates read 0 while a channel is held.
A non-finite true value reads as 0, so an observation is always finite.

Layout: the functions work on lane ``e`` of a chunk's lane block ``w``
(:mod:`tendon_gym.core.layout`). The random draws of a step (:func:`sensor_noise_lanes`,
:func:`dropouts_lanes`) go env by env; :func:`sense` is branch-free arithmetic that the
kernel runs over all the envs of a chunk at once (SIMD), and the reset reuses it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tendon_gym.core.jit import JIT
from tendon_gym.core.layout import (
    CH_ENCE,
    CH_ENCF,
    CH_FE,
    CH_FF,
    CH_POT,
    ENCODER_SPAN,
    N_CHANNELS,
    O_AE,
    O_AF,
    O_ENCE,
    O_ENCE_RATE,
    O_ENCF,
    O_ENCF_RATE,
    O_FE,
    O_FF,
    O_POT,
    O_POT_RATE,
    O_REF,
    O_REF_RATE,
    P_DROP_PROB,
    P_DROP_STEPS,
    P_ENC_RES,
    P_F_INV_LSB,
    P_F_LSB,
    P_F_NOISE,
    P_F_RANGE,
    P_INV_DT,
    P_INV_ENC_RES,
    P_JLIM,
    P_MTRAVEL,
    P_POT_HALF,
    P_POT_INV_LSB,
    P_POT_LSB,
    P_POT_NOISE,
    P_VLIM,
    S_AE,
    S_AF,
    S_DROP_POT,
    S_HOLD_FE,
    S_HOLD_FF,
    S_PREV_ENCE,
    S_PREV_ENCF,
    S_PREV_POT,
    S_REF,
    S_REF_RATE,
    S_SE,
    S_SF,
    S_TJ,
    S_TME,
    S_TMF,
    W_HOLD0,
    W_NFE,
    W_NFF,
    W_NPOT,
    W_OBS,
    W_STATE,
    W_STRIDE,
    W_ZIG,
)
from tendon_gym.core.rng import normal_lanes, uniform

L = W_STRIDE  # row length of a lane block: entry [row * L + e] is lane e's value
S0 = W_STATE  # state row k of a lane block is row S0 + k


@njit(**JIT)
def saturate(x: float, lim: float) -> float:
    """Clip to ±lim; NaN reads as 0 (branch-free)."""
    y = lim if x > lim else x
    y = -lim if x < -lim else y
    return y if x == x else 0.0


@njit(**JIT)
def quantize(x: float, lsb: float, inv_lsb: float) -> float:
    """Round to the nearest multiple of ``lsb`` (``inv_lsb`` = 1/lsb; exact when lsb = 0)."""
    q = lsb * np.floor(x * inv_lsb + 0.5)  # (np.floor stays a float: NaN stays NaN)
    return q if lsb > 0.0 else x


@njit(**JIT)
def sensor_noise_lanes(w: np.ndarray, rng: np.ndarray, lo: int, m: int) -> None:
    """This step's noise of the potentiometer (rad) and the two tension channels (N) of
    lanes 0 … m−1, drawn in that order from generators lo … lo+m−1 (none for a noiseless
    channel)."""
    normal_lanes(w, rng, lo, m, W_NPOT, P_POT_NOISE, W_ZIG)
    normal_lanes(w, rng, lo, m, W_NFF, P_F_NOISE, W_ZIG)
    normal_lanes(w, rng, lo, m, W_NFE, P_F_NOISE, W_ZIG)


@njit(**JIT)
def dropouts_lanes(w: np.ndarray, rng: np.ndarray, lo: int, m: int) -> None:
    """Which channels of lanes 0 … m−1 repeat their last reading this step (the hold
    rows): one held ``dropout_steps`` samples from a miss, a miss with probability
    ``dropout_prob`` (draws from generators lo …)."""
    on = False
    for e in range(m):
        on |= w[P_DROP_PROB * L + e] > 0.0
    if not on:
        return
    g = rng[lo:lo + m]
    for e in range(m):
        prob = w[P_DROP_PROB * L + e]
        if prob <= 0.0:  # its hold rows stay 0 (a reset clears them; prob changes only there)
            continue
        for c in range(N_CHANNELS):
            k = (S0 + S_DROP_POT + c) * L + e
            hold = 0.0
            if w[k] > 0.0:
                w[k] -= 1.0
                hold = 1.0
            elif uniform(g, e) < prob:
                w[k] = w[P_DROP_STEPS * L + e] - 1.0
                hold = 1.0
            w[(W_HOLD0 + c) * L + e] = hold


@njit(**JIT)
def sense(w: np.ndarray, e: int, first: bool) -> None:
    """Lane ``e``'s observation (the staged rows ``W_OBS + O_*``) from its state, this
    step's noise and hold rows, the reference and the last action. ``first`` (a reset)
    starts the rates at 0 and clears the dropouts."""
    pot = w[(S0 + S_TJ) * L + e] + w[W_NPOT * L + e]
    pot = saturate(quantize(pot, w[P_POT_LSB * L + e], w[P_POT_INV_LSB * L + e]),
                   w[P_POT_HALF * L + e])
    res, inv_res = w[P_ENC_RES * L + e], w[P_INV_ENC_RES * L + e]
    enc_lim = ENCODER_SPAN * w[P_MTRAVEL * L + e]
    encf, ence = w[(S0 + S_TMF) * L + e], w[(S0 + S_TME) * L + e]
    qf, qe = res * np.floor(encf * inv_res), res * np.floor(ence * inv_res)
    encf = saturate(qf if res > 0.0 else encf, enc_lim)
    ence = saturate(qe if res > 0.0 else ence, enc_lim)
    f_lsb, f_inv, f_range = w[P_F_LSB * L + e], w[P_F_INV_LSB * L + e], w[P_F_RANGE * L + e]
    ff = saturate(quantize(w[(S0 + S_SF) * L + e] + w[W_NFF * L + e], f_lsb, f_inv), f_range)
    fe = saturate(quantize(w[(S0 + S_SE) * L + e] + w[W_NFE * L + e], f_lsb, f_inv), f_range)
    if first:
        w[(S0 + S_PREV_POT) * L + e] = pot
        w[(S0 + S_PREV_ENCF) * L + e] = encf
        w[(S0 + S_PREV_ENCE) * L + e] = ence
        w[(S0 + S_HOLD_FF) * L + e], w[(S0 + S_HOLD_FE) * L + e] = ff, fe
        for c in range(N_CHANNELS):
            w[(S0 + S_DROP_POT + c) * L + e] = 0.0
    p_pot, p_encf = w[(S0 + S_PREV_POT) * L + e], w[(S0 + S_PREV_ENCF) * L + e]
    p_ence = w[(S0 + S_PREV_ENCE) * L + e]
    pot = p_pot if w[(W_HOLD0 + CH_POT) * L + e] > 0.0 else pot
    encf = p_encf if w[(W_HOLD0 + CH_ENCF) * L + e] > 0.0 else encf
    ence = p_ence if w[(W_HOLD0 + CH_ENCE) * L + e] > 0.0 else ence
    ff = w[(S0 + S_HOLD_FF) * L + e] if w[(W_HOLD0 + CH_FF) * L + e] > 0.0 else ff
    fe = w[(S0 + S_HOLD_FE) * L + e] if w[(W_HOLD0 + CH_FE) * L + e] > 0.0 else fe
    inv_dt, vlim = w[P_INV_DT * L + e], w[P_VLIM * L + e]
    w[(W_OBS + O_POT) * L + e] = pot
    w[(W_OBS + O_POT_RATE) * L + e] = saturate((pot - p_pot) * inv_dt, vlim)
    w[(W_OBS + O_ENCF) * L + e] = encf
    w[(W_OBS + O_ENCE) * L + e] = ence
    w[(W_OBS + O_ENCF_RATE) * L + e] = saturate((encf - p_encf) * inv_dt, vlim)
    w[(W_OBS + O_ENCE_RATE) * L + e] = saturate((ence - p_ence) * inv_dt, vlim)
    w[(W_OBS + O_FF) * L + e] = ff
    w[(W_OBS + O_FE) * L + e] = fe
    w[(W_OBS + O_REF) * L + e] = saturate(w[(S0 + S_REF) * L + e], w[P_JLIM * L + e])
    w[(W_OBS + O_REF_RATE) * L + e] = saturate(w[(S0 + S_REF_RATE) * L + e], vlim)
    w[(W_OBS + O_AF) * L + e] = w[(S0 + S_AF) * L + e]
    w[(W_OBS + O_AE) * L + e] = w[(S0 + S_AE) * L + e]
    w[(S0 + S_PREV_POT) * L + e] = pot
    w[(S0 + S_PREV_ENCF) * L + e] = encf
    w[(S0 + S_PREV_ENCE) * L + e] = ence
    w[(S0 + S_HOLD_FF) * L + e], w[(S0 + S_HOLD_FE) * L + e] = ff, fe
