"""Time to quality: when a training run's selected model first beats its selection
yardstick on every model-selection task.

Read from each run's learning curve (``learning_curve.csv``: every evaluation's wall
time, decisions and, for a recipe with a ``selection_mix``, each task's cost ratio to its
``selection_reference`` on the same selection episodes, seeds 10000+: the paper's
controller, the tracking form, or the strongest same-information controller per task).
A run reaches quality at the first evaluation with every task's ratio below 1
(``--below``).

    python benchmarks/time_to_quality.py agents/models/ppo_residual_s0 runs/my_run ...
    python benchmarks/time_to_quality.py --train ppo_residual --seed 7 --minutes 6

``--train`` first trains the recipe on the given seeds (one run after another, each
alone on the machine; ``--side-by-side`` runs two at once, one per core), each stopped
after ``--minutes`` of training (a checkpoint is kept), and then reads their curves.
Prints a table and, with ``--json``, writes it. The wall times include the periodic
evaluations (they are part of what a user waits for).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tendon_gym.agents.learning.curves import read_curve  # noqa: E402


def time_to_quality(run: Path, below: float = 1.0) -> dict[str, object]:
    """When the run first had every selection task's ratio below ``below``: wall seconds,
    decisions, the ratios then, and the run's best ratios (at its best score)."""
    c = read_curve(Path(run) / "learning_curve.csv")
    tasks = [k[len("ratio_"):] for k in c if k.startswith("ratio_")]
    if not tasks:
        raise ValueError(f"{run}: the learning curve has no per-task ratios (a recipe "
                         "with a selection_mix writes them)")
    ok = np.all([c[f"ratio_{t}"] < below for t in tasks], axis=0)
    first = int(np.argmax(ok)) if ok.any() else None
    best = int(np.argmin(c["eval_score"]))
    return {"run": str(run), "tasks": tasks,
            "seconds": float(c["wall_s"][first]) if first is not None else math.nan,
            "decisions": int(c["decisions"][first]) if first is not None else None,
            "ratios": ({t: float(c[f"ratio_{t}"][first]) for t in tasks}
                       if first is not None else {}),
            "best_seconds": float(c["wall_s"][best]),
            "best_ratios": {t: float(c[f"ratio_{t}"][best]) for t in tasks},
            "trained_seconds": float(c["wall_s"][-1])}


def train(recipe: str, seed: int, out: Path, minutes: float, folder: Any) -> subprocess.Popen:
    """Start ``train.py`` on ``recipe`` and ``seed`` into ``out`` (a run this benchmark
    wrote before is replaced; anything else there is refused), its log beside it."""
    cmd = [sys.executable, str(ROOT / "train.py"), "--config", recipe, "--seed", str(seed),
           "--out", str(out), "--overwrite", "--no-progress"]
    folder.add_dir(out)  # the run's own manifest lists its files
    folder.add(out.with_suffix(".log"))
    log = open(out.with_suffix(".log"), "w")  # noqa: SIM115 - closed with the process
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    proc.deadline = time.time() + 60.0 * minutes  # type: ignore[attr-defined]
    return proc


def wait(procs: list[subprocess.Popen]) -> None:
    """Wait for the runs, stopping each (SIGINT: it checkpoints) at its deadline."""
    while any(p.poll() is None for p in procs):
        for p in procs:
            if p.poll() is None and time.time() > p.deadline:  # type: ignore[attr-defined]
                p.send_signal(signal.SIGINT)
                p.deadline = math.inf  # type: ignore[attr-defined]
        time.sleep(2.0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="*", type=Path,
                   help="run folders (or shipped models, agents/models/NAME)")
    p.add_argument("--train", metavar="RECIPE", help="train this recipe first")
    p.add_argument("--seed", type=int, action="append", help="seeds to train (repeatable)")
    p.add_argument("--minutes", type=float, default=8.0,
                   help="stop each trained run after this many minutes (default 8)")
    p.add_argument("--side-by-side", action="store_true",
                   help="train two runs at once (one per core)")
    p.add_argument("--out", type=Path, default=Path("runs/time_to_quality"),
                   help="folder for the trained runs")
    p.add_argument("--below", type=float, default=1.0,
                   help="quality: every task's ratio below this (default 1)")
    p.add_argument("--json", type=Path, help="also write the table as JSON")
    args = p.parse_args(argv)
    runs = list(args.runs)
    if args.train:
        from tendon_gym.agents.common.outdir import read_manifest, writing

        todo = [args.out / f"{args.train}_s{s}" for s in (args.seed or [0])]
        width = 2 if args.side_by_side else 1
        with writing(args.out, "time_to_quality",
                     resume=read_manifest(args.out) is not None) as folder:
            for i in range(0, len(todo), width):
                group = todo[i:i + width]
                wait([train(args.train, int(r.name.rsplit("_s", 1)[1]), r, args.minutes,
                            folder) for r in group])
        runs += todo
    if not runs:
        p.error("give run folders or --train RECIPE")
    results = [time_to_quality(r, args.below) for r in runs]
    print(f"quality: every selection task's ratio to the run's selection yardstick below "
          f"{args.below:g}\n")
    print("| run | time to quality | decisions then | ratios then | best ratios (at) |")
    print("|---|---|---|---|---|")
    for r in results:
        when = (f"{r['seconds'] / 60:.1f} min" if math.isfinite(r["seconds"])
                else f"not within {r['trained_seconds'] / 60:.1f} min")
        then = ", ".join(f"{t} {v:.2f}" for t, v in r["ratios"].items()) or "–"
        best = ", ".join(f"{t} {v:.2f}" for t, v in r["best_ratios"].items())
        print(f"| {r['run']} | {when} | {r['decisions'] or '–'} | {then} | {best} "
              f"({r['best_seconds'] / 60:.1f} min) |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
