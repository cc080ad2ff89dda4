"""Loading what earlier versions saved: the module paths that moved.

SB3 model files and checkpoints pickle some objects by reference to the class that made
them (a smooth run's rollout buffer, the training env stack's wrappers in a checkpoint's
``latest_state.pkl``). Runs saved before the agents' modules moved into their rooms
name the old modules; :func:`find_class` reads them at the new ones, and
:func:`load_model` loads an SB3 model file through it. Nothing re-exports the old
paths: only loading knows them.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

#: old module -> the module it lives in now
MOVED = {
    **{f"tendon_gym.agents.{m}": f"tendon_gym.agents.learning.{m}"
       for m in ("residual", "repeat", "features", "lowpass", "shaping", "smoothness",
                 "sb3_vec", "resume", "optimize", "ship", "policies", "training")},
    "tendon_gym.agents.train_cli": "tendon_gym.agents.learning.cli",
    **{f"tendon_gym.agents.{m}": f"tendon_gym.agents.controllers.{m}"
       for m in ("baseline", "lqr", "mpc")},
    **{f"tendon_gym.agents.{m}": f"tendon_gym.agents.common.{m}"
       for m in ("rollout", "outdir", "io")},
    "tendon_gym.agents.compare": "tendon_gym.agents.evaluation.compare",
    "tendon_gym.agents.evaluate_cli": "tendon_gym.agents.evaluation.cli",
    "tendon_gym.agents.paper": "tendon_gym.agents.evaluation.paper",
    **{f"tendon_gym.{m}": f"tendon_gym.core.{m}"
       for m in ("simd_math", "params", "layout", "geometry", "dynamics", "sensors",
                 "tasks", "reward", "rng", "disturbance", "kernel", "batch",
                 "randomization", "snapshot", "compile")},
}
#: classes that moved to another module when theirs was split: (module now, name) -> module
SPLIT = {("tendon_gym.core.params", "EnvConfig"): "tendon_gym.core.config"}


def where(module: str, name: str) -> str:
    """The module that holds ``module.name`` now."""
    module = MOVED.get(module, module)
    return SPLIT.get((module, name), module)


class Unpickler(pickle.Unpickler):
    """A pickle reader that finds classes of earlier versions at their new modules."""

    def find_class(self, module: str, name: str) -> Any:
        return super().find_class(where(module, name), name)


def loads(data: bytes) -> Any:
    """``pickle.loads`` through :class:`Unpickler`."""
    return Unpickler(io.BytesIO(data)).load()


def _moved_objects(path: Path) -> dict[str, Any]:
    """The objects of an SB3 model file's ``data`` that name a moved module, read at
    their new modules (SB3's ``custom_objects``)."""
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data").decode())
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}  # not ours to judge: SB3's own load says what is wrong
    out = {}
    for key, value in data.items():
        if isinstance(value, dict) and ":serialized:" in value:
            raw = base64.b64decode(value[":serialized:"])
            if any(old.encode() in raw for old in MOVED):
                out[key] = loads(raw)
    return out


def load_model(cls: Any, path: Path | str, **kwargs: Any) -> Any:
    """``cls.load(path, **kwargs)`` for a model file of this or an earlier version."""
    custom = {**_moved_objects(Path(path)), **(kwargs.pop("custom_objects", None) or {})}
    return cls.load(path, custom_objects=custom or None, **kwargs)
