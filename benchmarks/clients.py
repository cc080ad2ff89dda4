"""Env steps per second through each RL library's own env path, against Pendulum-v1
through the same path in the same run.

Each client steps random actions (no learner) for ``--seconds`` per measurement, after a
warm-up, alternately ours and Pendulum's, ``--repeats`` times; the table gives medians.

- SB3: ``make_vec_env(id, n_envs=16)`` (a DummyVecEnv of single envs) for both, and our
  native SB3 adapter (``TendonArmSB3VecEnv``, 16 envs in one kernel call) against it.
- TorchRL: ``GymEnv(id).rollout`` (one env); ``GymEnv(id, num_envs=16)`` (which makes
  Gymnasium's async vector env, a process per env) for both; ``GymWrapper`` of the native
  vector env (16 envs, DISABLED autoreset) against ``GymEnv("Pendulum-v1", num_envs=16)``.
- skrl: ``wrap_env(gym.make(id))`` stepped with torch tensors; and the native vector env
  (16) against ``wrap_env(gym.make_vec("Pendulum-v1", 16))``.
- RLlib (new API stack): a local env runner's ``sample`` with 16 envs per runner (its
  module's forward pass included, as RLlib always samples through it): Gymnasium's sync
  vector env for both (ours also with ``info="cost"`` in ``env_config``), and ours with
  ``gym_env_vectorize_mode`` = the native vector env.

    python benchmarks/clients.py [--seconds 2] [--repeats 3] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import tendon_gym  # noqa: E402,F401

N = 16
OURS, PENDULUM = "TendonArm-v2", "Pendulum-v1"


def rate(step: Callable[[], int], seconds: float) -> float:
    """Env steps per second of calling ``step`` (which returns the env steps it made)."""
    step()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        n += step()
    return n / (time.perf_counter() - t0)


def sb3(env_id: str, native: bool = False) -> Callable[[], int]:
    from stable_baselines3.common.env_util import make_vec_env

    if native:
        from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv

        venv = TendonArmSB3VecEnv(N)  # (TendonArm-v2's defaults)
    else:
        venv = make_vec_env(env_id, n_envs=N, seed=0)
    venv.reset()
    rng = np.random.default_rng(0)
    low, high = venv.action_space.low, venv.action_space.high

    def step() -> int:
        venv.step(rng.uniform(low, high, (N, *low.shape)).astype(np.float32))
        return N
    return step


def torchrl(env_id: str, vec: str = "single") -> Callable[[], int]:
    from gymnasium.vector import AutoresetMode
    from torchrl.envs import GymEnv, GymWrapper

    if vec == "single":
        env, n = GymEnv(env_id), 1
    elif vec == "native":
        env, n = GymWrapper(gym.make_vec(env_id, num_envs=N,
                                         vectorization_mode="vector_entry_point",
                                         autoreset_mode=AutoresetMode.DISABLED)), N
    elif env_id == OURS:  # its worker processes import the package; numeric infos
        env, n = GymEnv(f"tendon_gym:{env_id}", num_envs=N, info="flat"), N
    else:
        env, n = GymEnv(env_id, num_envs=N), N
    steps = 200

    def step() -> int:
        env.rollout(steps, break_when_any_done=False)
        return steps * n
    return step


def skrl(env_id: str, vec: str = "single") -> Callable[[], int]:
    import torch
    from skrl.envs.wrappers.torch import wrap_env

    if vec == "single":
        env, n = wrap_env(gym.make(env_id), verbose=False), 1
    else:
        mode = "vector_entry_point" if vec == "native" else "sync"
        env, n = wrap_env(gym.make_vec(env_id, num_envs=N, vectorization_mode=mode),
                          verbose=False), N
    env.reset()
    low = torch.as_tensor(env.action_space.low, dtype=torch.float32)
    high = torch.as_tensor(env.action_space.high, dtype=torch.float32)
    gen = torch.Generator().manual_seed(0)

    def step() -> int:
        a = low + (high - low) * torch.rand((n, *low.shape), generator=gen)
        _, _, term, trunc, _ = env.step(a)
        if n == 1 and bool(term.any() or trunc.any()):
            env.reset()
        return n
    return step


def rllib(env_id: str, native: bool = False, **env_config: Any) -> Callable[[], int]:
    from ray.rllib.algorithms.ppo import PPOConfig

    mode = gym.VectorizeMode.VECTOR_ENTRY_POINT if native else gym.VectorizeMode.SYNC
    config = (PPOConfig().environment(env_id, env_config=env_config)
              .env_runners(num_env_runners=0, num_envs_per_env_runner=N,
                           gym_env_vectorize_mode=mode))
    algo = config.build_algo()
    runner = algo.env_runner
    steps = 50 * N

    def step() -> int:
        runner.sample(num_timesteps=steps, random_actions=True)
        return steps
    step.close = algo.stop  # type: ignore[attr-defined]
    return step


#: (client, path, how ours is made, how Pendulum is made)
CASES: list[tuple[str, str, Callable[[], Callable[[], int]], Callable[[], Callable[[], int]]]] = [
    ("SB3", "make_vec_env, 16 envs (DummyVecEnv)", lambda: sb3(OURS), lambda: sb3(PENDULUM)),
    ("SB3", "native adapter, 16 envs vs DummyVecEnv", lambda: sb3(OURS, native=True),
     lambda: sb3(PENDULUM)),
    ("TorchRL", "GymEnv, 1 env", lambda: torchrl(OURS), lambda: torchrl(PENDULUM)),
    ("TorchRL", "GymEnv(num_envs=16) (Gymnasium's async vector env), info='flat'",
     lambda: torchrl(OURS, "gym"), lambda: torchrl(PENDULUM, "gym")),
    ("TorchRL", "native vector env (GymWrapper) vs GymEnv(num_envs=16)",
     lambda: torchrl(OURS, "native"), lambda: torchrl(PENDULUM, "gym")),
    ("skrl", "wrap_env, 1 env", lambda: skrl(OURS), lambda: skrl(PENDULUM)),
    ("skrl", "native vector env vs sync vector env, 16 envs", lambda: skrl(OURS, "native"),
     lambda: skrl(PENDULUM, "sync")),
    ("RLlib", "env runner, 16 envs (sync vector env)", lambda: rllib(OURS),
     lambda: rllib(PENDULUM)),
    ("RLlib", "env runner, 16 envs (sync vector env), info='cost'",
     lambda: rllib(OURS, info="cost"), lambda: rllib(PENDULUM)),
    ("RLlib", "env runner, 16 envs (native vs sync)", lambda: rllib(OURS, native=True),
     lambda: rllib(PENDULUM)),
]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--client", action="append", default=None,
                   help="only these clients (SB3, TorchRL, skrl, RLlib)")
    args = p.parse_args(argv)
    warnings.filterwarnings("ignore")
    rows: list[dict[str, Any]] = []
    if args.client is None or "RLlib" in args.client:
        import ray

        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    versions = {}
    for client, path, ours_of, anchor_of in CASES:
        if args.client and client not in args.client:
            continue
        mod = {"SB3": "stable_baselines3", "TorchRL": "torchrl", "skrl": "skrl",
               "RLlib": "ray"}[client]
        versions[client] = __import__(mod).__version__
        ours, anchor = ours_of(), anchor_of()
        a, b = [], []
        for _ in range(args.repeats):
            a.append(rate(ours, args.seconds))
            b.append(rate(anchor, args.seconds))
        for f in (ours, anchor):
            getattr(f, "close", lambda: None)()
        row = {"client": client, "version": versions[client], "path": path,
               "tendon_steps_per_s": statistics.median(a),
               "pendulum_steps_per_s": statistics.median(b)}
        row["ratio"] = row["tendon_steps_per_s"] / row["pendulum_steps_per_s"]
        rows.append(row)
        print(f"{client} {row['version']}, {path}: {row['tendon_steps_per_s']:,.0f} vs "
              f"{row['pendulum_steps_per_s']:,.0f} env steps/s ({row['ratio']:.2f}x)",
              flush=True)
    print("\n| client | path | TendonArm (env steps/s) | Pendulum-v1 | ratio |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['client']} {r['version']} | {r['path']} | {r['tendon_steps_per_s']:,.0f} "
              f"| {r['pendulum_steps_per_s']:,.0f} | {r['ratio']:.2f}x |")
    if args.json:
        from tendon_gym.agents.common.io import atomic_write_json

        atomic_write_json(args.json, {"rows": rows, "seconds": args.seconds,
                                      "repeats": args.repeats})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
