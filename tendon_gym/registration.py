"""Registration of the TendonArm environment ids with Gymnasium."""

from __future__ import annotations

import gymnasium as gym

from tendon_gym.env import DEFAULT_HORIZON

#: id -> task of each registered variant; episode length from DEFAULT_HORIZON.
VARIANTS = {
    "TendonArm-v0": "random_steps",
    "TendonArmStep-v0": "step",
    "TendonArmSine-v0": "sine",
    "TendonArmChirp-v0": "chirp",
}


def register_envs() -> None:
    """Register every variant (idempotent)."""
    for env_id, task in VARIANTS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="tendon_gym.env:TendonArmEnv",
            vector_entry_point="tendon_gym.vector:TendonArmVectorEnv",
            max_episode_steps=DEFAULT_HORIZON[task],
            kwargs={"task": task},
        )
