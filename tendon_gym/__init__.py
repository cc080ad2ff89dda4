"""tendon-gym: Gymnasium environments of an antagonistic tendon-driven one-link manipulator.

Importing the package registers the environments::

    import gymnasium as gym
    import tendon_gym  # noqa: F401
    env = gym.make("TendonArm-v1")
"""

from tendon_gym.core.jit import configure_compiler

configure_compiler()

from tendon_gym.core.config import EnvConfig  # noqa: E402
from tendon_gym.core.params import (  # noqa: E402
    LinkParams,
    MotorParams,
    RewardParams,
    SensorParams,
    SimParams,
    TaskParams,
    TendonParams,
)
from tendon_gym.registration import register_envs  # noqa: E402

__all__ = [
    "EnvConfig",
    "LinkParams",
    "MotorParams",
    "RewardParams",
    "SensorParams",
    "SimParams",
    "TaskParams",
    "TendonParams",
    "register_envs",
]
__version__ = "0.2.0"

register_envs()

from tendon_gym import ray_registry as _ray_registry  # noqa: E402

_ray_registry.install()  # RLlib's env runners find the ids by name (no import of Ray)
