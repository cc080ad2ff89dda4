"""A tiny counter-free generator (SplitMix64) usable inside the compiled kernels.

Every env owns one uint64 state, seeded from its Gymnasium ``np_random`` at reset, so all
randomness still flows from ``reset(seed=...)`` while the batch path needs no Python-level
generator calls. SplitMix64 passes BigCrush and is what NumPy uses to seed its own
generators.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53


@njit(cache=True, inline="always")
def next_u64(rng: np.ndarray, b: int) -> np.uint64:
    """Advance generator ``b`` of the array and return 64 random bits."""
    s = rng[b] + _GOLDEN
    rng[b] = s
    z = (s ^ (s >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True, inline="always")
def uniform(rng: np.ndarray, b: int) -> float:
    """A float in [0, 1)."""
    return float(next_u64(rng, b) >> _S11) * _INV53


@njit(cache=True, inline="always")
def normal(rng: np.ndarray, b: int) -> float:
    """A standard normal deviate (Box-Muller)."""
    u1 = 1.0 - uniform(rng, b)  # (0, 1]
    u2 = uniform(rng, b)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def seed_from(np_random: np.random.Generator) -> np.uint64:
    """Draw a kernel seed from a Gymnasium ``np_random`` generator."""
    return np.uint64(np_random.integers(0, 2**63 - 1, dtype=np.int64))
