"""Torch's threads in a run's gradient steps (config key ``update_threads``).

Collection and evaluation run the policy on a batch of observations between env steps:
there torch's second thread costs more than it saves, and its threads must not spin
against the env's kernel (the run's ``threads``, default 1). The update is torch alone on
large minibatches: with minibatches of 4096 a second thread makes PPO's update 1.3-1.6x
faster on two cores (``benchmarks/learner_speed.py``). :func:`updating` switches to the
update's threads for its duration and back.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


def check_update_threads(n: object) -> int | None:
    """A valid ``update_threads`` (null or an integer ≥ 1), else ``ValueError``."""
    if n is None:
        return None
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"config key 'update_threads' must be null or an integer >= 1, "
                         f"got {n!r}")
    return n


@contextmanager
def updating(n: int | None) -> Iterator[None]:
    """Torch on ``n`` threads inside (None: as it is), the threads before after."""
    import torch

    before = torch.get_num_threads()
    if n is not None and n != before:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)
