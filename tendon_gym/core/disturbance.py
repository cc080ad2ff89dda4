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

from tendon_gym.core.jit import JIT
from tendon_gym.core.layout import (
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
    W_STATE,
    W_STRIDE,
)
from tendon_gym.core.rng import normal, uniform

L = W_STRIDE  # row length of a lane block: entry [row * L + e] is lane e's value
S0 = W_STATE


@njit(**JIT)
def disturbance_lanes(w: np.ndarray, rng: np.ndarray, lo: int, m: int) -> None:
    """Advance the disturbance force (state row ``S_FDIST``, N) of lanes 0 … m−1 by one
    period, with draws from generators lo … lo+m−1; lanes without one keep 0."""
    g = rng[lo:lo + m]
    for e in range(m):
        kind = int(w[P_DIST_KIND * L + e])
        if kind == 0:
            continue
        fd, left = (S0 + S_FDIST) * L + e, (S0 + S_DIST_LEFT) * L + e
        dt, mag = w[P_DT * L + e], w[P_DIST_MAG * L + e]
        if kind == DIST_IMPULSES:
            if w[left] > 0.0:
                w[left] -= dt
                if w[left] <= 0.0:
                    w[fd] = 0.0
            elif uniform(g, e) < w[P_DIST_RATE * L + e] * dt:
                w[fd] = mag if uniform(g, e) < 0.5 else -mag
                w[left] = w[P_DIST_DUR * L + e]
        elif kind == DIST_STEPS:
            if uniform(g, e) < w[P_DIST_RATE * L + e] * dt:
                w[fd] = mag * (2.0 * uniform(g, e) - 1.0)
        elif kind == DIST_NOISE:
            a = math.exp(-2.0 * math.pi * w[P_DIST_BW * L + e] * dt)
            w[fd] = a * w[fd] + math.sqrt(1.0 - a * a) * mag * normal(g, e)
