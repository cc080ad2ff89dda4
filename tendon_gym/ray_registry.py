"""The ids in Ray's registry too, so that RLlib's env runners make them by name.

RLlib's env runners are processes of their own that never import ``tendon_gym``: given
the plain id (``PPOConfig().environment("TendonArm-v2")``) Gymnasium there does not know
it. They do look in Ray Tune's registry first, which the driver shares with them. So when
Ray Tune's registry module is imported in a process that has imported ``tendon_gym`` (in
either order), every id is registered there with a creator that makes the env in the
runner: the single env, or with ``num_envs`` (``gym_env_vectorize_mode`` set to the
vector entry point) the native vector env. Without Ray nothing happens and nothing is
imported.
"""

from __future__ import annotations

import functools
import importlib.abc
import importlib.util
import sys
from typing import Any

_MODULE = "ray.tune.registry"


def make(env_id: str, env_config: Any) -> Any:
    """An env of ``env_id`` for an RLlib env runner: ``env_config`` (its EnvContext) holds
    the env's keyword arguments, and ``num_envs`` when RLlib asks for a vector env."""
    import gymnasium as gym

    import tendon_gym  # noqa: F401  (registers the ids in the runner's process)

    kwargs = dict(env_config)
    n = kwargs.pop("num_envs", None)
    if n is None:
        return gym.make(env_id, **kwargs)
    return gym.make_vec(env_id, num_envs=int(n), vectorization_mode="vector_entry_point",
                        **kwargs)


def register() -> None:
    """Register every id of :data:`tendon_gym.registration.VARIANTS` with Ray Tune, now
    and again at every later ``ray.init`` of this process (Ray Tune's registry keeps
    its entries in the running Ray's store, which goes with ``ray.shutdown``)."""
    from ray.tune.registry import register_env

    from tendon_gym.registration import VARIANTS

    for env_id in VARIANTS:
        register_env(env_id, functools.partial(make, env_id))
    try:  # the hook Ray Tune's registry itself uses to flush on init
        from ray._private import worker

        if _register_again not in worker._post_init_hooks:
            worker._post_init_hooks.insert(0, _register_again)
    except (ImportError, AttributeError):  # another Ray: registered for this session
        pass


def _register_again() -> None:
    register()


class _AfterImport(importlib.abc.MetaPathFinder):
    """Runs :func:`register` once Ray Tune's registry module has been imported."""

    def find_spec(self, name: str, path: Any, target: Any = None) -> Any:
        if name != _MODULE:
            return None
        sys.meta_path.remove(self)  # find the real spec, once
        try:
            spec = importlib.util.find_spec(name)
        finally:
            sys.meta_path.insert(0, self)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        run = loader.exec_module

        def exec_module(module: Any) -> None:
            run(module)
            if self in sys.meta_path:
                sys.meta_path.remove(self)
            register()

        loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


def install() -> None:
    """Register now if Ray Tune's registry is loaded, else as soon as it is."""
    if _MODULE in sys.modules:
        register()
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport())
