"""A tiny counter-free generator (SplitMix64) usable inside the compiled kernels.

Every env owns one uint64 state, seeded from its Gymnasium ``np_random`` at reset, so all
randomness still flows from ``reset(seed=...)`` while the batch path needs no Python-level
generator calls. SplitMix64 passes BigCrush and is what NumPy uses to seed its own
generators. Normal deviates come from Marsaglia and Tsang's ziggurat in Doornik's
formulation (ZIGNOR, 128 layers; Doornik 2005, "An Improved Ziggurat Method to Generate
Normal Random Samples"): one 64-bit draw and a multiply 99 % of the time (its low 7 bits
pick the layer, its top 53 bits the abscissa), exact rejection otherwise.

Episode seeds come from each env's Gymnasium generator (PCG64) through :func:`seed_from`,
always in Python and through NumPy's public interface; the vector env's in-kernel
autoreset takes seeds drawn ahead (``KernelBatch.enable_autoreset``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from tendon_gym.core.jit import JIT
from tendon_gym.core.layout import W_STRIDE

L = W_STRIDE  # row length of a lane block: entry [row * L + e] is lane e's value

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53


@njit(**JIT)
def _mix(s: np.uint64) -> np.uint64:
    """SplitMix64's output function of the advanced state ``s``."""
    z = (s ^ (s >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(**JIT, inline="always")
def next_u64(rng: np.ndarray, b: int) -> np.uint64:
    """Advance generator ``b`` of the array and return 64 random bits."""
    s = rng[b] + _GOLDEN
    rng[b] = s
    return _mix(s)


@njit(**JIT, inline="always")
def uniform(rng: np.ndarray, b: int) -> float:
    """A float in [0, 1)."""
    return float(next_u64(rng, b) >> _S11) * _INV53


_ZIG_R = 3.442619855899  # start of the tail
_ZIG_V = 9.91256303526217e-3  # area of each layer
_INV52 = 1.0 / 4503599627370496.0  # 2**-52
_LOW7 = np.uint64(127)


def _ziggurat_tables(c: int = 128) -> tuple[np.ndarray, np.ndarray]:
    """Layer edges X[0..c] and accept ratios X[i+1]/X[i] of the 128-layer ziggurat."""
    x = np.zeros(c + 1)
    f = math.exp(-0.5 * _ZIG_R * _ZIG_R)
    x[0] = _ZIG_V / f
    x[1] = _ZIG_R
    for i in range(2, c):
        x[i] = math.sqrt(-2.0 * math.log(_ZIG_V / x[i - 1] + f))
        f = math.exp(-0.5 * x[i] * x[i])
    return x, x[1:] / x[:-1]


_ZIG_X, _ZIG_RATIO = _ziggurat_tables()


@njit(**JIT)
def _zig_fast(bits: np.uint64) -> tuple[float, int, float, bool]:
    """The ziggurat's fast path for 64 random bits: (x, layer, abscissa fraction,
    accepted)."""
    i = np.int64(bits & _LOW7)
    u = float(bits >> _S11) * _INV52 - 1.0  # [-1, 1)
    return u * _ZIG_X[i], i, u, abs(u) < _ZIG_RATIO[i]


@njit(**JIT)
def _normal_slow(rng: np.ndarray, b: int, i: int, u: float) -> float:
    """The ziggurat's rejection step for layer ``i`` at abscissa fraction ``u``, and the
    fresh draws after a rejection."""
    while True:
        if i == 0:  # tail beyond R, by Marsaglia's exponential rejection
            while True:
                x = math.log(1.0 - uniform(rng, b)) / _ZIG_R
                y = math.log(1.0 - uniform(rng, b))
                if -2.0 * y >= x * x:
                    return x - _ZIG_R if u < 0.0 else _ZIG_R - x
        x = u * _ZIG_X[i]
        f0 = math.exp(-0.5 * (_ZIG_X[i] * _ZIG_X[i] - x * x))
        f1 = math.exp(-0.5 * (_ZIG_X[i + 1] * _ZIG_X[i + 1] - x * x))
        if f1 + uniform(rng, b) * (f0 - f1) < 1.0:
            return x
        x, i, u, ok = _zig_fast(next_u64(rng, b))
        if ok:
            return x


@njit(**JIT, inline="always")
def normal(rng: np.ndarray, b: int) -> float:
    """A standard normal deviate (ziggurat)."""
    x, i, u, ok = _zig_fast(next_u64(rng, b))
    if ok:
        return x
    return _normal_slow(rng, b, i, u)


@njit(**JIT)
def normal_lanes(w: np.ndarray, rng: np.ndarray, lo: int, m: int, out: int, scale: int,
                 scratch: int) -> None:
    """Row ``out`` of lane block ``w`` ← row ``scale`` × N(0, 1) for lanes 0 … m−1 with
    generators lo … lo+m−1 (0 and no draw where the scale is 0): the same numbers as
    :func:`normal` env by env, its fast path run over all lanes at once (SIMD) and the
    ≈ 1 % rejections redone one by one (their layer and abscissa recomputed from the
    advanced state). Row ``scratch`` marks the rejected lanes."""
    g = rng[lo:lo + m]  # a view: its index is provably ≥ 0, so the loop vectorises
    for e in range(m):
        sc = w[scale * L + e]
        s0 = g[e]
        s = s0 + _GOLDEN
        x, _, _, ok = _zig_fast(_mix(s))
        draw = sc > 0.0
        g[e] = s if draw else s0
        w[out * L + e] = sc * x if draw else 0.0
        w[scratch * L + e] = 0.0 if (ok | ~draw) else 1.0
    for e in range(m):
        if w[scratch * L + e] != 0.0:
            _, i, u, _ = _zig_fast(_mix(g[e]))
            w[out * L + e] = w[scale * L + e] * _normal_slow(g, e, i, u)


_SEED_SPAN = 2**63 - 1
_LOW64 = 2**64 - 1
_LEMIRE_THRESHOLD = (2**64 - _SEED_SPAN) % _SEED_SPAN


def seed_from(np_random: np.random.Generator, count: bool = False) -> Any:
    """Draw a kernel seed from a Gymnasium ``np_random`` generator: the value (and the
    generator state after it) of ``np_random.integers(0, 2**63 - 1, dtype=np.int64)``,
    computed as NumPy does (Lemire's multiply-and-reject on one raw 64-bit draw) at a
    third of the cost of the call; a test holds it to ``integers``. With ``count``:
    (seed, raw draws taken), the draws almost always 1."""
    bits = np_random.bit_generator
    x = bits.random_raw() * _SEED_SPAN
    k = 1
    while (x & _LOW64) < _LEMIRE_THRESHOLD:  # (2 in 2**64: essentially never)
        x = bits.random_raw() * _SEED_SPAN
        k += 1
    return (x >> 64, k) if count else x >> 64
