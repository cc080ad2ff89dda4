"""Lane blocks (:mod:`tendon_gym.core.layout`): a zeroed block, and a block whose lane 0
holds one parameter row, for the scalar calls of the geometry and the dynamics."""

from __future__ import annotations

import numpy as np
from numba import njit

from tendon_gym.core.jit import JIT
from tendon_gym.core.layout import N_PARAMS, N_WORK, W_STRIDE

L = W_STRIDE


@njit(**JIT)
def lane_array() -> np.ndarray:
    """A zeroed lane block (N_WORK · W_STRIDE,)."""
    return np.zeros(N_WORK * L)


@njit(**JIT)
def lane_params(p: np.ndarray) -> np.ndarray:
    """A lane block whose lane 0 holds the parameter row ``p`` (for scalar calls)."""
    w = lane_array()
    for k in range(N_PARAMS):
        w[k * L] = p[k]
    return w
