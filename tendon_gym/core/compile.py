"""Compiling the simulator ahead, and saying so when it happens on first use.

The kernels are compiled by numba for this machine's CPU the first time they run after
an install or an update, and cached on disk next to the sources (or in numba's user
cache where the package folder is read-only); later processes load them in about a
second. The first compile takes about a minute on two cores (:data:`ESTIMATE`), so the
first env made in a process checks the cache and, when it is cold, says what it is doing
and compiles every kernel at once (the parallel kernel included, which would otherwise
stall a later step):

    tendon-gym: compiling the simulator for this machine (first use after an install or
    an update; about 1-2 min on 2 cores, cached for next time) ...

``python -m tendon_gym.core.compile`` (or the ``tendon-gym-compile`` command) does it ahead,
for example right after ``pip install``. A wheel cannot carry the cache: numba's cached
code is specific to the CPU and the numba version it was compiled with, and pip runs no
code at install time.
"""

from __future__ import annotations

import sys
import time
from typing import Any

#: how long a cold compile takes (measured: see docs/speed.md)
ESTIMATE = "about 1-2 min on 2 cores"
_done = False  # this process has checked (and if need be compiled) the kernels


def _entry_points() -> list[Any]:
    """The compiled functions the envs call from Python (the others are compiled into
    them)."""
    from tendon_gym.core import kernel

    return [kernel.step_batch, kernel.step_batch_parallel, kernel.reset_rows,
            kernel.finite_actions]


def is_cached() -> bool:
    """Whether every entry point has compiled code in numba's on-disk cache for these
    sources (an index written for other sources does not count:
    :mod:`tendon_gym.core.jit`)."""
    try:
        return all(d._cache._cache_file._load_index() for d in _entry_points())
    except (AttributeError, OSError, EOFError):  # another numba's layout: compile once
        return False


def warm_up() -> None:
    """Run every kernel once, as the envs call them: a batch of one, batches of two lane
    blocks serial and on every core (with the next-step autoreset in the kernel and
    without), and a batch whose plant is drawn per episode."""
    import numpy as np

    from tendon_gym.core.batch import KernelBatch
    from tendon_gym.core.config import EnvConfig
    from tendon_gym.core.layout import N_AUX_STEP, W_LANES
    from tendon_gym.core.randomization import EpisodeVariation, parse_ranges

    cfg = EnvConfig()
    gens = [np.random.default_rng(i) for i in range(2 * W_LANES)]
    single = KernelBatch([cfg], 3, EpisodeVariation())
    single.reset_rows(np.zeros(1, dtype=np.int64), gens[:1])
    single.step()
    n = 2 * W_LANES
    rows = np.arange(n, dtype=np.int64)
    for threads, fused, ranges in ((1, True, None), (2, True, None), (1, False, None),
                                   (1, False, {"motor.inertia": (0.9, 1.1)})):
        batch = KernelBatch([cfg] * n, 3, EpisodeVariation(parse_ranges(ranges)),
                            N_AUX_STEP, threads)
        batch.max_steps = np.full(n, 3.0)
        if fused:
            batch.enable_autoreset(gens)
        batch.reset_rows(rows, gens)
        for _ in range(4):
            batch.step(fresh=True)


def ensure_compiled() -> None:
    """Once per process: if the kernels are not in the cache, say so and compile them
    all now (:func:`warm_up`)."""
    global _done
    if _done:
        return
    _done = True
    if is_cached():
        return
    print(f"tendon-gym: compiling the simulator for this machine (first use after an "
          f"install or an update; {ESTIMATE}, cached for next time) ...", file=sys.stderr,
          flush=True)
    t0 = time.perf_counter()
    warm_up()
    print(f"tendon-gym: compiled in {time.perf_counter() - t0:.0f} s", file=sys.stderr,
          flush=True)


def main(argv: list[str] | None = None) -> int:
    """``python -m tendon_gym.core.compile``: compile (or load) every kernel now."""
    import argparse

    argparse.ArgumentParser(prog="tendon-gym-compile", description=__doc__.split("\n\n")[0]
                            ).parse_args(argv)
    import tendon_gym.core.compile as this  # this module also when run as __main__

    this._done = True  # no second announcement from the envs warm_up makes
    cached = is_cached()
    t0 = time.perf_counter()
    print("compiling the simulator for this machine ..." if not cached else
          "the simulator is compiled for this machine already; loading it", flush=True)
    warm_up()
    print(f"done in {time.perf_counter() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
