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
    W_LANES,
    W_STATE,
)
from tendon_gym.rng import normal, uniform

L = W_LANES
S0 = W_STATE


@njit(**JIT)
def update_disturbance(w: np.ndarray, e: int, rng: np.ndarray, b: int) -> float:
    """Advance lane ``e``'s disturbance by one period (draws from generator ``b``);
    returns the force (N) for this period."""
    kind = int(w[P_DIST_KIND * L + e])
    fd, left = (S0 + S_FDIST) * L + e, (S0 + S_DIST_LEFT) * L + e
    if kind == 0:
        return 0.0
    dt, mag = w[P_DT * L + e], w[P_DIST_MAG * L + e]
    if kind == DIST_IMPULSES:
        if w[left] > 0.0:
            w[left] -= dt
            if w[left] <= 0.0:
                w[fd] = 0.0
        elif uniform(rng, b) < w[P_DIST_RATE * L + e] * dt:
            w[fd] = mag if uniform(rng, b) < 0.5 else -mag
            w[left] = w[P_DIST_DUR * L + e]
    elif kind == DIST_STEPS:
        if uniform(rng, b) < w[P_DIST_RATE * L + e] * dt:
            w[fd] = mag * (2.0 * uniform(rng, b) - 1.0)
    elif kind == DIST_NOISE:
        a = math.exp(-2.0 * math.pi * w[P_DIST_BW * L + e] * dt)
        w[fd] = a * w[fd] + math.sqrt(1.0 - a * a) * mag * normal(rng, b)
    return w[fd]
