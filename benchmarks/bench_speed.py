#!/usr/bin/env python
"""Speed of TendonArm next to Gymnasium's own envs, measured in the same run.

Prints one Markdown table:
1. single env steps/s (fixed and random actions) vs ``Pendulum-v1``;
2. native vector env env-steps/s at 1 … 8192 envs vs ``CartPole-v1``'s native vector env;
3. SB3 PPO timesteps/s on TendonArm-v2 vs Pendulum-v1 with the same settings;
4. state bytes per env in the batched env and peak RSS at 8192 envs.

    python benchmarks/bench_speed.py            # full run (~2 min)
    python benchmarks/bench_speed.py --quick    # smoke run (seconds, numbers are noisy)
    python benchmarks/bench_speed.py --check    # exit 1 if a speed guard fails
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

import tendon_gym  # noqa: F401

#: the speed guard (``--check``): paired-median ratios that must hold on a quiet machine
GUARD_SINGLE = 1.0
GUARD_VECTOR = 1.0


def steps_per_s(env: gym.Env, actions: np.ndarray) -> float:
    env.reset(seed=0)
    for a in actions[:200]:  # warm-up (compile caches, branch predictors)
        env.step(a)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return len(actions) / (time.perf_counter() - t0)


def single_env(n: int) -> list[tuple[str, float, float, float]]:
    rng = np.random.default_rng(0)
    rows = []
    for label, make_actions in (
        ("fixed action", lambda sp: np.tile(np.full(sp.shape, 0.15, np.float32), (n, 1))),
        ("random actions", lambda sp: rng.uniform(sp.low, sp.high, (n, *sp.shape)).astype(
            np.float32)),
    ):
        ours = gym.make("TendonArm-v2")
        pend = gym.make("Pendulum-v1")
        a_ours = make_actions(ours.action_space)
        a_pend = make_actions(pend.action_space)
        # paired blocks (ours, then Pendulum's), medians: a slow spell hits both sides
        pairs = np.array([(steps_per_s(ours, a_ours), steps_per_s(pend, a_pend))
                          for _ in range(5)])
        rows.append((label, float(np.median(pairs[:, 0])), float(np.median(pairs[:, 1])),
                     float(np.median(pairs[:, 0] / pairs[:, 1]))))
    return rows


def vector_stepper(env_id: str, num_envs: int, continuous: bool):
    """A warmed-up native vector env and a function ``run(steps)`` -> env-steps/s."""
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    if continuous:
        acts = rng.uniform(-1, 1, (8, num_envs, 2)).astype(np.float32)
    else:
        acts = rng.integers(0, 2, (8, num_envs))
    for k in range(5):
        venv.step(acts[k % 8])

    def run(steps: int) -> float:
        t0 = time.perf_counter()
        for k in range(steps):
            venv.step(acts[k % 8])
        return steps * num_envs / (time.perf_counter() - t0)

    return venv, run


def vector_envs(counts: list[int], budget: int, blocks: int) -> list[tuple[int, float, float,
                                                                          float]]:
    """(n, ours, CartPole, ratio) per env count: medians over ``blocks`` pairs of
    back-to-back blocks of steps (ours, then CartPole's vector env), so a slow spell of a
    shared machine hits both sides of a pair; the ratio is the median of the pairs'."""
    rows = []
    for n in counts:
        steps = min(max(budget // n // blocks, 10), 5_000)
        ours_env, ours = vector_stepper("TendonArm-v2", n, True)
        cart_env, cart = vector_stepper("CartPole-v1", n, False)
        pairs = np.array([(ours(steps), cart(steps)) for _ in range(blocks)])
        ours_env.close()
        cart_env.close()
        rows.append((n, float(np.median(pairs[:, 0])), float(np.median(pairs[:, 1])),
                     float(np.median(pairs[:, 0] / pairs[:, 1]))))
    return rows


def ppo_learner(env_id: str):
    """A warmed-up SB3 PPO on one env and a function ``run(timesteps)`` -> timesteps/s."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(env_id, n_envs=1, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=1024, batch_size=64, seed=0, device="cpu", verbose=0)
    model.learn(1024)  # warm-up

    def run(timesteps: int) -> float:
        t0 = time.perf_counter()
        model.learn(timesteps, reset_num_timesteps=False)
        return timesteps / (time.perf_counter() - t0)

    return run


def ppo_pair(timesteps: int, blocks: int) -> tuple[float, float, float]:
    """(ours, Pendulum, ratio): medians over ``blocks`` pairs of back-to-back learning
    blocks of ``timesteps`` each (whole PPO rollouts + updates), as for the vector envs."""
    ours, pend = ppo_learner("TendonArm-v2"), ppo_learner("Pendulum-v1")
    pairs = np.array([(ours(timesteps), pend(timesteps)) for _ in range(blocks)])
    return (float(np.median(pairs[:, 0])), float(np.median(pairs[:, 1])),
            float(np.median(pairs[:, 0] / pairs[:, 1])))


def native_ppo_rate(timesteps: int, n_envs: int) -> float:
    from stable_baselines3 import PPO
    from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv

    venv = TendonArmSB3VecEnv(n_envs, max_episode_steps=2000)
    model = PPO("MlpPolicy", venv, n_steps=1024 // n_envs * 4, batch_size=64, seed=0,
                device="cpu", verbose=0)
    model.learn(1024)
    t0 = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return timesteps / (time.perf_counter() - t0)


def peak_rss_mb(num_envs: int) -> tuple[float, float]:
    """(peak RSS of the process, RSS added by the envs) in MB, for a fresh process that
    builds and steps a ``num_envs`` vector env (RSS read from /proc before and after)."""
    code = (
        "import numpy as np, gymnasium as gym, tendon_gym\n"
        "def rss(key):\n"
        "    for line in open('/proc/self/status'):\n"
        "        if line.startswith(key): return int(line.split()[1])\n"
        "v = gym.make_vec('TendonArm-v2', num_envs=1, vectorization_mode='vector_entry_point')\n"
        "v.reset(seed=0); v.step(np.zeros((1, 2), np.float32))\n"
        "before = rss('VmRSS:')\n"
        "v = gym.make_vec('TendonArm-v2', num_envs={n}, vectorization_mode='vector_entry_point')\n"
        "v.reset(seed=0)\n"
        "for _ in range(20): v.step(np.zeros(({n}, 2), np.float32))\n"
        "print(rss('VmHWM:'), rss('VmRSS:') - before)\n"
    ).replace("{n}", str(num_envs))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    return int(out[-2]) / 1024.0, int(out[-1]) / 1024.0


def state_bytes_per_env() -> int:
    from tendon_gym.core.layout import N_AUX_STEP, N_OBS, N_WORK, W_LANES, W_STRIDE

    # the lane block rows (parameters, state, per-step scratch; float64, rows padded to
    # W_STRIDE), obs (float32),
    # the vector env's aux rows (float64), flags (3 bool) and termination code (int8), rng
    # (uint64), action (2 float64), autoreset flag (bool) and generator addresses (2 uint64)
    return 8 * N_WORK * W_STRIDE // W_LANES + 4 * N_OBS + 8 * N_AUX_STEP + 4 + 8 + 16 + 1 + 16


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="tiny budgets (smoke test)")
    p.add_argument("--no-ppo", action="store_true", help="skip the SB3 PPO comparison")
    p.add_argument("--check", action="store_true",
                   help=f"exit 1 unless the single env is >= {GUARD_SINGLE}x Pendulum-v1 and "
                        f"the 1024-env vector env >= {GUARD_VECTOR}x CartPole's (paired "
                        "medians; the speed guard of issue #13)")
    args = p.parse_args()
    n_single = 2_000 if args.quick else 50_000
    counts = [1, 16, 256] if args.quick else [1, 16, 256, 1024, 8192]
    budget = 20_000 if args.quick else 4_000_000
    ppo_steps = 1_024 if args.quick else 4_096  # per block

    print(f"machine: {platform.processor() or platform.machine()}, "
          f"{platform.python_implementation()} {platform.python_version()}, "
          f"numpy {np.__version__}, gymnasium {gym.__version__}\n")
    print("| benchmark | TendonArm | anchor | anchor value | ratio |")
    print("|---|---|---|---|---|")
    failures = []
    for label, ours, pend, ratio in single_env(n_single):
        print(f"| single env, {label} (steps/s) | {ours:,.0f} | Pendulum-v1 | {pend:,.0f} "
              f"| {ratio:.2f}x |")
        if ratio < GUARD_SINGLE:
            failures.append(f"single env ({label}) {ratio:.2f}x Pendulum-v1 < {GUARD_SINGLE}x")
    for n, ours, cart, ratio in vector_envs(counts, budget, 4 if args.quick else 16):
        print(f"| vector env, {n} envs (env-steps/s) | {ours:,.0f} | CartPoleVectorEnv "
              f"| {cart:,.0f} | {ratio:.2f}x |")
        if n == 1024 and ratio < GUARD_VECTOR:
            failures.append(f"1024-env vector env {ratio:.2f}x CartPole's < {GUARD_VECTOR}x")
    if not args.no_ppo:
        ours, pend, ratio = ppo_pair(ppo_steps, 2 if args.quick else 8)
        print(f"| SB3 PPO, 1 env DummyVecEnv (timesteps/s) | {ours:,.0f} | Pendulum-v1 "
              f"| {pend:,.0f} | {ratio:.2f}x |")
        nat = native_ppo_rate(4 * ppo_steps, 16)
        print(f"| SB3 PPO, 16 native envs (timesteps/s) | {nat:,.0f} | Pendulum-v1 1 env "
              f"| {pend:,.0f} | {nat / pend:.2f}x |")
    print(f"| state bytes per env (batched: parameters, state, scratch) | "
          f"{state_bytes_per_env()} | | | |")
    if not args.quick:
        peak, added = peak_rss_mb(8192)
        print(f"| 8192 envs: peak RSS of the process / RSS the envs add (MB) | {peak:.0f} / "
              f"{added:.1f} | | | |")
    if args.check:
        print("\nspeed guard: " + ("passed" if not failures else "FAILED: " + "; ".join(
            failures)))
        return 1 if failures else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
