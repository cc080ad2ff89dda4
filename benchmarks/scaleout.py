"""Scale-out on Ray, measured: N short trainings one after another (as ``make models``
runs them without Ray, one at a time) against the same N as Ray tasks on a local Ray of
two workers, then the fault test: two trainings on Ray, one of whose workers is killed
(SIGKILL) after its run's first checkpoint; the retry resumes from it and ends with the
weights of the same run untouched, bit for bit.

    python benchmarks/scaleout.py                       # 6 runs of 20000 decisions
    python benchmarks/scaleout.py --runs 4 --decisions 10000 --out runs/bench_scaleout

Each run is the ``ppo_residual`` recipe (``--recipe``) with a short budget, evaluations
every 5000 decisions on 16 episodes and a checkpoint every 2500. Prints a table and
writes ``OUT/scaleout.json``; the run folders stay in ``OUT``.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SHORT = "eval_freq: 5000\neval_episodes: 16\ncheckpoint_freq: 2500\ncheckpoint_minutes: 1\n"


def _kill_after_checkpoint(run: Path, name: str, found: dict[str, Any]) -> None:
    import psutil
    from tendon_gym.agents.learning.checkpoints import checkpoint_decisions

    deadline = time.time() + 1800
    while time.time() < deadline:
        latest = run / "checkpoints" / "latest.json"
        if latest.exists():
            for p in psutil.process_iter(["cmdline"]):
                if (p.info["cmdline"] or [""])[0] == f"ray::train {name}":
                    time.sleep(float(found.get("wait", 0.0)))
                    found["checkpoint"] = checkpoint_decisions(run)
                    found["since_checkpoint_s"] = time.time() - latest.stat().st_mtime
                    os.kill(p.pid, signal.SIGKILL)
                    found["killed_at_s"] = time.perf_counter() - found["t0"]
                    return
        time.sleep(0.05)


def _same_weights(a: Path, b: Path) -> bool:
    import numpy as np
    from tendon_gym.agents.learning.policies import _algo_class

    ma, mb = (_algo_class("ppo").load(p / "model.zip", device="cpu") for p in (a, b))
    return all(np.array_equal(x.numpy(), y.numpy()) for x, y in
               zip(ma.policy.state_dict().values(), mb.policy.state_dict().values(),
                   strict=True))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=6)
    p.add_argument("--decisions", type=int, default=20_000)
    p.add_argument("--recipe", default="ppo_residual")
    p.add_argument("--out", type=Path, default=Path("runs/bench_scaleout"))
    args = p.parse_args(argv)
    from tendon_gym.agents.common.cluster import connect
    from tendon_gym.agents.common.io import atomic_write_json, atomic_write_text
    from tendon_gym.agents.common.outdir import writing
    from tendon_gym.agents.scaleout import run_name, train_runs

    results: dict[str, Any] = {"runs": args.runs, "decisions": args.decisions,
                               "recipe": args.recipe, "cpus": os.cpu_count()}
    with writing(args.out, "bench_scaleout", overwrite=True) as folder:
        short = args.out / "short.yaml"
        atomic_write_text(short, SHORT)
        extra = ["--decisions", str(args.decisions), "--config", str(short)]
        seeds = list(range(args.runs))

        t0 = time.perf_counter()  # one after another, each a train.py process alone
        for s in seeds:
            folder.add_dir(args.out / "sequential" / run_name(args.recipe, s))
            subprocess.run([sys.executable, str(ROOT / "train.py"), "--config", args.recipe,
                            *extra, "--seed", str(s), "--no-progress", "--threads", "1",
                            "--out", str(args.out / "sequential" / run_name(args.recipe, s))],
                           check=True, stdout=subprocess.DEVNULL)
        results["sequential_s"] = time.perf_counter() - t0
        print(f"{args.runs} runs one after another: {results['sequential_s'] / 60:.2f} min",
              flush=True)

        t0 = time.perf_counter()  # Ray's start included
        ray = connect("local", cpus=2)
        for s in seeds:
            folder.add_dir(args.out / "ray" / run_name(args.recipe, s))
            if s < 2:
                folder.add_dir(args.out / "fault" / run_name(args.recipe, s))
        train_runs([args.recipe], seeds, args.out / "ray", extra=extra, progress=False)
        results["ray_s"] = time.perf_counter() - t0
        print(f"{args.runs} runs on a local Ray of 2 workers: {results['ray_s'] / 60:.2f} min "
              f"({results['sequential_s'] / results['ray_s']:.2f}x)", flush=True)

        found: dict[str, Any] = {"t0": time.perf_counter(), "wait": 1.0}
        name = run_name(args.recipe, 0)
        killer = threading.Thread(target=_kill_after_checkpoint,
                                  args=(args.out / "fault" / name, name, found))
        killer.start()
        res = train_runs([args.recipe], [0, 1], args.out / "fault", extra=extra,
                         progress=False)
        killer.join()
        results["fault_s"] = time.perf_counter() - found["t0"]
        ray.shutdown()
        killed = res[0]
        results["fault"] = {
            "killed_after_s": found.get("killed_at_s"),
            "checkpoint_at_kill": found.get("checkpoint"),
            "seconds_since_that_checkpoint": found.get("since_checkpoint_s"),
            "resumed_from": killed["resumed_from"],
            "same_weights_as_untouched_run": _same_weights(
                args.out / "fault" / name, args.out / "sequential" / name),
            "same_weights_other_run": _same_weights(
                args.out / "fault" / run_name(args.recipe, 1),
                args.out / "sequential" / run_name(args.recipe, 1)),
        }
        atomic_write_json(args.out / "scaleout.json", results)
    f = results["fault"]
    print(f"fault test: 2 runs, {name}'s worker killed {f['killed_after_s']:.0f} s in, "
          f"{f['seconds_since_that_checkpoint']:.1f} s after its checkpoint at "
          f"{f['checkpoint_at_kill']} decisions; the retry resumed from "
          f"{f['resumed_from']}; both runs in {results['fault_s'] / 60:.2f} min; weights "
          f"equal to the untouched runs': {f['same_weights_as_untouched_run']} and "
          f"{f['same_weights_other_run']}")
    print(f"wrote {args.out / 'scaleout.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
