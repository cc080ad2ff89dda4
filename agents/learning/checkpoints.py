"""A run's files on disk: the model with its normalisation, and checkpoints staged
and committed whole (a killed process leaves the last one intact)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from tendon_gym.agents.common.io import (
    atomic_save_model,
    atomic_save_pickle,
)

import tendon_gym  # noqa: F401  (registers the envs)


def save_run(model: Any, venv: VecEnv, path: Path) -> None:
    """Model zip and its VecNormalize statistics (``<stem>_vecnormalize.pkl``), atomically."""
    atomic_save_model(model, path)
    if isinstance(venv, VecNormalize):
        # VecNormalize pickles without its wrapped env (its __getstate__ drops it)
        atomic_save_pickle(venv, path.with_name(path.stem + "_vecnormalize.pkl"))


#: an off-policy run's replay buffer, saved in checkpoints/ beside latest.zip
REPLAY_BUFFER = "latest_replay_buffer.pkl"


#: where a checkpoint's files are written before they replace the last one's; the marker
#: written once they all are
STAGING, COMMITTED = ".staging", "COMMITTED"


def settle_checkpoint(out: Path) -> None:
    """Finish or undo a checkpoint that a killed process left half written: the staged
    files replace the last checkpoint's if all of them were written (the marker is
    there), else they are dropped. The last checkpoint is then whole, old or new."""
    from tendon_gym.agents.common.outdir import settle_staged

    ckpt = Path(out) / "checkpoints"
    settle_staged(out, ckpt / STAGING, ckpt, COMMITTED)


def checkpoint_decisions(out: Path) -> int | None:
    """Decisions of the run's last checkpoint, or None if it has none."""
    settle_checkpoint(out)
    p = Path(out) / "checkpoints" / "latest.json"
    if not p.exists():
        return None
    d = json.loads(p.read_text())
    return int(d.get("decisions", d.get("timesteps", 0)))


#: the generators' and the env stack's state in checkpoints/ (:mod:`.resume`)
RUN_STATE = "latest_state.pkl"
