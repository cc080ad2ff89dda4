"""A first-order low-pass on a policy's output: part of the learned controller.

A network's mean action reacts to every bit of sensor noise, and Gaussian exploration at
500 Hz is white; through the amplifiers both become voltage chatter that the tendons
turn into tension fluctuation. The learned controllers therefore end in a discrete
first-order low-pass, as a hand-designed digital controller would::

    y_t = y_{t−1} + α (u_t − y_{t−1}),   α = 1 − exp(−2π f_c dt)

(u the network's output, y what is applied; f_c the cutoff in Hz, dt = 2 ms); with an
``offset`` (``action_offset: hold``: the constant command that holds the pretension at
rest, 0.15 of full voltage by default) the applied action is offset + y, so that a
network output of 0 holds the tendons taut instead of letting them go slack. The env
still receives a voltage every control period (500 Hz); the filter only decides how fast
the policy may change it. Its state y is the last applied action (the observation's
entries 10-11) for a direct policy, or the last residual (starting at 0) for a residual
policy. :class:`LowPassVecEnv` runs the filter inside training (the agent sees the env
through it) and :class:`LowPassPolicy` does the same around a trained model; both use
:class:`LowPass`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from tendon_gym.core.layout import O_AE, O_AF


def lowpass_alpha(cutoff_hz: float, dt: float) -> float:
    """Filter gain α of a first-order low-pass at ``cutoff_hz`` (Hz) sampled every ``dt`` s."""
    if not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
        raise ValueError(f"action_filter.cutoff_hz must be a positive number, got {cutoff_hz!r}")
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)


def filter_settings(config: dict[str, Any], residual: bool) -> tuple[float | None, bool]:
    """(cutoff in Hz or None, whether the holding offset applies) of a run config: the
    offset only ever applies to a direct (non-residual) policy."""
    filt = config.get("action_filter")
    cutoff = None if not filt else float(filt["cutoff_hz"])
    return cutoff, config.get("action_offset") == "hold" and not residual


class LowPass:
    """The filter state of ``n`` rows: ``y ← y + α (u − y)``; output offset + y, both
    clipped to [-1, 1]."""

    def __init__(self, alpha: float, n: int = 1, offset: float = 0.0) -> None:
        self.alpha = float(alpha)
        self.offset = np.float32(offset)
        self.y = np.zeros((n, 2), dtype=np.float32)

    def start(self, rows: Any, obs: np.ndarray, residual: bool) -> None:
        """Episode start of ``rows``: y = 0 for a residual policy, else the observation's
        held action (minus the offset)."""
        obs = np.atleast_2d(obs)
        self.y[rows] = 0.0 if residual else obs[:, [O_AF, O_AE]] - self.offset

    def __call__(self, u: np.ndarray) -> np.ndarray:
        u = np.clip(np.asarray(u, dtype=np.float32).reshape(self.y.shape), -1.0, 1.0)
        self.y = (self.y + self.alpha * (u - self.y)).astype(np.float32)
        return np.clip(self.offset + self.y, -1.0, 1.0).astype(np.float32)


class LowPassVecEnv(VecEnvWrapper):
    """Training: the agent's actions pass the low-pass before the wrapped VecEnv.

    Wrap below VecNormalize (the filter start reads raw observations) and above the
    residual wrapper if any (then the residual is filtered, the baseline is not).
    """

    def __init__(self, venv: VecEnv, cutoff_hz: float, dt: float, residual: bool,
                 offset: float = 0.0) -> None:
        super().__init__(venv)
        self.residual = residual
        self.filter = LowPass(lowpass_alpha(cutoff_hz, dt), venv.num_envs, offset)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.filter.start(slice(None), obs, self.residual)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(self.filter(actions))

    def step_wait(self) -> Any:
        obs, rew, dones, infos = self.venv.step_wait()
        if dones.any():
            self.filter.start(dones, obs[dones], self.residual)
        return obs, rew, dones, infos


class LowPassPolicy:
    """Evaluation: a trained model's output through the same low-pass."""

    def __init__(self, policy: Any, alpha: float, residual: bool, offset: float = 0.0) -> None:
        self.policy = policy
        self.alpha = float(alpha)
        self.residual = residual
        self.offset = float(offset)
        self.filter: LowPass | None = None

    def reset(self) -> None:
        self.filter = None
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation)
        rows = np.atleast_2d(obs)
        if self.filter is None or self.filter.y.shape[0] != rows.shape[0]:
            self.filter = LowPass(self.alpha, rows.shape[0], self.offset)
            episode_start = np.ones(rows.shape[0], dtype=bool)
        if episode_start is not None:
            start = np.asarray(episode_start, dtype=bool).reshape(rows.shape[0])
            if start.any():
                self.filter.start(start, rows[start], self.residual)
        u, _ = self.policy.predict(obs, episode_start=episode_start,
                                   deterministic=deterministic)
        y = self.filter(u)
        return (y[0] if obs.ndim == 1 else y), None
