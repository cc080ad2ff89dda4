"""The kernels' random numbers: SplitMix64 uniforms and ziggurat normals."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from scipy import stats

from tendon_gym.core.rng import normal, uniform

pytestmark = pytest.mark.fast  # make check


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
    from tendon_gym.core.rng import seed_from

    for s in (0, 1, 12345):
        a, b = np.random.default_rng(s), np.random.default_rng(s)
        for _ in range(20_000):
            assert seed_from(a) == int(b.integers(0, 2**63 - 1, dtype=np.int64))
        assert a.random() == b.random()


def test_autoreset_seeds_are_drawn_ahead_in_order_from_each_envs_generator():
    """The in-kernel autoreset takes seeds drawn ahead in Python: env i's k-th episode
    seed is the k-th seed_from draw of its generator (so it matches a single env seeded
    the same), and a snapshot records the generator state before the draw ahead."""
    from tendon_gym.core.rng import seed_from
    from tendon_gym.vector import TendonArmVectorEnv

    venv = TendonArmVectorEnv(num_envs=2, task="step", max_episode_steps=3)
    venv.reset(seed=11)
    ref = [np.random.default_rng(11), np.random.default_rng(12)]
    expect = [[seed_from(g) for _ in range(4)] for g in ref]
    batch = venv._batch
    taken = [[], []]
    for _ in range(12):  # episodes of 3 steps, restarted in the 4th
        for i in range(2):
            if batch.pending[i]:
                taken[i].append(int(batch.next_seed[i]))
        venv.step(np.zeros((2, 2)))
    assert [t[:3] for t in taken] == [e[1:4] for e in expect]
    g = np.random.default_rng(12)
    for _ in range(4):
        seed_from(g)  # the reset's draw and the three autoresets
    assert (venv.get_state().generator[1] == np.array(
        [int(x) for x in _pcg_words(g)], dtype=np.uint64)).all()


def _pcg_words(g: np.random.Generator) -> list[int]:
    st = g.bit_generator.state
    s, inc = st["state"]["state"], st["state"]["inc"]
    m = 2**64 - 1
    return [s >> 64, s & m, inc >> 64, inc & m, st["has_uint32"], st["uinteger"]]


def test_lane_normals_are_the_scalar_normals():
    """normal_lanes (SIMD fast path + one-by-one rejections) draws exactly the numbers
    and leaves exactly the generator states that normal() gives env by env, lanes with a
    zero scale drawing nothing."""
    from tendon_gym.core.layout import N_WORK, W_NPOT, W_STRIDE, W_ZIG, P
    from tendon_gym.core.rng import normal_lanes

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
