#!/usr/bin/env python
"""Does the second core pay in the way the env is used? The vector env stepped as a
learner steps it, each setting against the serial kernel in the same run.

Patterns:

- **tight**: steps back to back (a benchmark loop);
- **interleaved**: between steps a policy's forward pass on the batch's observations
  (torch, one thread, a 64 × 64 MLP), as collection does;

each on a **quiet** machine and **loaded** (a process spinning on every other core), and
for each ``num_threads`` setting (``default``: None, the env's own choice; ``1``: the
serial kernel; ``2``: OpenMP on two cores). Blocks of ``--block`` steps of each setting
alternate (each setting keeps its env), ``--blocks`` rounds; a setting's time is its
median block. **first calls**: the first ``--block`` steps of a new env, interleaved
(median of the rounds). Prints a table of microseconds a step and the ratio of the
serial kernel's time to each setting's (above 1: faster than serial).

    python benchmarks/second_core.py                  # 256 and 1024 envs, ~2 min
    python benchmarks/second_core.py --envs 1024 --blocks 4
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SETTINGS = {"default": None, "1": 1, "2": 2}


def spinners(count: int) -> list[subprocess.Popen]:
    """``count`` processes that keep a core busy until killed."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]


def policy(n_obs: int):  # noqa: ANN201  (a closure over torch)
    import torch

    torch.set_num_threads(1)
    net = torch.nn.Sequential(torch.nn.Linear(n_obs, 64), torch.nn.Tanh(),
                              torch.nn.Linear(64, 64), torch.nn.Tanh(), torch.nn.Linear(64, 2))

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return np.tanh(net(torch.as_tensor(obs)).numpy()) * 0.2 + 0.15

    return act


def make(n: int, threads: int | None) -> object:
    from tendon_gym.vector import TendonArmVectorEnv

    env = TendonArmVectorEnv(num_envs=n, num_threads=threads)
    env.reset(seed=0)
    return env


def block(env: object, act: object, steps: int, interleaved: bool) -> float:
    """Seconds a step inside ``env.step`` over ``steps`` steps."""
    obs = env.step(np.full((env.num_envs, 2), 0.15))[0]
    total = 0.0
    fixed = np.full((env.num_envs, 2), 0.15)
    for _ in range(steps):
        a = act(obs) if interleaved else fixed
        t = time.perf_counter()
        obs = env.step(a)[0]
        total += time.perf_counter() - t
    return total / steps


def measure(n: int, blocks: int, steps: int) -> list[dict[str, object]]:
    from tendon_gym.vector import TendonArmVectorEnv

    act = policy(TendonArmVectorEnv(num_envs=1).single_observation_space.shape[0])
    rows = []
    for load in ("quiet", "loaded"):
        procs = spinners(max(1, (os.cpu_count() or 2) - 1)) if load == "loaded" else []
        try:
            time.sleep(0.2)
            for pattern in ("tight", "interleaved"):
                envs = {s: make(n, t) for s, t in SETTINGS.items()}
                for env in envs.values():  # the kernels loaded and warm
                    block(env, act, 20, False)
                times: dict[str, list[float]] = {s: [] for s in SETTINGS}
                for _ in range(blocks):
                    for s, env in envs.items():
                        times[s].append(block(env, act, steps, pattern == "interleaved"))
                for env in envs.values():
                    env.close()
                rows.append({"envs": n, "load": load, "pattern": pattern,
                             **{s: float(np.median(v)) for s, v in times.items()}})
            first: dict[str, list[float]] = {s: [] for s in SETTINGS}
            for _ in range(blocks):
                for s, t in SETTINGS.items():
                    env = make(n, t)
                    first[s].append(block(env, act, steps, True))
                    env.close()
                    time.sleep(0.2)  # the last setting's OpenMP threads gone to sleep
            rows.append({"envs": n, "load": load, "pattern": "first calls",
                         **{s: float(np.median(v)) for s, v in first.items()}})
        finally:
            for p in procs:
                p.kill()
                p.wait()
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--envs", type=int, action="append", help="batch sizes (default 256, 1024)")
    p.add_argument("--blocks", type=int, default=6, help="rounds of blocks (default 6)")
    p.add_argument("--block", type=int, default=150, help="steps a block (default 150)")
    args = p.parse_args(argv)
    from tendon_gym.core.compile import warm_up

    warm_up()
    print("| envs | machine | pattern | " + " | ".join(
        f"num_threads={s} (µs/step, x serial)" for s in SETTINGS) + " |")
    print("|---|---|---|" + "---|" * len(SETTINGS))
    for n in args.envs or [256, 1024]:
        for r in measure(n, args.blocks, args.block):
            cells = [f"{r[s] * 1e6:.0f} ({r['1'] / r[s]:.2f}x)" for s in SETTINGS]
            print(f"| {n} | {r['load']} | {r['pattern']} | " + " | ".join(cells) + " |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
