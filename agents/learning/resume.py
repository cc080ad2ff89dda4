"""What a bit-for-bit resume needs beyond SB3's model zip.

SB3's ``model.save`` keeps the network, the optimiser, the step counters and the last
observation, and ``load`` reseeds the global generators from the run's seed. A resumed
run is the run it continues only if everything else that decides the next sample is
restored too:

- the global generators SB3 samples from (torch: actions; NumPy: minibatch order and
  SAC's replay sampling; Python's ``random``) and the action space's generator (SAC's
  random actions before ``learning_starts``);
- every layer of the training env stack (:func:`tendon_gym.agents.learning.envs.make_train_env`):
  each wrapper's own attributes (the residual's base controller and its integrators, the
  action low-pass, the features' integral, VecNormalize's statistics and running
  returns, VecMonitor's episode sums) and the native vector env's snapshot
  (:mod:`tendon_gym.core.snapshot`: plants, sensors, task schedules, generators, step counts).

:func:`capture` takes all of it, :func:`restore` puts it back into a freshly built model
and env stack of the same run. Taken at the start of a rollout (between SB3's update and
the next collection), the continuation is then bit-identical to an uninterrupted run
(tests/test_training.py).
"""

from __future__ import annotations

import io
import pickle
import random
from typing import Any

import numpy as np
from tendon_gym.agents.learning.saved import Unpickler, loads

#: wrapper attributes that are rebuilt, not restored: the wrapped env, and SB3's table of
#: the wrapper class's members
_REBUILT = ("venv", "class_attributes")
#: attributes of the native vector env beyond its kernel batch's snapshot
_NATIVE = ("_done", "_n_done", "episode_values")


def _layers(venv: Any) -> list[Any]:
    """The SB3 wrapper chain from the outside in, ending with the native env's adapter."""
    out = [venv]
    while hasattr(out[-1], "venv") and not _is_native(out[-1].venv):
        out.append(out[-1].venv)
    return out


def _is_native(env: Any) -> bool:
    from tendon_gym.vector import TendonArmVectorEnv

    return isinstance(env, TendonArmVectorEnv)


class _Pickler(pickle.Pickler):
    """Pickles layer attributes, with references to the layers themselves, the native env
    and its kernel batch written as names (they are rebuilt, not copied)."""

    def __init__(self, fh: Any, refs: dict[int, str]) -> None:
        super().__init__(fh, protocol=pickle.HIGHEST_PROTOCOL)
        self.refs = refs

    def persistent_id(self, obj: Any) -> str | None:
        return self.refs.get(id(obj))


class _Unpickler(Unpickler):
    def __init__(self, fh: Any, objs: dict[str, Any]) -> None:
        super().__init__(fh)
        self.objs = objs

    def persistent_load(self, pid: str) -> Any:
        return self.objs[pid]


def _named(venv: Any) -> dict[str, Any]:
    layers = _layers(venv)
    native = layers[-1].venv
    named = {f"layer{i}": layer for i, layer in enumerate(layers)}
    named.update(native=native, batch=native._batch)
    return named


def capture(model: Any, venv: Any) -> dict[str, Any]:
    """The generators' and the env stack's state (picklable) of a run in progress."""
    import torch

    named = _named(venv)
    layers = [v for k, v in named.items() if k.startswith("layer")]
    native = named["native"]
    buf = io.BytesIO()
    _Pickler(buf, {id(v): k for k, v in named.items()}).dump(
        [{k: v for k, v in vars(layer).items() if k not in _REBUILT} for layer in layers])
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),  # noqa: NPY002 - the generator SB3 draws from
        "random": random.getstate(),
        "action_space": model.action_space.np_random.bit_generator.state,
        "layers": buf.getvalue(),
        "snapshot": native.get_state(),
        "native": {k: pickle.dumps(getattr(native, k)) for k in _NATIVE},
        "native_generator": native._np_random.bit_generator.state
        if native._np_random is not None else None,
    }


def restore(model: Any, venv: Any, state: dict[str, Any]) -> None:
    """Put :func:`capture`'s state back into ``model`` and ``venv`` (built afresh for the
    same run)."""
    import torch

    named = _named(venv)
    layers = [v for k, v in named.items() if k.startswith("layer")]
    native = named["native"]
    saved = _Unpickler(io.BytesIO(state["layers"]), named).load()
    if len(saved) != len(layers):
        raise ValueError(f"the checkpoint's env has {len(saved)} wrapper layers, this run's "
                         f"{len(layers)}: resume with the config the run started with")
    for layer, attrs in zip(layers, saved, strict=True):
        vars(layer).update(attrs)
    native.set_state(state["snapshot"])
    for k in _NATIVE:
        setattr(native, k, loads(state["native"][k]))
    if state["native_generator"] is not None:
        native._np_random = np.random.Generator(np.random.PCG64())
        native._np_random.bit_generator.state = state["native_generator"]
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])  # noqa: NPY002 - the generator SB3 draws from
    random.setstate(state["random"])
    model.action_space.np_random.bit_generator.state = state["action_space"]
