"""``KernelBatch``: the arrays of N envs and the reset/step sequence around the kernel.

The single env is a batch of one, the vector env a batch of N; both own one of these, so
the order of random draws at a reset (episode variation, then the kernel seed) and the
order of work in a step (action delay, kernel, observation delay) exist once.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numba
import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.kernel import (
    finite_actions,
    lane_blocks,
    reset_rows,
    step_batch,
    step_batch_parallel,
)
from tendon_gym.core.layout import (
    F_SLACK,
    F_TERMINATED,
    F_TRUNCATED,
    N_AUX,
    N_OBS,
    N_PARAMS,
    N_STATE,
    N_WORK,
    P_HORIZON,
    S_AE,
    S_AF,
    S_STEP,
    W_LANES,
    W_STATE,
    W_STRIDE,
    pack_params,
)
from tendon_gym.core.openmp import counts, restore
from tendon_gym.core.randomization import Delays, EpisodeVariation
from tendon_gym.core.rng import seed_from
from tendon_gym.core.snapshot import Snapshot, generator_state, set_generator_state

#: From this many envs on (two chunks of W_LANES), the kernel spreads its chunks over all
#: cores (numba prange); a single chunk cannot be split.
PARALLEL_MIN_ENVS = W_LANES + 1

_NO_EXTRAS: list[dict[str, Any]] = []


class ThreadChooser:
    """``num_threads=None``: run the kernel serially or on every core, whichever is
    faster *now*. Alone on the machine the parallel kernel is ≈ 2x faster on 2 cores;
    next to another busy process its threads spin against that process and it collapses
    (two 1024-env processes side by side: 0.3-8 M env-steps/s together against 13-14 M
    for one alone, benchmarks/bench_threads.py). So the batch times its kernel calls (an EMA
    per mode), uses the faster mode (switching as soon as the one in use gets slower than
    the other was), and re-times the other for ``probe`` calls after ``period`` calls;
    the period doubles (up to ``max_period``) while the choice stands and starts again
    at ``period`` when it changes. The parallel kernel is first timed after ``FIRST``
    seconds of serial calls: next to a busy process its first calls take about 10 ms each
    (a new 1024-env batch's first 150 steps were 1.8x slower than serial's for those
    alone; benchmarks/second_core.py), so a new env's first steps stay serial and the
    probe costs a small share of that time. Both kernels give the same results,
    so the choice never changes a trajectory."""

    #: serial seconds before the parallel kernel is first timed
    FIRST = 0.25

    def __init__(self, period: int = 64, probe: int = 3, max_period: int = 8192) -> None:
        self.period0, self.period, self.probe, self.max_period = period, period, probe, max_period
        self.cost = [0.0, 0.0]  # EMA seconds per call: serial, parallel (0: not timed yet)
        self.best = 1
        self.left = period  # calls until the next probe of the other mode
        self.probing = 0
        self._mode = -1  # mode of the last call
        self._last_end = 0.0  # when it returned (perf_counter s)
        self.serial_s = 0.0  # timed serial seconds before the parallel kernel's first time

    def call(self, kernels: tuple[Any, Any], args: tuple[Any, ...]) -> Any:
        """Run ``kernels[mode](*args)`` (serial, parallel) in the mode :meth:`pick`
        gives, and time it. After a switch or a pause (the caller busy elsewhere: the
        threads slept, the caches went cold) a call is slow for reasons of its own and
        is not timed."""
        mode = self.pick()
        t0 = time.perf_counter()
        out = kernels[mode](*args)
        t1 = time.perf_counter()
        idle = t0 - self._last_end > max(1e-3, 10.0 * (t1 - t0))
        self.record(mode, t1 - t0, mode != self._mode or idle)
        self._mode, self._last_end = mode, t1
        return out

    def pick(self) -> int:
        """The mode (0 serial, 1 parallel) for the next call."""
        if self.cost[0] == 0.0 or self.cost[1] == 0.0:  # time each mode first
            return 0 if self.cost[0] == 0.0 or self.serial_s < self.FIRST else 1
        faster = 0 if self.cost[0] <= self.cost[1] else 1
        if faster != self.best and self.cost[self.best] < 1.25 * self.cost[faster]:
            faster = self.best  # within 25 %: no switch on noise (hysteresis)
        if self.probing:
            self.probing -= 1
            if self.probing == 0:  # probe over: keep (and wait longer) or switch
                self.period = (min(2 * self.period, self.max_period) if faster == self.best
                               else self.period0)
                self.best, self.left = faster, self.period
                return faster
            return 1 - self.best
        if faster != self.best:  # the mode in use got slower than the other's last time
            self.best, self.period, self.left = faster, self.period0, self.period0
        self.left -= 1
        if self.left <= 0:
            self.probing = self.probe
        return self.best

    def record(self, mode: int, seconds: float, first: bool) -> None:
        """Time of a call in ``mode``; the first call after a switch (threads waking up,
        caches cold) does not count."""
        if not first:
            c = self.cost[mode]  # (a sample counts at most twice the mean: one slow
            # spell of a shared machine does not flip the choice)
            s = seconds if c == 0.0 else min(seconds, 2 * c)
            if mode == 0 and self.cost[1] == 0.0:
                self.serial_s += s
            self.cost[mode] = c + 0.3 * (s - c) if c else s


def check_threads(num_threads: int | None) -> int | None:
    """Validate a ``num_threads`` setting: None (adaptive, :class:`ThreadChooser`) or
    1 … numba.config.NUMBA_NUM_THREADS."""
    if num_threads is None:
        return None
    top = numba.config.NUMBA_NUM_THREADS
    if (isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer))
            or not 1 <= num_threads <= top):
        raise ValueError(f"num_threads must be None or an integer in [1, {top}], "
                         f"got {num_threads!r}")
    return int(num_threads)


class KernelBatch:
    """Parameter, state, generator, observation, aux and action arrays of
    ``len(configs)`` envs, each with its own nominal plant ``configs[i]``.

    Parameters and state live in the kernel's lane blocks (``lanes``, see
    :mod:`tendon_gym.core.layout`); :attr:`state` and :attr:`params` give row-per-env copies,
    :meth:`set_state` and :meth:`set_config` write single envs.
    """

    def __init__(self, configs: list[EnvConfig], horizon: int | list[int],
                 variation: EpisodeVariation, aux_rows: int = N_AUX,
                 num_threads: int | None = None) -> None:
        n = len(configs)
        self.n = n
        self.configs = list(configs)
        self.episode_configs = list(configs)
        #: each env's horizon (steps) of the terminal cost C × steps left
        self.horizons = [int(h) for h in (horizon if isinstance(horizon, (list, tuple))
                                          else [horizon] * n)]
        self.variation = variation
        self.lanes = lane_blocks(n)
        self._packed: dict[tuple[EnvConfig, int], np.ndarray] = {}
        for i, c in enumerate(self.configs):
            self.set_config(i, c)
        self.rng = np.zeros(n, dtype=np.uint64)
        points = {c.task.preview_points for c in self.configs}
        if len(points) > 1:
            raise ValueError("every env of a batch must have the same TaskParams."
                             f"preview_points, got {sorted(points)}")
        #: observation entries: layout.OBS and the preview points
        self.n_obs = N_OBS + points.pop()
        self.obs = np.zeros((n, self.n_obs), dtype=np.float32)
        # a row per quantity, the first ``aux_rows`` of layout.AUX_NAMES
        self.aux = np.zeros((aux_rows, n), dtype=np.float64)
        self.action = np.zeros((n, 2), dtype=np.float64)
        # the last step's terminated, truncated and slack flags (rows F_*), termination codes
        self.flags = np.zeros((3, n), dtype=bool)
        self.code = np.zeros(n, dtype=np.int8)
        # next-step autoreset in the kernel (see enable_autoreset): the envs its next call
        # restarts, the seed each env's next episode takes (drawn ahead from its
        # generator), and the generator states before those draws
        self.pending = np.zeros(n, dtype=bool)
        self.next_seed = np.zeros(n, dtype=np.uint64)
        self._ahead = np.zeros(n, dtype=np.int64)  # raw draws the seed drawn ahead took
        self._gen_refs: list[np.random.Generator | None] = [None] * n
        self._autoreset = False
        self.delays = Delays(n, variation)
        self.num_threads = check_threads(num_threads)
        parallel = n >= PARALLEL_MIN_ENVS and self.num_threads != 1
        self._kernel = step_batch_parallel if parallel else step_batch
        self._chooser = ThreadChooser() if parallel and self.num_threads is None else None
        self._varied = variation.active  # plants or delays drawn per episode (in Python)
        self.reset_extras: list[dict[str, Any]] = _NO_EXTRAS
        #: each env's truncation after this many steps (the vector env's limits)
        self.max_steps = np.full(n, math.inf)

    def enable_autoreset(self, generators: list[np.random.Generator]) -> None:
        """Let the kernel restart each env in the step after it finished (Gymnasium's
        next-step autoreset). Only without episode variation (which draws in Python).

        Each env's episode seeds still come from its own ``generators[i]``, in order, as
        :meth:`reset_rows` draws them, with no call into NumPy from compiled code: the
        batch keeps every env's *next* seed drawn ahead in ``next_seed`` (snapshots record
        the generator's state from before that draw), the kernel takes it
        when it restarts an env, and the batch draws the one after once the step is
        back. Every seed an env takes is therefore the same draw, in the same order, as
        a single env's ``reset()`` would make."""
        if self._varied:
            raise ValueError("in-kernel autoreset needs a batch without episode variation")
        self._autoreset = True
        self.set_generators(np.arange(self.n), generators)

    def set_generators(self, rows: np.ndarray, generators: list[np.random.Generator]) -> None:
        """The generators the episode seeds of ``rows`` come from (kept here)."""
        for r, g in zip(rows, generators, strict=True):
            self._gen_refs[r] = g
        if self._autoreset:
            self._draw_ahead(rows)

    def _draw_ahead(self, rows: Any) -> None:
        """Draw the next episode seed of ``rows`` from their generators."""
        refs, seeds, ahead = self._gen_refs, self.next_seed, self._ahead
        for r in np.asarray(rows).reshape(-1).tolist():  # Python ints: a third faster
            seeds[r], ahead[r] = seed_from(refs[r], count=True)

    def _take_seeds(self, rows: np.ndarray) -> np.ndarray:
        """The seeds ``rows`` start their episodes with now (drawn ahead), and the next."""
        seeds = self.next_seed[rows].copy()
        self._draw_ahead(rows)
        return seeds

    def generator_states(self, generators: list[np.random.Generator]) -> np.ndarray:
        """(n, 6) states of the envs' generators as a snapshot records them: before any
        seed drawn ahead."""
        if not self._autoreset:
            return np.stack([generator_state(g) for g in generators])
        out = np.empty((self.n, 6), dtype=np.uint64)
        for r, g in enumerate(generators):  # a copy of each, stepped back over the draw
            back = np.random.PCG64()
            back.state = g.bit_generator.state
            back.advance(2**128 - int(self._ahead[r]))  # (PCG64 advances modulo 2**128)
            out[r] = generator_state(np.random.Generator(back))
        return out

    @property
    def terminated(self) -> np.ndarray:
        return self.flags[F_TERMINATED]

    @property
    def truncated(self) -> np.ndarray:
        return self.flags[F_TRUNCATED]

    def copy_outputs(self) -> None:
        """Give ``obs``, ``aux``, ``flags`` and ``code`` new arrays holding the current
        values, so that arrays already handed out are never written again (a reset
        writes only the rows it resets; a step gets new arrays of its own)."""
        self.obs, self.aux = self.obs.copy(), self.aux.copy()
        self.flags, self.code = self.flags.copy(), self.code.copy()

    @property
    def _blocks(self) -> np.ndarray:
        """``lanes`` viewed as (chunks, N_WORK, W_LANES) (the used part of each row)."""
        return self.lanes.reshape(self.lanes.shape[0], N_WORK, W_STRIDE)[:, :, :W_LANES]

    def _rows(self, lo: int, count: int) -> np.ndarray:
        """A copy of lane-block rows lo … lo+count−1 as (n, count), a row per env."""
        out = self._blocks[:, lo:lo + count, :].transpose(0, 2, 1).reshape(-1, count)
        return out[:self.n].copy()

    @property
    def elapsed_steps(self) -> np.ndarray:
        """Each env's steps into its episode, (n,) int64 (0 right after a reset)."""
        return self._rows(W_STATE + S_STEP, 1)[:, 0].astype(np.int64)

    @property
    def state(self) -> np.ndarray:
        """A copy of the state, (n, N_STATE) (``layout.S_*`` columns)."""
        return self._rows(W_STATE, N_STATE)

    @property
    def params(self) -> np.ndarray:
        """A copy of the parameter rows, (n, N_PARAMS) (``layout.P_*`` columns)."""
        return self._rows(0, N_PARAMS)

    def set_state(self, env: int, index: int | list[int], value: Any) -> None:
        """Write state entries ``index`` (``layout.S_*``) of env ``env``."""
        c, e = divmod(int(env), W_LANES)
        self._blocks[c, W_STATE + np.asarray(index), e] = value

    def set_config(self, env: int, cfg: EnvConfig, horizon: int | None = None) -> None:
        """Give env ``env`` the plant, sensors, reward and task of ``cfg`` (packed by
        ``layout.pack_params``; ``horizon``: the terminal cost's, default the env's): the
        only way parameters change, at construction, at randomised resets and when a
        snapshot is restored."""
        env = int(env)
        if horizon is not None:
            self.horizons[env] = int(horizon)
        key = (cfg, self.horizons[env])
        row = self._packed.get(key)
        if row is None:
            if len(self._packed) > 4096:  # (randomised plants: a new config per reset)
                self._packed.clear()
            row = self._packed[key] = pack_params(cfg, self.horizons[env])
        c, e = divmod(env, W_LANES)
        self._blocks[c, :N_PARAMS, e] = row

    def snapshot(self, generators: list[np.random.Generator], pending: np.ndarray) -> Snapshot:
        """A :class:`~tendon_gym.core.snapshot.Snapshot` of every env; ``generators[i]`` is env
        i's ``np_random``, ``pending`` (n,) whether it restarts at the next step."""
        kw: dict[str, Any] = {}
        for name, line in self.delays.lines():
            if line is not None:
                kw[f"{name}_hist"], kw[f"{name}_delay"] = line.history()
        return Snapshot(state=self.state, params=self.params, rng=self.rng.copy(),
                        generator=self.generator_states(generators),
                        obs=self.obs.copy(), pending=np.array(pending, dtype=bool),
                        episode_configs=tuple(self.episode_configs), **kw)

    def restore(self, snap: Snapshot, rows: np.ndarray,
                generators: list[np.random.Generator]) -> None:
        """Write snapshot row j into env ``rows[j]`` (its generator ``generators[j]``
        restored in place); the pending flags are the caller's."""
        rows = np.asarray(rows, dtype=np.int64)
        if len(snap) != len(rows):
            raise ValueError(f"snapshot has {len(snap)} rows for {len(rows)} envs")
        for name, line in self.delays.lines():
            hist = getattr(snap, f"{name}_hist")
            if (line is None) != (hist is None) or (
                    line is not None and hist.shape[1] != line.buf.shape[0]):
                raise ValueError(f"snapshot's {name} delay line does not match this env's "
                                 f"{name}_delay setting")
        if snap.params.shape[1] != N_PARAMS or snap.state.shape[1] != N_STATE:
            raise ValueError("snapshot from an incompatible tendon-gym version")
        c, e = np.divmod(rows, W_LANES)
        blocks = self._blocks
        for j in range(len(rows)):
            # the parameters through the episode's config, as everywhere; the snapshot's
            # packed row must be that config's (else it comes from another version)
            self.set_config(rows[j], snap.episode_configs[j], int(snap.params[j, P_HORIZON]))
            if not np.array_equal(blocks[c[j], :N_PARAMS, e[j]], snap.params[j]):
                raise ValueError("snapshot's parameters are not its episode config's "
                                 "(a snapshot from another tendon-gym version?)")
            blocks[c[j], W_STATE:W_STATE + N_STATE, e[j]] = snap.state[j]
            set_generator_state(generators[j], snap.generator[j])
            self.episode_configs[rows[j]] = snap.episode_configs[j]
        self.rng[rows] = snap.rng
        self.obs[rows] = snap.obs
        if self._autoreset:
            self._draw_ahead(rows)
        for name, line in self.delays.lines():
            if line is not None:
                line.set_history(rows, getattr(snap, f"{name}_hist"),
                                 getattr(snap, f"{name}_delay"))

    def reset_rows(self, rows: np.ndarray, generators: list[np.random.Generator]) -> list[
            dict[str, Any]]:
        """Reset ``rows``, drawing from ``generators[j]`` for row ``rows[j]``: first the
        episode variation (plant, delays), then the kernel seed. Returns each row's extra
        reset info (drawn values and delays)."""
        rows = np.asarray(rows, dtype=np.int64)
        if self._autoreset:  # the seeds drawn ahead (the same draws, see enable_autoreset)
            seeds = self._take_seeds(rows)
            reset_rows(self.lanes, self.rng, seeds, rows, self.obs, self.aux, self.flags,
                       self.code)
            return [{} for _ in range(len(rows))]
        if not self._varied:  # the common case: only the kernel seeds
            seeds = np.array([seed_from(g) for g in generators], dtype=np.uint64)
            reset_rows(self.lanes, self.rng, seeds, rows, self.obs, self.aux, self.flags,
                       self.code)
            return [{} for _ in range(len(rows))]
        extras: list[dict[str, Any]] = []
        delays: list[tuple[int, int]] = []
        seeds = np.zeros(len(rows), dtype=np.uint64)
        for j, (r, gen) in enumerate(zip(rows, generators, strict=True)):
            cfg, da, do, extra = self.variation.draw(self.configs[r], gen)
            self.episode_configs[r] = cfg
            self.set_config(r, cfg)
            extras.append(extra)
            delays.append((da, do))
            seeds[j] = seed_from(gen)
        reset_rows(self.lanes, self.rng, seeds, rows, self.obs, self.aux, self.flags, self.code)
        c, e = np.divmod(rows, W_LANES)  # the actions the plants were reset with
        held = self._blocks[c, W_STATE + S_AF:W_STATE + S_AE + 1, e]
        self.delays.reset(rows, self.obs, held, delays)
        return extras

    def step(self, rows: np.ndarray | None = None,
             generators: list[np.random.Generator] | None = None,
             fresh: bool = False) -> int:
        """One control period of every env for the actions the caller wrote into
        ``self.action`` (n, 2); returns how many envs are done (``terminated``,
        ``truncated``: rows of ``flags``). Raises ``ValueError`` for a non-finite action,
        changing nothing.

        ``fresh``: write the step's outputs into new arrays (the vector env hands them
        out). Envs ``rows`` start a new episode after the step (the next-step autoreset
        done in Python, for episode variation), drawing from ``generators``; their extra
        reset info goes to ``reset_extras``. With :meth:`enable_autoreset` the kernel
        restarts the envs in ``pending`` itself.
        """
        self.reset_extras = _NO_EXTRAS
        delays = self.delays.active
        if delays:
            if not finite_actions(self.action):  # checked before the delay line moves
                raise ValueError("actions must be finite (got NaN or inf)")
            self.delays.delay_actions(self.action)
        n = self.n
        if fresh:
            obs = np.empty((n, self.n_obs), dtype=np.float32)
            aux = np.empty((self.aux.shape[0], n), dtype=np.float64)
            flags, code = np.empty((3, n), dtype=bool), np.empty(n, dtype=np.int8)
        else:
            obs, aux, flags, code = self.obs, self.aux, self.flags, self.code
        restarting = self.pending.nonzero()[0] if self._autoreset else None
        args = (self.lanes, self.rng, self.action, obs, aux, self.pending, self.next_seed,
                self.max_steps, self._autoreset, flags, code)
        parallel = self._chooser is not None or self._kernel is step_batch_parallel
        before = counts() if parallel else None  # the caller's OpenMP threads (torch's)
        if self._chooser is not None:
            done = self._chooser.call((step_batch, step_batch_parallel), args)
        else:
            if self.num_threads is not None and self._kernel is step_batch_parallel:
                numba.set_num_threads(self.num_threads)  # (this thread's launches only)
            done = self._kernel(*args)
        if before is not None:
            restore(before)
        if done < 0:
            raise ValueError("actions must be finite (got NaN or inf)")
        if restarting is not None and len(restarting):  # they took their seeds
            self._draw_ahead(restarting)
        self.obs, self.aux, self.flags, self.code = obs, aux, flags, code
        if delays:
            self.delays.delay_obs(obs)
        if rows is not None and len(rows) > 0:
            self.reset_extras = self.reset_rows(rows, generators)
            flags[F_TERMINATED, rows] = False
            flags[F_TRUNCATED, rows] = False
            done = int(np.count_nonzero(flags[:F_SLACK]))
        return done
