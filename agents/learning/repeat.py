"""Action repeat: a learned policy that decides every ``k`` control periods.

The env and everything below the policy keep running at 500 Hz: the paper's controller
under a residual, the action low-pass (:mod:`tendon_gym.agents.learning.lowpass`), the
amplifiers. Only the network is asked for a new output every ``k`` periods (config key
``action_repeat``), as legged-robot policies run at 50 Hz over a 1 kHz joint loop. Each
of the network's decisions then stands for k periods of experience, so a training run
needs k times fewer samples (and gradient steps) per second of simulated time; the
low-pass turns the held output into a smooth voltage. The discount of a recipe with a
repeat is per decision (γ = 0.98 at k = 5 is a 0.1 s half-life, as γ = 0.996 at k = 1).

:class:`ActionRepeatVecEnv` does this inside training (the agent sees the sum of the k
rewards and the observation after them); :class:`RepeatPolicy` around a trained model.
An env whose episode ends inside a repeat is reported done at the end of it with the
rewards up to its end and its final observation; the remaining periods of the repeat
step its next episode with the same output (their rewards are not the agent's). Episode
lengths that are multiples of k (every registered task's) end exactly at a repeat's end.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper


def check_repeat(k: Any) -> int:
    """A valid ``action_repeat`` (an integer ≥ 1), else ``ValueError``."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"config key 'action_repeat' must be an integer >= 1, got {k!r}")
    return int(k)


class ActionRepeatVecEnv(VecEnvWrapper):
    """Each agent action is applied for ``k`` steps of the wrapped VecEnv; the agent gets
    the summed reward (see the module docstring for episodes that end inside)."""

    def __init__(self, venv: VecEnv, k: int) -> None:
        super().__init__(venv)
        self.k = check_repeat(k)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> Any:
        n = self.num_envs
        total = np.zeros(n, dtype=np.float32)
        done = np.zeros(n, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(n)]
        obs = None
        for _ in range(self.k):
            self.venv.step_async(self._actions)
            obs, rew, dones, step_infos = self.venv.step_wait()
            total += np.where(done, 0.0, rew).astype(np.float32)
            for i in np.flatnonzero(dones & ~done):
                infos[i] = step_infos[i]
            done |= dones
        return obs, total, done, infos


class RepeatPolicy:
    """Evaluation: ``policy`` is asked every ``k`` steps (and at each episode start); in
    between its last action is returned again, per row."""

    def __init__(self, policy: Any, k: int) -> None:
        self.policy = policy
        self.k = check_repeat(k)
        self._age: np.ndarray | None = None
        self._last: np.ndarray | None = None

    def reset(self) -> None:
        self._age = None
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation)
        rows = np.atleast_2d(obs)
        n = rows.shape[0]
        if self._age is None or self._age.shape[0] != n:
            self._age = np.zeros(n, dtype=np.int64)
            episode_start = np.ones(n, dtype=bool)
        start = (np.zeros(n, dtype=bool) if episode_start is None
                 else np.asarray(episode_start, dtype=bool).reshape(n))
        self._age[start] = 0
        ask = self._age % self.k == 0
        if ask.all() or self._last is None:
            a, _ = self.policy.predict(rows, episode_start=start, deterministic=deterministic)
            self._last = np.array(a, dtype=np.float32).reshape(n, -1)
        elif ask.any():  # rows out of step (an episode restarted mid-repeat): ask all, keep
            a, _ = self.policy.predict(rows, episode_start=start, deterministic=deterministic)
            self._last[ask] = np.asarray(a, dtype=np.float32).reshape(n, -1)[ask]
        self._age += 1
        out = self._last.copy()
        return (out[0] if obs.ndim == 1 else out), None
