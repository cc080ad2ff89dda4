"""``TendonArmVectorEnv``: a native batched Gymnasium ``VectorEnv`` over the same kernel.

``gym.make_vec("TendonArm-v1", num_envs=N, vectorization_mode="vector_entry_point")``
returns one of these. Every env is a row of the same arrays the single env uses, stepped
by the same compiled :func:`tendon_gym.core.kernel.step_batch`, so env ``i`` seeded with
``seed + i`` reproduces a single ``TendonArmEnv`` reset with ``seed + i`` bit for bit.

Every Gymnasium 1.x autoreset mode is honoured, with the observations, rewards and flags
of Gymnasium's own ``SyncVectorEnv`` of the same env in that mode, bit for bit (tested):
``NEXT_STEP`` (the default): the step after an env terminates or truncates resets it and
returns its first observation with reward 0 and both flags False (the action for that
env is ignored); ``SAME_STEP``: a done env is reset in the same call, its last
observation in ``info["final_obs"]`` / ``info["final_info"]`` (what SB3's adapter
needs); ``DISABLED``: a done env stays done until ``reset(options={"reset_mask": mask})``
resets it (or ``reset()`` all), and stepping it before that is a ``RuntimeError``.

Each env may have its own plant: pass ``configs=[EnvConfig, ...]`` (one per env), and
``randomize=`` / ``action_delay=`` / ``obs_delay=`` draw a new plant and delays per env at
each of its resets (``info["randomized"]`` holds every env's current values).

``num_threads``: from 65 envs on (two lane blocks) the kernel can spread its blocks over
cores. None (default) times both and uses whichever is faster at the moment, serial or
every core (:class:`~tendon_gym.core.batch.ThreadChooser`: alone on 2 cores the parallel
kernel is ≈ 2x faster, next to another busy process it collapses); 1 always runs
serially, k on k threads. Results are bit-identical whatever the setting. Also
``gym.make_vec(..., vectorization_mode="vector_entry_point", num_threads=1)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from tendon_gym.core.batch import KernelBatch
from tendon_gym.core.compile import ensure_compiled
from tendon_gym.core.config import EnvConfig
from tendon_gym.core.layout import (
    A_REWARD,
    F_SLACK,
    INFO_COLUMNS,
    N_AUX_STEP,
    REWARD_TERM_COLUMNS,
    TERMINATION_REASONS,
)
from tendon_gym.core.snapshot import Snapshot
from tendon_gym.env import (
    DEFAULT_HORIZON,
    FLAT_TERMS,
    TendonArmEnv,
    flat_key,
    observation_bounds,
)

#: termination code -> the single env's termination_reason (None for 0), to index with
#: the codes
_REASONS = np.array([TERMINATION_REASONS[k] for k in sorted(TERMINATION_REASONS)],
                    dtype=object)


class TendonArmVectorEnv(VectorEnv):
    """N TendonArm envs stepped together by one compiled kernel call.

    Same observation, action, reward, termination and ``info`` meaning as
    :class:`~tendon_gym.env.TendonArmEnv`, per env; ``info`` values are arrays of length N.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | list[int] | None = None,
        configs: list[EnvConfig] | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        num_threads: int | None = None,
        **env_kwargs: Any,
    ) -> None:
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError("TendonArmVectorEnv does not render; use the single env")
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self._next_step = self.autoreset_mode == AutoresetMode.NEXT_STEP
        self._disabled = self.autoreset_mode == AutoresetMode.DISABLED
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        # One template env validates the kwargs exactly as gym.make would.
        template = TendonArmEnv(**env_kwargs)
        if configs is None:
            configs = [template.config] * num_envs
        if len(configs) != num_envs or not all(isinstance(c, EnvConfig) for c in configs):
            raise ValueError("configs must be a list of num_envs EnvConfig")
        if max_episode_steps is None:  # each env's task's own (or the horizon given)
            max_episode_steps = [env_kwargs.get("horizon") or DEFAULT_HORIZON[c.task.kind]
                                 for c in configs]
        steps = (list(max_episode_steps) if isinstance(max_episode_steps, (list, tuple))
                 else [max_episode_steps] * num_envs)
        if len(steps) != num_envs or any(isinstance(m, bool) or not isinstance(
                m, (int, np.integer)) or m < 1 for m in steps):
            raise ValueError("max_episode_steps must be a positive integer or a list of "
                             f"num_envs of them, got {max_episode_steps!r}")
        #: each env's episode length (steps); ``max_episode_steps`` the longest
        self.episode_steps = np.array(steps, dtype=np.int64)
        self.max_episode_steps = int(self.episode_steps.max())
        # the terminal cost's horizon: the ``horizon`` given, else each env's episode
        # length when the envs differ (a task mix), else the template's
        self.horizon = template.horizon
        horizons: int | list[int] = self.horizon
        if "horizon" not in env_kwargs and len(set(steps)) > 1:
            horizons = [int(m) for m in steps]
        self.num_envs = int(num_envs)
        self.configs = list(configs)
        self.render_mode = None
        self.dt = template.dt

        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        lows, highs = zip(*(observation_bounds(c) for c in self.configs), strict=True)
        low, high = np.min(lows, axis=0), np.max(highs, axis=0)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

        n = self.num_envs
        self.variation = template.variation
        # only the aux rows of the float info values, reward terms and the reward
        ensure_compiled()  # once per process: announces and does a cold cache's compile
        self._batch = KernelBatch(self.configs, horizons, self.variation, N_AUX_STEP,
                                  num_threads)
        self._np_randoms: list[np.random.Generator] = [
            seeding.np_random(None)[0] for _ in range(n)
        ]
        self.episode_values: dict[str, np.ndarray] = {
            r.key: np.full(n, np.nan) for r in self.variation.ranges}
        self._batch.max_steps = self.episode_steps.astype(np.float64)
        # next-step autoreset inside the kernel unless episode variation draws in Python
        self._fused = self._next_step and not self.variation.active
        if self._fused:
            self._batch.enable_autoreset(self._np_randoms)
        self._done = np.zeros(n, dtype=bool)  # done at the last step (Python autoreset)
        self._n_done = 0
        self._all = np.arange(n, dtype=np.int64)
        self._mask = np.ones(n, dtype=bool)
        self.info_format = template.info_format
        if self.info_format == "cost":
            keys = ["cost"]
        elif self.info_format == "flat":
            keys = [*INFO_COLUMNS, *FLAT_TERMS, "slack", "termination_code"]
        else:
            keys = [*INFO_COLUMNS, "reward_terms", "slack", "termination_code"]
        self._info_masks = {"_" + k: self._mask for k in keys}
        #: each env's delays of its current episode (reset infos carry them)
        self.episode_delays: dict[str, np.ndarray] = {
            name: np.zeros(n, dtype=np.int64) for name, lohi in (
                ("action_delay", self.variation.action_delay),
                ("obs_delay", self.variation.obs_delay)) if lohi[1] > 0}
        self._fresh = np.zeros(n, dtype=bool)  # envs that reset in this call
        self._n_fresh = 0  # how many (a count: ndarray.any costs microseconds a step)
        self._maybe_ended = True  # whether an env may have terminated in this call
        self._term_masks = {"_" + k: self._mask for k in REWARD_TERM_COLUMNS}

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed list must have {n} entries, got {len(seeds)}")
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        reseeded = [i for i, s in enumerate(seeds) if s is not None]
        for i in reseeded:
            self._np_randoms[i] = seeding.np_random(seeds[i])[0]
        if self._fused and reseeded:
            self._batch.set_generators(reseeded, [self._np_randoms[i] for i in reseeded])
        mask = None if options is None else options.get("reset_mask")
        rows = self._all if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
        self._batch.copy_outputs()  # the rows not reset keep their values
        self._clear_fresh()
        self._reset_rows(rows)
        self._batch.pending[rows] = False
        self._done[rows] = False
        self._n_done = int(np.count_nonzero(self._done))
        # arrays of this reset's own; as SyncVectorEnv, masked to the envs reset
        return self._batch.obs, self._info(self._batch, None if mask is None else self._fresh)

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a = np.asarray(actions)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {a.shape}")
        batch = self._batch
        np.copyto(batch.action, a)  # the kernel's action rows, float64
        self._clear_fresh()
        # the arrays returned are this step's own (fresh=True)
        self._maybe_ended = True  # (the fused path knows: a step with no env done has none)
        if self._fused:  # the kernel restarts the envs done at the last step
            self._maybe_ended = batch.step(fresh=True) > 0
        elif self._next_step:
            # envs done at the last step start afresh in this one (reward 0, flags False),
            # reset after the kernel call: their episode variation draws in Python
            prev = self._n_done
            rows = self._done.nonzero()[0] if prev else None
            gens = None if rows is None else [self._np_randoms[r] for r in rows]
            self._n_done = batch.step(rows, gens, fresh=True)
            if rows is not None:
                self._record(rows, batch.reset_extras)
            if self._n_done:
                self._done = batch.terminated | batch.truncated
            elif prev:
                self._done[:] = False
        elif self._disabled:
            if self._n_done:
                rows = np.flatnonzero(self._done)
                raise RuntimeError(f"envs {rows.tolist()} are done and autoreset is "
                                   "DISABLED: reset them first, reset(options={'reset_mask': "
                                   "mask})")
            if batch.step(fresh=True):
                self._done = batch.terminated | batch.truncated
                self._n_done = int(np.count_nonzero(self._done))
        elif batch.step(fresh=True):
            return self._same_step_resets()
        return (batch.obs, batch.aux[A_REWARD], batch.terminated, batch.truncated,
                self._info(batch))

    def _same_step_resets(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                         dict[str, Any]]:
        """SAME_STEP after a step in which envs finished: reset them now, their final
        observation and info in ``info``."""
        batch = self._batch
        terminated, truncated = batch.terminated, batch.truncated  # a reset leaves them
        done = terminated | truncated
        # the finished envs' last step, as SyncVectorEnv gives it: masked to them
        final = _masked(self._info(batch), done)
        reward = batch.aux[A_REWARD]
        final_obs = np.array([None] * self.num_envs, dtype=object)
        rows = np.flatnonzero(done)
        for r in rows:
            final_obs[r] = batch.obs[r].copy()
        batch.copy_outputs()  # the resets below write into copies
        self._clear_fresh()
        self._reset_rows(rows)
        info = self._info(batch)  # the finished envs' values: their reset's
        info["final_obs"], info["_final_obs"] = final_obs, done.copy()
        info["final_info"], info["_final_info"] = final, done.copy()
        return batch.obs, reward, terminated, truncated, info

    @property
    def elapsed_steps(self) -> np.ndarray:
        """Each env's steps into its episode, (n,) (0 in the observation an episode starts
        with: after ``reset`` and after an autoreset)."""
        return self._batch.elapsed_steps

    # ------------------------------------------------------------------ snapshots
    def get_state(self) -> Snapshot:
        """A snapshot of every env (one row each; :mod:`tendon_gym.core.snapshot`)."""
        pending = self._batch.pending if self._fused else (
            self._done if self._next_step else np.zeros(self.num_envs, dtype=bool))
        return self._batch.snapshot(self._np_randoms, pending)

    def set_state(self, snapshots: Snapshot, env_ids: Any = None) -> np.ndarray:
        """Restore envs ``env_ids`` (default all) from ``snapshots``: one row per env, or
        a one-row snapshot (a single env's, or ``snapshot[i]``) broadcast to all of them.
        Returns the observations of all envs (a new array). A continuation with the same
        actions is bit-identical to the original's."""
        if not isinstance(snapshots, Snapshot):
            raise ValueError("set_state needs a Snapshot (from get_state)")
        rows = self._all if env_ids is None else np.asarray(env_ids, dtype=np.int64).reshape(-1)
        if rows.size and (rows.min() < 0 or rows.max() >= self.num_envs):
            raise ValueError(f"env_ids must be in [0, {self.num_envs})")
        if len(snapshots) == 1 and len(rows) != 1:
            snapshots = snapshots.take(np.zeros(len(rows), dtype=np.int64))
        elif len(snapshots) != len(rows):
            raise ValueError(f"{len(snapshots)} snapshot rows for {len(rows)} envs "
                             "(give one row per env, or one row to broadcast)")
        self._batch.copy_outputs()  # arrays already handed out keep their values
        self._batch.restore(snapshots, rows, [self._np_randoms[r] for r in rows])
        if self._next_step:
            target = self._batch.pending if self._fused else self._done
            target[rows] = snapshots.pending
        else:  # a restored env is running, not done
            self._done[rows] = False
        self._n_done = int(np.count_nonzero(self._done))
        return self._batch.obs

    # ------------------------------------------------------------------ helpers
    def _clear_fresh(self) -> None:
        """No env has reset in this call yet."""
        if self._n_fresh:
            self._fresh[:] = False
            self._n_fresh = 0

    def _reset_rows(self, rows: np.ndarray) -> None:
        """Reset ``rows`` with their own generators (same draws as the single env)."""
        self._record(rows, self._batch.reset_rows(rows, [self._np_randoms[r] for r in rows]))

    def _record(self, rows: np.ndarray, extras: list[dict[str, Any]]) -> None:
        """Keep the plant values and delays drawn at the resets of ``rows`` (their
        reset infos carry them)."""
        if len(rows):
            self._fresh[rows] = True
            self._n_fresh = int(np.count_nonzero(self._fresh))
        if not (self.episode_values or self.episode_delays):
            return
        for r, extra in zip(rows, extras, strict=True):
            for k, v in extra.get("randomized", {}).items():
                self.episode_values[k][r] = v
            for k, line in self.episode_delays.items():
                line[r] = extra.get(k, 0)

    def _info(self, batch: KernelBatch, rows: np.ndarray | None = None) -> dict[str, Any]:
        """``info`` of a step or reset from the batch's outputs (whose rows it hands out,
        not copies), as Gymnasium's SyncVectorEnv merges the single envs' infos: every key
        with its ``_key`` mask of the envs whose info holds it. ``rows`` (bool): the envs
        this info is of (None: all); the values drawn at a reset (``randomized``, the
        delays) are masked to the envs that reset in this call, ``termination_reason``
        (the full info) to those that terminated."""
        info = (dict(self._info_masks) if rows is None else
                {k: rows.copy() for k in self._info_masks})
        aux = batch.aux
        if self.info_format == "cost":
            info["cost"] = aux[INFO_COLUMNS["cost"]]
            return info
        for k, c in INFO_COLUMNS.items():
            info[k] = aux[c]
        fresh = None
        if self._n_fresh:
            fresh = self._fresh if rows is None else self._fresh & rows
        if self.info_format == "flat":  # numbers only, at the top level
            for k, c in FLAT_TERMS.items():
                info[k] = aux[c]
            info["slack"] = batch.flags[F_SLACK].astype(np.float64)
            info["termination_code"] = batch.code
            if fresh is not None and np.count_nonzero(fresh):
                for k, v in self.episode_values.items():
                    key = flat_key(k)
                    info[key], info["_" + key] = v.copy(), fresh.copy()
                for k, v in self.episode_delays.items():
                    info[k], info["_" + k] = v.copy(), fresh.copy()
            return info
        terms = (dict(self._term_masks) if rows is None else
                 {k: rows.copy() for k in self._term_masks})
        for k, c in REWARD_TERM_COLUMNS.items():  # Gymnasium's layout: nested, with masks
            terms[k] = aux[c]
        info["reward_terms"] = terms
        info["slack"] = batch.flags[F_SLACK]
        # the single env's termination_reason string is this code (layout.TERM_*): the
        # strings are made only for a step in which an env terminated (an object array of
        # 1024 of them would cost a fifth of a 1024-env step)
        info["termination_code"] = batch.code
        if self._maybe_ended and np.count_nonzero(batch.code):
            ended = batch.code != 0
            if rows is not None:
                ended &= rows
            if np.count_nonzero(ended):
                reasons = _REASONS[batch.code]  # (None where no env terminated)
                if rows is not None:
                    reasons[~ended] = None
                info["termination_reason"], info["_termination_reason"] = reasons, ended
        if fresh is not None and np.count_nonzero(fresh):
            if self.episode_values:
                drawn: dict[str, Any] = {}
                for k, v in self.episode_values.items():
                    drawn[k], drawn["_" + k] = v.copy(), fresh.copy()
                info["randomized"], info["_randomized"] = drawn, fresh.copy()
            for k, v in self.episode_delays.items():
                info[k], info["_" + k] = v.copy(), fresh.copy()
        return info

    @property
    def state(self) -> np.ndarray:
        """A copy of the simulator state rows (num_envs, N_STATE)."""
        return self._batch.state


def _masked(info: dict[str, Any], rows: np.ndarray) -> dict[str, Any]:
    """``info`` with every ``_key`` mask (nested ones too) restricted to ``rows``."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        if isinstance(v, dict):
            out[k] = _masked(v, rows)
        elif k.startswith("_") and isinstance(v, np.ndarray) and v.dtype == bool:
            out[k] = v & rows
        else:
            out[k] = v.copy() if isinstance(v, np.ndarray) else v
    return out
