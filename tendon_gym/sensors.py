"""Sensor models: joint potentiometer, motor encoders, strain-gauge tension sensors.

- Potentiometer: θ_j + N(0, σ_pot), quantised by a ``pot_bits`` A/D over ``pot_span``,
  saturating at ±span/2.
- Encoders: on the motor shaft, 500 pulses/rev × 4 (quadrature) × 50 (gear) = 100 000
  counts per output revolution (6.28e-5 rad at the output); the count is the floor of
  θ_m / resolution; the reading saturates at ±1.25 × the motor travel limit.
- Tension: first-order 100 Hz low-pass of the true tension (updated exactly per substep
  in :func:`tendon_gym.dynamics.advance_lanes`), + N(0, σ_F), quantised by a ``tension_bits``
  A/D over ±``tension_range``, saturating there.
- Rates: backward differences of consecutive readings / dt, clipped to ±velocity_limit,
  as the controller itself would compute them.
- Faults (off by default): each channel misses a sample with probability
  ``dropout_prob`` per step and then repeats its last reading for ``dropout_steps``
  samples (a large value models a stuck sensor); rates read 0 while a channel is held.
A non-finite true value reads as 0, so an observation is always finite.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tendon_gym._jit_cache import JIT
from tendon_gym.layout import (
    O_ENCE,
    O_ENCE_RATE,
    O_ENCF,
    O_ENCF_RATE,
    O_FE,
    O_FF,
    O_POT,
    O_POT_RATE,
    P_DROP_PROB,
    P_DROP_STEPS,
    P_ENC_RES,
    P_F_INV_LSB,
    P_F_LSB,
    P_F_NOISE,
    P_F_RANGE,
    P_INV_DT,
    P_INV_ENC_RES,
    P_MTRAVEL,
    P_POT_HALF,
    P_POT_INV_LSB,
    P_POT_LSB,
    P_POT_NOISE,
    P_VLIM,
    S_DROP_POT,
    S_HOLD_FE,
    S_HOLD_FF,
    S_PREV_ENCE,
    S_PREV_ENCF,
    S_PREV_POT,
    S_SE,
    S_SF,
    S_TJ,
    S_TME,
    S_TMF,
)
from tendon_gym.rng import normal, uniform

ENCODER_SPAN = 1.25  # encoder reading saturates at this multiple of the motor travel limit


@njit(**JIT, inline="always")
def saturate(x: float, lim: float) -> float:
    """Clip to ±lim; NaN reads as 0."""
    if not (x == x):
        return 0.0
    if x > lim:
        return lim
    if x < -lim:
        return -lim
    return x


@njit(**JIT, inline="always")
def quantize(x: float, lsb: float, inv_lsb: float) -> float:
    """Round to the nearest multiple of ``lsb`` (``inv_lsb`` = 1/lsb; exact when lsb = 0)."""
    if lsb <= 0.0:
        return x
    return lsb * math.floor(x * inv_lsb + 0.5)


@njit(**JIT, inline="always")
def _dropout(st: np.ndarray, c: int, new: float, held: float, p: np.ndarray,
             rng: np.ndarray, b: int) -> float:
    """Channel ``c``'s reading: ``held`` while a dropout lasts, else ``new``; a dropout
    starts with probability ``dropout_prob`` and holds for ``dropout_steps`` samples."""
    k = S_DROP_POT + c
    if st[k] > 0.0:
        st[k] -= 1.0
        return held
    if uniform(rng, b) < p[P_DROP_PROB]:
        st[k] = p[P_DROP_STEPS] - 1.0
        return held
    return new


@njit(**JIT)
def read_sensors(state: np.ndarray, params: np.ndarray, rng: np.ndarray, b: int,
                 obs: np.ndarray, first: bool) -> None:
    """Write the sensor part of env ``b``'s observation row; ``first`` zeroes the rates."""
    st = state[b]
    p = params[b]
    obs = obs[b]
    pot = st[S_TJ]
    if p[P_POT_NOISE] > 0.0:
        pot += p[P_POT_NOISE] * normal(rng, b)
    pot = saturate(quantize(pot, p[P_POT_LSB], p[P_POT_INV_LSB]), p[P_POT_HALF])
    res = p[P_ENC_RES]
    enc_lim = ENCODER_SPAN * p[P_MTRAVEL]
    encf, ence = st[S_TMF], st[S_TME]
    if res > 0.0:
        inv_res = p[P_INV_ENC_RES]
        encf = res * math.floor(encf * inv_res)
        ence = res * math.floor(ence * inv_res)
    encf = saturate(encf, enc_lim)
    ence = saturate(ence, enc_lim)
    ff, fe = st[S_SF], st[S_SE]
    if p[P_F_NOISE] > 0.0:
        ff += p[P_F_NOISE] * normal(rng, b)
        fe += p[P_F_NOISE] * normal(rng, b)
    ff = saturate(quantize(ff, p[P_F_LSB], p[P_F_INV_LSB]), p[P_F_RANGE])
    fe = saturate(quantize(fe, p[P_F_LSB], p[P_F_INV_LSB]), p[P_F_RANGE])
    if first:
        st[S_PREV_POT], st[S_PREV_ENCF], st[S_PREV_ENCE] = pot, encf, ence
        st[S_HOLD_FF], st[S_HOLD_FE] = ff, fe
        for c in range(5):
            st[S_DROP_POT + c] = 0.0
    elif p[P_DROP_PROB] > 0.0:
        pot = _dropout(st, 0, pot, st[S_PREV_POT], p, rng, b)
        encf = _dropout(st, 1, encf, st[S_PREV_ENCF], p, rng, b)
        ence = _dropout(st, 2, ence, st[S_PREV_ENCE], p, rng, b)
        ff = _dropout(st, 3, ff, st[S_HOLD_FF], p, rng, b)
        fe = _dropout(st, 4, fe, st[S_HOLD_FE], p, rng, b)
    st[S_HOLD_FF], st[S_HOLD_FE] = ff, fe
    inv_dt, vlim = p[P_INV_DT], p[P_VLIM]
    obs[O_POT] = pot
    obs[O_POT_RATE] = saturate((pot - st[S_PREV_POT]) * inv_dt, vlim)
    obs[O_ENCF] = encf
    obs[O_ENCE] = ence
    obs[O_ENCF_RATE] = saturate((encf - st[S_PREV_ENCF]) * inv_dt, vlim)
    obs[O_ENCE_RATE] = saturate((ence - st[S_PREV_ENCE]) * inv_dt, vlim)
    obs[O_FF] = ff
    obs[O_FE] = fe
    st[S_PREV_POT], st[S_PREV_ENCF], st[S_PREV_ENCE] = pot, encf, ence
