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
    P_FREQ,
    P_HOLD_MAX,
    P_HOLD_MIN,
    P_STEP_SIZE,
    P_STEP_TIME,
    P_TASK,
    P_TRANGE,
    S_REF_NEXT,
    S_REF_TARGET,
    TASK_CHIRP,
    TASK_RANDOM_STEPS,
    TASK_SINE,
    TASK_STEP,
)
from tendon_gym.rng import uniform

TWO_PI = 2.0 * math.pi


@njit(**JIT)
def reference(params: np.ndarray, state: np.ndarray, rng: np.ndarray, b: int,
              t: float) -> tuple[float, float]:
    """Env ``b``'s (θ_ref, dθ_ref/dt) at time ``t`` (s); advances its random-step
    schedule in ``state``."""
    p = params[b]
    st = state[b]
    kind = int(p[P_TASK])
    if kind == TASK_STEP:
        return (p[P_STEP_SIZE] if t >= p[P_STEP_TIME] else 0.0), 0.0
    if kind == TASK_SINE:
        w = TWO_PI * p[P_FREQ]
        return p[P_AMP] * math.sin(w * t), p[P_AMP] * w * math.cos(w * t)
    if kind == TASK_RANDOM_STEPS:
        while t >= st[S_REF_NEXT]:
            st[S_REF_TARGET] = p[P_TRANGE] * (2.0 * uniform(rng, b) - 1.0)
            hold = p[P_HOLD_MIN] + (p[P_HOLD_MAX] - p[P_HOLD_MIN]) * uniform(rng, b)
            st[S_REF_NEXT] += hold
        return st[S_REF_TARGET], 0.0
    if kind == TASK_CHIRP:
        f0, f1, dur = p[P_CF0], p[P_CF1], p[P_CDUR]
        if t < dur:
            f = f0 + (f1 - f0) * t / dur
            phase = TWO_PI * (f0 * t + 0.5 * (f1 - f0) * t * t / dur)
        else:
            f = f1
            phase = TWO_PI * (0.5 * (f0 + f1) * dur + f1 * (t - dur))
        return p[P_AMP] * math.sin(phase), p[P_AMP] * TWO_PI * f * math.cos(phase)
    return 0.0, 0.0
