"""SB3 ``VecEnv`` adapter over the native :class:`~tendon_gym.vector.TendonArmVectorEnv`.

SB3 resets a finished env inside the same ``step`` and puts its last observation in
``infos[i]["terminal_observation"]`` (with ``"TimeLimit.truncated"``); that is Gymnasium's
``AutoresetMode.SAME_STEP``, which the native vector env implements. All envs still step
in one compiled kernel call; only finished envs get an info entry beyond ``{}``.
Seeding: ``venv.seed(s)`` then ``reset()`` gives env ``i`` the seed ``s + i``, the same as
SB3's ``DummyVecEnv`` of single envs, and the same trajectories.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from tendon_gym.vector import TendonArmVectorEnv


class TendonArmSB3VecEnv(VecEnv):
    """``num_envs`` TendonArm envs as one SB3 VecEnv. ``env_kwargs`` as for ``gym.make``;
    ``num_threads`` as for :class:`~tendon_gym.vector.TendonArmVectorEnv` (None: serial
    or every core, whichever is faster at the moment). ``step_info``: every step's infos
    carry what the single env's do (``cost``, the true quantities, ``slack`` and the
    ``reward_terms``; True, the default), or only the episode ends (False: what SB3
    itself reads, and faster: ``train.py`` uses it)."""

    def __init__(self, num_envs: int, max_episode_steps: int | list[int] | None = None,
                 num_threads: int | None = None, step_info: bool = True,
                 **env_kwargs: Any) -> None:
        env_kwargs["info"] = "full"  # the adapter builds SB3's infos from the full one
        self.venv = TendonArmVectorEnv(num_envs=num_envs, max_episode_steps=max_episode_steps,
                                       autoreset_mode=AutoresetMode.SAME_STEP,
                                       num_threads=num_threads, **env_kwargs)
        self.render_mode = None
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)
        self._actions: np.ndarray | None = None
        self.step_info = bool(step_info)

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        assert self._actions is not None, "step_async first"
        obs, rew, term, trunc, info = self.venv.step(self._actions)
        dones = term | trunc
        infos: list[dict[str, Any]] = (per_env_infos(info["final_info"] if dones.any() else
                                                     info, dones) if self.step_info
                                       else [{} for _ in range(self.num_envs)])
        if dones.any():
            final_obs = info["final_obs"]
            for i in np.flatnonzero(dones):
                infos[i].update({"terminal_observation": final_obs[i],
                                 "TimeLimit.truncated": bool(trunc[i] and not term[i])})
                code = int(info["final_info"]["termination_code"][i])
                if code:
                    infos[i]["termination_code"] = code
        return obs, rew.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        idx = list(self._get_indices(indices))
        if attr_name == "config":
            return [self.venv.configs[i] for i in idx]
        if attr_name == "render_mode":
            return [None for _ in idx]
        value = getattr(self.venv, attr_name)
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        raise NotImplementedError("TendonArmSB3VecEnv has no per-env methods")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


def per_env_infos(info: dict[str, Any], dones: np.ndarray) -> list[dict[str, Any]]:
    """The native vector env's ``info`` (arrays) as one dict per env, with the keys and
    types of the single env's ``info`` (the step's values: a finished env's from its
    last step, not its reset's)."""
    from tendon_gym.core.layout import INFO_COLUMNS, REWARD_TERM_COLUMNS, TERMINATION_REASONS

    n = len(dones)
    cols = {k: np.asarray(info[k]).tolist() for k in INFO_COLUMNS}
    terms = {k: np.asarray(info["reward_terms"][k]).tolist() for k in REWARD_TERM_COLUMNS}
    slack = np.asarray(info["slack"]).tolist()
    codes = np.asarray(info["termination_code"]).tolist()
    out = []
    for i in range(n):
        d = {k: v[i] for k, v in cols.items()}
        d["slack"] = bool(slack[i])
        d["reward_terms"] = {k: v[i] for k, v in terms.items()}
        if codes[i]:
            d["termination_reason"] = TERMINATION_REASONS[int(codes[i])]
        out.append(d)
    return out
