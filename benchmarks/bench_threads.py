#!/usr/bin/env python
"""Vector-env throughput when processes share the cores (issue #13, thread control).

Runs a 1024-env ``TendonArmVectorEnv`` for a fixed time in one process, then in two
processes side by side, for each ``num_threads`` setting, and prints env-steps/s alone,
together, and the ratio together / alone (of the same setting, and of the default
alone). Two training seeds side by side on a 2-core machine are this situation.

    python benchmarks/bench_threads.py            # ~1 min
    python benchmarks/bench_threads.py --seconds 2
"""

from __future__ import annotations

import argparse
import subprocess
import sys

_CHILD = r"""
import sys, time, numpy as np
from tendon_gym.vector import TendonArmVectorEnv
arg = sys.argv[1]
v = TendonArmVectorEnv(num_envs=1024, num_threads=None if arg == "default" else int(arg))
v.reset(seed=0)
a = np.full((1024, 2), 0.15)
for _ in range(50):
    v.step(a)
print("ready", flush=True)
sys.stdin.readline()  # start together
n, t0 = 0, time.perf_counter()
while time.perf_counter() - t0 < float(sys.argv[2]):
    v.step(a)
    n += 1
print(n * 1024 / (time.perf_counter() - t0), flush=True)
"""


def run(setting: str, procs: int, seconds: float) -> float:
    """Total env-steps/s of ``procs`` processes stepping at once."""
    ps = [subprocess.Popen([sys.executable, "-c", _CHILD, setting, str(seconds)],
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
          for _ in range(procs)]
    for p in ps:
        assert p.stdout.readline().strip() == "ready"
    for p in ps:
        p.stdin.write("go\n")
        p.stdin.flush()
    total = sum(float(p.stdout.readline()) for p in ps)
    for p in ps:
        p.wait()
    return total


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=5.0, help="measuring time per run")
    p.add_argument("--settings", nargs="*", default=["default", "1", "2"],
                   help="num_threads values to compare (default: default 1 2)")
    args = p.parse_args()
    rows = []
    alone_default = None
    for s in args.settings:
        alone = run(s, 1, args.seconds)
        both = run(s, 2, args.seconds)
        alone_default = alone if s == "default" else alone_default
        rows.append((s, alone, both))
    print("| num_threads | 1 process (M env-steps/s) | 2 processes together | together / alone "
          "| together / default alone |")
    print("|---|---|---|---|---|")
    for s, alone, both in rows:
        ref = alone_default or alone
        print(f"| {s} | {alone / 1e6:.2f} | {both / 1e6:.2f} | {both / alone:.2f} "
              f"| {both / ref:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
