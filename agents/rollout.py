"""Running any policy with an SB3-style ``predict`` on a TendonArm env and recording it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Episode:
    """One recorded episode; arrays have one entry per control step (after the step)."""

    t: np.ndarray
    theta: np.ndarray
    reference: np.ndarray
    tension_flexor: np.ndarray
    tension_extensor: np.ndarray
    voltage_flexor: np.ndarray
    voltage_extensor: np.ndarray
    reward: np.ndarray
    slack: np.ndarray
    terminated: bool
    termination_reason: str | None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def ret(self) -> float:
        return float(np.sum(self.reward))


def run_episode(env: Any, policy: Any, seed: int, max_steps: int | None = None,
                deterministic: bool = True) -> Episode:
    """Roll ``policy`` out on ``env`` from ``reset(seed=seed)`` until the episode ends."""
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    state = None
    start = np.ones(1, dtype=bool)
    rec: dict[str, list[float]] = {k: [] for k in (
        "theta", "reference", "tension_flexor", "tension_extensor", "voltage_flexor",
        "voltage_extensor", "reward", "slack")}
    dt = env.unwrapped.dt
    terminated, reason, n = False, None, 0
    while True:
        action, state = policy.predict(obs, state=state, episode_start=start,
                                       deterministic=deterministic)
        start = np.zeros(1, dtype=bool)
        obs, r, terminated, truncated, info = env.step(action)
        n += 1
        rec["theta"].append(info["joint_angle"])
        rec["reference"].append(info["reference"])
        rec["tension_flexor"].append(info["tension_flexor"])
        rec["tension_extensor"].append(info["tension_extensor"])
        rec["voltage_flexor"].append(info["voltage_flexor"])
        rec["voltage_extensor"].append(info["voltage_extensor"])
        rec["reward"].append(r)
        rec["slack"].append(info["slack"])
        if terminated:
            reason = info.get("termination_reason")
        if terminated or truncated or (max_steps is not None and n >= max_steps):
            break
    arrays = {k: np.asarray(v) for k, v in rec.items()}
    return Episode(t=dt * np.arange(1, n + 1), terminated=bool(terminated),
                   termination_reason=reason, **arrays)


class ConstantPolicy:
    """Always the same action (``zero``: both amplifiers off)."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return self.action.copy(), None
        return np.tile(self.action, (obs.shape[0], 1)), None


class RandomPolicy:
    """Uniform random actions in [-1, 1]², from its own seeded generator."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation)
        shape = (2,) if obs.ndim == 1 else (obs.shape[0], 2)
        return self.rng.uniform(-1, 1, size=shape).astype(np.float32), None
