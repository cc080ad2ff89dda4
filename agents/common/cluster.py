"""Ray for the tools: connecting (here or to a cluster), waiting on tasks with a bar, and
a ``map`` over Ray tasks (the comparisons of ``evaluate.py --ray``).

``address``: ``None`` or ``"local"`` starts a Ray on this machine (one worker per core
unless ``cpus`` says otherwise); ``"auto"`` joins the Ray already running here; any other
value is a cluster's address (``ray://host:10001``, ``host:6379``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

#: what ``address=None`` means
LOCAL = "local"


def connect(address: str | None = None, cpus: int | None = None) -> Any:
    """``ray.init`` as the module docstring says (once: an
    initialised Ray is used as it is); returns the ``ray`` module."""
    try:
        import ray
    except ImportError:  # pragma: no cover - the message is the point
        raise ImportError("scale-out needs Ray: pip install 'tendon-gym[ray]'") from None
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": True,
                                  "configure_logging": False}
        if address in (None, LOCAL):
            kwargs["num_cpus"] = cpus or os.cpu_count() or 1
        else:
            kwargs["address"] = address
        ray.init(**kwargs)
    return ray


def wait_all(ray: Any, refs: list[Any], what: Callable[[int], str], progress: bool
              ) -> list[Any]:
    """``ray.get`` of every ref, in order, with a bar (or a line per result) as they end."""
    from tendon_gym.agents.common.progress import _bar

    bar = _bar(len(refs), progress)
    index = {r: i for i, r in enumerate(refs)}
    results: list[Any] = [None] * len(refs)
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for r in done:
            results[index[r]] = ray.get(r)
            bar.update(1, what(index[r]))
    bar.close()
    return results


def ray_mapper(address: str | None = None, progress: bool = True) -> Callable[..., list[Any]]:
    """A ``map(fn, items)`` that runs ``fn(*item)`` as one Ray task per item (one CPU
    each) and returns the results in order: what ``evaluate.py --ray`` hands
    :func:`tendon_gym.agents.evaluation.compare.run_all`."""
    ray = connect(address)

    def run(fn: Callable[..., Any], items: list[tuple[Any, ...]],
            what: Callable[[int], str]) -> list[Any]:
        task = ray.remote(num_cpus=1, max_retries=2)(fn)
        refs = [task.remote(*item) for item in items]
        return wait_all(ray, refs, what, progress)

    return run
