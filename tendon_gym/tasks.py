"""Joint references θ_ref(t) (rad) and their rates (rad/s), compiled.

- ``step``: 0 until ``step_time``, then ``step_size`` (paper: 25°, Figs 7-9).
- ``sine``: ``amplitude`` · sin(2π f t) (paper: 2 Hz, Figs 10-11).
- ``random_steps``: a new target uniform in ±``target_range`` after holds drawn uniform in
  [``hold_min``, ``hold_max``] s, the first at t = 0 (the default training task).
- ``chirp``: amplitude · sin(φ(t)) with the frequency rising linearly from ``chirp_f0`` to
  ``chirp_f1`` over ``chirp_duration``, then held.
Random targets come from the env's kernel generator, so they follow ``reset(seed=...)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tendon_gym._jit_cache import JIT
from tendon_gym.layout import (
    P_AMP,
    P_CDUR,
    P_CF0,
    P_CF1,
    P_DT,
    P_FREQ,
    P_HOLD_MAX,
    P_HOLD_MIN,
    P_STEP_SIZE,
    P_STEP_TIME,
    P_TASK,
    P_TRANGE,
    S_REF,
    S_REF_NEXT,
    S_REF_RATE,
    S_REF_TARGET,
    S_STEP,
    TASK_CHIRP,
    TASK_RANDOM_STEPS,
    TASK_SINE,
    TASK_STEP,
    W_STATE,
    W_STRIDE,
)
from tendon_gym.rng import uniform

TWO_PI = 2.0 * math.pi
L = W_STRIDE  # row length of a lane block: entry [row * L + e] is lane e's value
S0 = W_STATE


@njit(**JIT)
def reference_lanes(w: np.ndarray, rng: np.ndarray, lo: int, m: int) -> None:
    """θ_ref (rad) and dθ_ref/dt (rad/s) of lanes 0 … m−1 at their time step · dt, into
    their ``S_REF, S_REF_RATE`` state rows; advances the random-step schedules with draws
    from generators lo … lo+m−1. (A lane loop in one function: per-lane calls that take
    arrays cost reference-count updates.)"""
    g = rng[lo:lo + m]
    for e in range(m):
        t = w[(S0 + S_STEP) * L + e] * w[P_DT * L + e]
        kind = int(w[P_TASK * L + e])
        amp = w[P_AMP * L + e]
        ref, rate = 0.0, 0.0
        if kind == TASK_RANDOM_STEPS:
            target, nxt = (S0 + S_REF_TARGET) * L + e, (S0 + S_REF_NEXT) * L + e
            while t >= w[nxt]:
                w[target] = w[P_TRANGE * L + e] * (2.0 * uniform(g, e) - 1.0)
                h0, h1 = w[P_HOLD_MIN * L + e], w[P_HOLD_MAX * L + e]
                w[nxt] += h0 + (h1 - h0) * uniform(g, e)
            ref = w[target]
        elif kind == TASK_STEP:
            ref = w[P_STEP_SIZE * L + e] * (t >= w[P_STEP_TIME * L + e])
        elif kind == TASK_SINE:
            om = TWO_PI * w[P_FREQ * L + e]
            ref, rate = amp * math.sin(om * t), amp * om * math.cos(om * t)
        elif kind == TASK_CHIRP:
            f0, f1, dur = w[P_CF0 * L + e], w[P_CF1 * L + e], w[P_CDUR * L + e]
            if t < dur:
                f = f0 + (f1 - f0) * t / dur
                phase = TWO_PI * (f0 * t + 0.5 * (f1 - f0) * t * t / dur)
            else:
                f = f1
                phase = TWO_PI * (0.5 * (f0 + f1) * dur + f1 * (t - dur))
            ref, rate = amp * math.sin(phase), amp * TWO_PI * f * math.cos(phase)
        w[(S0 + S_REF) * L + e], w[(S0 + S_REF_RATE) * L + e] = ref, rate
