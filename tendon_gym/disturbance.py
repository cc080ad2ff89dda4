"""External tip-force disturbances (compiled), updated once per control period.

Kinds (``DisturbanceParams.kind``): ``impulses`` (±magnitude for ``duration`` s, starting
at Poisson times of ``rate`` per s, sign at random), ``steps`` (a new level uniform in
±magnitude at Poisson times), ``noise`` (x ← a x + √(1 − a²) σ N(0, 1), a = e^{−2π f_b dt}:
first-order band-limited noise of std σ = magnitude). The force adds to
``LinkParams.external_force`` in eq (10); draws come from the env's kernel generator.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tendon_gym._jit_cache import JIT
from tendon_gym.layout import (
    DIST_IMPULSES,
    DIST_NOISE,
    DIST_STEPS,
    P_DIST_BW,
    P_DIST_DUR,
    P_DIST_KIND,
    P_DIST_MAG,
    P_DIST_RATE,
    P_DT,
    S_DIST_LEFT,
    S_FDIST,
)
from tendon_gym.rng import normal, uniform


@njit(**JIT)
def update_disturbance(params: np.ndarray, state: np.ndarray, rng: np.ndarray, b: int) -> float:
    """Advance env ``b``'s disturbance by one period; returns the force (N) for this
    period."""
    p = params[b]
    st = state[b]
    kind = int(p[P_DIST_KIND])
    if kind == 0:
        return 0.0
    dt, mag = p[P_DT], p[P_DIST_MAG]
    if kind == DIST_IMPULSES:
        if st[S_DIST_LEFT] > 0.0:
            st[S_DIST_LEFT] -= dt
            if st[S_DIST_LEFT] <= 0.0:
                st[S_FDIST] = 0.0
        elif uniform(rng, b) < p[P_DIST_RATE] * dt:
            st[S_FDIST] = mag if uniform(rng, b) < 0.5 else -mag
            st[S_DIST_LEFT] = p[P_DIST_DUR]
    elif kind == DIST_STEPS:
        if uniform(rng, b) < p[P_DIST_RATE] * dt:
            st[S_FDIST] = mag * (2.0 * uniform(rng, b) - 1.0)
    elif kind == DIST_NOISE:
        a = math.exp(-2.0 * math.pi * p[P_DIST_BW] * dt)
        st[S_FDIST] = a * st[S_FDIST] + math.sqrt(1.0 - a * a) * mag * normal(rng, b)
    return st[S_FDIST]
