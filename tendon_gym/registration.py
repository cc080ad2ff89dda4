"""Registration of the TendonArm environment ids with Gymnasium."""

from __future__ import annotations

import gymnasium as gym

from tendon_gym.env import DEFAULT_HORIZON

#: id -> task of each registered variant; episode length from DEFAULT_HORIZON.
#: v2 (the default task became ``moves``, references a controller can follow) is the
#: current version; v1's ids stay registered with their trajectories unchanged, so that
#: v1 results reproduce. v1 (the reward redesign) replaced v0: Gymnasium answers
#: ``gym.make("TendonArm-v0")`` with ``DeprecatedEnv``; v0's reward is
#: ``reward=RewardParams.v0()``.
VARIANTS = {
    "TendonArm-v2": "moves",
    "TendonArmStep-v2": "step",
    "TendonArmSine-v2": "sine",
    "TendonArmChirp-v2": "chirp",
    "TendonArm-v1": "random_steps",
    "TendonArmStep-v1": "step",
    "TendonArmSine-v1": "sine",
    "TendonArmChirp-v1": "chirp",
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
            # the id's task is a default: ``task=`` and ``config=`` both take precedence
            kwargs={"default_task": task},
        )
