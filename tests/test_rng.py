"""The kernels' random numbers: SplitMix64 uniforms and ziggurat normals."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from scipy import stats

from tendon_gym.rng import normal, uniform


@njit(cache=False)
def _draw(n: int, seed: int, kind: int) -> np.ndarray:
    rng = np.array([np.uint64(seed)])
    out = np.empty(n)
    for k in range(n):
        out[k] = normal(rng, 0) if kind == 0 else uniform(rng, 0)
    return out


def test_normals_are_standard_normal_including_the_tail():
    x = _draw(400_000, 2024, 0)
    assert abs(x.mean()) < 0.01 and abs(x.std() - 1.0) < 0.01
    assert stats.kstest(x, "norm").pvalue > 1e-3
    edges = np.linspace(-4.5, 4.5, 61)
    counts, _ = np.histogram(x, edges)
    expect = np.diff(stats.norm.cdf(edges)) * len(x)
    keep = expect > 20
    assert stats.chisquare(counts[keep], expect[keep] * counts[keep].sum() / expect[keep].sum()
                           ).pvalue > 1e-3
    tail = np.mean(np.abs(x) > 3.442619855899)  # the ziggurat's separate tail branch
    assert abs(tail / (2 * stats.norm.sf(3.442619855899)) - 1.0) < 0.2


def test_uniforms_are_uniform_and_seeded():
    u = _draw(200_000, 7, 1)
    assert u.min() >= 0.0 and u.max() < 1.0
    assert stats.kstest(u, "uniform").pvalue > 1e-3
    assert np.array_equal(u, _draw(200_000, 7, 1))
    assert not np.array_equal(u, _draw(200_000, 8, 1))


def test_seed_from_is_numpys_integers_draw():
    """seed_from replicates Generator.integers(0, 2**63 - 1) (value and stream position),
    so every reset(seed=...) keeps its documented meaning."""
    from tendon_gym.rng import seed_from

    for s in (0, 1, 12345):
        a, b = np.random.default_rng(s), np.random.default_rng(s)
        for _ in range(20_000):
            assert seed_from(a) == int(b.integers(0, 2**63 - 1, dtype=np.int64))
        assert a.random() == b.random()


def test_compiled_seed_draw_is_seed_from():
    """The kernel's autoreset seed (PCG64 drawn through its C function, Lemire in 64-bit
    pieces) equals seed_from: the same values and generator state; the product's pieces
    are exact, rejection cases (low half < 2) included."""
    from tendon_gym.rng import bitgen_addresses, seed_from, seed_from_bitgen, span_product

    for raw in (0, 1, 2, 3, 2**62, 2**63 - 1, 2**63, 2**63 + 1, 2**64 - 1, 0x9E3779B97F4A7C15):
        p = raw * (2**63 - 1)
        assert tuple(int(v) for v in span_product(np.uint64(raw))) == (p >> 64, p % 2**64)
    assert int(span_product(np.uint64(2**63 - 1))[1]) < 2  # a value Lemire rejects
    for s in (0, 7):
        a, b = np.random.default_rng(s), np.random.default_rng(s)
        fn, state = (np.uint64(v) for v in bitgen_addresses(b))
        for _ in range(5_000):
            assert seed_from(a) == int(seed_from_bitgen(fn, state))
        assert a.bit_generator.state == b.bit_generator.state
    with pytest.raises(TypeError, match="PCG64"):
        bitgen_addresses(np.random.Generator(np.random.MT19937(0)))


def test_lane_normals_are_the_scalar_normals():
    """normal_lanes (SIMD fast path + one-by-one rejections) draws exactly the numbers
    and leaves exactly the generator states that normal() gives env by env, lanes with a
    zero scale drawing nothing."""
    from tendon_gym.layout import N_WORK, W_NPOT, W_STRIDE, W_ZIG, P
    from tendon_gym.rng import normal_lanes

    m, lo, scale_row = 50, 7, P["POT_NOISE"]
    w = np.zeros(N_WORK * W_STRIDE)
    scales = np.linspace(0.5, 2.0, m)
    scales[::9] = 0.0
    w[scale_row * W_STRIDE:scale_row * W_STRIDE + m] = scales
    rng_lanes = np.arange(lo + m, dtype=np.uint64) * np.uint64(7919) + np.uint64(3)
    rng_scalar = rng_lanes.copy()
    expect = np.empty(m)
    for _ in range(3000):
        normal_lanes(w, rng_lanes, lo, m, W_NPOT, scale_row, W_ZIG)
        expect[:] = [s * _one(rng_scalar, lo + e) if s > 0 else 0.0
                     for e, s in enumerate(scales)]
        assert np.array_equal(w[W_NPOT * W_STRIDE:W_NPOT * W_STRIDE + m], expect)
    assert np.array_equal(rng_lanes, rng_scalar)


@njit(cache=False)
def _one(rng: np.ndarray, b: int) -> float:
    return normal(rng, b)
